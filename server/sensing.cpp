#include "server/sensing.h"

#include <cstdio>

#include "fusion/hand_profiles.h"
#include "fusion/people.h"
#include "perception/pipeline.h"
#include "server/hands_wiring.h"
#include "storage/event_log.h"
#include "storage/events/people_events.h"
#include "storage/events/pointing_events.h"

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

void RobotPoses::apply(const Event& e) {
  if (e.type != kRobotPose) return;
  std::lock_guard lock(mu_);
  if (world_.apply(e)) ++poses_;
}

bool RobotPoses::camera_at(Micros t, CameraModel* camera) const {
  CameraPose p;
  {
    std::lock_guard lock(mu_);
    p = world_.camera_pose_at(t, mount_);
  }
  constexpr double kRad = 3.14159265358979323846 / 180.0;
  camera->x = p.x;
  camera->y = p.y;
  camera->height_m = p.height_m;
  camera->yaw = p.yaw_deg * kRad;
  camera->tilt = p.tilt_deg * kRad;
  return true;
}

std::size_t RobotPoses::poses() const {
  std::lock_guard lock(mu_);
  return poses_;
}

Sensing::Sensing(EventLog& log) : log_(log), sink_(log) {}

Sensing::~Sensing() { stop(); }

Status Sensing::start(std::unique_ptr<FrameSource> source, const PerceptionOptions& options,
                      std::optional<CameraMount> mount) {
  PerceptionOptions with = options;
  with.identity.wait_for_gallery = true;  // learn_galleries hands the first gallery over
  auto p = Perception::create(std::move(source), sink_, with);
  if (!p.ok()) return p.status();
  perception_ = std::move(*p);
  say_after_ = log_.last_seq();
  if (mount) {
    // The poses so far, before the first frame; the forwarder folds the later ones.
    poses_ = std::make_unique<RobotPoses>(*mount);
    Query q;
    q.types = {kRobotPose};
    q.to_seq = say_after_;
    for (;;) {
      auto r = log_.read(q);
      if (!r.ok()) return r.status().with_context("robot.pose history");
      for (const Event& e : *r) poses_->apply(e);
      if (r->size() < q.limit) break;
      q.after = r->back().seq;
    }
    perception_->set_camera_pose([poses = poses_.get()](std::int64_t t, CameraModel* cam) {
      return poses->camera_at(t, cam);
    });
  }
  perception_->start();
  if (perception_->identity())
    gallery_learner_ = std::jthread([this](std::stop_token st) { learn_galleries(st); });
  forwarder_ = std::jthread([this](std::stop_token st) { forward(st); });
  return Status::Ok();
}

