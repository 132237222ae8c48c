// The transport of the API: listener, HTTP sessions, WebSocket stream sessions (all Beast code
// of the server is in this file; the routes are in routes.cpp). Design: api/README.md.
// With ApiOptions::tls_cert every connection is TLS first: HttpSession and WsSession are
// templates on the stream (beast::tcp_stream or beast::ssl_stream over it), so both transports
// share every line of the HTTP, upgrade and stream code (api/README.md "TLS").
//
// Threads: `threads` I/O threads run one io_context; every session runs on its own strand, so a
// session's members are touched only from its strand (no locks inside a session). Two other
// threads reach in: the storage writer (append acknowledgements, subscription notifications) and
// the blocking-work thread (quarantine writes). They never touch a session directly: they post
// to its strand through a Gate, which refuses once the io_context is about to be destroyed.
#include "api/api_server.h"

#include <openssl/err.h>
#include <openssl/pem.h>
#include <openssl/ssl.h>
#include <openssl/x509.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <boost/asio/dispatch.hpp>
#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/ssl.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/strand.hpp>
#include <boost/asio/thread_pool.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/ssl.hpp>
#include <boost/beast/websocket.hpp>
#include <boost/beast/websocket/ssl.hpp>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <optional>
#include <thread>
#include <type_traits>
#include <utility>
#include <vector>

#include "api/replay.h"
#include "api/routes.h"

namespace hri {
namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace ssl = asio::ssl;
using tcp = asio::ip::tcp;
// The two transports of a session: plain TCP, or TLS over it (ApiOptions::tls_cert).
using PlainStream = beast::tcp_stream;
using TlsStream = beast::ssl_stream<beast::tcp_stream>;
template <typename S>
constexpr bool kIsTls = std::is_same_v<S, TlsStream>;

constexpr auto kIdleTimeout = std::chrono::seconds(30);    // keep-alive wait for the next request
constexpr auto kWriteTimeout = std::chrono::seconds(30);   // sending one HTTP response
constexpr auto kReplyTimeout = std::chrono::seconds(30);   // waiting for the storage writer
constexpr auto kDiscardTimeout = std::chrono::seconds(5);  // reading away a refused body
constexpr auto kHandshakeTimeout = std::chrono::seconds(10);   // the TLS handshake
constexpr auto kTlsShutdownTimeout = std::chrono::seconds(5);  // close_notify both ways
constexpr auto kCloseTimeout =
    std::chrono::seconds(30);                         // WS close handshake (incl. a stuck write)
constexpr auto kStopGrace = std::chrono::seconds(2);  // stop(): in-flight work may finish
constexpr auto kStopForce = std::chrono::seconds(1);  // stop(): after sockets are closed
constexpr auto kAcceptRetry = std::chrono::milliseconds(50);  // after EMFILE and the like
constexpr size_t kHeaderLimit = 16 * 1024;                    // bytes of request line + headers
constexpr size_t kDiscardLimit = 64 << 20;                    // bytes read away after a 413
constexpr size_t kWsReadLimit = 64 * 1024;                    // largest client WS message
constexpr size_t kDrainBatch = 256;                           // events per subscription poll
constexpr int kDrainRounds = 4;                               // polls per drain before yielding
constexpr size_t kCloseReasonMax = 123;                       // RFC 6455 5.5: 125 - 2 code bytes

// Lets threads outside Asio post into the io_context only while it exists: holders check `open`
// under `mu` and post while holding it; the server closes it before destroying the io_context.
struct Gate {
  std::mutex mu;
  bool open = true;  // GUARDED_BY(mu)
};

class Session;

// What every session shares with the server. Lives in ApiServer::Impl, longer than any session.
struct Shared {
  Shared(ApiOptions o, EventLog& l, ReducerHost* host, api::RunBlocking run_blocking)
      : options(std::move(o)), log(l), router(options, l, host, std::move(run_blocking)) {}

  const ApiOptions options;
  EventLog& log;
  const api::Router router;
  const std::shared_ptr<Gate> gate = std::make_shared<Gate>();
  std::atomic<bool> stopping{false};

  // Live sessions, for stop(). Sessions add themselves when they start and remove themselves in
  // their destructor.
  std::mutex mu;
  std::condition_variable cv;
  std::map<const Session*, std::weak_ptr<Session>> sessions;  // GUARDED_BY(mu)

