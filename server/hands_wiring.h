// Wiring of the Hands issue into the server: the teaching routes' HandTeacher (api/teaching.h)
// made of perception's teaching functions, and the sets the hands stage matches against, built
// from the generic ones and every person's profile.postures / profile.gestures (folded by
// fusion's HandProfiles, DESIGN "Folders").
#pragma once

#include <functional>
#include <memory>
#include <string>

#include "api/teaching.h"
#include "fusion/hand_profiles.h"
#include "perception/hands/teaching.h"

namespace hri {

class HandsStage;

// Request forms are in api/README.md ("Teaching"). `live` may be null (no camera pipeline):
// live captures then answer Unavailable. Thread-safe.
class PerceptionTeacher final : public HandTeacher {
 public:
  PerceptionTeacher(HandsStage* live, TeachingOptions options = {});
  Result<Taught> posture(const std::string& user_id, const nlohmann::json& request,
                         const std::function<void()>& ask) override;
  Result<Taught> gesture(const std::string& user_id, const nlohmann::json& request,
                         const std::function<void()>& ask) override;

 private:
  // A live capture of `live`'s duration (default_s); wait_raised_s/settle_s as HandsStage's.
  Result<HandCapture> capture(const nlohmann::json& live, double default_s,
                              const std::function<void()>& ask, double wait_raised_s = 0,
                              double settle_s = 0);
  HandsStage* live_;
  TeachingOptions options_;
};

// Hands the stage the generic sets plus every person's own from `profiles`. A person's item
// that does not parse is skipped and counted in *skipped (the rest still apply).
Status apply_hand_profiles(const HandProfiles& profiles, HandsStage& stage, int* skipped);

}  // namespace hri
