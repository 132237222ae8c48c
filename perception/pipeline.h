// The perception pipeline: one thread that pulls frames from a source, runs the recognisers on
// them and hands their events to a sink (issue "RGB-D sensing"). server/ creates it, connects
// the sink to the log, forwards the log events the source reacts to (robot.say) through
// observe() and a gaze tracker's samples through observe_gaze(), and stops it. When the camera
// rides on a moving robot, server/ sets a camera-pose provider: each frame's CameraModel pose is
// replaced by the provider's pose at the frame's time before any recogniser runs.
//
// The source's health is reported as sensor.status events: started, stalled (no frame for
// stall_after_s), lost (device gone; reopened every reopen_every_s until it is back), recovered,
// ended (a finite source played through), error (a bad frame; at most one such event a second,
// the counters say how many), stopped. A lost sensor never stops the server: the thread keeps
// trying and the rest of hri runs on.
#pragma once

#include <atomic>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "perception/event_sink.h"
#include "perception/hands/hands_stage.h"
#include "perception/identity/identity_stage.h"
#include "perception/pointing/attention.h"
#include "perception/pointing/pointing_stage.h"
#include "perception/presence.h"
#include "perception/sim_skeletons.h"
#include "perception/source.h"
#include "perception/vision/face_tracker.h"

namespace hri {

// One frame's processing cost on the perception thread (the source's own time to deliver the
// frame, e.g. the simulator's rendering, is not in it).
struct FrameTiming {
  std::int64_t frame = 0;
  double face_ms = 0, hands_ms = 0, pointing_ms = 0, attention_ms = 0;
  double total_ms = 0;  // everything from the frame in hand to its events handed to the sink
};

struct PerceptionOptions {
  std::string session = "perception";  // session id stamped on the events
  std::string label = "perception";    // the events' source field
  double stall_after_s = 2.0;          // no frame this long → sensor.status stalled
  double reopen_every_s = 1.0;         // retry period for a lost device
  FaceTrackerOptions face;             // async_detection is turned on for a paced source
  PresenceOptions presence;
  HandsOptions hands;          // hands.enabled = false: no hand tracking or gestures
  PointingOptions pointing;    // pointing.enabled = false (or no hands): no pointing vectors
  AttentionOptions attention;  // attention.enabled = false: no attention vectors (needs no hands)
  // Identification by face (thesis 3.3): off unless asked for (server/ turns it on); the gallery
  // comes from server/ through identity()->set_gallery.
  IdentityStageOptions identity;
  // The simulator's ground-truth joints as body.skeleton events (perception/sim_skeletons.h), at
  // most this many a second per person; 0: none. Frames without truth give nothing.
  double sim_skeleton_hz = 0;
  // Audio the source captured or synthesised (the simulator's speech); called on the perception
  // thread. Unset: clips are counted and dropped (stats().audio_dropped says how many).
  std::function<void(AudioClip)> on_audio;
  // Each frame's cost, on the perception thread (benchmarks); keep it quick. Unset: none.
  std::function<void(const FrameTiming&)> on_frame_timing;
};

struct PerceptionStats {
  std::string state;               // running | stalled | lost | ended | stopped
  std::int64_t frames = 0;         // frames processed
  std::int64_t bad_frames = 0;     // frames the source reported as corrupt
  std::int64_t events = 0;         // events handed to the sink
  std::int64_t sink_errors = 0;    // batches the sink refused (a full log queue)
  std::int64_t audio_clips = 0;    // clips handed to on_audio
  std::int64_t audio_dropped = 0;  // clips with no on_audio to take them
  double fps = 0;                  // frames per second over the last ~2 s
  double face_ms = 0;              // mean face stage cost per frame over the last ~2 s
  double hands_ms = 0;             // mean hands stage cost per frame over the last ~2 s
  double pointing_ms = 0;          // mean pointing stage cost per frame over the last ~2 s
  double attention_ms = 0;         // mean attention stage cost per frame over the last ~2 s
  double frame_p50_ms = 0;         // median whole-frame cost over the last ~2 s (FrameTiming)
  double frame_p99_ms = 0;         // its 99th percentile (the frame budget at 30 fps: 33 ms)
  std::int64_t gaze_samples = 0;   // tracker samples accepted by observe_gaze()
  std::int64_t gaze_refused = 0;   // refused by check_gaze_sample (observe_gaze's Status)
  std::int64_t camera_poses = 0;   // frames whose pose came from the camera-pose provider
};

// The camera's pose at a frame time: sets `camera`'s x, y, height_m, yaw and tilt (intrinsics
// untouched) and returns true, or returns false to keep the source's own pose. Called on the
// perception thread once per frame; must not block for long.
using CameraPoseProvider = std::function<bool(std::int64_t time_us, CameraModel* camera)>;

// Thread-safe: start/stop from the owning thread; observe() and stats() from any thread.
class Perception {
 public:
  // Takes an opened source. Fails when the recognisers cannot be set up (a missing cascade).
  // `sink` must outlive the Perception.
  static Result<std::unique_ptr<Perception>> create(std::unique_ptr<FrameSource> source,
                                                    EventSink& sink,
                                                    const PerceptionOptions& options = {});
  ~Perception();

