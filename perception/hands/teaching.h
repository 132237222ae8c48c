// Turning a person's demonstrations into their own posture templates and gesture definitions
// (issue "Hands", "Teaching"): from uploaded frames, from a folder written by `hri record`, or
// from a live capture of the hands stage (hands_stage.h). server/ adapts these to the API's
// HandTeacher (api/teaching.h).
//
// Thread: any; the functions only read their arguments (and the files they are given).
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "perception/frame.h"
#include "perception/hands/hand_depth.h"
#include "perception/hands/hand_tracker.h"
#include "perception/hands/hand_types.h"
#include "perception/hands/hands_stage.h"
#include "perception/hands/motion_gestures.h"
#include "perception/hands/postures.h"

namespace hri {

struct TeachingOptions {
  PostureOptions posture;
  HandDepthOptions depth;  // finds the hand in a frame that does not say where it is
  HandTrackerOptions tracker;
  LearnOptions learn;
  int max_frames = 12;  // frames of a recording used for a posture template
  // A live posture: the capture starts when the person raises a hand, at most this long after
  // the request (the robot asks first, and saying the request takes ~3 s), and shots are taken
  // from settle_s after the raise (the hand comes up in ~0.5 s and forms the posture).
  double live_raise_wait_s = 10;
  double live_settle_s = 0.5;
};

// A frame from encoded images: colour PNG or JPEG, and depth as a 16-bit PNG of millimetres
// registered to it, both of the camera's size. InvalidArgument naming which image is bad.
Result<FramePtr> decode_frame(std::string_view colour, std::string_view depth,
                              const CameraModel& camera = {});

// A template from frames of one hand shape: the hand in each frame is `hands[i]` when given
// (hands is empty or as long as frames), else the nearest hand by depth (4.1-4.2). With several
// frames the template is the medoid of their shapes. InvalidArgument when no frame shows a hand.
Result<PostureTemplate> posture_template_from_frames(
    const std::vector<FramePtr>& frames, const std::vector<std::optional<HandObservation>>& hands,
    const std::string& name, const std::string& variant, const std::string& owner,
    const TeachingOptions& options = {});

// Up to max_frames frames of a recorded folder, spread evenly over it. NotFound / Corruption as
// the recorded source reports them.
Result<std::vector<FramePtr>> read_recorded_frames(const std::string& dir, int max_frames);

// The trajectory (gesture frame) of the hand that moved most in a recorded folder: the face by
// the face tracker, both hands by the particle filter. InvalidArgument when no face was found
// or no hand was tracked.
Result<std::vector<TimedPosition>> hand_trajectory_from_recording(
    const std::string& dir, const TeachingOptions& options = {});

// The longer (by path length) of a capture's two hand trajectories; empty when neither moved.
std::vector<TimedPosition> moving_trajectory(const std::array<std::vector<TimedPosition>, 2>& t);

}  // namespace hri
