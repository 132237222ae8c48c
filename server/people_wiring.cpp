#include "server/people_wiring.h"

#include <chrono>
#include <cstdio>
#include <ctime>
#include <future>

#include "fusion/people.h"
#include "perception/identity/identity_stage.h"
#include "storage/event_log.h"
#include "storage/events/people_events.h"
#include "storage/reducer_host.h"

namespace hri {

namespace {

EnrolledFace to_enrolled(const StorableFace& s) {
  return {s.template_text, s.template_version, s.png, s.quality};
}

// "<user>/face_images/<YYYY-MM-DD>" → user and the day's start (µs, UTC); false for other keys.
bool parse_image_key(const std::string& subject, std::string* user, Micros* day) {
  const std::string mark = "/face_images/";
  const size_t at = subject.rfind(mark);
  if (at == std::string::npos || at == 0) return false;
  const std::string date = subject.substr(at + mark.size());
  std::tm tm{};
  if (date.size() != 10 || !strptime(date.c_str(), "%Y-%m-%d", &tm)) return false;
  *user = subject.substr(0, at);
  *day = static_cast<Micros>(timegm(&tm)) * 1000000;
  return true;
}

}  // namespace

Result<int> apply_face_image_retention(EventLog& log, Micros now,
                                       const std::function<int(const std::string&)>& days_of) {
  auto keys = log.subjects("");
  if (!keys.ok()) return keys.status();
  int destroyed = 0;
  for (const auto& k : *keys) {
    std::string user;
    Micros day = 0;
    if (!parse_image_key(k.subject, &user, &day)) continue;
    // A day's images are kept for `days` full days after that day ends.
    const Micros keep_until = day + static_cast<Micros>(days_of(user) + 1) * 86400 * 1000000LL;
    if (now < keep_until) continue;
    Status s = log.shred_key(k.subject);
    if (s.ok())
      ++destroyed;
    else if (s.code() != Status::Code::kNotFound)
      return s.with_context(k.subject);
  }
  return destroyed;
}

Result<std::shared_ptr<PeopleWiring>> PeopleWiring::create(EventLog& log, ReducerHost* host,
                                                           IdentityStage* live,
                                                           PeopleWiringOptions options) {
  // Make the recogniser now, so a missing cascade stops the start-up, not the first upload.
  auto probe = encode_upload("");
  if (!probe.ok() && probe.status().code() != Status::Code::kInvalidArgument &&
      probe.status().code() != Status::Code::kNotFound)
    return probe.status().with_context("face recogniser for enrolment");
  return std::shared_ptr<PeopleWiring>(new PeopleWiring(log, host, live, options));
}

PeopleWiring::PeopleWiring(EventLog& log, ReducerHost* host, IdentityStage* live,
                           PeopleWiringOptions o)
    : log_(log), host_(host), live_(live), options_(o) {}

PeopleWiring::~PeopleWiring() { stop(); }

Result<EnrolledFace> PeopleWiring::face_from_image(const std::string& bytes) {
  auto f = encode_upload(bytes);
  if (!f.ok()) return f.status();
  return to_enrolled(*f);
}

Result<std::vector<EnrolledFace>> PeopleWiring::faces_live(const std::string& user_id, int count,
                                                           double timeout_s) {
  if (!live_)
    return Status::Unavailable(
        "live capture needs the camera pipeline with identification, and this server runs "
        "without one");
  // The person identified as user_id, if in view; else the capture takes the only person.
  std::string person;
  if (host_) {
    (void)host_->inspect("people", [&](const Reducer& r) {
      for (const auto& [pid, pr] : static_cast<const People&>(r).present())
        if (pr.user_id == user_id) person = pid;
    });
  }
  auto fut = live_->capture(person, count, timeout_s);
  // Frame time drives the capture; a stalled camera must not hang the request.
  if (fut.wait_for(std::chrono::duration<double>(timeout_s + 5)) != std::future_status::ready)
    return Status::Unavailable("the camera delivered no frames during the capture");
  auto got = fut.get();
  if (!got.ok()) return got.status();
  std::vector<EnrolledFace> out;
  for (const auto& f : *got) out.push_back(to_enrolled(f));
  return out;
}

int PeopleWiring::days_of(const std::string& user_id) const {
  int days = options_.face_image_days;
  if (host_)
    (void)host_->inspect("people", [&](const Reducer& r) {
      if (const Person* p = static_cast<const People&>(r).find(user_id))
        if (p->consent.face_image_days > 0) days = p->consent.face_image_days;
    });
  return days;
}

void PeopleWiring::start() {
  follower_ = std::jthread([this](std::stop_token st) { follow(st); });
}

void PeopleWiring::stop() {
  if (follower_.joinable()) {
    follower_.request_stop();
    follower_.join();
  }
  std::vector<std::jthread> learners;
  {
    std::lock_guard l(mu_);
    learners.swap(learners_);
  }
  for (auto& t : learners) {
    t.request_stop();
    if (t.joinable()) t.join();
  }
}

void PeopleWiring::follow(std::stop_token st) {
  EventLog::SubscribeOptions so;
  so.after = log_.last_seq();  // enrolments from now on (earlier ones were handled then)
  so.types = {kUserIdentified};
  auto sub = log_.subscribe(so);
  auto last_retention = std::chrono::steady_clock::now() - std::chrono::hours(24);
  while (!st.stop_requested()) {
    if (std::chrono::steady_clock::now() - last_retention >=
        std::chrono::duration<double>(options_.retention_every_s)) {
      last_retention = std::chrono::steady_clock::now();
      auto n = apply_face_image_retention(log_, now_micros(),
                                          [this](const std::string& u) { return days_of(u); });
      if (n.ok()) {
        expired_ += *n;
      } else {
        std::lock_guard l(mu_);
        last_error_ = "retention: " + n.status().to_string();
      }
    }
    auto r = sub->next(64, std::chrono::milliseconds(200));
    if (!r.ok()) return;  // the log closed
    for (const EventPtr& e : *r) {
      if (e->source != "reducer:people" || e->payload.value("method", "") != "enrolled") continue;
      const std::string user = e->payload.value("user_id", "");
      const std::string person = e->payload.value("person_id", "");
      if (user.empty() || !live_) continue;
      std::lock_guard l(mu_);
      learners_.emplace_back([this, user, person](std::stop_token s) { learn(user, person, s); });
    }
  }
}

void PeopleWiring::learn(const std::string& user_id, const std::string& person_id,
                         std::stop_token st) {
  auto fut = live_->capture(person_id, options_.learn_faces, options_.learn_timeout_s);
  const auto deadline = std::chrono::steady_clock::now() +
                        std::chrono::duration<double>(options_.learn_timeout_s + 5);
  while (fut.wait_for(std::chrono::milliseconds(100)) != std::future_status::ready) {
    if (st.stop_requested() || std::chrono::steady_clock::now() > deadline) {
      ++learn_failures_;
      return;
    }
  }
  auto got = fut.get();
  if (!got.ok()) {
    ++learn_failures_;
    std::lock_guard l(mu_);
    last_error_ = "learning " + user_id + ": " + got.status().to_string();
    return;
  }
  std::vector<Event> events;
  const std::string batch = new_uuid_v7().substr(24);  // random: face ids never repeat
  for (size_t i = 0; i < got->size(); ++i) {
    const EnrolledFace f = to_enrolled((*got)[i]);
    Event e;
    e.type = kProfileFace;
    e.source = "people";
    e.session = "people";
    e.user_id = user_id;
    e.occurred_at = now_micros();
    // Learning by dialogue keeps templates only: the consent it records does not keep images.
    e.payload = {{"op", "add"},
                 {"face_id", "f-" + batch + "-" + std::to_string(i)},
                 {"template", f.template_text},
                 {"template_version", f.template_version},
                 {"source", "dialogue"},
                 {"quality", f.quality}};
    events.push_back(std::move(e));
  }
  auto r = log_.append(std::move(events));
  if (r.ok()) {
    learned_ += static_cast<std::int64_t>(got->size());
  } else {
    ++learn_failures_;
    std::lock_guard l(mu_);
    last_error_ = "learning " + user_id + ": " + r.status().to_string();
  }
}

nlohmann::json PeopleWiring::status_json() const {
  nlohmann::json j = {{"recogniser", "ready"},
                      {"live", live_ != nullptr},
                      {"learned_faces", learned_.load()},
                      {"learn_failures", learn_failures_.load()},
                      {"images_expired", expired_.load()}};
  if (live_) j["gallery_templates"] = live_->gallery_templates();
  std::lock_guard l(mu_);
  if (!last_error_.empty()) j["last_error"] = last_error_;
  return j;
}

}  // namespace hri
