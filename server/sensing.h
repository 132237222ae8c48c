// Wiring of perception into the server (issue "RGB-D sensing"): which source `--source` (or the
// config's `source`) names, the sink that hands perception's events to the log, and the thread
// that forwards robot.say events from the log to the source (the simulator answers them) and
// folds every person's profile.postures / profile.gestures into the sets the hands stage
// matches against (issue "Hands"), hands an external tracker's gaze.sample events to perception
// (Perception::observe_gaze: the pointing stage's eye end and the attention stage; a refused
// sample is reported on stderr and counted in /health), and, with a camera mount configured,
// folds robot.pose so each frame's camera pose is the robot's pose at the frame's time composed
// with the mount (issue "Pointing": the moving camera).
// Created, started and stopped by main's thread.
#pragma once

#include <atomic>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "fusion/world.h"
#include "perception/event_sink.h"
#include "perception/identity/identity_types.h"
#include "perception/source.h"
#include "storage/events/status.h"

namespace hri {

class EventLog;
class Perception;
class People;
struct GalleryEntry;

// What identification matches against: every enrolled person with at least one face, their
// templates decoded (a template of another version is skipped and counted in *skipped).
std::vector<GalleryEntry> gallery_of(const People& people, int* skipped);

// What `source` resolved to.
struct SourcePlan {
  std::string spec;   // empty: no perception
  bool demo = false;  // the auto fallback: the bundled demo scenario, into the demo log
  std::unique_ptr<FrameSource> source;
  std::string message;  // what was decided, for the start-up banner
};

// "none" → no source; "auto" → a Kinect when one answers, else `sim:demo` looping in real time
// (demo = true); anything else → open_source_retrying(spec), so an absent Kinect is a lost
// sensor that may come back, while a bad spec is an error.
Result<SourcePlan> plan_source(const std::string& source, const SourceOptions& options);

// Appends perception's batches to the log without blocking the perception thread.
class LogSink : public EventSink {
 public:
  explicit LogSink(EventLog& log) : log_(log) {}
  Status emit(std::vector<Event> batch) override;
  std::int64_t failed() const { return failed_.load(); }

 private:
  EventLog& log_;
  std::atomic<std::int64_t> failed_{0};  // batches the log refused after accepting them
};

struct PerceptionOptions;
struct CameraModel;

// The robot's pose history (robot.pose folded by fusion's WorldState) and the camera pose it
// gives a frame. Thread-safe: apply() from the forwarder, camera_at() from the perception thread.
class RobotPoses {
 public:
  explicit RobotPoses(CameraMount mount) : mount_(mount) {}
  // Folds one robot.pose event (other types are ignored).
  void apply(const Event& e);
  // Sets `camera`'s pose (x, y, height_m, yaw, tilt in radians) to camera_pose_at(t, mount):
  // the latest robot.pose at or before t, the earliest before any, the room origin before the
  // first one. Intrinsics are untouched. Always true (the mount is configured).
  bool camera_at(Micros t, CameraModel* camera) const;
  std::size_t poses() const;

 private:
  CameraMount mount_;
  mutable std::mutex mu_;
  WorldState world_;       // GUARDED_BY(mu_)
  std::size_t poses_ = 0;  // GUARDED_BY(mu_)
};

// Perception running into the log, with robot.say forwarded back to its source.
class Sensing {
 public:
  explicit Sensing(EventLog& log);
  ~Sensing();
  // Sets up the pipeline on `source` and starts it. Fails when the recognisers cannot be set
  // up (a missing cascade file). With `mount`, the robot.pose events already in the log are
  // folded before the first frame, later ones as they arrive, and the frames' camera poses
  // follow the robot.
  Status start(std::unique_ptr<FrameSource> source, const PerceptionOptions& options,
               std::optional<CameraMount> mount = std::nullopt);
  // Stops perception (its last events are queued to the log) and the forwarder. Idempotent.
  void stop();
  Perception* perception() { return perception_.get(); }
  // The source and its state for GET /api/v1/health: {source, state, frames, fps, bad_frames,
  // dropped_events, face_ms, hands_ms, pointing_ms, attention_ms, hands: {posture_templates,
  // gesture_definitions, postures, gestures}, gaze: {samples, refused, discarded, late},
  // attention: {vectors, head_estimates}, camera: {mount, robot_poses, frames_posed}}. Any
  // thread, once start() has returned.
  nlohmann::json status_json() const;

 private:
  void forward(std::stop_token st);
  // Learns each gallery handed over by forward() (the latest wins): learning 50 people takes
  // seconds, which the forwarder's gaze samples and robot.say events should not wait for.
  void learn_galleries(std::stop_token st);
  void observe_gaze(const Event& e);
  void identified(const Event& e);  // user.identified → the stages that attribute events
  EventLog& log_;
  std::int64_t say_after_ = 0;  // robot.say events up to this seq were before the start
  LogSink sink_;
  std::unique_ptr<RobotPoses> poses_;         // with a camera mount only
  std::atomic<std::int64_t> gaze_errors_{0};  // refused gaze samples reported on stderr
  std::unique_ptr<Perception> perception_;
  std::mutex gallery_mu_;
  std::condition_variable_any gallery_cv_;
  std::optional<std::vector<GalleryEntry>> pending_gallery_;  // GUARDED_BY(gallery_mu_)
  std::jthread gallery_learner_;
  std::jthread forwarder_;
};

}  // namespace hri