  // Starts the thread; emits sensor.status started.
  void start();
  // Stops and joins the thread; emits person.left for whoever is present and sensor.status
  // stopped (unless the source had already ended). Idempotent.
  void stop();

  // Queues a log event for the source (the simulator answers robot.say).
  void observe(const Event& e);
  // A gaze tracker's sample (gaze.sample from the log), `occurred_at` its occurrence time: one
  // entry point for both users, the pointing stage (its eye position) and the attention stage
  // (6.1). InvalidArgument (check_gaze_sample's reason) for a bad sample, counted in
  // stats().gaze_refused; the caller logs it.
  Status observe_gaze(const GazeSample& sample, Micros occurred_at);
  // Installs (or, with an empty function, removes) the camera-pose provider; any thread.
  void set_camera_pose(CameraPoseProvider provider);
  // True once a finite source has played through (the thread has ended by itself).
  bool finished() const { return finished_.load(); }
  PerceptionStats stats() const;
  const std::string& source_name() const { return source_name_; }
  // The hands stage, for the sets it matches against and live teaching captures (its set_* and
  // capture() are thread-safe). Null when hands are disabled.
  HandsStage* hands() { return hands_.get(); }
  // The pointing stage, for gaze samples from the log (observe_gaze() is thread-safe). Null when
  // pointing or hands are disabled.
  PointingStage* pointing() { return pointing_.get(); }
  // The attention stage (its stats() are thread-safe). Null when attention is disabled.
  AttentionStage* attention() { return attention_.get(); }
  // The identification stage (set_gallery, set_identity, capture, encode_image are
  // thread-safe). Null when identification is disabled. Its decisions also attribute the events
  // about a person (their envelope's user_id).
  IdentityStage* identity() { return identity_.get(); }

 private:
  Perception(std::unique_ptr<FrameSource> source, std::unique_ptr<FaceTracker> faces,
             std::unique_ptr<HandsStage> hands, std::unique_ptr<PointingStage> pointing,
             std::unique_ptr<AttentionStage> attention, EventSink& sink,
             const PerceptionOptions& options);
  std::vector<Event> flush_stages(Micros at);
  void run(std::stop_token stop);
  void emit(std::vector<Event> batch);
  Event status_event(const std::string& state, const std::string& message, Micros at);

  std::unique_ptr<FrameSource> source_;        // perception thread only, after start()
  std::unique_ptr<FaceTracker> faces_;         // perception thread only
  PresenceTracker presence_;                   // perception thread only
  std::unique_ptr<HandsStage> hands_;          // process() on the perception thread only
  std::unique_ptr<PointingStage> pointing_;    // process() on the perception thread only
  std::unique_ptr<AttentionStage> attention_;  // process() on the perception thread only
  std::unique_ptr<IdentityStage> identity_;    // process() on the perception thread only
  SimSkeletons skeletons_;                     // perception thread only
  EventSink& sink_;
  PerceptionOptions options_;
  std::string source_name_;
  Mode mode_;
  std::atomic<bool> finished_{false};
  bool stopped_ = false;  // owner thread only

  mutable std::mutex mu_;
  std::deque<Event> inbox_;         // GUARDED_BY(mu_)
  PerceptionStats stats_;           // GUARDED_BY(mu_)
  CameraPoseProvider camera_pose_;  // GUARDED_BY(mu_)
  int width_ = 0, height_ = 0;      // perception thread only

  std::jthread thread_;
};

}  // namespace hri
