// What the replay routes need from the server (DESIGN "Folders": api/ declares a small interface,
// server/ implements it — server/replay.h ReplayJobs — and hands it in through ApiOptions).
//
//   POST /api/v1/replays                 {"from":SEQ,"to":SEQ} (both optional): replay that range
//                                        of the live log, from a snapshot copy taken when the job
//                                        starts; or ?upload=1 with an `hri export` file as the
//                                        body → 202 {"id","state"}
//   GET  /api/v1/replays                 every job kept, newest first, without differences
//   GET  /api/v1/replays/{id}            state, progress, counts, each difference side by side
//   WS   /api/v1/replays/{id}/stream     JSON messages: "state", then "progress"…, then "result"
//
// Message and job forms: api/README.md "Replays".
//
// Thread: the router calls the service on I/O threads, so every method must be thread-safe and
// quick (start() queues the job; a worker thread runs it). ReplayFeed is filled by the worker and
// drained by one WebSocket session.
#pragma once

#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "storage/events/status.h"

namespace hri {

struct ReplayJobRequest {
  std::int64_t from = 0;  // first seq whose decisions count (0: the first)
  std::int64_t to = 0;    // last seq (0: the live log's last seq when the job is posted)
  std::string upload;     // an `hri export` file's bytes; empty: replay the live log
};

// The messages of one job for one watcher, in order. Any thread may push(); one consumer polls.
class ReplayFeed {
 public:
  void push(std::string message) {
    std::function<void()> notify;
    {
      std::lock_guard<std::mutex> l(mu_);
      if (closed_ || finished_) return;
      queue_.push_back(std::move(message));
      notify = notify_;
    }
    if (notify) notify();
  }
  // No message follows: the consumer closes once it has sent what it polled.
  void finish() {
    std::function<void()> notify;
    {
      std::lock_guard<std::mutex> l(mu_);
      finished_ = true;
      notify = notify_;
    }
    if (notify) notify();
  }
  std::vector<std::string> poll(size_t max) {
    std::lock_guard<std::mutex> l(mu_);
    std::vector<std::string> out;
    while (!queue_.empty() && out.size() < max) {
      out.push_back(std::move(queue_.front()));
      queue_.pop_front();
    }
    return out;
  }
  // Finished, and everything pushed was polled.
  bool done() const {
    std::lock_guard<std::mutex> l(mu_);
    return finished_ && queue_.empty();
  }
  // The consumer went away: later pushes are dropped.
  bool closed() const {
    std::lock_guard<std::mutex> l(mu_);
    return closed_;
  }
  // `fn` runs on the pushing thread after each push and at finish(); keep it short.
  void set_notify(std::function<void()> fn) {
    std::lock_guard<std::mutex> l(mu_);
    notify_ = std::move(fn);
  }
  void close() {
    std::lock_guard<std::mutex> l(mu_);
    closed_ = true;
    queue_.clear();
    notify_ = nullptr;
  }

 private:
  mutable std::mutex mu_;
  std::deque<std::string> queue_;  // GUARDED_BY(mu_)
  std::function<void()> notify_;   // GUARDED_BY(mu_)
  bool finished_ = false;          // GUARDED_BY(mu_)
  bool closed_ = false;            // GUARDED_BY(mu_)
};

class ReplayService {
 public:
  virtual ~ReplayService() = default;
  // Queues a job: {"id","state"}. InvalidArgument for a bad range, Busy when the queue is full,
  // Unavailable when the service is stopping.
  virtual Result<nlohmann::json> start(ReplayJobRequest request) = 0;
  // The job with its result (NotFound for an unknown id).
  virtual Result<nlohmann::json> job(const std::string& id) const = 0;
  // {"replays":[job without differences, …]}, newest first.
  virtual nlohmann::json jobs() const = 0;
  // A feed that starts with the job's current state; a finished job's feed holds the result and
  // is finished. NotFound for an unknown id.
  virtual Result<std::shared_ptr<ReplayFeed>> watch(const std::string& id) = 0;
};

}  // namespace hri
