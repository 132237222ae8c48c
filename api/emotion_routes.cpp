// GET /api/v1/emotions?user=&person=&from=&to=&limit= (issue 10): each matching person's emotion
// history from the "emotion" projection (fusion/emotion.h) and the alert.raised events of the
// same people and time range from the log. Form in api/README.md ("Emotions").
#include <chrono>

#include "api/routes.h"
#include "fusion/emotion.h"
#include "storage/events/emotion_events.h"

namespace hri::api {
namespace {

constexpr std::chrono::milliseconds kReadWait{200};
constexpr std::int64_t kDefaultLimit = 100;
constexpr std::int64_t kMaxLimit = 2000;

}  // namespace

Reply Router::emotions(const Request& request, const Target& t) const {
  if (request.method != "GET") return method_not_allowed(request, t.path, "GET");
  std::string user, person;
  Micros from = 0, to = 0;
  std::int64_t limit = kDefaultLimit;
  for (const auto& [name, value] : t.query) {
    if (name == "user" || name == "person") {
      if (value.empty()) return error_reply(bad_param(name, "must not be empty"));
      (name == "user" ? user : person) = value;
    } else if (name == "from" || name == "to") {
      auto v = parse_int(name, value, 1);
      if (!v.ok()) return error_reply(v.status());
      (name == "from" ? from : to) = *v;
    } else if (name == "limit") {
      auto v = parse_int(name, value, 1);
      if (!v.ok()) return error_reply(v.status());
      limit = std::min(*v, kMaxLimit);
    } else {
      return error_reply(bad_param(name, "is unknown (known: user, person, from, to, limit)"));
    }
  }
  if (to != 0 && to <= from) return error_reply(bad_param("to", "must be later than from"));
  if (!host_) return error_reply(Status::Unavailable("the emotion projection is not running"));
  (void)host_->wait_applied(log_.last_seq(), kReadWait);  // late: serve what it has
  nlohmann::json people = nlohmann::json::array();
  Status s = host_->inspect("emotion", [&](const Reducer& r) {
    const auto* h = dynamic_cast<const EmotionHistory*>(&r);
    if (!h) return;
    for (const std::string& key : h->keys(user, person))
      people.push_back(h->person(key, from, static_cast<std::size_t>(limit), to));
  });
  if (!s.ok()) {
    if (s.code() == Status::Code::kNotFound)
      return error_reply(Status::Unavailable("the emotion projection is not running"));
    return error_reply(s);
  }
  Query q;
  q.types = {kAlertRaised};
  q.limit = static_cast<std::size_t>(kMaxLimit);
  if (!user.empty()) q.user = user;
  if (from) q.from = from;
  if (to) q.to = to;
  auto events = log_.read(q);
  if (!events.ok()) return error_reply(events.status());
  nlohmann::json alerts = nlohmann::json::array();
  for (const Event& e : *events) {
    if (!person.empty() && e.payload.value("person_id", "") != person) continue;
    alerts.push_back(hri::to_json(e));
  }
  // The newest `limit` alerts, like the histories.
  if (alerts.size() > static_cast<std::size_t>(limit))
    alerts.erase(alerts.begin(), alerts.end() - limit);
  return json_reply(200, {{"people", people},
                          {"alerts", alerts},
                          {"applied_seq", host_->applied_seq()},
                          {"last_seq", log_.last_seq()}});
}

}  // namespace hri::api