  void enroll(const Session* s, std::weak_ptr<Session> w) {
    std::lock_guard lock(mu);
    sessions.emplace(s, std::move(w));
  }
  void withdraw(const Session* s) {
    std::lock_guard lock(mu);
    sessions.erase(s);
    if (sessions.empty()) cv.notify_all();
  }
  std::vector<std::shared_ptr<Session>> snapshot() {
    std::vector<std::shared_ptr<Session>> out;
    std::lock_guard lock(mu);
    for (auto& [p, w] : sessions)
      if (auto s = w.lock()) out.push_back(std::move(s));
    return out;
  }
  bool wait_empty(std::chrono::steady_clock::duration timeout) {
    std::unique_lock lock(mu);
    return cv.wait_for(lock, timeout, [&] { return sessions.empty(); });
  }
};

// Posts `fn(self)` to the strand of a session held by `weak`, from any thread, if the session and
// the io_context still exist. The shared_ptr moves into the posted handler, so a session is never
// destroyed on the calling (writer) thread.
template <typename S, typename Fn>
void post_to(const std::shared_ptr<Gate>& gate, const std::weak_ptr<S>& weak, Fn&& fn) {
  std::lock_guard lock(gate->mu);
  if (!gate->open) return;
  std::shared_ptr<S> self = weak.lock();
  if (!self) return;
  auto ex = self->executor();
  asio::post(ex, [self = std::move(self), fn = std::forward<Fn>(fn)]() mutable { fn(*self); });
}

std::string peer_of(const tcp::socket& s) {
  beast::error_code ec;
  auto ep = s.remote_endpoint(ec);
  if (ec) return "unknown";
  return ep.address().to_string() + ":" + std::to_string(ep.port());
}

// --- TLS ------------------------------------------------------------------------------------

// The OpenSSL error queue's oldest entry as text (and the queue cleared).
std::string openssl_error() {
  const unsigned long e = ERR_get_error();
  ERR_clear_error();
  if (e == 0) return "no detail from OpenSSL";
  std::array<char, 256> buf{};
  ERR_error_string_n(e, buf.data(), buf.size());
  return buf.data();
}

// The whole of one of the two configured PEM files; `what` is its option name.
Result<std::string> read_pem_file(const std::string& what, const std::string& path) {
  const std::string field = "/" + what;
  if (path.empty())
    return Status::InvalidArgument(what + " is not set (tls_cert and tls_key go together)", field);
  std::error_code fs_ec;
  if (std::filesystem::is_directory(path, fs_ec))
    return Status::InvalidArgument(what + " " + path + " is a folder, not a PEM file", field);
  std::ifstream in(path, std::ios::binary);
  if (!in)
    return Status::InvalidArgument(what + " " + path + " cannot be read: " + std::strerror(errno),
                                   field);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

int refuse_passphrase(char*, int, int, void*) { return 0; }

using Bio = std::unique_ptr<BIO, decltype(&BIO_free)>;
Bio bio_of(const std::string& pem) {
  return {BIO_new_mem_buf(pem.data(), static_cast<int>(pem.size())), BIO_free};
}

// Checks the certificate chain and key (PEM, the key unencrypted and matching the first
// certificate) and loads them into `ctx`, TLS 1.2 and later only. InvalidArgument naming the file
// and the option (as the field) otherwise.
Status load_tls(ssl::context& ctx, const std::string& cert_path, const std::string& key_path) {
  auto cert = read_pem_file("tls_cert", cert_path);
  if (!cert.ok()) return cert.status();
  auto key = read_pem_file("tls_key", key_path);
  if (!key.ok()) return key.status();
  ERR_clear_error();
  std::unique_ptr<X509, decltype(&X509_free)> leaf(
      PEM_read_bio_X509(bio_of(*cert).get(), nullptr, refuse_passphrase, nullptr), X509_free);
  if (!leaf)
    return Status::InvalidArgument(
        "tls_cert " + cert_path + " holds no PEM certificate (" + openssl_error() + ")",
        "/tls_cert");
  std::unique_ptr<EVP_PKEY, decltype(&EVP_PKEY_free)> pkey(
      PEM_read_bio_PrivateKey(bio_of(*key).get(), nullptr, refuse_passphrase, nullptr),
      EVP_PKEY_free);
  if (!pkey)
    return Status::InvalidArgument(
        "tls_key " + key_path + " holds no unencrypted PEM private key (" + openssl_error() + ")",
        "/tls_key");
  if (X509_check_private_key(leaf.get(), pkey.get()) != 1) {
    ERR_clear_error();
    return Status::InvalidArgument(
        "tls_key " + key_path + " does not match the certificate in tls_cert " + cert_path,
        "/tls_key");
  }
  beast::error_code ec;
  ctx.set_options(ssl::context::default_workarounds | ssl::context::no_sslv2 |
                      ssl::context::no_sslv3 | ssl::context::no_tlsv1 | ssl::context::no_tlsv1_1 |
                      ssl::context::no_compression,
                  ec);
  if (!ec && SSL_CTX_set_min_proto_version(ctx.native_handle(), TLS1_2_VERSION) != 1)
    return Status::IoError("TLS: cannot require TLS 1.2: " + openssl_error());
  if (!ec) ctx.use_certificate_chain(asio::buffer(*cert), ec);
  if (ec)
    return Status::InvalidArgument("tls_cert " + cert_path + ": " + ec.message(), "/tls_cert");
  ctx.use_private_key(asio::buffer(*key), ssl::context::pem, ec);
  if (ec) return Status::InvalidArgument("tls_key " + key_path + ": " + ec.message(), "/tls_key");
  return Status::Ok();
}

// One line on why a TLS handshake failed, with the usual cause when OpenSSL's words are terse.
std::string describe_tls_error(const beast::error_code& ec) {
  if (ec == beast::error::timeout)
    return "no handshake within " + std::to_string(kHandshakeTimeout.count()) + " s";
  if (ec == ssl::error::stream_truncated || ec == asio::error::eof ||
      ec == asio::error::connection_reset)
    return "the client closed the connection during the handshake (" + ec.message() + ")";
  if (ec.category() == asio::error::get_ssl_category()) {
    const int reason = ERR_GET_REASON(static_cast<unsigned long>(ec.value()));
    if (reason == SSL_R_HTTP_REQUEST || reason == SSL_R_HTTPS_PROXY_REQUEST)
      return "the client spoke plain HTTP to this https port (" + ec.message() + ")";
    if (reason == SSL_R_TLSV1_ALERT_UNKNOWN_CA || reason == SSL_R_SSLV3_ALERT_BAD_CERTIFICATE ||
        reason == SSL_R_SSLV3_ALERT_CERTIFICATE_UNKNOWN)
      return "the client does not trust this server's certificate (" + ec.message() + ")";
    if (reason == SSL_R_UNSUPPORTED_PROTOCOL || reason == SSL_R_WRONG_VERSION_NUMBER)
      return "the client offered no TLS version of 1.2 or later, or no TLS at all (" +
             ec.message() + ")";
  }
  return ec.message();
}

class Session {
 public:
  explicit Session(Shared& shared) : shared_(shared) {}
  virtual ~Session() { shared_.withdraw(this); }
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;
  // From any thread: finish politely (false) or close the socket now (true).
  virtual void shutdown(bool force) = 0;
  // From any thread (the token store's revocation listener): the token `token_id` was revoked.
  // A stream it opened closes; HTTP requests are checked one by one anyway.
  virtual void revoked(const std::string& token_id) { (void)token_id; }

 protected:
  Shared& shared_;
};

// ---------------------------------------------------------------------------------------------
// What a WebSocket session sends: the events of a log subscription, or the messages of a replay
// job's feed. The consumer is the session's strand; set_notify's hook runs on the producer.

class WsSource {
 public:
  virtual ~WsSource() = default;
  // Up to `max` ready messages; Busy (fell behind) or Unavailable (closed) as Subscription.
  virtual Result<std::vector<std::string>> poll(size_t max) = 0;
  // True while history is read at the client's pace.
  virtual bool catching_up() const = 0;
  // Nothing more will come: the session closes normally once everything polled is sent.
  virtual bool done() const = 0;
  virtual void set_notify(std::function<void()> fn) = 0;
  virtual void close() = 0;
  // Messages to send again now (command.stop not yet acknowledged); default none.
  virtual std::vector<std::string> resend() { return {}; }
};

// WS /api/v1/stream and /api/v1/commands/stream: catch-up then live events, one text message
// each; the subscription filters the types, the spec the modes.
class SubscriptionSource final : public WsSource {
 public:
  SubscriptionSource(std::unique_ptr<Subscription> sub, api::StreamSpec spec)
      : sub_(std::move(sub)), spec_(std::move(spec)) {}
  Result<std::vector<std::string>> poll(size_t max) override {
    auto ready = sub_->poll(max);
    if (!ready.ok()) return ready.status();
    std::vector<std::string> out;
    out.reserve(ready->size());
    for (const EventPtr& e : *ready) {
      if (!spec_.passes(*e)) continue;
      nlohmann::json j = to_json(*e);
      if (spec_.redact) spec_.redact(j);
      out.push_back(api::dump_json(j));
      if (spec_.stop_pending && e->type == "command.stop" && e->payload.is_object())
        sent_stops_.emplace_back(e->payload.value("command_id", ""), out.back());
    }
    return out;
  }
  std::vector<std::string> resend() override {
    std::vector<std::string> out;
    for (auto it = sent_stops_.begin(); it != sent_stops_.end();) {
      if (spec_.stop_pending(it->first)) {
        out.push_back(it->second);
        ++it;
      } else {
        it = sent_stops_.erase(it);  // acknowledged (or unknown): never again
      }
    }
    return out;
  }
  bool catching_up() const override { return sub_->catching_up(); }
  bool done() const override { return false; }
  void set_notify(std::function<void()> fn) override { sub_->set_notify(std::move(fn)); }
  void close() override { sub_->close(); }

 private:
  std::unique_ptr<Subscription> sub_;
  const api::StreamSpec spec_;                                   // which modes pass
  std::vector<std::pair<std::string, std::string>> sent_stops_;  // stop id, message as sent
};

// WS /api/v1/replays/{id}/stream: a replay job's state, progress and result messages. `redact`
// (when set) is applied to each message, whose differences hold recorded and replayed events.
class FeedSource final : public WsSource {
 public:
  FeedSource(std::shared_ptr<ReplayFeed> feed, std::function<void(nlohmann::json&)> redact)
      : feed_(std::move(feed)), redact_(std::move(redact)) {}
  Result<std::vector<std::string>> poll(size_t max) override {
    std::vector<std::string> out = feed_->poll(max);
    if (!redact_) return out;
    for (std::string& m : out) {
      nlohmann::json j = nlohmann::json::parse(m, nullptr, false);
      if (j.is_discarded()) continue;  // the service writes JSON; nothing else to hide in
      redact_(j);
      m = api::dump_json(j);
    }
    return out;
  }
  bool catching_up() const override { return false; }
  bool done() const override { return feed_->done(); }
  void set_notify(std::function<void()> fn) override { feed_->set_notify(std::move(fn)); }
  void close() override { feed_->close(); }

 private:
  std::shared_ptr<ReplayFeed> feed_;
  const std::function<void(nlohmann::json&)> redact_;
};

// ---------------------------------------------------------------------------------------------
// WebSocket session: sends its source's messages, one text message each.

template <typename Stream>
class WsSession final : public Session, public std::enable_shared_from_this<WsSession<Stream>> {
 public:
  // `safety`: the command stream's heartbeat and stop re-sending (StreamSpec); none for others.
  WsSession(Stream&& stream, std::unique_ptr<WsSource> sub, Shared& shared,
            const api::StreamSpec* safety = nullptr)
      : Session(shared),
        ws_(std::move(stream)),
        ex_(ws_.get_executor()),
        sub_(std::move(sub)),
        close_timer_(ex_),
        resend_timer_(ex_) {
    if (safety) {
      heartbeat_ = safety->heartbeat;
      on_lost_ = safety->on_lost;
      stop_resend_ = safety->stop_resend;
    }
  }

  ~WsSession() override { detach_subscription(); }

  const asio::any_io_executor& executor() const { return ex_; }
  void set_peer(std::string peer) { peer_ = std::move(peer); }
  // The token that opened the stream ("" when access control is off); before run().
  void set_token(std::string token_id) { token_id_ = std::move(token_id); }

  void revoked(const std::string& token_id) override {
    if (token_id_.empty() || token_id != token_id_) return;
    post_to(shared_.gate, this->weak_from_this(), [](WsSession& s) { s.close_revoked(); });
  }

  // On the strand of the HTTP session that read the upgrade request (the same strand as ours).
  void run(http::request<http::string_body> req) {
    shared_.enroll(this, this->weak_from_this());
    if (shared_.stopping.load()) return finish();
    std::weak_ptr<WsSession> weak = this->weak_from_this();
    auto gate = shared_.gate;
    auto posted = drain_posted_;
    // Runs on the writer thread: at most one drain is queued at a time.
    sub_->set_notify([weak, gate, posted] {
      if (posted->exchange(true)) return;
      post_to(gate, weak, [](WsSession& s) { s.drain(); });
    });
    beast::get_lowest_layer(ws_).expires_never();  // the websocket stream keeps its own timeouts
    auto timeouts = websocket::stream_base::timeout::suggested(beast::role_type::server);
    if (heartbeat_.count() > 0) {
      // Beast pings after half the idle time and fails the read with `timeout` when the client
      // answered nothing (no pong, no frame) for the whole of it.
      timeouts.idle_timeout = heartbeat_;
      timeouts.keep_alive_pings = true;
    }
    ws_.set_option(timeouts);
    ws_.set_option(websocket::stream_base::decorator(
        [](websocket::response_type& res) { res.set(http::field::server, "hri"); }));
    ws_.read_message_max(kWsReadLimit);
    req_ = std::move(req);
    ws_.async_accept(req_,
                     beast::bind_front_handler(&WsSession::on_accept, this->shared_from_this()));
  }

  void shutdown(bool force) override {
    asio::post(ex_, [self = this->shared_from_this(), force] {
      if (force)
        self->finish();
      else
        self->begin_close(websocket::close_code::going_away, "server shutting down");
    });
  }

 private:
  void on_accept(beast::error_code ec) {
    if (ec || closing_) return finish();
    accepted_ = true;
    // Revoked between the upgrade's access check and now: the listener may have missed us.
    if (revoked_ || token_revoked()) return close_revoked();
    do_read();
    drain();
    if (stop_resend_.count() > 0) arm_resend();
  }

  // Every stop_resend: the command.stop messages not yet acknowledged go out again.
  void arm_resend() {
    resend_timer_.expires_after(stop_resend_);
    resend_timer_.async_wait([self = this->shared_from_this()](beast::error_code ec) {
      if (ec || self->closing_ || !self->sub_) return;
      for (std::string& m : self->sub_->resend()) self->queue_.push_back(std::move(m));
      self->do_write();
      self->arm_resend();
    });
  }

  // Keeps one read outstanding so pings, pongs and close frames are processed. Client text is
  // ignored: the stream is one-way.
  void do_read() {
    ws_.async_read(read_buffer_,
                   beast::bind_front_handler(&WsSession::on_read, this->shared_from_this()));
  }
  void on_read(beast::error_code ec, size_t) {
    if (ec == beast::error::timeout && on_lost_ && !closing_) {
      auto lost = std::move(on_lost_);
      lost("navigation client " + peer_ + " missed the command stream's heartbeat for " +
           std::to_string(heartbeat_.count()) + " ms");
    }
    if (ec) return finish();  // closed by the peer, or torn down
    read_buffer_.consume(read_buffer_.size());
    do_read();
  }

  // Moves ready events from the subscription to the outgoing queue. While the subscription
  // catches up from the file, it reads only as much as the queue has room for (history goes at
  // the client's pace); once live, everything ready is taken and a queue over ws_queue_limit
  // means the client fell behind.
  void drain() {
    drain_posted_->store(false);
    if (!accepted_ || closing_) return;
    const size_t limit = std::max<size_t>(shared_.options.ws_queue_limit, 1);
    for (int round = 0; round < kDrainRounds; ++round) {
      size_t want = kDrainBatch;
      if (sub_->catching_up())
        want = std::min(want, queue_.size() < limit ? limit - queue_.size() : 0);
      if (want == 0) break;  // on_write resumes
      auto ready = sub_->poll(want);
      if (!ready.ok()) return on_subscription_error(ready.status());
      for (std::string& m : *ready) queue_.push_back(std::move(m));
      if (queue_.size() > limit) {
        return begin_close(
            websocket::close_code::policy_error,
            "client too slow: fell more than " + std::to_string(limit) + " events behind");
      }
      if (ready->size() < want) break;
      if (round + 1 == kDrainRounds && !drain_posted_->exchange(true)) {
        // More is ready: yield the thread to other sessions and continue later.
        asio::post(ex_, [self = this->shared_from_this()] { self->drain(); });
      }
    }
    // A finished source (a replay's result was the last message) closes once all is sent.
    if (queue_.empty() && !writing_ && sub_->done())
      return begin_close(websocket::close_code::normal, "done");
    do_write();
  }

  void on_subscription_error(const Status& s) {
    if (s.code() == Status::Code::kBusy) {
      return begin_close(websocket::close_code::policy_error,
                         "client too slow: fell more than " +
                             std::to_string(shared_.log.options().subscription_buffer) +
                             " events behind");
    }
    if (s.code() == Status::Code::kUnavailable)
      return begin_close(websocket::close_code::going_away, "server shutting down");
    begin_close(websocket::close_code::internal_error, "stream failed: " + s.message());
  }

  void do_write() {
    if (writing_ || closing_ || queue_.empty()) return;
    if (token_revoked()) return close_revoked();  // nothing more for a revoked token
    writing_ = true;
    ws_.text(true);
    ws_.async_write(asio::buffer(queue_.front()),
                    beast::bind_front_handler(&WsSession::on_write, this->shared_from_this()));
  }
  void on_write(beast::error_code ec, size_t) {
    writing_ = false;
    if (ec) return finish();
    queue_.pop_front();
    if (closing_) return;
    const size_t limit = std::max<size_t>(shared_.options.ws_queue_limit, 1);
    if (queue_.size() <= limit / 2) return drain();  // drain() writes the next one
    do_write();
  }

  void begin_close(websocket::close_code code, std::string reason) {
    if (closing_) return;
    closing_ = true;
    resend_timer_.cancel();
    detach_subscription();
    // Drop what was not sent yet; the message being written must stay alive until on_write.
    while (queue_.size() > (writing_ ? 1u : 0u)) queue_.pop_back();
    if (!accepted_) return finish();
    if (reason.size() > kCloseReasonMax) reason.resize(kCloseReasonMax);
    // A client that does not read never lets the close frame out: give up after a while.
    close_timer_.expires_after(kCloseTimeout);
    close_timer_.async_wait([self = this->shared_from_this()](beast::error_code ec) {
      if (!ec) self->finish();
    });
    ws_.async_close(websocket::close_reason(code, reason),
                    [self = this->shared_from_this()](beast::error_code) { self->finish(); });
  }

  // Whether the token that opened the stream was revoked: a look at the store's count of
  // revocations, and only when it moved, at the token itself.
  bool token_revoked() {
    const auto& store = shared_.options.tokens;
    if (token_id_.empty() || !store) return false;
    const std::uint64_t n = store->revocations();
    if (n == revocations_seen_) return false;
    revocations_seen_ = n;
    return !store->valid(token_id_);
  }

  // Revocation ends the stream at once (README "Access"): 1008 "token revoked", nothing queued
  // is sent. Before the handshake completed, on_accept closes it.
  void close_revoked() {
    revoked_ = true;
    if (accepted_) begin_close(websocket::close_code::policy_error, "token revoked");
  }

  // Tears the connection down; outstanding operations complete with errors and release us.
  void finish() {
    if (finished_) return;
    finished_ = closing_ = true;
    detach_subscription();
    close_timer_.cancel();
    resend_timer_.cancel();
    beast::error_code ec;
    beast::get_lowest_layer(ws_).socket().close(ec);
  }

  // No notification may reach this session after this, and the log forgets the subscription.
  void detach_subscription() {
    if (!sub_) return;
    sub_->set_notify(nullptr);
    sub_->close();
    sub_.reset();
  }

  websocket::stream<Stream> ws_;
  const asio::any_io_executor ex_;  // our strand
  std::unique_ptr<WsSource> sub_;
  const std::shared_ptr<std::atomic<bool>> drain_posted_ =
      std::make_shared<std::atomic<bool>>(false);
  http::request<http::string_body> req_;  // the upgrade request, alive during async_accept
  beast::flat_buffer read_buffer_;
  std::deque<std::string> queue_;  // outgoing messages; front() is in flight while writing_
  asio::steady_timer close_timer_;
  asio::steady_timer resend_timer_;
  std::chrono::milliseconds heartbeat_{0};
  std::function<void(const std::string&)> on_lost_;
  std::chrono::milliseconds stop_resend_{0};
  std::string peer_ = "unknown";
  std::string token_id_;                // const once run() started (read by revoked())
  std::uint64_t revocations_seen_ = 0;  // TokenStore::revocations() at the last look
  bool revoked_ = false;                // the token was revoked: close, send nothing more
  bool accepted_ = false;
  bool writing_ = false;
  bool closing_ = false;   // no more events are queued or sent
  bool finished_ = false;  // the socket is closed
};

// ---------------------------------------------------------------------------------------------
// HTTP/1.1 with keep-alive; hands WebSocket upgrades to WsSession.

template <typename Stream>
class HttpSession final : public Session, public std::enable_shared_from_this<HttpSession<Stream>> {
 public:
  // `stream_args`: the accepted socket (and, for TLS, the ssl::context).
  template <typename... StreamArgs>
  HttpSession(Shared& shared, std::string peer, StreamArgs&&... stream_args)
      : Session(shared),
        peer_(std::move(peer)),
        stream_(std::forward<StreamArgs>(stream_args)...),
        ex_(stream_.get_executor()),
        deadline_(ex_) {}

  const asio::any_io_executor& executor() const { return ex_; }

  void run() {
    shared_.enroll(this, this->weak_from_this());
    asio::dispatch(ex_, [self = this->shared_from_this()] {
      if constexpr (kIsTls<Stream>)
        self->handshake();
      else
        self->do_read();
    });
  }

  void shutdown(bool force) override {
    asio::post(ex_, [self = this->shared_from_this(), force] {
      self->stopping_ = true;
      if (self->upgraded_) return;
      // Idle (between requests) or forced: close now. Otherwise the reply in flight goes out
      // with "Connection: close" and the session ends after it.
      if (force || (!self->in_flight_ && !self->writing_)) self->close_now();
    });
  }

 private:
  beast::tcp_stream& tcp() { return beast::get_lowest_layer(stream_); }

  // TLS: the handshake comes first, bounded in time. A failure (a plain-HTTP client, an
  // untrusted or mismatched certificate on the client's side, a silent peer) is one log line and
  // the connection closes; nothing is answered.
  void handshake() {
    tcp().expires_after(kHandshakeTimeout);
    stream_.async_handshake(ssl::stream_base::server,
                            [self = this->shared_from_this()](beast::error_code ec) {
                              if (!ec) return self->do_read();
                              if (!self->stopping_ && !self->shared_.stopping.load())
                                std::fprintf(stderr, "hri api: TLS handshake with %s failed: %s\n",
                                             self->peer_.c_str(), describe_tls_error(ec).c_str());
                              self->close_now();
                            });
  }

  // The client may expect no more from us: TCP half-close, or TLS close_notify (then the socket
  // closes when the peer answered it, or after kTlsShutdownTimeout).
  void end_output() {
    beast::error_code ec;
    if constexpr (kIsTls<Stream>) {
      tcp().expires_after(kTlsShutdownTimeout);
      stream_.async_shutdown(
          [self = this->shared_from_this()](beast::error_code) { self->close_now(); });
    } else {
      stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
    }
  }

  void do_read() {
    if (stopping_ || shared_.stopping.load()) return close_now();
    parser_.emplace();
    parser_->body_limit(shared_.options.body_limit);
    parser_->header_limit(kHeaderLimit);
    tcp().expires_after(kIdleTimeout);
    http::async_read_header(
        stream_, buffer_, *parser_,
        beast::bind_front_handler(&HttpSession::on_header, this->shared_from_this()));
  }

  // A client that sent "Expect: 100-continue" (curl does for large bodies) waits for an interim
  // 100 before it sends the body; an oversized body was already refused by the header parse.
  void on_header(beast::error_code ec, size_t n) {
    if (ec || parser_->is_done()) return on_read(ec, n);
    if (beast::iequals(parser_->get()[http::field::expect], "100-continue")) {
      continue_ = {http::status::continue_, parser_->get().version()};
      return http::async_write(stream_, continue_,
                               [self = this->shared_from_this()](beast::error_code ec, size_t) {
                                 if (ec) return self->close_now();
                                 self->read_body();
                               });
    }
    read_body();
  }

  void read_body() {
    http::async_read(stream_, buffer_, *parser_,
                     beast::bind_front_handler(&HttpSession::on_read, this->shared_from_this()));
  }

  void on_read(beast::error_code ec, size_t) {
    if (ec == http::error::end_of_stream) return end_output();
    if (ec == http::error::body_limit) {
      // The body is refused before it is buffered; the rest of it is read away after the reply
      // so the client sees the 413 rather than a reset.
      version_ = parser_->get().version();
      keep_alive_ = false;
      return write_reply(
          api::error_reply(Status::TooLarge("request body is larger than the limit of " +
                                            std::to_string(shared_.options.body_limit) + " bytes")),
          /*discard_rest=*/true);
    }
    if (ec && ec.category() == http::make_error_code(http::error::end_of_stream).category() &&
        parser_->got_some()) {
      version_ = 11;
      keep_alive_ = false;
      return write_reply(
          api::error_reply(Status::InvalidArgument("malformed HTTP request: " + ec.message())));
    }
    if (ec) return close_now();  // timeout, reset, or aborted by stop()

    http::request<http::string_body> req = parser_->release();
    version_ = req.version();
    keep_alive_ = req.keep_alive();
    if (websocket::is_upgrade(req)) return upgrade(std::move(req));

    api::Request request{std::string(req.method_string()),
                         std::string(req.target()),
                         std::move(req.body()),
                         peer_,
                         std::string(req[http::field::authorization]),
                         std::nullopt};
    in_flight_ = true;
    const std::uint64_t id = ++request_id_;
    deadline_.expires_after(kReplyTimeout);
    deadline_.async_wait([self = this->shared_from_this(), id](beast::error_code ec) {
      if (!ec)
        self->on_reply(
            id, api::error_reply(Status::Unavailable("the event log did not answer in time")));
    });
    std::weak_ptr<HttpSession> weak = this->weak_from_this();
    auto gate = shared_.gate;
    shared_.router.handle(std::move(request), [weak, gate, id](api::Reply reply) {
      post_to(gate, weak, [id, reply = std::move(reply)](HttpSession& s) mutable {
        s.on_reply(id, std::move(reply));
      });
    });
  }

  void upgrade(http::request<http::string_body> req) {
    const std::string raw_target(req.target());
    auto target = api::parse_target(raw_target);
    if (!target.ok()) return write_reply(api::error_reply(target.status()));
    // The one access check, as for plain requests (a WebSocket upgrade is a GET).
    api::Request access{
        "GET", raw_target, {}, peer_, std::string(req[http::field::authorization]), std::nullopt};
    if (auto refusal = shared_.router.check_access(access, *target))
      return write_reply(std::move(*refusal));
    if (const std::string job = api::Router::replay_stream_id(target->path); !job.empty())
      return upgrade_replay(std::move(req), job, access);
    if (!api::Router::is_stream_path(target->path))
      return write_reply(api::error_reply(Status::NotFound(
          "no WebSocket endpoint at " + target->path +
          " (use /api/v1/stream, /api/v1/commands/stream or /api/v1/replays/{id}/stream)")));
    auto spec = shared_.router.stream_spec(raw_target);
    if (!spec.ok()) return write_reply(api::error_reply(spec.status()));
    if (shared_.router.hides_personal(access)) {
      const api::Router* router = &shared_.router;
      spec->redact = [router](nlohmann::json& j) { router->hide_personal(j); };
    }
    if (shared_.stopping.load())
      return write_reply(api::error_reply(Status::Unavailable("server shutting down")));
    auto sub = shared_.log.subscribe(spec->subscribe);
    if (!sub) return write_reply(api::error_reply(Status::Unavailable("the event log is closed")));
    upgraded_ = true;
    deadline_.cancel();
    const bool commands = target->path == api::kCommandStreamPath;
    api::StreamSpec safety;
    if (commands) {
      safety.heartbeat = spec->heartbeat;
      safety.on_lost = spec->on_lost;
      safety.stop_resend = spec->stop_resend;
    }
    auto session = std::make_shared<WsSession<Stream>>(
        std::move(stream_),
        std::make_unique<SubscriptionSource>(std::move(sub), std::move(spec).value()), shared_,
        commands ? &safety : nullptr);
    session->set_peer(peer_);
    session->set_token(access.principal ? access.principal->token_id : "");
    session->run(std::move(req));
    // This session has no operation left and ends here; the stream lives on in the WsSession.
  }

  // `access`: the upgrade request as check_access() left it (its principal).
  void upgrade_replay(http::request<http::string_body> req, const std::string& job,
                      const api::Request& access) {
    const auto& service = shared_.router.replay_service();
    if (!service)
      return write_reply(api::error_reply(Status::Unavailable(
          "replay is not available: this server runs without a replay service")));
    if (shared_.stopping.load())
      return write_reply(api::error_reply(Status::Unavailable("server shutting down")));
    auto feed = service->watch(job);
    if (!feed.ok()) return write_reply(api::error_reply(feed.status()));
    std::function<void(nlohmann::json&)> redact;
    if (shared_.router.hides_personal(access)) {
      const api::Router* router = &shared_.router;
      redact = [router](nlohmann::json& j) { router->hide_personal(j); };
    }
    upgraded_ = true;
    deadline_.cancel();
    auto session = std::make_shared<WsSession<Stream>>(
        std::move(stream_), std::make_unique<FeedSource>(std::move(*feed), std::move(redact)),
        shared_);
    session->set_peer(peer_);
    session->set_token(access.principal ? access.principal->token_id : "");
    session->run(std::move(req));
  }

  // The router's answer, on our strand. A reply for an older request (after its deadline) is
  // dropped.
  void on_reply(std::uint64_t id, api::Reply reply) {
    if (!in_flight_ || id != request_id_) return;
    in_flight_ = false;
    deadline_.cancel();
    write_reply(std::move(reply));
  }

  void write_reply(api::Reply reply, bool discard_rest = false) {
    res_ = {};
    res_.version(version_);
    res_.result(static_cast<unsigned>(reply.status));
    res_.set(http::field::server, "hri");
    res_.set(http::field::content_type, reply.content_type);
    for (auto& [name, value] : reply.headers) res_.set(name, value);
    res_.body() = std::move(reply.body);
    const bool keep = keep_alive_ && !stopping_ && !shared_.stopping.load();
    res_.keep_alive(keep);
    res_.prepare_payload();
    writing_ = true;
    tcp().expires_after(kWriteTimeout);
    http::async_write(
        stream_, res_,
        [self = this->shared_from_this(), keep, discard_rest](beast::error_code ec, size_t) {
          self->on_write(ec, keep, discard_rest);
        });
  }

  void on_write(beast::error_code ec, bool keep, bool discard_rest) {
    writing_ = false;
    res_ = {};
    if (ec) return close_now();
    if (discard_rest) {
      // Plain TCP half-closes; TLS cannot (close_notify ends reading too), so it just reads on.
      if constexpr (!kIsTls<Stream>) stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
      discard_buffer_.resize(16 * 1024);
      tcp().expires_after(kDiscardTimeout);
      return discard();
    }
    if (!keep) return end_output();
    do_read();
  }

  void discard() {
    if (stopping_) return close_now();
    stream_.async_read_some(asio::buffer(discard_buffer_),
                            [self = this->shared_from_this()](beast::error_code ec, size_t n) {
                              self->discarded_ += n;
                              if (ec || self->discarded_ > kDiscardLimit) return self->close_now();
                              self->discard();
                            });
  }

  void close_now() {
    deadline_.cancel();
    if (upgraded_) return;  // the stream moved to a WsSession (a moved-from ssl_stream is empty)
    beast::error_code ec;
    tcp().socket().close(ec);
  }

  const std::string peer_;
  Stream stream_;
  const asio::any_io_executor ex_;  // our strand
  beast::flat_buffer buffer_;
  std::optional<http::request_parser<http::string_body>> parser_;
  http::response<http::string_body> res_;      // being written while writing_
  http::response<http::empty_body> continue_;  // the interim "100 Continue"
  asio::steady_timer deadline_;                // bounds the wait for the router's reply
  std::vector<char> discard_buffer_;
  size_t discarded_ = 0;
  std::uint64_t request_id_ = 0;
  unsigned version_ = 11;
  bool keep_alive_ = true;
  bool in_flight_ = false;  // a request waits for its reply
  bool writing_ = false;
  bool upgraded_ = false;  // the stream moved to a WsSession
  bool stopping_ = false;
};

}  // namespace

// ---------------------------------------------------------------------------------------------

class ApiServer::Impl {
 public:
  Impl(ApiOptions options, EventLog& log, ReducerHost* host)
      : shared_(std::move(options), log, host,
                [this](std::function<void()> work) { asio::post(blocking_, std::move(work)); }) {}
  ~Impl() { stop(); }

