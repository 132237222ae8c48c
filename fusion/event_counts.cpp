#include "fusion/event_counts.h"

namespace hri {

void EventCounts::apply(const Event& e, std::vector<Event>*) {
  ++by_type_[e.type];
  ++by_mode_[std::string(to_string(e.mode))];
  ++total_;
  last_seq_ = e.seq;
  last_occurred_at_ = std::max(last_occurred_at_, e.occurred_at);
}

nlohmann::json EventCounts::snapshot() const {
  return {{"total", total_},
          {"by_type", by_type_},
          {"by_mode", by_mode_},
          {"last_seq", last_seq_},
          {"last_occurred_at", last_occurred_at_}};
}

Status EventCounts::restore(const nlohmann::json& s) {
  try {
    total_ = s.at("total").get<std::int64_t>();
    by_type_ = s.at("by_type").get<std::map<std::string, std::int64_t>>();
    by_mode_ = s.at("by_mode").get<std::map<std::string, std::int64_t>>();
    last_seq_ = s.at("last_seq").get<std::int64_t>();
    last_occurred_at_ = s.at("last_occurred_at").get<Micros>();
  } catch (const nlohmann::json::exception& e) {
    return Status::Corruption(std::string("event_counts snapshot: ") + e.what());
  }
  return Status::Ok();
}

}  // namespace hri
