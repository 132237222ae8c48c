// The emotion projection and alert rule (issue 10): a per-person history of emotion.estimate
// events for the caregivers' dashboard, and alert.raised when a negative state (angry or sad, in
// any mix) has persisted for `threshold_s` of event time. Deterministic: time comes from the
// estimates' occurred_at only.
//
// Persistence: a run of negative estimates starts at the first negative one; it continues while
// each next estimate of the person is negative and arrives within `max_gap_s` of the previous
// (longer silences, e.g. the person left, end the run); a non-negative estimate ends it. One alert
// per run, when the run's span reaches threshold_s; its label is the run's most frequent one.
// People are keyed by the event's user_id when known, else "person:<person_id>".
// Estimates whose personal fields were erased ({"$erased": true}) are not part of any history.
//
// Thread: the reducer host's fusion thread; snapshot() also under the host's lock.
#pragma once

#include <cstdint>
#include <deque>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "storage/events/reducer.h"

namespace hri {

struct EmotionAlertConfig {
  double threshold_s = 120;  // negative state this long -> alert.raised (config emotion.alert_s)
  double max_gap_s = 10;     // a silence this long ends a run
  std::set<std::string> negative = {"angry", "sad"};
  std::size_t history_max = 2000;  // estimates kept per person (oldest dropped)
};

class EmotionHistory final : public Reducer {
 public:
  explicit EmotionHistory(EmotionAlertConfig config = {}) : config_(std::move(config)) {}
  std::string_view name() const override { return "emotion"; }
  void apply(const Event& e, std::vector<Event>* out) override;
  // {"people": {key: {"person_id", "user_id", "history": [{"at", "label", "scores"}],
  //  "run": {...} | null, "alerts": n}}}
  nlohmann::json snapshot() const override;
  Status restore(const nlohmann::json& snapshot) override;

  // One person's history for the API: newest last, at most `limit` (0: all) with
  // since <= at (and at < until when until is not 0).
  nlohmann::json person(const std::string& key, Micros since = 0, std::size_t limit = 0,
                        Micros until = 0) const;
  // The keys of the people whose user_id is `user` and person_id is `person` ("" any).
  std::vector<std::string> keys(const std::string& user, const std::string& person) const;

 private:
  struct Entry {
    Micros at = 0;
    std::string label;
    nlohmann::json scores;
  };
  struct Run {
    Micros since = 0, last = 0;
    std::map<std::string, int> labels;
    bool alerted = false;
  };
  struct Person {
    std::string person_id, user_id;
    std::deque<Entry> history;
    std::optional<Run> run;
    int alerts = 0;
  };
  EmotionAlertConfig config_;
  std::map<std::string, Person> people_;
};

}  // namespace hri
