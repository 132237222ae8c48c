#include "perception/pipeline.h"

#include <algorithm>
#include <chrono>

#include "storage/events/sensing_events.h"

namespace hri {
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

}  // namespace

Result<std::unique_ptr<Perception>> Perception::create(std::unique_ptr<FrameSource> source,
                                                       EventSink& sink,
                                                       const PerceptionOptions& options) {
  if (!source) return Status::InvalidArgument("perception needs a frame source");
  // A paced source's frames come at their own rate: the cascade must not hold one up.
  FaceTrackerOptions face = options.face;
  if (source->paced()) face.async_detection = true;
  auto faces = FaceTracker::create(face);
  if (!faces.ok()) return faces.status().with_context("face tracker");
  std::unique_ptr<HandsStage> hands;
  if (options.hands.enabled) {
    auto h = HandsStage::create(options.hands);
    if (!h.ok()) return h.status().with_context("hands");
    hands = std::move(*h);
  }
  std::unique_ptr<PointingStage> pointing;
  if (hands && options.pointing.enabled) {
    auto pt = PointingStage::create(options.pointing);
    if (!pt.ok()) return pt.status().with_context("pointing");
    pointing = std::move(*pt);
  }
  std::unique_ptr<AttentionStage> attention;
  if (options.attention.enabled) {
    auto at = AttentionStage::create(options.attention);
    if (!at.ok()) return at.status().with_context("attention");
    attention = std::move(*at);
  }
  std::unique_ptr<IdentityStage> identity;
  if (options.identity.enabled) {
    auto id = IdentityStage::create(options.identity);
    if (!id.ok()) return id.status().with_context("identification");
    identity = std::move(*id);
  }
  std::unique_ptr<Perception> p(new Perception(std::move(source), std::move(*faces),
                                               std::move(hands), std::move(pointing),
                                               std::move(attention), sink, options));
  p->identity_ = std::move(identity);
  return p;
}

Perception::Perception(std::unique_ptr<FrameSource> source, std::unique_ptr<FaceTracker> faces,
                       std::unique_ptr<HandsStage> hands, std::unique_ptr<PointingStage> pointing,
                       std::unique_ptr<AttentionStage> attention, EventSink& sink,
                       const PerceptionOptions& options)
    : source_(std::move(source)),
      faces_(std::move(faces)),
      presence_(options.presence),
      hands_(std::move(hands)),
      pointing_(std::move(pointing)),
      attention_(std::move(attention)),
      skeletons_(options.sim_skeleton_hz > 0 ? options.sim_skeleton_hz : 10.0),
      sink_(sink),
      options_(options),
      source_name_(source_->name()),
      mode_(source_->mode()) {
  stats_.state = "created";
}

Perception::~Perception() { stop(); }

std::vector<Event> Perception::flush_stages(Micros at) {
  std::vector<Event> batch = hands_ ? hands_->flush(at) : std::vector<Event>();
  if (pointing_)
    for (Event& e : pointing_->flush(at)) batch.push_back(std::move(e));
  if (attention_)
    for (Event& e : attention_->flush(at)) batch.push_back(std::move(e));
  return batch;
}

void Perception::start() {
  if (thread_.joinable() || stopped_) return;
  {
    std::lock_guard lock(mu_);
    stats_.state = "running";
  }
  emit({status_event("started", "source " + source_name_ + " started", now_micros())});
  thread_ = std::jthread([this](std::stop_token st) { run(st); });
}

void Perception::stop() {
  if (stopped_) return;
  stopped_ = true;
  if (thread_.joinable()) {
    thread_.request_stop();
    thread_.join();
  }
  if (!finished_.load()) {
    const Micros at = now_micros();
    std::vector<Event> batch = flush_stages(at);
    for (Event& e : presence_.leave_all(at, "source_ended")) batch.push_back(std::move(e));
    batch.push_back(status_event("stopped", "perception stopped", at));
    emit(std::move(batch));
  }
  std::lock_guard lock(mu_);
  stats_.state = finished_.load() ? "ended" : "stopped";
}

void Perception::observe(const Event& e) {
  std::lock_guard lock(mu_);
  if (inbox_.size() < 1000) inbox_.push_back(e);
}

Status Perception::observe_gaze(const GazeSample& sample, Micros occurred_at) {
  Status s = check_gaze_sample(sample);
  if (s.ok() && pointing_) s = pointing_->observe_gaze(sample, occurred_at);
  if (s.ok() && attention_) s = attention_->observe_gaze(sample, occurred_at);
  std::lock_guard lock(mu_);
  ++(s.ok() ? stats_.gaze_samples : stats_.gaze_refused);
  return s;
}

