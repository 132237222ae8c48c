// The reference navigation-stack client (api/nav_client.h).
//
// Threads: run()'s caller runs an io_context with the WebSocket (connect, handshake, one read
// outstanding, reconnect timer); an executor thread plays the navigation stack and posts the
// reports with blocking HTTP requests. They share only the work queues under mu_. A stop jumps
// the queue and wakes the executor out of a step's wait, so it is acknowledged at once.
#include "api/nav_client.h"

#include <openssl/ssl.h>

#include <atomic>
#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/ssl.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/ssl.hpp>
#include <boost/beast/websocket.hpp>
#include <boost/beast/websocket/ssl.hpp>
#include <cerrno>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <fstream>
#include <mutex>
#include <optional>
#include <thread>
#include <type_traits>

#include "storage/events/event.h"

namespace hri {
namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace ssl = asio::ssl;
using tcp = asio::ip::tcp;
using TlsStream = beast::ssl_stream<beast::tcp_stream>;
template <typename S>
constexpr bool kIsTls = std::is_same_v<S, TlsStream>;

constexpr auto kConnectTimeout = std::chrono::seconds(5);

// A client context: TLS 1.2 or later, the server's certificate verified against `ca_file` (or
// the system's store).
Status make_client_tls(ssl::context& ctx, const std::string& ca_file) {
  beast::error_code ec;
  if (SSL_CTX_set_min_proto_version(ctx.native_handle(), TLS1_2_VERSION) != 1)
    return Status::IoError("TLS: cannot require TLS 1.2");
  if (!ca_file.empty() && !std::ifstream(ca_file))
    return Status::InvalidArgument("ca file " + ca_file +
                                   " cannot be read: " + std::strerror(errno));
  ctx.set_verify_mode(ssl::verify_peer, ec);
  if (ca_file.empty())
    ctx.set_default_verify_paths(ec);
  else
    ctx.load_verify_file(ca_file, ec);
  if (ec)
    return Status::InvalidArgument(
        (ca_file.empty() ? std::string("the system's trust store") : "ca file " + ca_file) +
        " gives no certificate to trust: " + ec.message());
  return Status::Ok();
}

// One connection's TLS settings: SNI (for a name) and the check that the certificate is for
// `host` (a name or an IP address).
void prepare_tls(TlsStream& stream, const std::string& host) {
  beast::error_code ec;
  asio::ip::make_address(host, ec);
  if (ec) SSL_set_tlsext_host_name(stream.native_handle(), host.c_str());
  stream.set_verify_callback(ssl::host_name_verification(host));
}

std::string join(const std::vector<std::string>& v, const char* sep) {
  std::string out;
  for (const std::string& s : v) {
    if (!out.empty()) out += sep;
    out += s;
  }
  return out;
}

}  // namespace

Result<HttpUrl> parse_http_url(const std::string& url) {
  HttpUrl u;
  u.tls = url.rfind("https://", 0) == 0;
  if (!u.tls && url.rfind("http://", 0) != 0)
    return Status::InvalidArgument("the URL must look like http(s)://host:port/path, got '" + url +
                                   "'");
  std::string rest = url.substr(u.tls ? 8 : 7);
  const size_t slash = rest.find('/');
  u.path = slash == std::string::npos ? "/" : rest.substr(slash);
  std::string authority = rest.substr(0, slash);
  const size_t colon = authority.rfind(':');
  if (colon == std::string::npos) {
    u.host = authority;
    u.port = u.tls ? "443" : "80";
  } else {
    u.host = authority.substr(0, colon);
    u.port = authority.substr(colon + 1);
  }
  if (u.host.empty()) return Status::InvalidArgument("the URL has no host: '" + url + "'");
  if (u.port.empty() || u.port.find_first_not_of("0123456789") != std::string::npos ||
      u.port.size() > 5 || std::stoi(u.port) == 0 || std::stoi(u.port) > 65535)
    return Status::InvalidArgument("the URL's port must be 1..65535: '" + url + "'");
  return u;
}

