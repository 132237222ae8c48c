// The simulator's ground-truth joints as a skeleton tracker would report them (issue 10 "Body
// joints": Debian packages no Kinect skeleton tracker, so on the simulated scene the truth stands
// in for one): each frame's truth people with joints become `body.skeleton` events in the Kinect
// SDK's 20-joint set (room metres, z up), attributed to the presence person whose face is nearest
// the truth head (within 0.5 m), at most `rate_hz` per person. Spine is the truth's `spine` joint
// (the pelvis-neck midpoint, or a recorded motion's chest: perception/sim/README.md
// "play_motion"), that midpoint when the truth has none. Frames without truth (a Kinect, a
// recording without it) give nothing.
//
// Thread: the perception thread only.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "perception/frame.h"
#include "perception/presence.h"
#include "storage/events/event.h"

namespace hri {

class SimSkeletons {
 public:
  explicit SimSkeletons(double rate_hz = 10.0)
      : period_us_(static_cast<std::int64_t>(1e6 / rate_hz)) {}
  // The body.skeleton events of this frame (type, payload, occurred_at set).
  std::vector<Event> process(const Frame& frame, const std::map<std::string, PersonState>& people);

 private:
  std::int64_t period_us_;
  std::map<std::string, std::int64_t> last_;  // person → frame time of their last skeleton
};

}  // namespace hri
