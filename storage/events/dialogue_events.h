// Typed payloads of the Understanding-and-dialogue issue's event types (DESIGN "Events and who
// owns them"): the decisions fusion derives (fusion.result, dialogue.prompt, command.issued,
// command.stop, robot.status) and the lifecycle reports the navigation stack posts
// (command.accepted, command.progress, command.done, command.failed, command.cancelled).
// Schemas: schema/<type>.v1.json.
//
// A decision event carries its whole reasoning (the PRS of every candidate per class and mode,
// the weights, the alignment chosen, the rule that fired) as JSON built by fusion/fusion.h and
// fusion/dialogue.h; the structs here give the fields every reader relies on. Command ids are
// deterministic ("cmd-<seq of the decision's cause>"), so a replay derives the same ids.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "storage/events/event.h"

namespace hri {

inline constexpr char kFusionResult[] = "fusion.result";
inline constexpr char kDialoguePrompt[] = "dialogue.prompt";
inline constexpr char kCommandIssued[] = "command.issued";
inline constexpr char kCommandStop[] = "command.stop";
inline constexpr char kCommandAccepted[] = "command.accepted";
inline constexpr char kCommandProgress[] = "command.progress";
inline constexpr char kCommandDone[] = "command.done";
inline constexpr char kCommandFailed[] = "command.failed";
inline constexpr char kCommandCancelled[] = "command.cancelled";
inline constexpr char kRobotStatus[] = "robot.status";

// One execution step of a command (the translation table of 6.2.5: "bring me that cup" →
// localise cup 3, grasp it, go to the user).
struct CommandStep {
  std::string op;      // localise | grasp | release | place | go_to | turn | go_to_user | stop
  std::string target;  // object id, place name, direction, "user", or ""
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(CommandStep, op, target)

struct CommandTarget {         // where a command goes or what it moves
  std::string kind;            // object | place | spot | direction
  std::string id;              // object id, place name, direction word; "" for a spot
  double x = 0, y = 0, z = 0;  // room metres (object position, place pose, floor spot)
  double yaw_deg = 0;          // place heading
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(CommandTarget, kind, id, x, y, z, yaw_deg)

struct CommandIssued {
  std::string command_id;  // "cmd-<seq>"
  std::string action;      // a command-table action ("pick_up", "bring", "go_to", "turn", …)
  std::vector<CommandTarget> targets;  // in the order of the action's classes
  std::vector<CommandStep> steps;
  std::string text;        // what the robot understood, in words ("bring cup 3 to you")
  std::string turn;        // the dialogue turn it came from
  bool confirmed = false;  // the person said yes to it
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(CommandIssued, command_id, action, targets, steps,
                                                text, turn, confirmed)

struct CommandStop {
  std::string command_id;          // "stop-<seq>": a stop is a command too, and is acknowledged
  std::vector<std::string> stops;  // the commands it preempts (may be empty: nothing running)
  std::string mode;                // speech | posture | motion | api
  std::string trigger;             // the word, posture or gesture that meant stop
  double confidence = 0;           // of that recognition, whatever it was (6.2.4: any wins)
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(CommandStop, command_id, stops, mode, trigger,
                                                confidence)

// A lifecycle report from the navigation stack (command.accepted|progress|done|failed|cancelled).
struct CommandReport {
  std::string command_id;
  std::string message;  // free text from the navigation stack
  int step = 0;         // progress: the step now running (1-based); 0 unknown
  double fraction = 0;  // progress: 0..1 of the whole command
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(CommandReport, command_id, message, step, fraction)

struct RobotStatus {
  std::string state;       // waiting | asking | working | finished | failed | stopped
  std::string command_id;  // the command it is about, "" none
  std::string holding;     // object id in the robot's hand, "" none
  std::string text;        // the status sentence ("task finished")
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(RobotStatus, state, command_id, holding, text)

}  // namespace hri