namespace {

// connect, (TLS) handshake, write, read on `stream`, all within `timeout` from now.
template <typename Stream>
Result<HttpAnswer> exchange_on(asio::io_context& ioc, Stream& stream, const HttpUrl& url,
                               const tcp::resolver::results_type& endpoints,
                               http::request<http::string_body>& req,
                               std::chrono::milliseconds timeout) {
  const std::string where = url.host + ":" + url.port;
  http::response<http::string_body> res;
  beast::flat_buffer buffer;
  beast::error_code ec;
  std::string step = "connect";
  auto send = [&] {
    step = "write";
    http::async_write(stream, req, [&](beast::error_code e, size_t) {
      if (e) {
        ec = e;
        return;
      }
      step = "read";
      http::async_read(stream, buffer, res, [&](beast::error_code e, size_t) { ec = e; });
    });
  };
  beast::get_lowest_layer(stream).expires_after(timeout);
  beast::get_lowest_layer(stream).async_connect(
      endpoints, [&](beast::error_code e, const tcp::endpoint&) {
        if (e) {
          ec = e;
          return;
        }
        if constexpr (kIsTls<Stream>) {
          step = "handshake";
          prepare_tls(stream, url.host);
          stream.async_handshake(ssl::stream_base::client, [&](beast::error_code e) {
            if (e) {
              ec = e;
              return;
            }
            send();
          });
        } else {
          send();
        }
      });
  ioc.run();
  if (ec) {
    if (ec == beast::error::timeout)
      return Status::IoError(step + " " + where + ": no answer within " +
                             std::to_string(timeout.count()) + " ms");
    return Status::IoError(step + " " + where + ": " + ec.message());
  }
  beast::get_lowest_layer(stream).socket().shutdown(tcp::socket::shutdown_both, ec);
  return HttpAnswer{static_cast<int>(res.result_int()), std::move(res.body())};
}

}  // namespace

Result<HttpAnswer> http_exchange(const HttpUrl& url, const std::string& method,
                                 const std::string& target, const std::string& body,
                                 std::chrono::milliseconds timeout,
                                 const std::string& bearer_token) {
  asio::io_context ioc;
  beast::error_code ec;
  tcp::resolver resolver(ioc);
  auto endpoints = resolver.resolve(url.host, url.port, ec);
  if (ec) return Status::IoError("resolve " + url.host + ":" + url.port + ": " + ec.message());
  http::request<http::string_body> req{http::string_to_verb(method), target, 11};
  req.set(http::field::host, url.host);
  req.set(http::field::user_agent, "hri-nav-client");
  req.set(http::field::connection, "close");
  if (!body.empty()) req.set(http::field::content_type, "application/json");
  if (!bearer_token.empty()) req.set(http::field::authorization, "Bearer " + bearer_token);
  req.body() = body;
  req.prepare_payload();
  if (!url.tls) {
    beast::tcp_stream stream(ioc);
    return exchange_on(ioc, stream, url, endpoints, req, timeout);
  }
  ssl::context ctx(ssl::context::tls_client);
  if (Status s = make_client_tls(ctx, url.ca_file); !s.ok()) return s;
  TlsStream stream(ioc, ctx);
  return exchange_on(ioc, stream, url, endpoints, req, timeout);
}

// ---------------------------------------------------------------------------------------------

struct NavClient::Impl {
  Impl(NavClient& owner, NavClientOptions o) : self(owner), options(std::move(o)) {}

  NavClient& self;
  const NavClientOptions options;
  HttpUrl url;

  // Socket side (run()'s thread, inside ioc).
  asio::io_context ioc;
  std::optional<ssl::context> tls;                         // https: made once in run()
  std::optional<websocket::stream<beast::tcp_stream>> ws;  // http: ws://
  std::optional<websocket::stream<TlsStream>> wss;         // https: wss://
  std::optional<asio::steady_timer> retry;
  beast::flat_buffer buffer;
  std::atomic<std::int64_t> last_seq{0};
  std::atomic<int> connects{0};

  // Shared with the executor.
  std::mutex mu;
  std::condition_variable cv;
  std::deque<NavDelivery> commands;  // GUARDED_BY(mu) waiting command.issued
  std::deque<NavDelivery> stops;     // GUARDED_BY(mu) waiting command.stop
  std::string executing;             // GUARDED_BY(mu) the command being executed, "" none
  bool cancelled = false;            // GUARDED_BY(mu) the server cancelled `executing`
  bool stopping = false;             // GUARDED_BY(mu)
  std::atomic<bool> stop_requested{false};
  std::mutex run_mu;
  std::condition_variable run_cv;
  bool running = false;  // GUARDED_BY(run_mu): run() has not returned