void Sensing::stop() {
  if (forwarder_.joinable()) {
    forwarder_.request_stop();
    forwarder_.join();
  }
  if (gallery_learner_.joinable()) {
    gallery_learner_.request_stop();  // wakes the wait; a learning under way finishes first
    gallery_learner_.join();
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
  nlohmann::json gaze = {{"samples", st.gaze_samples}, {"refused", gaze_errors_.load()}};
  nlohmann::json attention = nullptr;
  if (AttentionStage* a = perception_->attention()) {
    const AttentionStage::Stats as = a->stats();
    gaze["discarded"] = as.gaze_discarded;
    gaze["late"] = as.gaze_late;
    attention = {{"vectors", as.vectors}, {"head_estimates", as.head_estimates}};
  }
  nlohmann::json camera = {{"mount", poses_ ? "robot" : "source"},
                           {"robot_poses", poses_ ? poses_->poses() : 0},
                           {"frames_posed", st.camera_poses}};
  return {{"source", perception_->source_name()},
          {"state", st.state},
          {"frames", st.frames},
          {"fps", st.fps},
          {"bad_frames", st.bad_frames},
          {"events", st.events},
          {"dropped_events", st.sink_errors + sink_.failed()},
          {"face_ms", st.face_ms},
          {"hands_ms", st.hands_ms},
          {"pointing_ms", st.pointing_ms},
          {"attention_ms", st.attention_ms},
          {"frame_p50_ms", st.frame_p50_ms},
          {"frame_p99_ms", st.frame_p99_ms},
          {"hands", hands},
          {"gaze", gaze},
          {"attention", attention},
          {"camera", camera}};
}

void Sensing::observe_gaze(const Event& e) {
  Status s;
  try {
    s = perception_->observe_gaze(e.payload.get<GazeSample>(), e.occurred_at);
  } catch (const nlohmann::json::exception& x) {
    s = Status::InvalidArgument(std::string("gaze sample payload does not decode: ") + x.what());
  }
  // The schema let it in, the stage refused it: say so (the first ten, then every hundredth).
  if (!s.ok()) {
    const std::int64_t n = gaze_errors_.fetch_add(1);
    if (n < 10 || n % 100 == 0)
      std::fprintf(stderr, "hri: gaze.sample seq %lld refused (%lld so far): %s\n",
                   static_cast<long long>(e.seq), static_cast<long long>(n + 1),
                   s.to_string().c_str());
  }
}

std::vector<GalleryEntry> gallery_of(const People& people, int* skipped) {
  std::vector<GalleryEntry> gallery;
  for (const auto& [id, person] : people.users()) {
    GalleryEntry g;
    g.user_id = id;
    g.height_m = person.height_m;
    for (const auto& [face_id, f] : person.faces) {
      auto t = decode_template(f.template_text);
      if (t.ok())
        g.templates.push_back(std::move(*t));
      else
        ++*skipped;
    }
    if (!g.templates.empty()) gallery.push_back(std::move(g));
  }
  return gallery;
}

void Sensing::identified(const Event& e) {
  const std::string person = e.payload.value("person_id", "");
  if (person.empty()) return;
  const std::string user =
      e.payload.value("status", "") == "identified" ? e.payload.value("user_id", "") : "";
  if (IdentityStage* id = perception_->identity()) id->set_identity(person, user);
  if (HandsStage* hands = perception_->hands()) hands->set_identity(person, user);
}

void Sensing::learn_galleries(std::stop_token st) {
  IdentityStage* identity = perception_->identity();
  while (!st.stop_requested()) {
    std::vector<GalleryEntry> gallery;
    {
      std::unique_lock lock(gallery_mu_);
      if (!gallery_cv_.wait(lock, st, [this] { return pending_gallery_.has_value(); })) return;
      gallery = std::move(*pending_gallery_);
      pending_gallery_.reset();
    }
    identity->set_gallery(std::move(gallery));  // identification goes on with the old one
  }
}

void Sensing::forward(std::stop_token st) {
  // From the start of the log: the profile events of every person taught so far (a few per
  // person); robot.say only from when perception started.
  EventLog::SubscribeOptions so;
  so.after = 0;
  so.types = {"robot.say", "profile.postures", "profile.gestures", "user.erased",  kGazeSample,
              kRobotPose,  kUserEnrolled,      kProfileFace,       kProfilePerson, kUserIdentified};
  auto sub = log_.subscribe(so);
  HandProfiles profiles;
  People people;                      // the gallery: every enrolled person's templates and height
  std::int64_t applied = -1;          // profiles.changes() last handed to the hands stage
  std::int64_t gallery_applied = -1;  // people.gallery_changes() last handed to identification
  std::vector<Event> unused;
  while (!st.stop_requested()) {
    auto r = sub->next(256, std::chrono::milliseconds(100));
    if (!r.ok()) return;  // the log closed
    for (const EventPtr& e : *r) {
      if (e->type == kUserEnrolled || e->type == kProfileFace || e->type == kProfilePerson ||
          e->type == kUserErased)
        people.apply(*e, &unused);
      if (e->type == kUserIdentified) {
        if (e->seq > say_after_) identified(*e);
      } else if (HandProfiles::folds(*e)) {
        profiles.apply(*e, &unused);
      } else if (e->type == kUserEnrolled || e->type == kProfileFace || e->type == kProfilePerson) {
        continue;
      } else if (e->seq <= say_after_) {
        continue;  // before the start (robot.pose: folded by start())
      } else if (e->type == kRobotPose) {
        if (poses_) poses_->apply(*e);
      } else if (e->type == kGazeSample) {
        observe_gaze(*e);
      } else {
        perception_->observe(*e);
      }
    }
    IdentityStage* identity = perception_->identity();
    if (identity && people.gallery_changes() != gallery_applied) {
      gallery_applied = people.gallery_changes();
      int skipped = 0;
      {
        std::lock_guard lock(gallery_mu_);
        pending_gallery_ = gallery_of(people, &skipped);
      }
      gallery_cv_.notify_one();
      if (skipped > 0)
        std::fprintf(stderr, "hri: identification: %d face templates skipped (another version)\n",
                     skipped);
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