  Status start() {
    if (started_) return Status::InvalidArgument("the API server was already started");
    if (!shared_.options.tls_cert.empty() || !shared_.options.tls_key.empty()) {
      tls_.emplace(ssl::context::tls_server);
      if (Status s = load_tls(*tls_, shared_.options.tls_cert, shared_.options.tls_key); !s.ok()) {
        tls_.reset();
        return s;
      }
    }
    const std::string where = shared_.options.bind + ":" + std::to_string(shared_.options.port);
    beast::error_code ec;
    auto address = asio::ip::make_address(shared_.options.bind, ec);
    if (ec) return Status::IoError("cannot listen on " + where + ": " + ec.message());
    tcp::endpoint endpoint(address, shared_.options.port);
    acceptor_->open(endpoint.protocol(), ec);
    if (!ec) acceptor_->set_option(asio::socket_base::reuse_address(true), ec);
    if (!ec) acceptor_->bind(endpoint, ec);
    if (!ec) acceptor_->listen(asio::socket_base::max_listen_connections, ec);
    if (ec) {
      beast::error_code ignored;
      acceptor_->close(ignored);
      return Status::IoError("cannot listen on " + where + ": " + ec.message());
    }
    port_.store(acceptor_->local_endpoint(ec).port());
    started_ = true;
    if (const auto& tokens = shared_.options.tokens) {
      // Revocation closes the streams the token opened (README "Access").
      revoke_listener_ = tokens->add_revoke_listener([this](const std::string& id) {
        for (auto& s : shared_.snapshot()) s->revoked(id);
      });
    }
    work_.emplace(ioc_->get_executor());
    do_accept();
    const int n = std::max(1, shared_.options.threads);
    for (int i = 0; i < n; ++i) threads_.emplace_back([this] { run_io(); });
    return Status::Ok();
  }