  void log(const std::string& line) {
    if (self.on_log) self.on_log(line);
  }

  std::string stream_target() const {
    return url.path.substr(0, url.path.size() - (url.path.back() == '/' ? 1 : 0)) +
           "/api/v1/commands/stream?after=" + std::to_string(last_seq.load()) +
           "&mode=" + join(options.modes, ",");
  }

  // --- socket -------------------------------------------------------------------------------

  void connect() {
    if (stop_requested.load()) return;
    if (url.tls) {
      wss.emplace(ioc, *tls);  // a fresh TLS session per connection
      connect_on(*wss);
    } else {
      ws.emplace(ioc);
      connect_on(*ws);
    }
  }

  template <typename Ws>
  void connect_on(Ws& s) {
    beast::get_lowest_layer(s).expires_after(kConnectTimeout);
    beast::error_code ec;
    tcp::resolver resolver(ioc);
    auto endpoints = resolver.resolve(url.host, url.port, ec);
    if (ec) return reconnect("resolve: " + ec.message());
    beast::get_lowest_layer(s).async_connect(endpoints, [this, &s](beast::error_code ec,
                                                                   const tcp::endpoint&) {
      if (ec) return reconnect("connect: " + ec.message());
      beast::get_lowest_layer(s).socket().set_option(tcp::no_delay(true), ec);
      if constexpr (std::is_same_v<Ws, websocket::stream<TlsStream>>) {
        prepare_tls(s.next_layer(), url.host);
        s.next_layer().async_handshake(ssl::stream_base::client, [this, &s](beast::error_code ec) {
          if (ec) return reconnect("TLS handshake: " + ec.message());
          upgrade(s);
        });
      } else {
        upgrade(s);
      }
    });
  }

  template <typename Ws>
  void upgrade(Ws& s) {
    const std::string target = stream_target();
    if (!options.token.empty()) {
      s.set_option(
          websocket::stream_base::decorator([token = options.token](websocket::request_type& req) {
            req.set(http::field::authorization, "Bearer " + token);
          }));
    }
    s.async_handshake(url.host + ":" + url.port, target, [this, &s, target](beast::error_code ec) {
      if (ec) return reconnect("handshake: " + ec.message());
      beast::get_lowest_layer(s).expires_never();
      s.set_option(websocket::stream_base::timeout::suggested(beast::role_type::client));
      ++connects;
      log(std::string(url.tls ? "connected: wss://" : "connected: ws://") + url.host + ":" +
          url.port + target);
      read(s);
    });
  }

  void reconnect(const std::string& why) {
    if (stop_requested.load()) return;
    log("stream dropped (" + why + "); reconnecting after seq " + std::to_string(last_seq.load()));
    retry.emplace(ioc);
    retry->expires_after(options.reconnect_delay);
    retry->async_wait([this](beast::error_code ec) {
      if (!ec) connect();
    });
  }

  template <typename Ws>
  void read(Ws& s) {
    s.async_read(buffer, [this, &s](beast::error_code ec, size_t) {
      if (ec) return reconnect(ec.message());
      const auto received = std::chrono::steady_clock::now();
      const Micros received_at = now_micros();
      std::string text = beast::buffers_to_string(buffer.data());
      buffer.consume(buffer.size());
      on_message(text, received, received_at);
      read(s);
    });
  }

