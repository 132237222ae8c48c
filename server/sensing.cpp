#include "server/sensing.h"

#include <cstdio>

#include "fusion/hand_profiles.h"
#include "perception/pipeline.h"
#include "server/hands_wiring.h"
#include "storage/event_log.h"

namespace hri {

Result<SourcePlan> plan_source(const std::string& source, const SourceOptions& options) {
  SourcePlan plan;
  if (source == "none") {
    plan.message = "perception off (source none)";
    return plan;
  }
  if (source == "auto") {
    auto kinect = open_source("kinect", options);
    if (kinect.ok()) {
      plan.spec = "kinect";
      plan.source = std::move(*kinect);
      plan.message = "source kinect";
      return plan;
    }
    SourceOptions demo = options;
    demo.loop = true;
    demo.realtime = true;
    auto sim = open_source("sim:demo", demo);
    if (!sim.ok()) return sim.status().with_context("the bundled demo scenario");
    plan.spec = "sim:demo";
    plan.demo = true;
    plan.source = std::move(*sim);
    plan.message = "no Kinect (" + kinect.status().message() +
                   "): playing the bundled demo scenario (sim:demo, simulated mode)";
    return plan;
  }
  auto opened = open_source_retrying(source, options);
  if (!opened.ok()) return opened.status();
  plan.spec = source;
  plan.source = std::move(*opened);
  plan.message = "source " + source;
  return plan;
}

Status LogSink::emit(std::vector<Event> batch) {
  return log_.append_async(std::move(batch), [this](Result<AppendResult> r) {
    if (!r.ok()) {
      if (failed_.fetch_add(1) < 10)
        std::fprintf(stderr, "hri: perception events not stored: %s\n",
                     r.status().to_string().c_str());
    }
  });
}

Sensing::Sensing(EventLog& log) : log_(log), sink_(log) {}

Sensing::~Sensing() { stop(); }

Status Sensing::start(std::unique_ptr<FrameSource> source, const PerceptionOptions& options) {
  auto p = Perception::create(std::move(source), sink_, options);
  if (!p.ok()) return p.status();
  perception_ = std::move(*p);
  say_after_ = log_.last_seq();
  perception_->start();
  forwarder_ = std::jthread([this](std::stop_token st) { forward(st); });
  return Status::Ok();
}

void Sensing::stop() {
  if (forwarder_.joinable()) {
    forwarder_.request_stop();
    forwarder_.join();
  }
  if (perception_) perception_->stop();
}

nlohmann::json Sensing::status_json() const {
  if (!perception_) return nullptr;
  const PerceptionStats st = perception_->stats();
  nlohmann::json hands = nullptr;
  if (HandsStage* h = perception_->hands()) {
    const HandsStage::Stats hs = h->stats();
    hands = {{"posture_templates", hs.posture_templates},
             {"gesture_definitions", hs.gesture_definitions},
             {"postures", hs.postures},
             {"gestures", hs.gestures}};
  }
  return {{"source", perception_->source_name()},
          {"state", st.state},
          {"frames", st.frames},
          {"fps", st.fps},
          {"bad_frames", st.bad_frames},
          {"events", st.events},
          {"dropped_events", st.sink_errors + sink_.failed()},
          {"face_ms", st.face_ms},
          {"hands_ms", st.hands_ms},
          {"hands", hands}};
}

void Sensing::forward(std::stop_token st) {
  // From the start of the log: the profile events of every person taught so far (a few per
  // person); robot.say only from when perception started.
  EventLog::SubscribeOptions so;
  so.after = 0;
  so.types = {"robot.say", "profile.postures", "profile.gestures", "user.erased"};
  auto sub = log_.subscribe(so);
  HandProfiles profiles;
  std::int64_t applied = -1;  // profiles.changes() last handed to the hands stage
  std::vector<Event> unused;
  while (!st.stop_requested()) {
    auto r = sub->next(256, std::chrono::milliseconds(100));
    if (!r.ok()) return;  // the log closed
    for (const EventPtr& e : *r) {
      if (HandProfiles::folds(*e))
        profiles.apply(*e, &unused);
      else if (e->seq > say_after_)
        perception_->observe(*e);
    }
    HandsStage* hands = perception_->hands();
    if (hands && profiles.changes() != applied) {
      applied = profiles.changes();
      int skipped = 0;
      Status s = apply_hand_profiles(profiles, *hands, &skipped);
      if (!s.ok() || skipped > 0)
        std::fprintf(stderr, "hri: hand profiles: %s (%d items skipped)\n",
                     s.ok() ? "applied" : s.to_string().c_str(), skipped);
    }
  }
}

}  // namespace hri
