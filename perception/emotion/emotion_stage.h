// The online emotion stage (issue 10 "Online", thesis 7.4): a person's stream of bodies ->
// candidate frames every SamplingOptions::step_s, each classified by the loaded model with its
// motion features over +-window_s (the same rule as training, so a candidate is decided
// window_s after it was seen) -> over the last `smooth_s`, the more expressive share of the
// candidates by motion energy (keep_fraction, 7.4) vote -> at most one estimate per person every
// `emit_every_s`. A hand posture that a priority rule names (7.2.1.2) decides at once instead.
//
// Frames arrive at the tracker's rate, not the training data's: the frame time used for the
// motion features is the mean interval of the person's frames before their first candidate
// (window_s of them), kept until the person starts afresh.
//
// Thread: one caller at a time (the server's emotion follower); no clock: time comes from the
// frames only, so the same frames give the same estimates.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "perception/emotion/body.h"
#include "perception/emotion/classifier.h"
#include "perception/emotion/dataset.h"

namespace hri::emotion {

struct StageOptions {
  SamplingOptions sampling;   // candidates and motion window, as in training
  double smooth_s = 4.0;      // candidates of the last smooth_s vote
  double emit_every_s = 1.0;  // at most one estimate per person per this (<= 1 Hz)
  int min_candidates = 3;     // fewer decided candidates in the window: no estimate yet
  double forget_s = 5.0;      // a gap this long in a person's frames starts them afresh
  std::vector<HandRule> hand_rules = default_hand_rules();
};

struct StageFrame {
  std::string person_id;
  std::int64_t at_us = 0;  // capture time
  Body body;
  std::string left_posture, right_posture;  // "" none
};

struct StageEstimate {
  std::string person_id;
  std::int64_t at_us = 0;  // the frame that completed it
  std::string label;
  std::map<std::string, double> scores;  // each class's share of the votes
  std::string decided_by = "svm";        // svm | hand_rule
  int frames = 0;                        // candidates that voted
  double window_s = 0;
};

class EmotionStage {
 public:
  EmotionStage(Classifier model, StageOptions options = {});

  // One frame; an estimate when one is due. Frames older than the person's last are ignored
  // (counted in stale()).
  std::optional<StageEstimate> push(const StageFrame& frame);

  const Classifier& model() const { return model_; }
  const StageOptions& options() const { return options_; }
  std::int64_t frames() const { return frames_; }
  std::int64_t candidates() const { return candidates_; }
  std::int64_t stale() const { return stale_; }
  std::size_t people() const { return people_.size(); }

 private:
  struct Candidate {
    std::int64_t at_us = 0;
    double energy = 0;
    int decision = -1;
  };
  struct Person {
    std::vector<Body> bodies;
    std::vector<std::int64_t> times;
    std::vector<HandShape> shapes;
    std::vector<Candidate> candidates;
    double dt_s = 0;  // 0 until the first candidate
    std::int64_t next_candidate_us = 0;
    std::int64_t last_emit_us = 0;
    bool emitted = false;
  };
  void decide_candidates(Person& p);

  Classifier model_;
  StageOptions options_;
  std::map<std::string, Person> people_;
  std::int64_t frames_ = 0, candidates_ = 0, stale_ = 0;
};

}  // namespace hri::emotion