  void on_message(const std::string& text, std::chrono::steady_clock::time_point received,
                  Micros received_at) {
    NavDelivery d;
    try {
      d.envelope = nlohmann::json::parse(text);
      d.seq = d.envelope.at("seq").get<std::int64_t>();
      d.type = d.envelope.at("type").get<std::string>();
      d.command_id = d.envelope.at("payload").value("command_id", "");
    } catch (const nlohmann::json::exception& e) {
      log(std::string("ignored a message that is no event: ") + e.what());
      return;
    }
    d.received = received;
    d.received_at_us = received_at;
    if (d.seq > last_seq.load()) last_seq.store(d.seq);
    if (self.on_delivery) self.on_delivery(d);
    if (d.type == "command.cancelled") {
      // The server cancelled a command (the dialogue: "cancel", the dashboard's button): abandon
      // it where it is. A waiting one is dropped; the server already recorded it as final.
      std::lock_guard lock(mu);
      if (d.command_id == executing) cancelled = true;
      commands.erase(
          std::remove_if(commands.begin(), commands.end(),
                         [&](const NavDelivery& c) { return c.command_id == d.command_id; }),
          commands.end());
      cv.notify_all();
      return;
    }
    if (d.type != "command.issued" && d.type != "command.stop") return;  // reports=1 streams
    {
      std::lock_guard lock(mu);
      (d.type == "command.stop" ? stops : commands).push_back(std::move(d));
    }
    cv.notify_all();
  }

  void close_socket() {
    if (retry) retry->cancel();
    beast::error_code ec;
    if (ws) beast::get_lowest_layer(*ws).socket().close(ec);
    if (wss) beast::get_lowest_layer(*wss).socket().close(ec);
  }

  // --- executor -----------------------------------------------------------------------------

  NavReport report(const std::string& id, const std::string& kind, const std::string& message,
                   int step = 0, double fraction = 0) {
    NavReport r;
    r.command_id = id;
    r.kind = kind;
    r.message = message;
    r.step = step;
    r.fraction = fraction;
    nlohmann::json body = nlohmann::json::object();
    if (!message.empty()) body["message"] = message;
    if (kind == "progress") {
      body["step"] = step;
      body["fraction"] = fraction;
    }
    const std::string base = url.path.substr(0, url.path.size() - (url.path.back() == '/' ? 1 : 0));
    auto answer = http_exchange(url, "POST", base + "/api/v1/commands/" + id + "/" + kind,
                                body.dump(), options.http_timeout, options.token);
    if (!answer.ok()) {
      r.error = answer.status().message();
    } else {
      r.http_status = answer->status;
      try {
        nlohmann::json j = nlohmann::json::parse(answer->body);
        if (answer->status == 201)
          r.seq = j.at("seq").get<std::int64_t>();
        else
          r.error = j.at("error").at("message").get<std::string>();
      } catch (const nlohmann::json::exception&) {
        r.error = "unreadable answer: " + answer->body.substr(0, 200);
      }
    }
    std::string line = kind + " " + id;
    if (kind == "progress")
      line += " step " + std::to_string(step) + " (" + std::to_string(int(fraction * 100)) + "%)";
    if (!message.empty()) line += " \"" + message + "\"";
    line += r.http_status == 201 ? " → seq " + std::to_string(r.seq)
                                 : " → refused: " + std::to_string(r.http_status) + " " + r.error;
    log(line);
    if (self.on_report) self.on_report(r);
    return r;
  }

  // Waits one step; false when a stop (or stop()) cut it short.
  bool wait_step() {
    std::unique_lock lock(mu);
    return !cv.wait_for(lock, options.step,
                        [&] { return stopping || cancelled || !stops.empty(); });
  }

  // Executes one command; returns false when a stop interrupted it (not reported yet).
  bool execute(const NavDelivery& d) {
    {
      std::lock_guard lock(mu);
      executing = d.command_id;
      cancelled = false;
    }
    const bool finished = execute_steps(d);
    bool abandoned = false;
    {
      std::lock_guard lock(mu);
      executing.clear();
      std::swap(abandoned, cancelled);
    }
    if (!abandoned) return finished;
    log("abandoned " + d.command_id + ": cancelled by the server");
    return true;
  }

  bool execute_steps(const NavDelivery& d) {
    const nlohmann::json& p = d.envelope["payload"];
    const std::string action = p.value("action", "");
    if (report(d.command_id, "accepted", "").http_status != 201) return true;
    const size_t steps = std::max<size_t>(p.value("steps", nlohmann::json::array()).size(), 1);
    const bool fail = std::find(options.fail_actions.begin(), options.fail_actions.end(), action) !=
                      options.fail_actions.end();
    for (size_t i = 1; i <= steps; ++i) {
      if (!wait_step()) return false;
      std::string what;
      if (p.contains("steps") && i <= p["steps"].size()) {
        const nlohmann::json& s = p["steps"][i - 1];
        what =
            s.value("op", "") + (s.value("target", "").empty() ? "" : " " + s.value("target", ""));
      }
      if (fail && i == steps) break;
      if (report(d.command_id, "progress", what, static_cast<int>(i), double(i) / double(steps))
              .http_status != 201)
        return true;
    }
    if (fail)
      report(d.command_id, "failed", "simulated failure of " + action);
    else
      report(d.command_id, "done", "");
    return true;
  }

