#include "fusion/hand_profiles.h"

#include "fusion/event_user.h"
#include "storage/events/hands_events.h"

namespace hri {
namespace {

constexpr char kUserErased[] = "user.erased";  // the People issue's type

nlohmann::json item_json(const HandProfileItem& it, const char* body_key) {
  return {{body_key, it.body}, {"taught_from", it.taught_from}, {"seq", it.seq}, {"at", it.at}};
}

HandProfileItem item_from(const nlohmann::json& j, const char* body_key) {
  HandProfileItem it;
  it.body = j.at(body_key);
  it.taught_from = j.at("taught_from").get<std::string>();
  it.seq = j.at("seq").get<std::int64_t>();
  it.at = j.at("at").get<Micros>();
  return it;
}

}  // namespace

bool HandProfiles::folds(const Event& e) {
  return e.type == kProfilePostures || e.type == kProfileGestures || e.type == kUserErased;
}

void HandProfiles::apply(const Event& e, std::vector<Event>*) {
  if (!folds(e)) return;
  const std::string uid = e.user_id.value_or("");
  if (e.type == kUserErased) {
    if (users_.erase(event_user_id(e)) > 0) ++changes_;
    return;
  }
  if (uid.empty()) {
    ++ignored_;
    return;
  }
  try {
    if (e.type == kProfilePostures) {
      const auto p = e.payload.get<ProfilePostures>();
      const auto key = std::make_pair(p.name, p.variant);
      if (p.op == "remove") {
        auto u = users_.find(uid);
        if (u == users_.end()) return;
        // Removing without a variant removes every variant of the name.
        auto& m = u->second.postures;
        const auto before = m.size();
        for (auto it = m.begin(); it != m.end();) {
          const bool hit = it->first.first == p.name && (p.variant.empty() || it->first == key);
          it = hit ? m.erase(it) : std::next(it);
        }
        if (m.size() != before) ++changes_;
        return;
      }
      if (!p.template_.is_object()) {
        ++ignored_;
        return;
      }
      users_[uid].postures[key] = {p.template_, p.taught_from, e.seq, e.occurred_at};
      ++changes_;
    } else {
      const auto g = e.payload.get<ProfileGestures>();
      if (g.op == "remove") {
        auto u = users_.find(uid);
        if (u != users_.end() && u->second.gestures.erase(g.name) > 0) ++changes_;
        return;
      }
      if (!g.definition.is_object()) {
        ++ignored_;
        return;
      }
      users_[uid].gestures[g.name] = {g.definition, g.taught_from, e.seq, e.occurred_at};
      ++changes_;
    }
  } catch (const nlohmann::json::exception&) {
    ++ignored_;  // the catalogue validated the payload; only a foreign schema version gets here
  }
}

nlohmann::json HandProfiles::user_json(const std::string& user_id) const {
  nlohmann::json j = {{"postures", nlohmann::json::array()}, {"gestures", nlohmann::json::array()}};
  auto u = users_.find(user_id);
  if (u == users_.end()) return j;
  for (const auto& [key, it] : u->second.postures) {
    auto p = item_json(it, "template");
    p["name"] = key.first;
    p["variant"] = key.second;
    j["postures"].push_back(std::move(p));
  }
  for (const auto& [name, it] : u->second.gestures) {
    auto g = item_json(it, "definition");
    g["name"] = name;
    j["gestures"].push_back(std::move(g));
  }
  return j;
}

nlohmann::json HandProfiles::snapshot() const {
  nlohmann::json users = nlohmann::json::object();
  for (const auto& [uid, _] : users_) users[uid] = user_json(uid);
  return {{"users", std::move(users)}, {"changes", changes_}, {"ignored", ignored_}};
}

Status HandProfiles::restore(const nlohmann::json& s) {
  try {
    std::map<std::string, HandProfile> users;
    for (const auto& [uid, u] : s.at("users").items()) {
      HandProfile& p = users[uid];
      for (const auto& j : u.at("postures"))
        p.postures[{j.at("name").get<std::string>(), j.at("variant").get<std::string>()}] =
            item_from(j, "template");
      for (const auto& j : u.at("gestures"))
        p.gestures[j.at("name").get<std::string>()] = item_from(j, "definition");
    }
    users_ = std::move(users);
    changes_ = s.at("changes").get<std::int64_t>();
    ignored_ = s.at("ignored").get<std::int64_t>();
  } catch (const nlohmann::json::exception& e) {
    return Status::Corruption(std::string("hand_profiles snapshot: ") + e.what());
  }
  return Status::Ok();
}

}  // namespace hri