void Perception::set_camera_pose(CameraPoseProvider provider) {
  std::lock_guard lock(mu_);
  camera_pose_ = std::move(provider);
}

PerceptionStats Perception::stats() const {
  std::lock_guard lock(mu_);
  return stats_;
}

Event Perception::status_event(const std::string& state, const std::string& message, Micros at) {
  SensorStatus s;
  s.source = source_name_;
  s.state = state;
  s.message = message;
  {
    std::lock_guard lock(mu_);
    s.frames = stats_.frames;
    s.bad_frames = stats_.bad_frames;
    s.fps = stats_.fps;
  }
  s.dropped = source_->dropped_frames();
  s.width = width_;
  s.height = height_;
  Event e;
  e.type = kSensorStatus;
  e.occurred_at = at;
  e.payload = s;
  return e;
}

void Perception::emit(std::vector<Event> batch) {
  if (batch.empty()) return;
  for (Event& e : batch) {
    e.source = options_.label;
    e.session = options_.session;
    e.mode = mode_;
    // Events about an identified person carry their user id (their personal fields are then
    // sealed with that person's key, and erasing them erases these too).
    if (identity_ && !e.user_id && e.payload.is_object()) {
      const auto pid = e.payload.find("person_id");
      if (pid != e.payload.end() && pid->is_string())
        if (std::string user = identity_->user_of(pid->get<std::string>()); !user.empty())
          e.user_id = std::move(user);
    }
  }
  const auto n = static_cast<std::int64_t>(batch.size());
  const Status s = sink_.emit(std::move(batch));
  std::lock_guard lock(mu_);
  if (s.ok())
    stats_.events += n;
  else
    ++stats_.sink_errors;
}

