// Loopback HTTP and WebSocket clients (see api_client.h). Every operation is asynchronous on a
// private io_context driven by the calling thread, so each one has a deadline.
#include "tests/support/api_client.h"

#include <algorithm>
#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/ssl.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/ssl.hpp>
#include <boost/beast/websocket.hpp>
#include <boost/beast/websocket/ssl.hpp>
#include <cctype>
#include <deque>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <type_traits>

namespace hri::test {
namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace ssl = asio::ssl;
using tcp = asio::ip::tcp;
using TlsStream = beast::ssl_stream<beast::tcp_stream>;

constexpr std::uint64_t kResponseBodyLimit = 1ull << 30;

bool iequals(const std::string& a, const std::string& b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
           return std::tolower(static_cast<unsigned char>(x)) ==
                  std::tolower(static_cast<unsigned char>(y));
         });
}

tcp::endpoint resolve(asio::io_context& ioc, const std::string& host, std::uint16_t port) {
  tcp::resolver resolver(ioc);
  beast::error_code ec;
  auto results = resolver.resolve(host, std::to_string(port), ec);
  if (ec || results.empty())
    throw std::runtime_error("cannot resolve " + host + ": " + ec.message());
  return results.begin()->endpoint();
}

// Runs `ioc` until every started operation has completed.
void run(asio::io_context& ioc) {
  ioc.restart();
  ioc.run();
}

void connect(asio::io_context& ioc, beast::tcp_stream& stream, const tcp::endpoint& ep,
             std::chrono::milliseconds timeout) {
  beast::error_code result;
  stream.expires_after(timeout);
  stream.async_connect(ep, [&](beast::error_code ec) { result = ec; });
  run(ioc);
  if (result)
    throw std::runtime_error("cannot connect to " + ep.address().to_string() + ":" +
                             std::to_string(ep.port()) + ": " + result.message());
}

// One request/response exchange. The request is written while the response is read; once the
// response is complete an unfinished write is cancelled. `*keep_alive` says whether the
// connection may carry another request.
HttpResponse exchange(asio::io_context& ioc, beast::tcp_stream& stream, beast::flat_buffer& buffer,
                      http::request<http::string_body>& req, std::chrono::milliseconds timeout,
                      bool* keep_alive) {
  req.prepare_payload();
  std::optional<http::response_parser<http::string_body>> parser;
  std::vector<int> interim;
  beast::error_code write_ec, read_ec;
  bool write_done = false;
  stream.expires_after(timeout);
  http::async_write(stream, req, [&](beast::error_code ec, size_t) {
    write_ec = ec;
    write_done = true;
  });
  // Interim responses (100 Continue) are skipped: the body is sent without waiting for them.
  std::function<void()> read_one = [&] {
    parser.emplace();
    parser->body_limit(kResponseBodyLimit);
    http::async_read(stream, buffer, *parser, [&](beast::error_code ec, size_t) {
      if (!ec && parser->get().result_int() / 100 == 1) {
        interim.push_back(static_cast<int>(parser->get().result_int()));
        return read_one();
      }
      read_ec = ec;
      if (!write_done) stream.cancel();
    });
  };
  read_one();
  run(ioc);
  const std::string what = std::string(req.method_string()) + " " + std::string(req.target());
  if (read_ec) {
    throw std::runtime_error(
        "HTTP " + what + ": reading the response failed: " + read_ec.message() +
        (write_ec ? " (writing the request: " + write_ec.message() + ")" : ""));
  }
  auto& res = parser->get();
  HttpResponse out;
  out.status = static_cast<int>(res.result_int());
  for (const auto& field : res)
    out.headers.emplace_back(std::string(field.name_string()), std::string(field.value()));
  out.body = std::move(res.body());
  out.interim = std::move(interim);
  *keep_alive = res.keep_alive() && !write_ec && write_done;
  return out;
}

http::request<http::string_body> make_request(const std::string& host, std::uint16_t port,
                                              const std::string& method, const std::string& target,
                                              const std::string& body, const Headers& headers,
                                              bool keep_alive) {
  http::request<http::string_body> req;
  req.method_string(method);
  req.target(target);
  req.version(11);
  req.set(http::field::host, host + ":" + std::to_string(port));
  req.set(http::field::user_agent, "hri-test");
  if (!body.empty()) req.set(http::field::content_type, "application/json");
  for (const auto& [name, value] : headers) req.set(name, value);
  req.keep_alive(keep_alive);
  req.body() = body;
  return req;
}

}  // namespace

