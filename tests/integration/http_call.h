// One HTTP exchange with a running `hri serve` that the test expects to answer `status`: the
// body parsed as JSON (null when empty). Fails the test, showing the exchange, otherwise.
#pragma once

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>
#include <string>

#include "tests/integration/hri_process.h"
#include "tests/support/api_client.h"

namespace hri::test {

inline nlohmann::json call(const HriServer& s, const std::string& method, const std::string& target,
                           const nlohmann::json& body, int status) {
  auto r = http_request("127.0.0.1", s.port(), method, target, body.is_null() ? "" : body.dump());
  INFO(method << " " << target << " -> " << r.status << " " << r.body);
  REQUIRE(r.status == status);
  return r.body.empty() ? nlohmann::json() : nlohmann::json::parse(r.body);
}

}  // namespace hri::test
