// A small built-in projection: how many events of each type (and mode) the log holds. It
// exercises the reducer host end to end (checkpoints, resume) and backs the dashboard's counters.
#pragma once

#include <cstdint>
#include <map>
#include <string>

#include "storage/events/reducer.h"

namespace hri {

class EventCounts final : public Reducer {
 public:
  std::string_view name() const override { return "event_counts"; }
  void apply(const Event& e, std::vector<Event>* out) override;
  nlohmann::json snapshot() const override;
  Status restore(const nlohmann::json& snapshot) override;

 private:
  std::map<std::string, std::int64_t> by_type_;  // type -> count
  std::map<std::string, std::int64_t> by_mode_;  // mode -> count
  std::int64_t total_ = 0;
  std::int64_t last_seq_ = 0;
  Micros last_occurred_at_ = 0;
};

}  // namespace hri