  std::uint16_t port() const { return port_.load(); }

  void stop() {
    if (!started_ || stopped_) return;
    stopped_ = true;
    if (revoke_listener_) shared_.options.tokens->remove_revoke_listener(*revoke_listener_);
    shared_.stopping.store(true);
    asio::post(acceptor_->get_executor(), [this] {
      beast::error_code ec;
      acceptor_->close(ec);
      accept_retry_->cancel();
    });
    for (auto& s : shared_.snapshot()) s->shutdown(false);
    if (!shared_.wait_empty(kStopGrace)) {
      for (auto& s : shared_.snapshot()) s->shutdown(true);
      shared_.wait_empty(kStopForce);
    }
    work_.reset();
    ioc_->stop();
    for (auto& t : threads_) t.join();
    threads_.clear();
    blocking_.join();  // pending quarantine writes finish; their replies go nowhere now
    {
      std::lock_guard lock(shared_.gate->mu);
      shared_.gate->open = false;
    }
    // Destroys what is left of the sessions (and their subscriptions) while the log is alive.
    accept_retry_.reset();
    acceptor_.reset();
    ioc_.reset();
  }

 private:
  void run_io() {
    for (;;) {
      try {
        ioc_->run();
        return;
      } catch (const std::exception& e) {
        // Handlers catch what they expect; anything else is a bug, but the server keeps serving.
        std::fprintf(stderr, "hri api: unexpected exception on an I/O thread: %s\n", e.what());
      }
    }
  }

