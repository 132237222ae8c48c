// The world routes over real loopback HTTP: an in-process EventLog, a ReducerHost running the
// "world" projection, and an ApiServer on an ephemeral port (api/world_routes.cpp).
#include <catch2/catch.hpp>
#include <future>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "api/api_server.h"
#include "fusion/world.h"
#include "storage/reducer_host.h"
#include "tests/support/api_client.h"
#include "tests/test_util.h"

using namespace hri;
using hri::test::HttpResponse;
using json = nlohmann::json;

namespace {

class WorldServer {
 public:
  explicit WorldServer(bool with_host = true) {
    LogOptions lo;
    lo.path = dir_.file("log.db");
    lo.checkpoint_every = 0;
    auto opened = EventLog::open(lo);
    REQUIRE(opened.ok());
    log_ = std::move(opened.value());
    if (with_host) {
      host_ = std::make_unique<ReducerHost>(*log_);
      host_->add(std::make_unique<WorldModel>());
      REQUIRE(host_->start().ok());
    }
    ApiOptions api;
    api.port = 0;
    server_ = std::make_unique<ApiServer>(api, *log_, host_.get());
    REQUIRE(server_->start().ok());
  }
  ~WorldServer() {
    server_.reset();
    if (host_) host_->stop();
    host_.reset();
    log_.reset();
  }
  HttpResponse call(const std::string& method, const std::string& target,
                    const std::string& body = {}) {
    return test::http_request("127.0.0.1", server_->port(), method, target, body);
  }
  HttpResponse call(const std::string& method, const std::string& target, const json& body) {
    return call(method, target, body.dump());
  }
  EventLog& log() { return *log_; }

 private:
  test::TempDir dir_;
  std::unique_ptr<EventLog> log_;
  std::unique_ptr<ReducerHost> host_;
  std::unique_ptr<ApiServer> server_;
};

json body_of(const HttpResponse& r, int status) {
  INFO("status " << r.status << " body " << r.body);
  REQUIRE(r.status == status);
  return json::parse(r.body);
}

json error_of(const HttpResponse& r, int status, const std::string& code) {
  json j = body_of(r, status);
  INFO(r.body);
  REQUIRE(j["error"]["code"] == code);
  return j["error"];
}

json cup(const std::string& id = "cup1") {
  return {{"object_id", id},
          {"type", "cup"},
          {"colour", "red"},
          {"position", {{"x", 1.0}, {"y", 2.0}, {"z", 0.7}}},
          {"size", {{"x", 0.08}, {"y", 0.08}, {"z", 0.12}}}};
}

std::string type_at(EventLog& log, std::int64_t seq) {
  auto e = log.get(seq);
  REQUIRE(e.ok());
  return e->type;
}

}  // namespace

TEST_CASE("ObjectsArePostedListedReplacedMovedAndDeleted", "[api][world]") {
  WorldServer s;
  json created = body_of(s.call("POST", "/api/v1/objects", cup()), 201);
  const std::int64_t seq = created["seq"];
  CHECK(type_at(s.log(), seq) == kObjectRegistered);
  CHECK(s.log().get(seq)->source == "api");
  CHECK(created["object"]["object_id"] == "cup1");

  // The caller reads its own write at once, in the list and as an item.
  json list = body_of(s.call("GET", "/api/v1/objects"), 200);
  REQUIRE(list["objects"].size() == 1);
  CHECK(list["objects"][0]["colour"] == "red");
  CHECK(list["applied_seq"].get<std::int64_t>() >= seq);
  json one = body_of(s.call("GET", "/api/v1/objects/cup1"), 200);
  CHECK(one["position"] == json{{"x", 1.0}, {"y", 2.0}, {"z", 0.7}});
  CHECK(one["movable"] == true);
  CHECK(one["place"] == "");

  // PUT with only a new position and place: object.moved.
  json moved = cup();
  moved.erase("object_id");  // the path names it
  moved["position"]["x"] = 3.0;
  moved["place"] = "kitchen";
  json m = body_of(s.call("PUT", "/api/v1/objects/cup1", moved), 200);
  CHECK(m["event"] == kObjectMoved);
  CHECK(type_at(s.log(), m["seq"]) == kObjectMoved);
  CHECK(s.log().get(m["seq"])->payload["place"] == "kitchen");
  CHECK(body_of(s.call("GET", "/api/v1/objects/cup1"), 200)["place"] == "kitchen");

  // The same again: nothing to append.
  json same = body_of(s.call("PUT", "/api/v1/objects/cup1", moved), 200);
  CHECK(same["seq"].is_null());
  CHECK(same["event"].is_null());

  // Another colour: a replacing object.registered.
  moved["colour"] = "blue";
  json r = body_of(s.call("PUT", "/api/v1/objects/cup1", moved), 200);
  CHECK(r["event"] == kObjectRegistered);
  CHECK(type_at(s.log(), r["seq"]) == kObjectRegistered);
  json after = body_of(s.call("GET", "/api/v1/objects/cup1"), 200);
  CHECK(after["colour"] == "blue");
  CHECK(after["position"]["x"] == 3.0);

  // DELETE: object.removed, then gone.
  json d = body_of(s.call("DELETE", "/api/v1/objects/cup1"), 200);
  CHECK(d["removed"] == "cup1");
  CHECK(type_at(s.log(), d["seq"]) == kObjectRemoved);
  error_of(s.call("GET", "/api/v1/objects/cup1"), 404, "not_found");
  error_of(s.call("DELETE", "/api/v1/objects/cup1"), 404, "not_found");
  CHECK(body_of(s.call("GET", "/api/v1/objects"), 200)["objects"].empty());
  // The projection says the same.
  CHECK(body_of(s.call("GET", "/api/v1/projections/world"), 200)["state"]["objects"].empty());
}