std::string HttpResponse::header(const std::string& name) const {
  for (const auto& [n, v] : headers)
    if (iequals(n, name)) return v;
  return {};
}

HttpResponse http_request(const std::string& host, std::uint16_t port, const std::string& method,
                          const std::string& target, const std::string& body,
                          const Headers& headers, std::chrono::milliseconds timeout) {
  asio::io_context ioc;
  beast::tcp_stream stream(ioc);
  connect(ioc, stream, resolve(ioc, host, port), timeout);
  beast::flat_buffer buffer;
  auto req = make_request(host, port, method, target, body, headers, false);
  bool keep_alive = false;
  HttpResponse res = exchange(ioc, stream, buffer, req, timeout, &keep_alive);
  beast::error_code ec;
  stream.socket().shutdown(tcp::socket::shutdown_both, ec);
  return res;
}

// ---------------------------------------------------------------------------------------------

struct HttpConnection::Impl {
  std::string host;
  std::uint16_t port = 0;
  std::chrono::milliseconds timeout;
  asio::io_context ioc;
  std::optional<beast::tcp_stream> stream;
  beast::flat_buffer buffer;
  int connects = 0;
};

HttpConnection::HttpConnection(std::string host, std::uint16_t port,
                               std::chrono::milliseconds timeout)
    : impl_(std::make_unique<Impl>()) {
  impl_->host = std::move(host);
  impl_->port = port;
  impl_->timeout = timeout;
}

HttpConnection::~HttpConnection() = default;

HttpResponse HttpConnection::request(const std::string& method, const std::string& target,
                                     const std::string& body, const Headers& headers) {
  Impl& m = *impl_;
  if (!m.stream) {
    m.stream.emplace(m.ioc);
    m.buffer.clear();
    connect(m.ioc, *m.stream, resolve(m.ioc, m.host, m.port), m.timeout);
    ++m.connects;
  }
  auto req = make_request(m.host, m.port, method, target, body, headers, true);
  bool keep_alive = false;
  try {
    HttpResponse res = exchange(m.ioc, *m.stream, m.buffer, req, m.timeout, &keep_alive);
    if (!keep_alive) m.stream.reset();
    return res;
  } catch (...) {
    m.stream.reset();
    throw;
  }
}

int HttpConnection::connects() const { return impl_->connects; }

// ---------------------------------------------------------------------------------------------

struct WsClient::Impl {
  asio::io_context ioc;
  std::optional<ssl::context> tls;                            // wss: trusts WsOptions::tls_ca
  std::optional<websocket::stream<beast::tcp_stream>> plain;  // ws
  std::optional<websocket::stream<TlsStream>> secure;         // wss
  beast::flat_buffer buffer;
  std::deque<std::string> inbox;
  bool reading = false;
  bool done = false;
  int code = 0;
  std::string reason;
  std::string error;

  // Calls `f` with whichever of the two streams this client uses.
  template <typename F>
  decltype(auto) with_ws(F&& f) {
    return secure ? f(*secure) : f(*plain);
  }

  void start_read() {
    if (reading || done) return;
    reading = true;
    with_ws([&](auto& ws) {
      ws.async_read(buffer, [this, &ws](beast::error_code ec, size_t) {
        reading = false;
        if (ec) {
          done = true;
          // A close frame may have arrived even when the closing handshake then failed (the
          // server gave up waiting for our reply): report its code and reason either way.
          code = ws.reason().code;
          reason = std::string(ws.reason().reason.c_str());
          if (ec != websocket::error::closed) error = ec.message();
          return;
        }
        inbox.push_back(beast::buffers_to_string(buffer.data()));
        buffer.consume(buffer.size());
        start_read();
      });
    });
  }

  // Drives the io_context until `ready()` or the deadline.
  template <typename Ready>
  void drive(std::chrono::steady_clock::time_point deadline, Ready ready) {
    while (!ready() && std::chrono::steady_clock::now() < deadline) {
      if (ioc.stopped()) ioc.restart();
      ioc.run_one_until(deadline);
    }
  }
};

