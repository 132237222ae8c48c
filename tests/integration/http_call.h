// One HTTP exchange with a running `hri serve` that the test expects to answer `status`: the
// body parsed as JSON (null when empty). Fails the test, showing the exchange, otherwise.
// call() speaks plain HTTP; call_tls() HTTPS through hri::http_exchange (the nav client's own
// TLS client), trusting only the certificates in `ca_file`.
#pragma once

#include <catch2/catch.hpp>
#include <chrono>
#include <nlohmann/json.hpp>
#include <string>

#include "api/nav_client.h"
#include "tests/integration/hri_process.h"
#include "tests/support/api_client.h"

namespace hri::test {

namespace detail {
inline nlohmann::json expect_answer(const std::string& method, const std::string& target, int got,
                                    const std::string& body, int status) {
  INFO(method << " " << target << " -> " << got << " " << body);
  REQUIRE(got == status);
  return body.empty() ? nlohmann::json() : nlohmann::json::parse(body);
}
}  // namespace detail

inline nlohmann::json call(const HriServer& s, const std::string& method, const std::string& target,
                           const nlohmann::json& body, int status) {
  auto r = http_request("127.0.0.1", s.port(), method, target, body.is_null() ? "" : body.dump());
  return detail::expect_answer(method, target, r.status, r.body, status);
}

// `token` non-empty: sent as "Authorization: Bearer <token>".
inline nlohmann::json call_tls(const HriServer& s, const std::string& ca_file,
                               const std::string& method, const std::string& target,
                               const nlohmann::json& body, int status,
                               const std::string& token = {}) {
  HttpUrl url;
  url.host = "127.0.0.1";
  url.port = std::to_string(s.port());
  url.tls = true;
  url.ca_file = ca_file;
  auto r = http_exchange(url, method, target, body.is_null() ? "" : body.dump(),
                         std::chrono::seconds(10), token);
  INFO("https " << method << " " << target << ": " << r.status().to_string());
  REQUIRE(r.ok());
  return detail::expect_answer(method, target, r->status, r->body, status);
}

}  // namespace hri::test
