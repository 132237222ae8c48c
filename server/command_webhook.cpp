#include "server/command_webhook.h"

#include <cstdio>

#include "api/nav_client.h"
#include "storage/events/dialogue_events.h"

namespace hri {

CommandWebhook::CommandWebhook(EventLog& log, WebhookOptions options)
    : log_(log), options_(std::move(options)) {}

Result<std::unique_ptr<CommandWebhook>> CommandWebhook::start(EventLog& log,
                                                              WebhookOptions options) {
  auto url = parse_http_url(options.url);
  if (!url.ok()) return url.status().with_context("command_webhook");
  if (url->tls)  // no trust setting of its own yet: plain HTTP to a receiver on a trusted network
    return Status::InvalidArgument("command_webhook: https is not supported: use http://host:port");
  if (options.attempts < 1) options.attempts = 1;
  std::unique_ptr<CommandWebhook> w(new CommandWebhook(log, std::move(options)));
  EventLog::SubscribeOptions so;
  so.after = log.last_seq();
  so.types = {kCommandIssued, kCommandStop};
  w->sub_ = log.subscribe(so);
  if (!w->sub_) return Status::Unavailable("command_webhook: the event log is closed");
  w->thread_ = std::thread([p = w.get()] { p->loop(); });
  return w;
}

CommandWebhook::~CommandWebhook() { stop(); }

void CommandWebhook::stop() {
  if (stop_.exchange(true)) return;
  { std::lock_guard lock(mu_); }
  cv_.notify_all();
  if (sub_) sub_->close();
  if (thread_.joinable()) thread_.join();
}

nlohmann::json CommandWebhook::status_json() const {
  std::lock_guard lock(mu_);
  return {{"url", options_.url}, {"delivered", delivered_}, {"failed", failed_},
          {"retries", retries_}, {"last_seq", last_seq_},   {"last_error", last_error_}};
}

void CommandWebhook::loop() {
  while (!stop_.load()) {
    auto ready = sub_->next(64, std::chrono::milliseconds(200));
    if (!ready.ok()) {
      if (ready.status().code() == Status::Code::kUnavailable) return;  // closed
      std::lock_guard lock(mu_);
      last_error_ = "subscription: " + ready.status().to_string();
      continue;
    }
    for (const EventPtr& e : *ready) {
      if (stop_.load()) return;
      if (e->mode != Mode::kLive) continue;
      const bool ok = deliver(*e);
      std::lock_guard lock(mu_);
      (ok ? delivered_ : failed_) += 1;
      last_seq_ = e->seq;
    }
  }
}

bool CommandWebhook::deliver(const Event& e) {
  auto url = parse_http_url(options_.url);  // checked in start()
  const std::string body =
      nlohmann::json(to_json(e)).dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  auto backoff = options_.backoff;
  for (int attempt = 1; attempt <= options_.attempts; ++attempt) {
    auto answer = http_exchange(*url, "POST", url->path, body, options_.timeout);
    std::string error;
    if (answer.ok() && answer->status >= 200 && answer->status < 300) return true;
    error = answer.ok()
                ? "HTTP " + std::to_string(answer->status) + " for seq " + std::to_string(e.seq)
                : answer.status().message();
    {
      std::lock_guard lock(mu_);
      last_error_ = error;
    }
    // A 4xx will not get better by asking again.
    if (answer.ok() && answer->status >= 400 && answer->status < 500) return false;
    if (attempt == options_.attempts) break;
    std::unique_lock lock(mu_);
    ++retries_;
    if (cv_.wait_for(lock, backoff, [&] { return stop_.load(); })) return false;
    backoff *= 2;
  }
  std::fprintf(stderr, "hri: command webhook gave up on seq %lld after %d attempts\n",
               static_cast<long long>(e.seq), options_.attempts);
  return false;
}

}  // namespace hri
