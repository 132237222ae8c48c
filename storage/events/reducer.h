// The reducer contract (STYLE "What each folder owns"): a reducer folds committed events, in seq
// order, into its state and may derive new events. It has no clock and no I/O; time comes only
// from event timestamps, so replaying a log reproduces every state and every derived event.
//
// Thread: the reducer host calls every method from its one fusion thread, except that
// snapshot() may also be called by the host under its lock to answer readers.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string_view>
#include <vector>

#include "storage/events/event.h"
#include "storage/events/status.h"

namespace hri {

class Reducer {
 public:
  virtual ~Reducer() = default;

  // Unique, stable name; it keys the reducer's checkpoint.
  virtual std::string_view name() const = 0;
  // Bump when the snapshot format changes: a checkpoint of another version is ignored and the
  // state is rebuilt from the start of the log.
  virtual int version() const { return 1; }

  // Applies one committed event. Derived events go to *out with type, payload and (optionally)
  // schema_version, user_id, occurred_at; the host fills id (deterministic), mode, session,
  // source ("reducer:<name>"), caused_by (this event's seq, unless the reducer set it) and
  // occurred_at (this event's, unless set).
  virtual void apply(const Event& e, std::vector<Event>* out) = 0;

  // The whole state as JSON; restore(snapshot()) must give an equal reducer.
  virtual nlohmann::json snapshot() const = 0;
  virtual Status restore(const nlohmann::json& snapshot) = 0;

  // The event time (µs) this reducer waits for, if any: when no event reaches it, the host
  // appends a clock.tick at that time (DESIGN "Time").
  virtual std::optional<Micros> wake_at() const { return std::nullopt; }
};

}  // namespace hri
