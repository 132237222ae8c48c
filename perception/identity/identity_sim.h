// Identification on simulated scenes (issue 8 "Evaluation": two people of different heights with
// similar faces, the height cue deciding), through the whole perception pipeline: the people are
// enrolled by the identity stage's learning-mode capture, then identified in fresh runs (other
// seeds). The simulator renders the same face for the same skin and hair, and the two people's
// enrolment crops are pooled so that their galleries are identical (twins): only the measured
// height can tell them apart. Pairs whose heights differ by more than twice the tolerance should
// be decided by the height cue (face+height, the right person); pairs of the same height should
// come out ambiguous, with both as candidates (the dialogue then asks).
//
// Thread: any; each call runs its own pipelines.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "perception/identity/identity_stage.h"
#include "storage/events/status.h"

namespace hri {

struct SimIdentityTrial {
  double height_a = 0, height_b = 0;  // metres
  std::string skin = "medium";
};

struct SimIdentityResult {
  int probes = 0;          // identifications asked for
  int height_decided = 0;  // face+height, right person (pairs of different heights)
  int ambiguous = 0;       // ambiguous with both candidates (pairs of the same height)
  int expected_height = 0, expected_ambiguous = 0;
  int wrong = 0;                                  // another person named
  nlohmann::json rows = nlohmann::json::array();  // one per probe
};

// Plays one person (`id`, `height`, `skin`) standing 2.3 m from the camera for `duration_s`
// through perception with identification on and `gallery`; `capture` > 0 takes that many crops
// of them first (learning mode). The events perception emitted and the crops. With
// `late_gallery_s` >= 0 the scene plays in real time with IdentityStageOptions::wait_for_gallery
// and `gallery` is handed over only that many seconds after the start (as the server does).
struct SimPlay {
  std::vector<Event> events;
  std::vector<StorableFace> captured;
};
Result<SimPlay> play_identity_scene(const std::string& id, double height, const std::string& skin,
                                    double duration_s, std::vector<GalleryEntry> gallery,
                                    int capture, std::uint64_t seed, double leave_at = 0,
                                    double back_after = 0, double late_gallery_s = -1);

// The protocol over `trials` (default: five pairs of different heights and two of the same).
Result<SimIdentityResult> eval_identity_sim(std::vector<SimIdentityTrial> trials = {},
                                            std::uint64_t seed = 1);

}  // namespace hri
