// Wiring of perception into the server (issue "RGB-D sensing"): which source `--source` (or the
// config's `source`) names, the sink that hands perception's events to the log, and the thread
// that forwards robot.say events from the log to the source (the simulator answers them) and
// folds every person's profile.postures / profile.gestures into the sets the hands stage
// matches against (issue "Hands").
// Created, started and stopped by main's thread.
#pragma once

#include <atomic>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "perception/event_sink.h"
#include "perception/source.h"
#include "storage/events/status.h"

namespace hri {

class EventLog;
class Perception;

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

// Perception running into the log, with robot.say forwarded back to its source.
class Sensing {
 public:
  explicit Sensing(EventLog& log);
  ~Sensing();
  // Sets up the pipeline on `source` and starts it. Fails when the recognisers cannot be set
  // up (a missing cascade file).
  Status start(std::unique_ptr<FrameSource> source, const PerceptionOptions& options);
  // Stops perception (its last events are queued to the log) and the forwarder. Idempotent.
  void stop();
  Perception* perception() { return perception_.get(); }
  // The source and its state for GET /api/v1/health: {source, state, frames, fps, bad_frames,
  // dropped_events, face_ms, hands_ms, hands: {posture_templates, gesture_definitions, postures,
  // gestures}}. Any thread, once start() has returned.
  nlohmann::json status_json() const;

 private:
  void forward(std::stop_token st);
  EventLog& log_;
  std::int64_t say_after_ = 0;  // robot.say events up to this seq were before the start
  LogSink sink_;
  std::unique_ptr<Perception> perception_;
  std::jthread forwarder_;
};

}  // namespace hri
