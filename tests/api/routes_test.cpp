// The transport-free parts of the API: target parsing and the error format.
#include "api/routes.h"

#include <catch2/catch.hpp>

using namespace hri;
using json = nlohmann::json;

TEST_CASE("TargetsArePercentDecodedAndSplit", "[api][routes]") {
  auto t = api::parse_target("/api/v1/events?type=a%2Cb&user=J+Doe&type=c&&flag");
  REQUIRE(t.ok());
  CHECK(t->path == "/api/v1/events");
  using Q = std::vector<std::pair<std::string, std::string>>;
  CHECK(t->query == Q{{"type", "a,b"}, {"user", "J Doe"}, {"type", "c"}, {"flag", ""}});
  auto p = api::parse_target("/a%20b+c");
  REQUIRE(p.ok());
  CHECK(p->path == "/a b+c");  // "+" is literal in a path
  CHECK_FALSE(api::parse_target("/x?y=%4").ok());
  CHECK_FALSE(api::parse_target("/x%g0").ok());
  CHECK_FALSE(api::parse_target("http://host/x").ok());
}

TEST_CASE("StatusCodesMapToHttpStatuses", "[api][routes]") {
  CHECK(api::http_status(Status::InvalidArgument("x")) == 400);
  CHECK(api::http_status(Status::NotFound("x")) == 404);
  CHECK(api::http_status(Status::PermissionDenied("x")) == 403);
  CHECK(api::http_status(Status::TooLarge("x")) == 413);
  CHECK(api::http_status(Status::Busy("x")) == 503);
  CHECK(api::http_status(Status::Unavailable("x")) == 503);
  CHECK(api::http_status(Status::IoError("x")) == 500);
  CHECK(api::http_status(Status::Corruption("x")) == 500);
  CHECK(api::http_status(Status::NotSupported("x")) == 400);
}

TEST_CASE("ErrorRepliesCarryCodeMessageAndField", "[api][routes]") {
  api::Reply r = api::error_reply(Status::InvalidArgument("must be >= 0", "/payload/n"));
  CHECK(r.status == 400);
  CHECK(r.content_type == "application/json");
  json j = json::parse(r.body);
  CHECK(
      j ==
      json{{"error",
            {{"code", "invalid_argument"}, {"message", "must be >= 0"}, {"field", "/payload/n"}}}});
  json no_field = json::parse(api::error_reply(Status::NotFound("gone")).body);
  CHECK_FALSE(no_field["error"].contains("field"));
  api::Reply busy = api::error_reply(Status::Busy("queue full"));
  CHECK(busy.status == 503);
  REQUIRE(busy.headers.size() == 1);
  CHECK(busy.headers[0] == std::pair<std::string, std::string>{"Retry-After", "1"});
  CHECK(api::error_reply(Status::NotSupported("no"), 405).status == 405);
}

TEST_CASE("JsonDumpNeverThrowsOnInvalidUtf8", "[api][routes]") {
  json j = {{"s", std::string("\xff\xfe")}};
  CHECK_NOTHROW(api::dump_json(j));
}
