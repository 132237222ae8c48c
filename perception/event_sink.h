// How perception hands events to the rest of hri without knowing about SQLite or HTTP: server/
// connects a sink to the log. Perception threads call emit() from their own thread.
#pragma once

#include <mutex>
#include <vector>

#include "storage/events/event.h"
#include "storage/events/status.h"

namespace hri {

class EventSink {
 public:
  virtual ~EventSink() = default;
  // Hands over a batch that belongs together (appended atomically). Returns Busy when the log's
  // queue is full, so a frame source can drop a frame and say so rather than grow memory.
  virtual Status emit(std::vector<Event> batch) = 0;
};

// Keeps every event in memory (evaluations and tests that run perception without a log).
class MemorySink : public EventSink {
 public:
  Status emit(std::vector<Event> batch) override {
    std::lock_guard lock(mu_);
    for (auto& e : batch) events_.push_back(std::move(e));
    return Status::Ok();
  }
  std::vector<Event> take() {
    std::lock_guard lock(mu_);
    return std::move(events_);
  }

 private:
  std::mutex mu_;
  std::vector<Event> events_;
};

}  // namespace hri
