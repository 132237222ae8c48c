// The task-oriented command table (thesis 6.2.4.1, Table 6-1) as configuration: for each action
// the classes it needs (object, place, direction), the words and gestures that name it, whether
// it is confirmed before it runs, and its translation into execution steps (6.2.5); plus the
// fusion weights (6.4, 6.7), the tie margin, the direction, deictic, region and yes/no words, and
// what each hand posture or motion gesture means. The default is fusion/models/command_table.json
// (compiled in); a deployment may load its own. Format "hri-command-table/1", documented in
// fusion/models/README.md.
//
// Thread: immutable once parsed; share it freely.
#pragma once

#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "storage/events/status.h"

namespace hri {

enum class CommandClass { kObject, kPlace, kDirection };
std::string_view to_string(CommandClass c);  // object | place | direction
std::optional<CommandClass> parse_command_class(std::string_view s);

struct ActionStep {
  std::string op;      // localise | grasp | release | place | go_to | turn | go_to_user | stop
  std::string target;  // a class name (object, place, direction), "user", or ""
};

struct ActionDef {
  std::string name;                               // "pick_up"
  std::vector<std::vector<std::string>> phrases;  // each a word sequence ("pick up" → pick, up)
  std::vector<CommandClass> needs;                // in order
  bool risky = false;                             // confirmed first under confirm = "risky"
  bool when_holding = false;                      // inferred when the robot holds the object named
  bool stop = false;  // the stop command: preempts everything, never confirmed
  std::vector<ActionStep> steps;
  std::string text;  // "pick up {object}": what the robot understood, in words
  bool needs_class(CommandClass c) const;
};

// What a posture or motion gesture (by its name) means.
struct GestureMeaning {
  std::string action;     // an action name, or ""
  std::string direction;  // a direction word, or ""
  std::string answer;     // "yes" | "no" | ""
};

struct FusionWeights {
  double speech = 0.5, pointing = 0.35, gaze = 0.15;  // 6.7 for objects and places
  double posture = 0.35, motion = 0.35;               // 6.7 for actions and directions
};

struct SpeechWeights {  // 6.4, and `side` for "on the left/right" (fusion/prs.h)
  double colour = 0.3, type = 0.5, region = 0.2, side = 0.2;
};

enum class ConfirmPolicy { kAlways, kRisky, kNever };

class CommandTable {
 public:
  // Parses and checks a table: every action's needs name a known class, every gesture names a
  // known action or direction, weights are in [0, 1]. InvalidArgument naming the JSON pointer of
  // the first problem and `name` (the file) otherwise.
  static Result<CommandTable> parse(std::string_view json_text, std::string_view name);
  // The compiled-in default (fusion/models/command_table.json); throws std::logic_error if it does
  // not parse (a build defect).
  static const CommandTable& builtin();

  const std::vector<ActionDef>& actions() const { return actions_; }
  const ActionDef* action(std::string_view name) const;
  const ActionDef* stop_action() const;  // null when the table has none
  const std::vector<std::string>& directions() const { return directions_; }
  bool is_direction(std::string_view w) const;
  bool is_object_deictic(std::string_view w) const;  // this, that, …
  bool is_place_deictic(std::string_view w) const;   // here, there
  bool is_region(std::string_view w) const;
  bool is_yes(std::string_view w) const;
  bool is_no(std::string_view w) const;
  const GestureMeaning* gesture(std::string_view name) const;
  const FusionWeights& weights() const { return weights_; }
  const SpeechWeights& speech_weights() const { return speech_weights_; }
  double tie_margin() const { return tie_margin_; }
  ConfirmPolicy confirm() const { return confirm_; }
  bool must_confirm(const ActionDef& a) const;
  // When several actions fit the classes given without an action word, the first of these that
  // fits is inferred (after what the person has asked for before); empty: ask instead.
  const std::vector<std::string>& infer_prefer() const { return infer_prefer_; }
  // Every word the table knows (action phrase words, directions, deictics, regions, answers): the
  // command part of the keyword set word maps keep.
  std::set<std::string> words() const;

 private:
  std::vector<ActionDef> actions_;
  std::vector<std::string> directions_;
  std::vector<std::string> infer_prefer_;
  std::set<std::string, std::less<>> object_deictic_, place_deictic_, regions_, yes_, no_;
  std::map<std::string, GestureMeaning, std::less<>> gestures_;
  FusionWeights weights_;
  SpeechWeights speech_weights_;
  double tie_margin_ = 0;
  ConfirmPolicy confirm_ = ConfirmPolicy::kRisky;
};

}  // namespace hri
