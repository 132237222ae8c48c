// Runs registered reducers over the log in seq order on one fusion thread (STYLE "Who owns which
// thread"). Derived events are appended with caused_by and deterministic ids (so re-deriving
// after a crash is idempotent). Each reducer's checkpoint (last seq, state snapshot) is saved
// every `checkpoint_every` events and at stop, so a restart resumes where it left off; resuming
// gives exactly the state a full replay gives.
//
// While some reducer waits for an event time (Reducer::wake_at) and no event reaches it, the host
// appends a clock.tick at that time once the wall clock passes it (DESIGN "Time"): waiting ends
// on time live, and replay sees the same ticks from the log.
//
// Thread-safety: add() before start(); the rest from any thread.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "storage/event_log.h"
#include "storage/events/reducer.h"

namespace hri {

struct ReducerHostOptions {
  std::int64_t checkpoint_every = 1000;  // events applied between saved checkpoints
  bool append_derived = true;  // false: derived events are collected, not appended (replay)
  bool emit_ticks = true;      // append clock.tick for waiting reducers
  bool resume = true;          // start from saved checkpoints (false: from seq 0)
  std::chrono::milliseconds idle_poll{20};  // how often an idle host re-checks wake times
};

class ReducerHost {
 public:
  ReducerHost(EventLog& log, ReducerHostOptions options = {});
  ~ReducerHost();  // stop()

  void add(std::unique_ptr<Reducer> reducer);

  // Restores checkpoints and starts the fusion thread.
  Status start();
  // Saves checkpoints and joins the thread. Idempotent.
  void stop();

  // Applies events synchronously on the caller's thread until every reducer has seen `seq`
  // (or the log's last seq when 0): for tools (replay, tests) that run without start().
  Status run_until(std::int64_t seq = 0);

  // Blocks until every reducer has applied `seq` or `timeout` passes; true if it got there.
  bool wait_applied(std::int64_t seq, std::chrono::milliseconds timeout);

  // The reducer's state snapshot, taken under the host's lock. NotFound for an unknown name.
  Result<nlohmann::json> snapshot(std::string_view name) const;
  // Runs `fn` on the reducer under the host's lock, for readers that need one answer from a big
  // state (a command by id) without copying all of it. `fn` must be quick and must not call the
  // host: the fusion thread waits for it. NotFound for an unknown name.
  Status inspect(std::string_view name, const std::function<void(const Reducer&)>& fn) const;
  std::vector<std::string> names() const;
  // Saves every reducer's checkpoint now (erasure: after the reducers dropped a person, so no
  // saved state still holds them). Any thread.
  Status save_checkpoints_now();
  std::int64_t applied_seq() const;  // lowest last-applied seq over all reducers

  // Every derived event produced so far when append_derived is false (replay, tests).
  std::vector<Event> take_collected();

  struct Slot;

 private:
  void loop();
  Status apply_one(const Event& e);
  void save_checkpoints();
  void maybe_tick();

  EventLog& log_;
  ReducerHostOptions options_;
  mutable std::mutex mu_;
  std::condition_variable applied_cv_;
  std::vector<std::unique_ptr<Slot>> slots_;  // GUARDED_BY(mu_) for state reads
  std::vector<Event> collected_;              // GUARDED_BY(mu_)
  std::int64_t applied_seq_ = 0;              // GUARDED_BY(mu_)
  Micros last_event_time_ = 0;                // event time seen so far (fusion thread)
  Micros last_tick_ = 0;                      // last tick appended (fusion thread)
  Mode last_mode_ = Mode::kLive;              // (fusion thread)
  std::string last_session_;                  // (fusion thread)
  std::int64_t since_checkpoint_ = 0;         // (fusion thread)
  std::unique_ptr<Subscription> sub_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace hri
