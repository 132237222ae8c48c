#include "fusion/emotion.h"

#include "storage/events/emotion_events.h"

namespace hri {

void EmotionHistory::apply(const Event& e, std::vector<Event>* out) {
  if (e.type != kEmotionEstimate) return;
  EmotionEstimate est;
  try {
    if (!e.payload.at("label").is_string()) return;  // erased or malformed: no history
    est = e.payload.get<EmotionEstimate>();
  } catch (const std::exception&) {
    return;
  }
  const std::string key = e.user_id ? *e.user_id : "person:" + est.person_id;
  Person& p = people_[key];
  p.person_id = est.person_id;
  if (e.user_id) p.user_id = *e.user_id;
  p.history.push_back({e.occurred_at, est.label, est.scores});
  while (p.history.size() > config_.history_max) p.history.pop_front();
  const Micros gap = static_cast<Micros>(config_.max_gap_s * 1e6);
  if (!config_.negative.count(est.label)) {
    p.run.reset();
    return;
  }
  if (!p.run || e.occurred_at - p.run->last > gap) p.run = Run{e.occurred_at, e.occurred_at, {}};
  p.run->last = e.occurred_at;
  ++p.run->labels[est.label];
  const double span_s = static_cast<double>(e.occurred_at - p.run->since) / 1e6;
  if (p.run->alerted || span_s < config_.threshold_s) return;
  p.run->alerted = true;
  ++p.alerts;
  AlertRaised a;
  a.person_id = est.person_id;
  a.since = p.run->since;
  a.duration_s = span_s;
  a.threshold_s = config_.threshold_s;
  int best = -1;
  for (const auto& [label, n] : p.run->labels)
    if (n > best) best = n, a.label = label;
  Event alert;
  alert.type = kAlertRaised;
  alert.user_id = e.user_id;
  alert.payload = a;
  out->push_back(std::move(alert));
}

nlohmann::json EmotionHistory::snapshot() const {
  nlohmann::json people = nlohmann::json::object();
  for (const auto& [key, p] : people_) {
    nlohmann::json h = nlohmann::json::array();
    for (const auto& en : p.history)
      h.push_back({{"at", en.at}, {"label", en.label}, {"scores", en.scores}});
    nlohmann::json run = nullptr;
    if (p.run)
      run = {{"since", p.run->since},
             {"last", p.run->last},
             {"labels", p.run->labels},
             {"alerted", p.run->alerted}};
    people[key] = {{"person_id", p.person_id},
                   {"user_id", p.user_id},
                   {"history", h},
                   {"run", run},
                   {"alerts", p.alerts}};
  }
  return {{"people", people}};
}

Status EmotionHistory::restore(const nlohmann::json& s) {
  try {
    std::map<std::string, Person> people;
    for (const auto& [key, j] : s.at("people").items()) {
      Person p;
      p.person_id = j.at("person_id").get<std::string>();
      p.user_id = j.at("user_id").get<std::string>();
      p.alerts = j.at("alerts").get<int>();
      for (const auto& h : j.at("history"))
        p.history.push_back(
            {h.at("at").get<Micros>(), h.at("label").get<std::string>(), h.at("scores")});
      if (!j.at("run").is_null()) {
        const auto& r = j.at("run");
        p.run = Run{r.at("since").get<Micros>(), r.at("last").get<Micros>(),
                    r.at("labels").get<std::map<std::string, int>>(), r.at("alerted").get<bool>()};
      }
      people[key] = std::move(p);
    }
    people_ = std::move(people);
    return Status::Ok();
  } catch (const std::exception& e) {
    return Status::Corruption(std::string("emotion snapshot: ") + e.what());
  }
}

nlohmann::json EmotionHistory::person(const std::string& key, Micros since, std::size_t limit,
                                      Micros until) const {
  const auto it = people_.find(key);
  nlohmann::json h = nlohmann::json::array();
  if (it == people_.end()) return {{"key", key}, {"history", h}, {"alerts", 0}};
  std::vector<const Entry*> picked;
  for (const auto& en : it->second.history)
    if (en.at >= since && (until == 0 || en.at < until)) picked.push_back(&en);
  const std::size_t from = limit && picked.size() > limit ? picked.size() - limit : 0;
  for (std::size_t i = from; i < picked.size(); ++i)
    h.push_back(
        {{"at", picked[i]->at}, {"label", picked[i]->label}, {"scores", picked[i]->scores}});
  return {{"key", key},
          {"person_id", it->second.person_id},
          {"user_id", it->second.user_id},
          {"history", h},
          {"alerts", it->second.alerts},
          {"negative_since", it->second.run ? nlohmann::json(it->second.run->since) : nullptr}};
}

std::vector<std::string> EmotionHistory::keys(const std::string& user,
                                              const std::string& person) const {
  std::vector<std::string> out;
  for (const auto& [key, p] : people_)
    if ((user.empty() || p.user_id == user) && (person.empty() || p.person_id == person))
      out.push_back(key);
  return out;
}

}  // namespace hri