WsClient::WsClient(const std::string& host, std::uint16_t port, const std::string& target,
                   WsOptions options)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  const std::string where = host + ":" + std::to_string(port);
  if (options.tls_ca.empty()) {
    m.plain.emplace(m.ioc);
  } else {
    beast::error_code ec;
    m.tls.emplace(ssl::context::tls_client);
    m.tls->set_verify_mode(ssl::verify_peer, ec);
    if (!ec) m.tls->load_verify_file(options.tls_ca, ec);
    if (ec) throw std::runtime_error("cannot trust " + options.tls_ca + ": " + ec.message());
    m.secure.emplace(m.ioc, *m.tls);
    m.secure->next_layer().set_verify_callback(ssl::host_name_verification(host));
  }
  tcp::endpoint ep = resolve(m.ioc, host, port);
  m.with_ws([&](auto& ws) {
    auto& stream = beast::get_lowest_layer(ws);
    if (options.receive_buffer > 0) {
      stream.socket().open(ep.protocol());
      stream.socket().set_option(asio::socket_base::receive_buffer_size(options.receive_buffer));
    }
    connect(m.ioc, stream, ep, options.timeout);
    beast::error_code result;
    if constexpr (std::is_same_v<std::decay_t<decltype(ws)>, websocket::stream<TlsStream>>) {
      stream.expires_after(options.timeout);
      ws.next_layer().async_handshake(ssl::stream_base::client,
                                      [&](beast::error_code ec) { result = ec; });
      run(m.ioc);
      if (result)
        throw std::runtime_error("TLS handshake with " + where + " failed: " + result.message());
    }
    websocket::response_type res;
    stream.expires_after(options.timeout);
    ws.async_handshake(res, where, target, [&](beast::error_code ec) { result = ec; });
    run(m.ioc);
    if (result) {
      throw std::runtime_error("WebSocket upgrade of " + target + " failed: " + result.message() +
                               " (HTTP " + std::to_string(res.result_int()) + " " + res.body() +
                               ")");
    }
    stream.expires_never();
  });
}

WsClient::~WsClient() {
  beast::error_code ec;
  impl_->with_ws([&](auto& ws) { beast::get_lowest_layer(ws).socket().close(ec); });
}

std::optional<std::string> WsClient::read(std::chrono::milliseconds timeout) {
  Impl& m = *impl_;
  if (m.inbox.empty() && !m.done) {
    m.start_read();
    m.drive(std::chrono::steady_clock::now() + timeout, [&] { return !m.inbox.empty() || m.done; });
  }
  if (m.inbox.empty()) return std::nullopt;
  std::string msg = std::move(m.inbox.front());
  m.inbox.pop_front();
  return msg;
}

std::optional<size_t> WsClient::read_until_close(std::chrono::milliseconds timeout) {
  Impl& m = *impl_;
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  size_t n = 0;
  while (true) {
    n += m.inbox.size();
    m.inbox.clear();
    if (m.done) return n;
    if (std::chrono::steady_clock::now() >= deadline) return std::nullopt;
    m.start_read();
    m.drive(deadline, [&] { return !m.inbox.empty() || m.done; });
  }
}

bool WsClient::closed() const { return impl_->done; }
int WsClient::close_code() const { return impl_->code; }
std::string WsClient::close_reason() const { return impl_->reason; }
std::string WsClient::error() const { return impl_->error; }

void WsClient::send_text(const std::string& text) {
  Impl& m = *impl_;
  // Shared with the handler: it may outlive this call if the write times out.
  auto state = std::make_shared<std::pair<bool, beast::error_code>>(false, beast::error_code());
  auto data = std::make_shared<std::string>(text);
  m.with_ws([&](auto& ws) {
    ws.text(true);
    ws.async_write(asio::buffer(*data), [state, data](beast::error_code ec, size_t) {
      *state = {true, ec};
    });
  });
  m.drive(std::chrono::steady_clock::now() + kClientTimeout, [&] { return state->first; });
  if (!state->first || state->second) {
    throw std::runtime_error("WebSocket write failed: " +
                             (state->first ? state->second.message() : std::string("timeout")));
  }
}

}  // namespace hri::test