  void handle_stop(const NavDelivery& stop, const std::optional<NavDelivery>& interrupted) {
    report(stop.command_id, "accepted", "stopping");
    std::deque<NavDelivery> waiting;
    {
      std::lock_guard lock(mu);
      waiting.swap(commands);
    }
    if (interrupted) report(interrupted->command_id, "cancelled", "stopped");
    for (const NavDelivery& w : waiting) report(w.command_id, "cancelled", "stopped");
    report(stop.command_id, "done", "");
  }

  void executor() {
    std::optional<NavDelivery> interrupted;  // the command a stop cut short
    for (;;) {
      NavDelivery next;
      bool is_stop = false;
      {
        std::unique_lock lock(mu);
        cv.wait(lock, [&] { return stopping || !stops.empty() || !commands.empty(); });
        if (stopping) return;
        if (!stops.empty()) {
          next = std::move(stops.front());
          stops.pop_front();
          is_stop = true;
        } else {
          next = std::move(commands.front());
          commands.pop_front();
        }
      }
      if (is_stop) {
        handle_stop(next, interrupted);
        interrupted.reset();
      } else if (!execute(next)) {
        interrupted = std::move(next);
        continue;  // the stop that interrupted it is next
      }
      if (options.once) return self.stop();
    }
  }
};

NavClient::NavClient(NavClientOptions options)
    : impl_(std::make_unique<Impl>(*this, std::move(options))) {}

NavClient::~NavClient() {
  stop();
  std::unique_lock lock(impl_->run_mu);
  impl_->run_cv.wait(lock, [&] { return !impl_->running; });
}

int NavClient::connects() const { return impl_->connects.load(); }

void NavClient::stop() {
  Impl& d = *impl_;
  if (d.stop_requested.exchange(true)) return;
  {
    std::lock_guard lock(d.mu);
    d.stopping = true;
  }
  d.cv.notify_all();
  asio::post(d.ioc, [&d] { d.close_socket(); });
}

Status NavClient::run() {
  Impl& d = *impl_;
  {
    std::lock_guard lock(d.run_mu);
    d.running = true;
  }
  struct Done {
    Impl& d;
    ~Done() {
      std::lock_guard lock(d.run_mu);
      d.running = false;
      d.run_cv.notify_all();
    }
  } done{d};
  auto url = parse_http_url(d.options.url);
  if (!url.ok()) return url.status();
  d.url = *url;
  d.url.ca_file = d.options.ca_file;
  if (d.url.tls) {
    d.tls.emplace(ssl::context::tls_client);
    if (Status s = make_client_tls(*d.tls, d.options.ca_file); !s.ok()) return s;
  }
  if (d.options.after >= 0) {
    d.last_seq.store(d.options.after);
  } else {
    // From now: a navigation stack that starts must not execute yesterday's commands.
    for (;;) {
      if (d.stop_requested.load()) return Status::Ok();
      auto health = http_exchange(d.url, "GET", "/api/v1/health", "", d.options.http_timeout,
                                  d.options.token);
      if (health.ok() && health->status == 200) {
        try {
          d.last_seq.store(nlohmann::json::parse(health->body).at("last_seq").get<std::int64_t>());
          break;
        } catch (const nlohmann::json::exception&) {
        }
      }
      d.log("waiting for the server at " + d.options.url + " (" +
            (health.ok() ? "status " + std::to_string(health->status) : health.status().message()) +
            ")");
      std::this_thread::sleep_for(d.options.reconnect_delay);
    }
  }
  std::thread executor([&d] { d.executor(); });
  d.connect();
  d.ioc.run();
  executor.join();
  return Status::Ok();
}

}  // namespace hri
