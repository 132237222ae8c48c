#include "server/emotion_wiring.h"

#include <chrono>

#include "storage/events/emotion_events.h"
#include "storage/events/people_events.h"

namespace hri {

Result<std::unique_ptr<EmotionWiring>> EmotionWiring::create(EventLog& log,
                                                             const std::string& model_path,
                                                             emotion::StageOptions options) {
  std::unique_ptr<EmotionWiring> w(new EmotionWiring(log, model_path));
  if (model_path.empty()) return w;
  auto model = emotion::Classifier::load(model_path);
  if (!model.ok()) return model.status().with_context("emotion_model");
  w->stage_ = std::make_unique<emotion::EmotionStage>(std::move(*model), std::move(options));
  return w;
}

EmotionWiring::~EmotionWiring() { stop(); }

Status EmotionWiring::start() {
  if (!stage_ || thread_.joinable()) return Status::Ok();
  EventLog::SubscribeOptions so;
  so.after = log_.last_seq();
  so.types = {kBodySkeleton, kUserIdentified};
  sub_ = log_.subscribe(so);
  if (!sub_) return Status::Unavailable("emotion: the event log is closed");
  thread_ = std::thread([this] { loop(); });
  return Status::Ok();
}

void EmotionWiring::stop() {
  if (stop_.exchange(true)) return;
  if (sub_) sub_->close();
  if (thread_.joinable()) thread_.join();
}

nlohmann::json EmotionWiring::status_json() const {
  if (!stage_)
    return {{"state", "no model"},
            {"message", "no emotion_model configured: emotions are not estimated"}};
  const auto& m = stage_->model();
  std::lock_guard lock(mu_);
  return {{"state", "loaded"},         {"model", path_},
          {"classes", m.classes()},    {"C", m.c()},
          {"sigma", m.sigma()},        {"skeletons", skeletons_},
          {"estimates", estimates_},   {"rejected", rejected_},
          {"last_error", last_error_}, {"people", people_}};
}

void EmotionWiring::loop() {
  while (!stop_.load()) {
    auto ready = sub_->next(256, std::chrono::milliseconds(200));
    if (!ready.ok()) {
      if (ready.status().code() == Status::Code::kUnavailable) return;  // closed
      std::lock_guard lock(mu_);
      last_error_ = "subscription: " + ready.status().to_string();
      continue;
    }
    for (const EventPtr& e : *ready) {
      if (stop_.load()) return;
      handle(*e);
    }
  }
}

void EmotionWiring::handle(const Event& e) {
  if (e.type == kUserIdentified) {
    const std::string person = e.payload.value("person_id", "");
    if (person.empty()) return;
    const auto& uid = e.payload.contains("user_id") ? e.payload["user_id"] : nlohmann::json();
    const std::string user = e.user_id ? *e.user_id : uid.is_string() ? uid.get<std::string>() : "";
    if (e.payload.value("status", "") == "identified" && !user.empty())
      user_of_person_[person] = user;
    else
      user_of_person_.erase(person);
    return;
  }
  auto reject = [&](const std::string& why) {
    std::lock_guard lock(mu_);
    ++rejected_;
    last_error_ = "seq " + std::to_string(e.seq) + ": " + why;
  };
  BodySkeleton sk;
  try {
    sk = e.payload.get<BodySkeleton>();
  } catch (const std::exception& ex) {
    return reject(std::string("body.skeleton payload: ") + ex.what());
  }
  auto mapping = emotion::builtin_joint_mapping(sk.joint_set);
  if (!mapping.ok()) return reject(mapping.status().to_string());
  std::map<std::string, Point3> named;
  for (const auto& j : sk.joints) named[j.name] = j.position;
  auto body = emotion::map_body(named, *mapping, 1.0, sk.up.empty() ? 'y' : sk.up[0]);
  if (!body.ok()) return reject(body.status().to_string());
  {
    std::lock_guard lock(mu_);
    ++skeletons_;
  }
  emotion::StageFrame f{sk.person_id, e.occurred_at, *body, sk.left_posture, sk.right_posture};
  auto est = stage_->push(f);
  {
    std::lock_guard lock(mu_);
    people_ = stage_->people();
  }
  if (!est) return;
  Event out;
  out.type = kEmotionEstimate;
  out.source = "emotion";
  out.session = e.session;
  out.mode = e.mode;
  out.occurred_at = e.occurred_at;
  out.caused_by = {e.seq};
  if (e.user_id)
    out.user_id = e.user_id;
  else if (auto it = user_of_person_.find(sk.person_id); it != user_of_person_.end())
    out.user_id = it->second;
  out.payload = EmotionEstimate{est->person_id,  est->label,  est->scores,
                                est->decided_by, est->frames, est->window_s};
  auto r = log_.append({std::move(out)});
  std::lock_guard lock(mu_);
  if (r.ok())
    ++estimates_;
  else
    last_error_ = "append emotion.estimate: " + r.status().to_string();
}

}  // namespace hri