TEST_CASE("ObjectRouteErrorsNameTheProblem", "[api][world]") {
  WorldServer s;
  REQUIRE(s.call("POST", "/api/v1/objects", cup()).status == 201);
  const std::int64_t last = s.log().last_seq();

  json dup = error_of(s.call("POST", "/api/v1/objects", cup()), 409, "conflict");
  CHECK(dup["field"] == "/object_id");

  json no_position = cup("cup2");
  no_position.erase("position");
  json e = error_of(s.call("POST", "/api/v1/objects", no_position), 400, "invalid_argument");
  CHECK(e["field"] == "/position");
  CHECK(e["message"].get<std::string>().find("position") != std::string::npos);

  json no_type = cup("cup2");
  no_type.erase("type");
  CHECK(error_of(s.call("POST", "/api/v1/objects", no_type), 400, "invalid_argument")["field"] ==
        "/type");
  json bad_z = cup("cup2");
  bad_z["position"]["z"] = "high";
  CHECK(error_of(s.call("POST", "/api/v1/objects", bad_z), 400, "invalid_argument")["field"] ==
        "/position/z");
  json extra = cup("cup2");
  extra["weight"] = 3;
  CHECK(error_of(s.call("POST", "/api/v1/objects", extra), 400, "invalid_argument")["field"] ==
        "/weight");
  CHECK(error_of(s.call("POST", "/api/v1/objects", cup("a/b")), 400, "invalid_argument")["field"] ==
        "/object_id");  // it could not be addressed as /api/v1/objects/{id}
  error_of(s.call("POST", "/api/v1/objects", std::string("{nope")), 400, "invalid_argument");
  error_of(s.call("POST", "/api/v1/objects", std::string("[1]")), 400, "invalid_argument");

  error_of(s.call("PUT", "/api/v1/objects/ghost", cup("ghost")), 404, "not_found");
  CHECK(error_of(s.call("PUT", "/api/v1/objects/cup1", cup("cup9")), 400,
                 "invalid_argument")["field"] == "/object_id");
  error_of(s.call("PATCH", "/api/v1/objects"), 405, "not_supported");
  error_of(s.call("POST", "/api/v1/objects/cup1", cup()), 405, "not_supported");
  error_of(s.call("GET", "/api/v1/objects/a/b"), 404, "not_found");
  CHECK(s.log().last_seq() == last);  // no refused request appended anything
}

TEST_CASE("RacingPostsOfOneIdRegisterItOnce", "[api][world]") {
  WorldServer s;
  std::vector<std::future<int>> posts;
  for (int i = 0; i < 8; ++i)
    posts.push_back(std::async(
        std::launch::async, [&s] { return s.call("POST", "/api/v1/objects", cup("mug")).status; }));
  int created = 0, conflicts = 0;
  for (auto& f : posts) {
    const int status = f.get();
    created += status == 201;
    conflicts += status == 409;
  }
  CHECK(created == 1);
  CHECK(conflicts == 7);
  Query q;
  q.types = {kObjectRegistered};
  CHECK(s.log().read(q)->size() == 1);
}

TEST_CASE("PlacesArePostedReplacedAndDeleted", "[api][world]") {
  WorldServer s;
  json kitchen = {{"name", "kitchen"}, {"x", 4.0}, {"y", 1.0}, {"yaw_deg", 90.0}};
  json c = body_of(s.call("POST", "/api/v1/places", kitchen), 201);
  CHECK(type_at(s.log(), c["seq"]) == kPlaceDefined);
  CHECK(error_of(s.call("POST", "/api/v1/places", kitchen), 409, "conflict")["field"] == "/name");
  json list = body_of(s.call("GET", "/api/v1/places"), 200);
  REQUIRE(list["places"].size() == 1);
  CHECK(list["places"][0] == kitchen);
  json moved = {{"x", 5.0}, {"y", 1.0}};
  json r = body_of(s.call("PUT", "/api/v1/places/kitchen", moved), 200);
  CHECK(type_at(s.log(), r["seq"]) == kPlaceDefined);
  json now = body_of(s.call("GET", "/api/v1/places/kitchen"), 200);
  CHECK(now["x"] == 5.0);
  CHECK(now["yaw_deg"] == 0.0);  // PUT replaces: an absent yaw is the default
  CHECK(body_of(s.call("PUT", "/api/v1/places/kitchen", moved), 200)["seq"].is_null());
  CHECK(error_of(s.call("POST", "/api/v1/places", json{{"name", "hall"}, {"y", 1.0}}), 400,
                 "invalid_argument")["field"] == "/x");
  error_of(s.call("PUT", "/api/v1/places/hall", moved), 404, "not_found");
  json d = body_of(s.call("DELETE", "/api/v1/places/kitchen"), 200);
  CHECK(type_at(s.log(), d["seq"]) == kPlaceRemoved);
  error_of(s.call("GET", "/api/v1/places/kitchen"), 404, "not_found");
}

TEST_CASE("WorldRoutesWithoutTheProjectionAre503", "[api][world]") {
  WorldServer s(false);
  error_of(s.call("GET", "/api/v1/objects"), 503, "unavailable");
  error_of(s.call("POST", "/api/v1/objects", cup()), 503, "unavailable");
  CHECK(s.log().last_seq() == 0);
}
