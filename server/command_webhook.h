// The command webhook (issue 7 "Optionally POST each command to a configured webhook URL"): a
// thread subscribed to the log POSTs every live command.issued and command.stop envelope, as the
// JSON of WS /api/v1/commands/stream, to `command_webhook`, in log order. Each POST has a timeout
// and a few retries with doubling backoff; a command that still fails is counted (and named in
// /health "webhook") and the next one goes out. The fusion thread never waits for it: the log's
// subscription buffers, and falling behind means reading the file again, not blocking appends.
// Commands of simulated and replayed sessions are never posted (DESIGN "Every session has a
// mode"). Only commands appended after start() are posted.
//
// Thread-safety: start() and stop() from one thread (main); status_json() from any thread.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "storage/event_log.h"
#include "storage/events/status.h"

namespace hri {

struct WebhookOptions {
  std::string url;                          // http://host:port/path
  std::chrono::milliseconds timeout{2000};  // one POST, connect to answer
  int attempts = 4;                         // tries per command (1 + retries)
  std::chrono::milliseconds backoff{100};   // wait before the first retry; doubles
};

class CommandWebhook {
 public:
  // Checks the URL (InvalidArgument naming the problem; https is refused) and starts the thread.
  static Result<std::unique_ptr<CommandWebhook>> start(EventLog& log, WebhookOptions options);
  ~CommandWebhook();  // stop()
  CommandWebhook(const CommandWebhook&) = delete;
  CommandWebhook& operator=(const CommandWebhook&) = delete;

  // Ends the thread; a POST in flight finishes or times out first. Idempotent.
  void stop();

  // {"url","delivered","failed","retries","last_seq","last_error"}: last_seq is the last command
  // handled (posted or given up).
  nlohmann::json status_json() const;

 private:
  CommandWebhook(EventLog& log, WebhookOptions options);
  void loop();
  bool deliver(const Event& e);  // true once posted with a 2xx answer

  EventLog& log_;
  const WebhookOptions options_;
  std::unique_ptr<Subscription> sub_;
  std::atomic<bool> stop_{false};
  mutable std::mutex mu_;
  std::condition_variable cv_;  // wakes a backoff wait on stop()
  std::int64_t delivered_ = 0;  // GUARDED_BY(mu_)
  std::int64_t failed_ = 0;     // GUARDED_BY(mu_)
  std::int64_t retries_ = 0;    // GUARDED_BY(mu_)
  std::int64_t last_seq_ = 0;   // GUARDED_BY(mu_)
  std::string last_error_;      // GUARDED_BY(mu_)
  std::thread thread_;
};

}  // namespace hri
