// The understanding-and-dialogue reducer "dialogue" (thesis 6.2.3-6.2.5, Figure 6-7): it aligns
// gestures with spoken keywords (fusion/alignment.h), scores every instance of each class of the
// command table per mode and fuses them (fusion/prs.h, fusion/selection.h), decides whether the
// command is complete, missing a class or ambiguous, asks, confirms, infers a missing action, and
// issues commands for the navigation stack, with stop winning over everything.
//
// Inputs (all events): speech.utterance (word maps applied here, per person), pointing.vector,
// attention.vector, gesture.posture, gesture.motion, user.identified, the world model, the
// profile facets it reads (profile.word_map, profile.pointing, profile.alignment), and the
// navigation stack's lifecycle reports. Outputs: fusion.result (every decision with its
// reasoning), dialogue.prompt and robot.say (questions, confirmations, status sentences),
// command.issued, command.stop, robot.status, and profile.pointing (what a confirmed pointing
// selection teaches).
//
// Waiting: an utterance with a keyword that wants a gesture ("that", "there", an object word) is
// decided once event time passes its last such word + wait_s (+ the person's typical lag), so a
// gesture recognised late still counts; event time is the largest occurred_at seen (clock.tick
// included), never the wall clock, so replay decides at the same point. A hand gesture meaning
// an action waits gesture_alone_wait_s for words that may come with it (they join it), and alone
// is confirmed. A question nobody answers is dropped after answer_timeout_s of event time.
//
// Stop: the word "stop" anywhere in an utterance (accepted or rejected by the recogniser, at any
// confidence), a posture or motion gesture meaning stop (a person's own only for that person):
// command.stop is derived from that event at once, preempting the running command and any
// dialogue.
//
// Cancel: operator.request {action: cancel} (POST /api/v1/commands/cancel), the words "cancel" or
// "never mind" heard in an utterance, or the posture "fist" (which the command table leaves
// unmapped; a table that gives it a meaning wins): command.cancelled of the running command
// (unlike stop, no stop manoeuvre: the navigation stack abandons the task), robot.status
// waiting and "Cancelled."; with no command running, a pending question is dropped.
//
// Timeouts: a running command not accepted within accept_timeout_s, or not done within
// done_timeout_s of its command.issued (event time; clock.tick wakes the reducer), becomes
// command.failed ("timed out: ...") and the robot says it could not do it.
//
// Thread: the Reducer contract (the fusion thread; snapshot under the host's lock).
#pragma once

#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "fusion/alignment.h"
#include "fusion/command_table.h"
#include "fusion/selection.h"
#include "fusion/word_map.h"
#include "fusion/world.h"
#include "storage/events/reducer.h"

namespace hri {

inline constexpr char kProfileAlignment[] = "profile.alignment";

struct DialogueOptions {
  AlignmentParams alignment;      // 6.3 (T_w, weights, threshold); lag from the person's profile
  SelectionParams selection;      // 5.6-5.8 and 6.2
  double wait_s = 1.5;            // after the last deictic keyword, for gestures reported late
  double answer_timeout_s = 20;   // an unanswered question is dropped after this (event time)
  double buffer_s = 20;           // deictic gestures and hand gestures kept for alignment
  double merge_s = 2.0;           // an utterance this soon after a waiting one joins it
  double gesture_group_s = 0.8;   // pointing vectors of different methods this close: one gesture
  double posture_repeat_s = 3.0;  // the same posture again within this is the same gesture
  double gesture_window_s = 3.0;  // hand gestures this close to an utterance are its evidence
  double gesture_alone_wait_s = 4.0;  // a gesture meaning an action waits this long for words
  // Timeouts of the running command, event time from its command.issued (0: none): not accepted
  // within accept_timeout_s, or not done within done_timeout_s → command.failed and the robot
  // says so. Off by default here; the server's configuration sets 10 s and 600 s.
  double accept_timeout_s = 0;
  double done_timeout_s = 0;
};

class Dialogue final : public Reducer {
 public:
  // A null table means CommandTable::builtin().
  explicit Dialogue(std::shared_ptr<const CommandTable> table = nullptr,
                    DialogueOptions options = {});
  ~Dialogue() override;

  std::string_view name() const override { return "dialogue"; }
  int version() const override { return 1; }
  void apply(const Event& e, std::vector<Event>* out) override;
  nlohmann::json snapshot() const override;
  Status restore(const nlohmann::json& snapshot) override;
  std::optional<Micros> wake_at() const override;

  struct State;

 private:
  std::shared_ptr<const CommandTable> table_;
  DialogueOptions options_;
  std::unique_ptr<State> s_;
};

}  // namespace hri
