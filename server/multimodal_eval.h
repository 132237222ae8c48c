// `hri eval multimodal [--data DIR] [--fast] [--seed N] [--json] [--every K] [--limit N]
// [--snr DB] [--fit-snr] [--no-postures]` (issue 7 "Evaluation", thesis 6.3): runs the trial set
// (format hri-multimodal-trials/1, tests/data/multimodal/README.md) in the three conditions of 6.3
// through the server's real reducers and reports, per condition, the commands understood at the
// first cycle of the dialogue and the extra turns the others needed.
//
// Each trial runs in a fresh temporary EventLog (real SQLite) with a ReducerHost running
// make_reducers(cfg), in event time: the host does not tick by itself (emit_ticks off); the runner
// steps the trial's scenario (scene + script, accepted by the simulator's parser) at 30 fps of
// scenario time with the simulator's ScriptPlayer, appends the events a recogniser would report
// at the time it would report them, appends a clock.tick when a reducer's wake_at passes, and
// hands every robot.say back to the script, whose waits answer the robot. No wall clock, no
// sleeping: the same trial, seed and build give the same outcome (in the full mode up to
// espeak-ng, whose synthesis varies by a few samples between calls).
//
// Recognisers: `--fast` injects errors at the event level (speech keywords kept with the
// thesis's 74% after word mapping, pointing errors of Table 5-2, attention and posture errors;
// FastErrorModel below, documented in server/README.md). The full mode (the default, the
// reported figure) renders the trial's scenario with the simulator (unpaced, seeded) and runs
// every frame through the real perception stages on the calling thread, in Perception::run's
// order (face tracker, presence, hands, pointing), so the events do not depend on how fast the
// machine is; the simulator's speech (espeak-ng, noise mixed at the scenario's SNR) goes through
// the real pocketsphinx recogniser in domain mode with the vocabulary serve would give it
// (VocabularyFold over the trial's world model). Attention: the attention stage after pointing,
// from its built-in head-pose estimate (the simulator has no gaze tracker: no gaze.sample).
//
// Success at the first cycle: the first command issued is the expected one (action and targets,
// or a floor spot within the tolerance) and the only question before it, if any, was its
// confirmation (answered yes). Extra turns: the questions the dialogue asked before the expected
// command was issued, not counting its confirmation; "never" when it was not issued.
//
// Thread: every function runs on the calling thread (each trial owns its log and host; the full
// mode's shared recogniser serialises its own calls).
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "server/config.h"
#include "storage/events/evaluation.h"
#include "storage/events/status.h"

namespace hri::speech {
class Recognizer;
}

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
  double face_error_m = 0.03;        // face.tracked position: per-axis standard deviation
  static FastErrorModel perfect();   // every error zero, every recognition made
};

// The full mode's noise level: the SNR at which pocketsphinx got about 74% of the keywords of
// the fitting trials right after word mapping (`hri eval multimodal --fit-snr`: the even-index
// trials of every file; server/README.md "hri eval multimodal" has the table). 10 dB: 624/851 =
// 0.733 with the grammar and world-model vocabulary of 2026-12-25 (15 dB, the earlier value,
// now gives 0.799, beyond the thesis's 0.736).
inline constexpr double kFullModeSnrDb = 10.0;

struct MultimodalOptions {
  bool fast = true;        // event-level error injection; false: the full mode
  FastErrorModel errors;   // --fast only
  std::uint64_t seed = 1;  // every random draw derives from (seed, trial id)
  bool progress = false;   // a line per trial on stderr
  // Full mode: the speech SNR (dB) of every trial; unset: a scene's own speech.snr_db, else
  // kFullModeSnrDb.
  std::optional<double> snr_db;
  // Full mode: the recogniser, loaded once by the caller and used for every trial (the domain
  // vocabulary is set per trial); null: run_multimodal_trial opens one for the trial.
  speech::Recognizer* recogniser = nullptr;
  // Full mode, a diagnostic (not the reported figure): perception's gesture.posture events are
  // not appended (noted in `heard` as dropped), to show what spurious postures cost.
  bool drop_postures = false;
};

struct TrialOutcome {
  std::string id, condition, kind;       // kind: object | navigation
  bool first_cycle = false;              // success at the first cycle (see above)
  bool succeeded = false;                // the expected command was issued at some point
  int extra_turns = 0;                   // questions before it, its confirmation not counted
  int keywords = 0, keywords_right = 0;  // spoken keywords of the commands (not the lone yes/no
                                         // answers) and those heard right (full: after word
                                         // mapping, keywords_right() of fusion/word_map.h)
  int answers = 0, answers_right = 0;    // full mode: lone "yes"/"no" answers, heard as said
  std::int64_t frames = 0;               // full mode: frames rendered and perceived
  // Full mode, wall clock for the whole trial (not a result: the outcome does not depend on it):
  // rendering, the perception stages, recognition.
  double render_ms = 0, perception_ms = 0, speech_ms = 0;
  std::string issued;                   // the first command issued ("bring cup2"), or ""
  std::vector<std::string> robot_said;  // every robot.say text, in order
  std::vector<std::string> decisions;   // each fusion.result's summary, in order
  std::vector<std::string> heard;       // the inputs as reported: "speech: give(0.81) cup(0.77)",
                                        // "pointing eye_hand 9.5 deg", "attention 4.1 deg", ...
  nlohmann::json to_json() const;
};

// Runs one trial. Errors: the scenario does not parse, the log cannot be opened, a reducer's
// event is refused by the catalogue; full mode: the perception stages or the recogniser cannot
// be set up (a missing cascade, no pocketsphinx model: Unavailable), espeak-ng cannot speak
// (the utterance is then reported in `heard` as not synthesised, and heard as nothing).
Result<TrialOutcome> run_multimodal_trial(const TrialSet& set, size_t index, const Config& cfg,
                                          const MultimodalOptions& options);

// The eval task: --data DIR (default: the source tree's tests/data/multimodal), --fast, --seed;
// full mode: --snr DB, and the subset: the odd-index trials of each file (the even ones fitted
// the SNR), of those every K-th (--every K: odd index i with ((i − 1) / 2) % K == 0), at most N
// per file (--limit N); --fast runs every trial (--every K: i % K == 0; --limit N). --fit-snr:
// the fit itself (keyword rate per SNR on the first command of each even-index trial).
// Metrics: speech=n/m natural=n/m deliberate=n/m (conditions absent from the data are left out).
Result<EvalOutcome> eval_multimodal(const EvalArgs& args);

}  // namespace hri
