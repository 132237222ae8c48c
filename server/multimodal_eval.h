// `hri eval multimodal [--data DIR] [--fast] [--seed N] [--json]` (issue 7 "Evaluation", thesis
// 6.3): runs the trial set (format hri-multimodal-trials/1, tests/data/multimodal/README.md) in
// the three conditions of 6.3 through the server's real reducers and reports, per condition, the
// commands understood at the first cycle of the dialogue and the extra turns the others needed.
//
// Each trial runs in a fresh temporary EventLog (real SQLite) with a ReducerHost running
// make_reducers(cfg), in event time: the host does not tick by itself (emit_ticks off); the runner
// steps the trial's scenario (scene + script, accepted by the simulator's parser) at 30 fps of
// scenario time with the simulator's ScriptPlayer, appends the events a recogniser would report
// at the time it would report them, appends a clock.tick when a reducer's wake_at passes, and
// hands every robot.say back to the script, whose waits answer the robot. No wall clock, no
// sleeping: the same trial, seed and build give the same outcome.
//
// Recognisers: `--fast` injects errors at the event level (speech keywords kept with the
// thesis's 74% after word mapping, pointing errors of Table 5-2, attention and posture errors;
// FastErrorModel below, documented in server/README.md). The full mode (frames into
// perception, synthesised speech into pocketsphinx) needs perception's pointing stage, which is
// not on main yet: it refuses with a message saying so.
//
// Success at the first cycle: the first command issued is the expected one (action and targets,
// or a floor spot within the tolerance) and the only question before it, if any, was its
// confirmation (answered yes). Extra turns: the questions the dialogue asked before the expected
// command was issued, not counting its confirmation; "never" when it was not issued.
//
// Thread: every function runs on the calling thread (each trial owns its log and host).
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "server/config.h"
#include "storage/events/evaluation.h"
#include "storage/events/status.h"

namespace hri {

inline constexpr char kMultimodalTrialsFormat[] = "hri-multimodal-trials/1";

// One file of trials: its scenes (by id) and trials, as parsed JSON.
struct TrialSet {
  std::string path;       // the file it came from
  std::string condition;  // speech | natural | deliberate
  nlohmann::json scenes;  // id → static part of an hri-scenario/1
  nlohmann::json trials;  // array
};

// Parses one trial file. InvalidArgument naming the file and the JSON pointer of the problem
// (wrong format, a trial naming an unknown scene, a bad expect, a missing field).
Result<TrialSet> parse_trial_set(const std::string& json_text, const std::string& path);
// Every *.json of `dir` in the format, in file-name order. NotFound when none is there.
Result<std::vector<TrialSet>> load_trial_sets(const std::string& dir);

// The hri-scenario/1 document of trial `index`: its scene, its script, its duration, a fixed
// start time (start_time_us), named by the trial id.
nlohmann::json assemble_scenario(const TrialSet& set, size_t index);

// The --fast recognisers' error model; the defaults are the thesis's figures (server/README.md
// "hri eval multimodal" says where each comes from). All-zero errors give perfect recognisers:
// what the trial design and the dialogue alone allow.
struct FastErrorModel {
  double keyword_right = 437.0 / 594.0;  // 6.3.2.1: keywords right after word mapping
  double wrong_replaced = 0.35;    // a wrong keyword that has a confusable one: replaced by it
  double dropped_rejected = 0.5;   // a dropped keyword still shows among the rejected words
  double function_kept = 0.7;      // a non-keyword is heard (the dialogue ignores it)
  double eye_hand_error_deg = 12;  // Table 5-2 (Kinect): mean angular error, eye/face-hand line
  double forearm_error_deg = 20;   //   and forearm direction
  double eye_hand_missed = 6.0 / 90, forearm_missed = 10.0 / 90;  // Table 5-2 MD / overall
  double gaze_error_deg = 8;         // attention vector: mean angular error
  double gaze_missed = 0.10;         // a look that gives no attention vector
  double posture_recognised = 0.85;  // a held turn_left / turn_right posture is recognised
  static FastErrorModel perfect();   // every error zero, every recognition made
};

struct MultimodalOptions {
  bool fast = true;        // event-level error injection (the only mode that runs for now)
  FastErrorModel errors;   // --fast only
  std::uint64_t seed = 1;  // every random draw derives from (seed, trial id)
  bool progress = false;   // a line per trial on stderr
};

struct TrialOutcome {
  std::string id, condition, kind;       // kind: object | navigation
  bool first_cycle = false;              // success at the first cycle (see above)
  bool succeeded = false;                // the expected command was issued at some point
  int extra_turns = 0;                   // questions before it, its confirmation not counted
  int keywords = 0, keywords_right = 0;  // --fast: spoken keywords and those heard right
  std::string issued;                    // the first command issued ("bring cup2"), or ""
  std::vector<std::string> robot_said;   // every robot.say text, in order
  std::vector<std::string> decisions;    // each fusion.result's summary, in order
  std::vector<std::string> heard;        // the inputs as reported: "speech: give(0.81) cup(0.77)",
                                         // "pointing eye_hand 9.5 deg", "attention 4.1 deg", ...
  nlohmann::json to_json() const;
};

// Runs one trial. Errors: the scenario does not parse, the log cannot be opened, a reducer's
// event is refused by the catalogue.
Result<TrialOutcome> run_multimodal_trial(const TrialSet& set, size_t index, const Config& cfg,
                                          const MultimodalOptions& options);

// The eval task: --data DIR (default: the source tree's tests/data/multimodal), --fast, --seed.
// Metrics: speech=n/m natural=n/m deliberate=n/m (conditions absent from the data are left out).
Result<EvalOutcome> eval_multimodal(const EvalArgs& args);

}  // namespace hri