void Perception::run(std::stop_token stop) {
  using std::chrono::milliseconds;
  auto last_frame = Clock::now();
  auto last_reopen = Clock::now();
  auto last_error_event = Clock::now() - std::chrono::hours(1);
  auto window_start = Clock::now();
  std::int64_t window_frames = 0;
  double window_face_ms = 0, window_hands_ms = 0, window_pointing_ms = 0, window_attention_ms = 0;
  std::vector<double> window_total_ms;  // each frame's whole cost in the window
  bool stalled = false, lost = false;
  Micros last_frame_time = 0;

  auto set_state = [&](const char* state) {
    std::lock_guard lock(mu_);
    stats_.state = state;
  };

  while (!stop.stop_requested()) {
    std::deque<Event> inbox;
    {
      std::lock_guard lock(mu_);
      inbox.swap(inbox_);
    }
    for (const Event& e : inbox) source_->observe(e);

    if (lost) {
      if (seconds_since(last_reopen) < options_.reopen_every_s) {
        std::this_thread::sleep_for(milliseconds(50));
        continue;
      }
      last_reopen = Clock::now();
      if (!source_->reopen().ok()) continue;
      lost = false;
      last_frame = Clock::now();
      set_state("running");
      emit({status_event("recovered", "the device is back", now_micros())});
    }

    auto r = source_->next(milliseconds(100));
    if (r.ok()) {
      // The moving camera: the pose at the frame's time, on a copy of the frame (sources hand
      // out immutable frames), before any recogniser sees it.
      CameraPoseProvider pose;
      {
        std::lock_guard lock(mu_);
        pose = camera_pose_;
      }
      if (pose) {
        CameraModel cam = (*r)->camera;
        if (pose((*r)->time_us, &cam)) {
          auto moved = std::make_shared<Frame>(**r);
          moved->camera = cam;
          *r = std::move(moved);
          std::lock_guard lock(mu_);
          ++stats_.camera_poses;
        }
      }
      const Frame& frame = **r;
      width_ = frame.width();
      height_ = frame.height();
      last_frame = Clock::now();
      if (stalled) {
        stalled = false;
        set_state("running");
        emit({status_event("recovered", "frames are arriving again", now_micros())});
      }
      const auto t0 = Clock::now();
      auto faces = faces_->process(frame);
      const double face_ms = seconds_since(t0) * 1e3;
      if (!faces.ok()) {
        {
          std::lock_guard lock(mu_);
          ++stats_.bad_frames;
        }
        if (seconds_since(last_error_event) >= 1.0) {
          last_error_event = Clock::now();
          emit({status_event(
              "error", "frame " + std::to_string(frame.index) + ": " + faces.status().to_string(),
              now_micros())});
        }
        continue;
      }
      std::vector<Event> events = presence_.update(frame, *faces);
      double hands_ms = 0, pointing_ms = 0, attention_ms = 0;
      const auto people = presence_.people();
      if (identity_)
        for (Event& e : identity_->process(frame, people)) events.push_back(std::move(e));
      if (options_.sim_skeleton_hz > 0)
        for (Event& e : skeletons_.process(frame, people)) events.push_back(std::move(e));
      if (hands_) {
        const auto t1 = Clock::now();
        for (Event& e : hands_->process(*r, people)) events.push_back(std::move(e));
        hands_ms = seconds_since(t1) * 1e3;
        if (pointing_) {
          const auto t2 = Clock::now();
          for (Event& e : pointing_->process(frame, people, hands_->latest_hands()))
            events.push_back(std::move(e));
          pointing_ms = seconds_since(t2) * 1e3;
        }
      }
      if (attention_) {
        const auto t3 = Clock::now();
        for (Event& e : attention_->process(frame, people)) events.push_back(std::move(e));
        attention_ms = seconds_since(t3) * 1e3;
      }
      last_frame_time = frame.time_us;
      emit(std::move(events));
      const double total_ms = seconds_since(t0) * 1e3;
      if (options_.on_frame_timing)
        options_.on_frame_timing(
            {frame.index, face_ms, hands_ms, pointing_ms, attention_ms, total_ms});
      window_total_ms.push_back(total_ms);

      for (AudioClip& clip : source_->take_audio()) {
        const bool taken = static_cast<bool>(options_.on_audio);
        if (taken) options_.on_audio(std::move(clip));
        std::lock_guard lock(mu_);
        ++(taken ? stats_.audio_clips : stats_.audio_dropped);
      }

      ++window_frames;
      window_face_ms += face_ms;
      window_hands_ms += hands_ms;
      window_pointing_ms += pointing_ms;
      window_attention_ms += attention_ms;
      std::lock_guard lock(mu_);
      ++stats_.frames;
      const double window = seconds_since(window_start);
      if (window >= 2.0) {
        stats_.fps = window_frames / window;
        stats_.face_ms = window_face_ms / window_frames;
        stats_.hands_ms = window_hands_ms / window_frames;
        stats_.pointing_ms = window_pointing_ms / window_frames;
        stats_.attention_ms = window_attention_ms / window_frames;
        std::sort(window_total_ms.begin(), window_total_ms.end());
        const auto n = window_total_ms.size();
        stats_.frame_p50_ms = window_total_ms[n / 2];
        stats_.frame_p99_ms = window_total_ms[std::min(n - 1, (n * 99 + 99) / 100 - 1)];
        window_total_ms.clear();
        window_start = Clock::now();
        window_frames = 0;
        window_face_ms = 0;
        window_hands_ms = 0;
        window_pointing_ms = 0;
        window_attention_ms = 0;
      }
      continue;
    }

    const Status& s = r.status();
    switch (s.code()) {
      case Status::Code::kTimeout:
        if (!stalled && seconds_since(last_frame) >= options_.stall_after_s) {
          stalled = true;
          set_state("stalled");
          emit({status_event(
              "stalled",
              "no frame for " + std::to_string(options_.stall_after_s) + " s: " + s.message(),
              now_micros())});
        }
        break;
      case Status::Code::kNotFound: {
        const Micros at = last_frame_time ? last_frame_time : now_micros();
        std::vector<Event> batch = flush_stages(at);
        for (Event& e : presence_.leave_all(at, "source_ended")) batch.push_back(std::move(e));
        // An unpaced simulation runs ahead of the wall clock: the end is after its last frame.
        batch.push_back(status_event("ended", s.message(), std::max(now_micros(), at)));
        set_state("ended");
        finished_.store(true);  // before the event, so whoever sees "ended" sees finished()
        emit(std::move(batch));
        return;
      }
      case Status::Code::kUnavailable: {
        lost = true;
        last_reopen = Clock::now();
        set_state("lost");
        std::vector<Event> batch = flush_stages(now_micros());
        for (Event& e : presence_.leave_all(now_micros(), "source_lost"))
          batch.push_back(std::move(e));
        batch.push_back(status_event("lost", s.message(), now_micros()));
        emit(std::move(batch));
        break;
      }
      default: {
        {
          std::lock_guard lock(mu_);
          ++stats_.bad_frames;
        }
        if (seconds_since(last_error_event) >= 1.0) {
          last_error_event = Clock::now();
          emit({status_event("error", s.to_string(), now_micros())});
        }
        break;
      }
    }
  }
}

}  // namespace hri