  void do_accept() {
    acceptor_->async_accept(asio::make_strand(*ioc_),
                            beast::bind_front_handler(&Impl::on_accept, this));
  }

  void on_accept(beast::error_code ec, tcp::socket socket) {
    if (shared_.stopping.load() || ec == asio::error::operation_aborted) return;
    if (ec) {
      accept_retry_->expires_after(kAcceptRetry);
      accept_retry_->async_wait([this](beast::error_code ec) {
        if (!ec && !shared_.stopping.load()) do_accept();
      });
      return;
    }
    socket.set_option(tcp::no_delay(true), ec);
    std::string peer = peer_of(socket);
    if (tls_)
      std::make_shared<HttpSession<TlsStream>>(shared_, std::move(peer), std::move(socket), *tls_)
          ->run();
    else
      std::make_shared<HttpSession<PlainStream>>(shared_, std::move(peer), std::move(socket))
          ->run();
    do_accept();
  }

  // Order matters: members are destroyed bottom-up, and sessions withdraw from shared_.
  Shared shared_;
  std::optional<ssl::context> tls_;  // set: every connection speaks TLS (outlives the sessions)
  asio::thread_pool blocking_{1};    // quarantine writes, off the I/O threads
  std::unique_ptr<asio::io_context> ioc_ = std::make_unique<asio::io_context>();
  std::optional<tcp::acceptor> acceptor_{std::in_place, asio::make_strand(*ioc_)};
  std::optional<asio::steady_timer> accept_retry_{std::in_place, acceptor_->get_executor()};
  std::optional<asio::executor_work_guard<asio::io_context::executor_type>> work_;
  std::vector<std::thread> threads_;
  std::atomic<std::uint16_t> port_{0};
  std::optional<int> revoke_listener_;  // TokenStore::add_revoke_listener's handle
  bool started_ = false;
  bool stopped_ = false;
};

Status check_tls_files(const std::string& cert, const std::string& key) {
  ssl::context ctx(ssl::context::tls_server);
  return load_tls(ctx, cert, key);
}

ApiServer::ApiServer(ApiOptions options, EventLog& log, ReducerHost* host)
    : impl_(std::make_unique<Impl>(std::move(options), log, host)) {}
ApiServer::~ApiServer() = default;
Status ApiServer::start() { return impl_->start(); }
std::uint16_t ApiServer::port() const { return impl_->port(); }
void ApiServer::stop() { impl_->stop(); }

}  // namespace hri
