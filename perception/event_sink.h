// How perception hands events to the rest of hri without knowing about SQLite or HTTP: server/
// connects a sink to the log. Perception threads call emit() from their own thread.
#pragma once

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

}  // namespace hri
