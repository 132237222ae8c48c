// The Hands issue's profile facets folded per person: each person's own posture templates
// (profile.postures) and motion gesture definitions (profile.gestures), from add/remove
// increments in log order; user.erased drops everything of that person. Served as the projection
// `hand_profiles`; server/ folds the same events with its own instance to hand perception the
// sets it matches against (DESIGN "Folders": perception never reads profiles itself).
//
// An add without its template/definition, or with an empty user_id, changes nothing and is
// counted in `ignored` (the API refuses such requests; a raw POST of the event could still
// carry one).
//
// Thread: one thread applies; const methods may be called by that thread or under the host's lock.
#pragma once

#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>

#include "storage/events/reducer.h"

namespace hri {

struct HandProfileItem {
  nlohmann::json body;      // the template (postures) or definition (gestures)
  std::string taught_from;  // as the event said
  std::int64_t seq = 0;     // the event that set it
  Micros at = 0;            // its occurred_at
};

struct HandProfile {
  // (name, variant) → template; variant "" when the meaning has one shape.
  std::map<std::pair<std::string, std::string>, HandProfileItem> postures;
  std::map<std::string, HandProfileItem> gestures;  // name → definition
};

class HandProfiles final : public Reducer {
 public:
  std::string_view name() const override { return "hand_profiles"; }
  void apply(const Event& e, std::vector<Event>* out) override;
  // {"users": {uid: {"postures": [{name, variant, template, taught_from, seq, at}],
  //                  "gestures": [{name, definition, taught_from, seq, at}]}},
  //  "changes": n, "ignored": n}
  nlohmann::json snapshot() const override;
  Status restore(const nlohmann::json& snapshot) override;

  // True when `e` is an event this projection folds (so a caller can filter a subscription).
  static bool folds(const Event& e);

  const std::map<std::string, HandProfile>& users() const { return users_; }
  // Counts every change, so a caller can tell whether the sets moved since it last looked.
  std::int64_t changes() const { return changes_; }
  std::int64_t ignored() const { return ignored_; }
  // One person's part of the snapshot ({"postures": [...], "gestures": [...]}); empty lists for
  // a person with nothing taught.
  nlohmann::json user_json(const std::string& user_id) const;

 private:
  std::map<std::string, HandProfile> users_;
  std::int64_t changes_ = 0;
  std::int64_t ignored_ = 0;
};

}  // namespace hri
