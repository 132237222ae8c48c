// The reference navigation-stack client (issue 7 "Commands for the navigation stack"): it reads
// WS /api/v1/commands/stream and plays a navigation stack that executes every command it gets,
// reporting over POST /api/v1/commands/{id}/... :
//   command.issued → accepted, one progress per step (each after step_ms), then done (or failed
//                    with a message when its action is in fail_actions);
//   command.stop   → accepted at once (the stop's acknowledgement), cancelled ("stopped") for the
//                    running command and the ones waiting, then done for the stop.
// When the socket drops it reconnects with after= the last seq it saw. Used by `hri nav-client`,
// by tests and by the end-to-end issue, which observe deliveries (with their receive times)
// and reports through the callbacks. Beast stays in nav_client.cpp.
//
// Thread-safety: run() on one thread; stop() from any thread. The callbacks run on the client's
// own threads (deliveries on the socket thread as each message arrives, reports and log lines on
// the executing thread); keep them short and thread-safe.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "storage/events/status.h"

namespace hri {

struct NavClientOptions {
  std::string url = "http://127.0.0.1:8080";  // the hri server: http:// (ws) or https:// (wss)
  std::vector<std::string> modes = {"live"};  // modes of the commands to execute
  std::chrono::milliseconds step{300};        // time per execution step (and per progress)
  std::vector<std::string> fail_actions;      // actions reported failed instead of done
  bool once = false;        // return after the first command (or stop) has finished
  std::int64_t after = -1;  // stream from this seq; -1: from the log's last seq at start
  std::chrono::milliseconds reconnect_delay{200};  // wait before reconnecting a dropped socket
  std::chrono::milliseconds http_timeout{5000};    // one report request
  std::string token;  // a navigation token (README "Access"); "" when the server's auth is off
  // https: a PEM file of the certificates to trust (e.g. the server's own self-signed one);
  // "": the system's trust store. The server's name or IP must be in its certificate.
  std::string ca_file;
};

struct NavDelivery {
  std::int64_t seq = 0;
  std::string type;  // command.issued | command.stop
  std::string command_id;
  nlohmann::json envelope;                         // the whole event as sent
  std::chrono::steady_clock::time_point received;  // when the message was read
  std::int64_t received_at_us = 0;                 // the same, µs since the Unix epoch
};

struct NavReport {
  std::string command_id;
  std::string kind;  // accepted | progress | done | failed | cancelled
  std::string message;
  int step = 0;
  double fraction = 0;
  int http_status = 0;   // the server's answer (201 appended; 0 no answer)
  std::int64_t seq = 0;  // the report's seq when appended
  std::string error;     // the server's error message or the transport error
};

class NavClient {
 public:
  explicit NavClient(NavClientOptions options);
  ~NavClient();  // stop() and wait for run() to return
  NavClient(const NavClient&) = delete;
  NavClient& operator=(const NavClient&) = delete;

  std::function<void(const NavDelivery&)> on_delivery;
  std::function<void(const NavReport&)> on_report;
  std::function<void(const std::string& line)> on_log;  // one line per report and per connect

  // Connects (retrying until it can), executes commands until stop() or, with `once`, the first
  // command finished. InvalidArgument for a URL that is not http(s)://host:port[/], or a ca_file
  // that holds no certificate. A server whose certificate is not trusted is retried like one
  // that is down (each attempt logged with the reason).
  Status run();
  void stop();

  // Connections made so far (1 + reconnects).
  int connects() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

// Splits "http://host:port[/path]" or "https://…" (port 80 / 443 when absent); InvalidArgument
// naming the problem.
struct HttpUrl {
  std::string host;
  std::string port;
  std::string path;  // "/" when absent
  bool tls = false;  // https: TLS 1.2 or later, the certificate checked against `host`
  // https: a PEM file of the certificates to trust; "": the system's trust store. Not parsed
  // from the URL: the caller sets it.
  std::string ca_file;
};
Result<HttpUrl> parse_http_url(const std::string& url);

struct HttpAnswer {
  int status = 0;
  std::string body;
};
// One request on a fresh connection ("Connection: close"), bounded by `timeout` in all (connect,
// TLS handshake, write, read). IoError naming the step that failed (resolve, connect, handshake
// (an untrusted certificate: "certificate verify failed"), write, read, timeout);
// InvalidArgument for an unreadable ca_file.
// Any thread; for the client's reports and the server's command webhook.
Result<HttpAnswer> http_exchange(const HttpUrl& url, const std::string& method,
                                 const std::string& target, const std::string& body,
                                 std::chrono::milliseconds timeout,
                                 const std::string& bearer_token = {});

}  // namespace hri
