// Synchronous loopback clients for tests and benchmarks: HTTP/1.1 (one-shot or keep-alive) and
// a WebSocket reader. Beast stays in api_client.cpp; this header shows only std types.
//
// Thread-safety: each object is used by one thread at a time; distinct objects are independent.
// Errors: connection and protocol failures throw std::runtime_error naming what failed (tests
// turn them into failures); an HTTP error status is a normal response, not an exception.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace hri::test {

using Headers = std::vector<std::pair<std::string, std::string>>;

struct HttpResponse {
  int status = 0;
  Headers headers;  // as received
  std::string body;
  std::vector<int> interim;  // statuses of interim (1xx) responses that came first
  // The first header of that name (case-insensitive), or "" when absent.
  std::string header(const std::string& name) const;
};

constexpr std::chrono::milliseconds kClientTimeout{10000};  // default bound on every exchange

// One request on a fresh connection ("Connection: close"). The body is sent while the response
// is read, so a server that answers early (413) is seen even if it stops reading the body.
HttpResponse http_request(const std::string& host, std::uint16_t port, const std::string& method,
                          const std::string& target, const std::string& body = {},
                          const Headers& headers = {},
                          std::chrono::milliseconds timeout = kClientTimeout);

// A keep-alive connection for many requests (benchmarks, keep-alive tests). Reconnects when the
// server closed the previous connection ("Connection: close").
class HttpConnection {
 public:
  HttpConnection(std::string host, std::uint16_t port,
                 std::chrono::milliseconds timeout = kClientTimeout);
  ~HttpConnection();
  HttpConnection(const HttpConnection&) = delete;
  HttpConnection& operator=(const HttpConnection&) = delete;

  HttpResponse request(const std::string& method, const std::string& target,
                       const std::string& body = {}, const Headers& headers = {});
  // Connections opened so far (1 while keep-alive held).
  int connects() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

struct WsOptions {
  std::chrono::milliseconds timeout = kClientTimeout;  // connect and handshake
  int receive_buffer = 0;  // SO_RCVBUF in bytes before connecting (0: system default)
  // Non-empty: wss (TLS 1.2+ first), trusting only the certificates in this PEM file; the host
  // must be in the server's certificate. A failed TLS handshake throws naming it.
  std::string tls_ca;
};

// A WebSocket client that only reads. Messages are read only inside read()/read_close(): a
// client that does not call them does not read from its socket at all (a "slow client").
class WsClient {
 public:
  // Connects and performs the upgrade on `target`. Throws std::runtime_error if the connection
  // fails; if the server refuses the upgrade, the error message holds the HTTP status and body.
  WsClient(const std::string& host, std::uint16_t port, const std::string& target,
           WsOptions options = {});
  ~WsClient();
  WsClient(const WsClient&) = delete;
  WsClient& operator=(const WsClient&) = delete;

  // The next text message, or nullopt when `timeout` passed or the stream ended (see closed()).
  std::optional<std::string> read(std::chrono::milliseconds timeout = kClientTimeout);
  // Reads and discards messages until the server closes the stream; returns how many messages
  // were discarded, or nullopt if the stream did not close within `timeout`.
  std::optional<size_t> read_until_close(std::chrono::milliseconds timeout = kClientTimeout);

  bool closed() const;               // the stream ended (close frame, EOF or error)
  int close_code() const;            // the server's close code (0: no close frame)
  std::string close_reason() const;  // the server's close reason ("" if none)
  std::string error() const;         // why the stream ended when it was not a close frame
  // Sends a text message (the server ignores them; for robustness tests).
  void send_text(const std::string& text);

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace hri::test
