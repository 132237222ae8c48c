// Access control (api/auth.h, README "Access") over real loopback HTTP and WebSocket: the role ×
// route matrix, per-type rights on POST /events, derived types refused to admins, revocation,
// the principal in `source`, auditors' hidden personal fields (also where a decision's explanation
// or a replay's differences would quote the words heard), revocation closing open streams, the
// failed-attempt limiter and the token file.
#include "api/auth.h"

#include <sys/stat.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <fstream>
#include <iterator>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "api/api_server.h"
#include "api/replay.h"
#include "fusion/commands.h"
#include "fusion/dialogue.h"
#include "fusion/word_map.h"
#include "storage/reducer_host.h"
#include "tests/api/loopback_server.h"
#include "tests/support/api_client.h"
#include "tests/test_util.h"

using namespace hri;
using namespace std::chrono_literals;
using json = nlohmann::json;
using api::Role;

namespace {

constexpr Micros kT0 = 1'700'000'000'000'000;

// The command projection, and with `dialogue` the dialogue manager (spoken commands) and the
// word maps.
std::vector<std::unique_ptr<Reducer>> reducers(bool dialogue) {
  std::vector<std::unique_ptr<Reducer>> r;
  r.push_back(std::make_unique<CommandsProjection>());
  if (dialogue) {
    r.push_back(std::make_unique<Dialogue>());
    r.push_back(std::make_unique<WordMaps>());
  }
  return r;
}

// A server with access control on and one token of each role.
class AuthServer {
 public:
  explicit AuthServer(bool auditor_sees_personal = false, bool dialogue = false,
                      std::shared_ptr<ReplayService> replay = nullptr)
      : tokens_(make_tokens()),
        server_(options(auditor_sees_personal, std::move(replay)), reducers(dialogue)) {}

  test::HttpResponse call(const std::string& method, const std::string& target,
                          const std::string& secret, const std::string& body = {}) {
    test::Headers h;
    if (!secret.empty()) h.emplace_back("Authorization", "Bearer " + secret);
    if (!body.empty()) h.emplace_back("Content-Type", "application/json");
    return test::http_request("127.0.0.1", port(), method, target, body, h);
  }
  test::HttpResponse call(const std::string& method, const std::string& target,
                          std::optional<Role> role, const std::string& body = {}) {
    return call(method, target, role ? secrets_.at(*role) : std::string(), body);
  }
  const std::string& secret(Role r) const { return secrets_.at(r); }
  const std::string& id(Role r) const { return ids_.at(r); }
  std::uint16_t port() const { return server_.port(); }
  EventLog& log() { return server_.log(); }

 private:
  std::shared_ptr<api::TokenStore> make_tokens() {
    auto store = api::TokenStore::open(dir_.file("tokens.json"));
    REQUIRE(store.ok());
    std::shared_ptr<api::TokenStore> tokens(std::move(*store));
    for (Role r :
         {Role::kRobot, Role::kNavigation, Role::kCaregiver, Role::kAuditor, Role::kAdmin}) {
      auto made = tokens->create(std::string(api::role_name(r)) + "-test", r);
      REQUIRE(made.ok());
      secrets_[r] = made->secret;
      ids_[r] = made->info.id;
    }
    return tokens;
  }
  ApiOptions options(bool auditor_sees_personal, std::shared_ptr<ReplayService> replay) const {
    ApiOptions ao;
    ao.tokens = tokens_;
    ao.auditor_sees_personal = auditor_sees_personal;
    ao.replay = std::move(replay);
    return ao;
  }

  test::TempDir dir_;  // the token file
  std::map<Role, std::string> secrets_;
  std::map<Role, std::string> ids_;
  std::shared_ptr<api::TokenStore> tokens_;
  test::LoopbackServer server_;
};

json sample(std::int64_t n) {
  return {{"type", "test.sample"},
          {"session", "s1"},
          {"occurred_at", kT0 + n},
          {"payload", {{"n", n}}}};
}

bool refused(int status) { return status == 401 || status == 403; }

}  // namespace

TEST_CASE("Role x route matrix: each role reaches exactly its routes, no token reaches none",
          "[auth]") {
  AuthServer s;
  // Which roles may use each route, written out here (not computed from the table): r robot,
  // n navigation, c caregiver, a auditor, d admin. "open": no token needed.
  struct Row {
    std::string method, target, body, roles;
  };
  const std::string event = sample(1).dump();
  const std::vector<Row> rows = {
      {"GET", "/api/v1/health", "", "open"},
      {"GET", "/", "", "open"},
      {"GET", "/api/v1/schema", "", "rncad"},
      {"POST", "/api/v1/events", event, "rcd"},  // test.sample: robot, caregiver? see below
      {"GET", "/api/v1/events", "", "cad"},
      {"GET", "/api/v1/events/1", "", "cad"},
      {"GET", "/api/v1/projections", "", "ncad"},
      {"GET", "/api/v1/projections/commands", "", "ncad"},
      {"GET", "/api/v1/projections/people", "", "cd"},
      {"GET", "/api/v1/commands", "", "ncad"},
      {"GET", "/api/v1/commands/none", "", "ncad"},
      {"POST", "/api/v1/commands/none/accepted", "{}", "nd"},
      {"POST", "/api/v1/commands/stop", "{}", "rncd"},
      {"POST", "/api/v1/commands/cancel", "{}", "cd"},
      {"GET", "/api/v1/decisions/1", "", "cad"},
      {"GET", "/api/v1/objects", "", "rncad"},
      {"GET", "/api/v1/places/kitchen", "", "rncad"},
      {"POST", "/api/v1/objects", "{}", "rcd"},
      {"PUT", "/api/v1/places/kitchen", "{}", "cd"},
      {"DELETE", "/api/v1/objects/cup1", "", "rcd"},
      {"POST", "/api/v1/audio", "", "rcd"},
      {"GET", "/api/v1/utterances/1.wav", "", "rcd"},
      {"GET", "/api/v1/users", "", "cd"},
      {"POST", "/api/v1/users", "{}", "cd"},
      {"GET", "/api/v1/users/u1", "", "cd"},
      {"PATCH", "/api/v1/users/u1", "{}", "cd"},
      {"DELETE", "/api/v1/users/u1", "", "d"},
      {"POST", "/api/v1/users/u1/faces", "{}", "cd"},
      {"POST", "/api/v1/users/u1/postures", "{}", "cd"},
      {"POST", "/api/v1/users/u1/word_map/training", "{}", "cd"},
      {"GET", "/api/v1/replays", "", "ad"},
      {"POST", "/api/v1/replays", "{}", "ad"},
      {"GET", "/api/v1/tokens", "", "d"},
      {"POST", "/api/v1/tokens", "{}", "d"},
      {"DELETE", "/api/v1/tokens/nosuch", "", "d"},
      {"GET", "/api/v1/tokens/self", "", "rncad"},
      {"DELETE", "/api/v1/tokens/self", "", "d"},
      {"GET", "/api/v1/nosuchroute", "", "d"},
  };
  const std::map<char, Role> letters = {{'r', Role::kRobot},
                                        {'n', Role::kNavigation},
                                        {'c', Role::kCaregiver},
                                        {'a', Role::kAuditor},
                                        {'d', Role::kAdmin}};
  for (const Row& row : rows) {
    const bool open = row.roles == "open";
    {
      auto r = s.call(row.method, row.target, std::nullopt, row.body);
      INFO(row.method << " " << row.target << " without a token: " << r.status << " " << r.body);
      if (open) {
        CHECK_FALSE(refused(r.status));
      } else {
        CHECK(r.status == 401);
        CHECK(r.header("WWW-Authenticate").find("Bearer") == 0);
      }
    }
    for (const auto& [letter, role] : letters) {
      // test.sample is not in the per-type table: only admin and robot may post it.
      auto r = s.call(row.method, row.target, role, row.body);
      const bool may = open || row.roles.find(letter) != std::string::npos;
      INFO(row.method << " " << row.target << " as " << api::role_name(role) << ": " << r.status
                      << " " << r.body);
      if (row.target == "/api/v1/events" && row.method == "POST" && role == Role::kCaregiver) {
        // The route is the caregiver's, the type is not: refused per type, naming /type.
        CHECK(r.status == 403);
        CHECK(json::parse(r.body)["error"]["field"] == "/type");
        continue;
      }
      if (may)
        CHECK_FALSE(refused(r.status));
      else
        CHECK(r.status == 403);
    }
  }
}

TEST_CASE("POST /events is checked per type, derived types stay 403 for an admin", "[auth]") {
  AuthServer s;
  const json pose = {{"type", "robot.pose"},
                     {"session", "s1"},
                     {"occurred_at", kT0},
                     {"payload", {{"x", 0.0}, {"y", 0.0}, {"yaw_deg", 0.0}}}};
  auto robot = s.call("POST", "/api/v1/events", Role::kRobot, pose.dump());
  CHECK(robot.status == 403);
  auto nav = s.call("POST", "/api/v1/events", Role::kNavigation, pose.dump());
  INFO(nav.body);
  CHECK(nav.status == 201);
  // A batch with one type the role may not post appends nothing.
  const std::int64_t before = s.log().last_seq();
  auto batch =
      s.call("POST", "/api/v1/events", Role::kNavigation, json::array({pose, sample(2)}).dump());
  CHECK(batch.status == 403);
  CHECK(json::parse(batch.body)["error"]["field"] == "/1/type");
  CHECK(s.log().last_seq() == before);

  const json derived = {{"type", "command.stop"},
                        {"session", "s1"},
                        {"occurred_at", kT0},
                        {"payload", {{"command_id", "x"}}}};
  auto admin = s.call("POST", "/api/v1/events", Role::kAdmin, derived.dump());
  CHECK(admin.status == 403);
  CHECK(admin.body.find("derived") != std::string::npos);
}

TEST_CASE("Written events carry the principal in source", "[auth]") {
  AuthServer s;
  json e = sample(3);
  e["source"] = "kinect-1";
  REQUIRE(s.call("POST", "/api/v1/events", Role::kRobot, e.dump()).status == 201);
  REQUIRE(s.call("POST", "/api/v1/commands/stop", Role::kCaregiver, R"({"by":"Ann"})").status ==
          202);
  auto events = s.log().read(Query{});
  REQUIRE(events.ok());
  REQUIRE(events->size() >= 2);
  CHECK((*events)[0].source == "token:" + s.id(Role::kRobot) + "/kinect-1");
  CHECK((*events)[1].type == "operator.request");
  CHECK((*events)[1].source == "token:" + s.id(Role::kCaregiver));
  CHECK((*events)[1].payload["by"] == "Ann");
}

TEST_CASE("GET /tokens/self names the token, its role and the routes the role may use", "[auth]") {
  AuthServer s;
  // Expected rights written out here (not computed from the table).
  const std::map<Role, std::map<std::string, bool>> expect = {
      {Role::kCaregiver,
       {{"POST /api/v1/commands/stop", true},
        {"POST /api/v1/users", true},
        {"DELETE /api/v1/users/{id}", false},
        {"POST /api/v1/replays", false},
        {"GET /api/v1/tokens", false},
        {"GET /api/v1/emotions", true}}},
      {Role::kAuditor,
       {{"POST /api/v1/commands/stop", false},
        {"GET /api/v1/users", false},
        {"POST /api/v1/replays", true},
        {"GET /api/v1/decisions/{seq}", true},
        {"GET /api/v1/stream", true},
        {"GET /api/v1/utterances/{seq}.wav", false}}},
      {Role::kNavigation,
       {{"POST /api/v1/commands/{id}/{report}", true}, {"GET /api/v1/events", false}}},
      {Role::kAdmin,
       {{"DELETE /api/v1/users/{id}", true},
        {"DELETE /api/v1/tokens/{id}", true},
        {"POST /api/v1/commands/{id}/{report}", true}}},
  };
  for (const auto& [role, routes] : expect) {
    auto r = s.call("GET", "/api/v1/tokens/self", role);
    INFO(api::role_name(role) << ": " << r.status << " " << r.body);
    REQUIRE(r.status == 200);
    const json self = json::parse(r.body);
    CHECK(self["auth"] == "on");
    CHECK(self["id"] == s.id(role));
    CHECK(self["name"] == std::string(api::role_name(role)) + "-test");
    CHECK(self["role"] == api::role_name(role));
    CHECK(self["source"] == "token:" + s.id(role));
    CHECK(self["permissions"]["GET /api/v1/tokens/self"] == true);
    for (const auto& [route, may] : routes) {
      INFO(route);
      CHECK(self["permissions"].at(route) == may);
    }
  }
  CHECK(s.call("GET", "/api/v1/tokens/self", "hri_" + std::string(64, '0')).status == 401);
  CHECK(s.call("POST", "/api/v1/tokens/self", Role::kAdmin, "{}").status == 405);
  CHECK(json::parse(s.call("GET", "/api/v1/health", std::nullopt).body)["auth"] == "on");
}

TEST_CASE("A revoked token is refused at once, and tokens are listed with their last use",
          "[auth]") {
  AuthServer s;
  auto made =
      s.call("POST", "/api/v1/tokens", Role::kAdmin, R"({"name":"dashboard","role":"caregiver"})");
  REQUIRE(made.status == 201);
  const json m = json::parse(made.body);
  const std::string secret = m["token"];
  CHECK(secret.rfind("hri_", 0) == 0);
  CHECK(s.call("GET", "/api/v1/events", secret).status == 200);

  auto list = s.call("GET", "/api/v1/tokens", Role::kAdmin);
  REQUIRE(list.status == 200);
  INFO(list.body);
  bool found = false;
  const json listed = json::parse(list.body);
  for (const auto& t : listed["tokens"]) {
    CHECK_FALSE(t.contains("hash"));
    if (t["id"] != m["id"]) continue;
    found = true;
    CHECK(t["role"] == "caregiver");
    CHECK(t["last_used_ms"].is_number());
    CHECK(t["revoked"] == false);
  }
  CHECK(found);
  CHECK(list.body.find(secret) == std::string::npos);

  REQUIRE(s.call("DELETE", "/api/v1/tokens/" + m["id"].get<std::string>(), Role::kAdmin).status ==
          200);
  auto after = s.call("GET", "/api/v1/events", secret);
  CHECK(after.status == 401);
  CHECK(after.body.find("revoked") != std::string::npos);
  CHECK(s.call("DELETE", "/api/v1/tokens/nosuch", Role::kAdmin).status == 404);
  CHECK(s.call("POST", "/api/v1/tokens", Role::kAdmin, R"({"name":"x","role":"root"})").status ==
        400);
}

TEST_CASE("Auditors read personal fields as hidden unless the configuration allows", "[auth]") {
  for (bool sees : {false, true}) {
    AuthServer s(sees);
    Event e;
    e.type = "test.personal";
    e.session = "s1";
    e.user_id = "u1";
    e.occurred_at = kT0;
    e.payload = {{"name", "Ann Smith"}, {"note", "kitchen"}};
    REQUIRE(s.log().append({e}).ok());
    auto audit = s.call("GET", "/api/v1/events", Role::kAuditor);
    auto care = s.call("GET", "/api/v1/events", Role::kCaregiver);
    REQUIRE(audit.status == 200);
    REQUIRE(care.status == 200);
    const json a = json::parse(audit.body)["events"][0]["payload"];
    const json c = json::parse(care.body)["events"][0]["payload"];
    CHECK(c["name"] == "Ann Smith");
    CHECK(a["note"] == "kitchen");
    if (sees)
      CHECK(a["name"] == "Ann Smith");
    else
      CHECK(a["name"] == json{{"$hidden", true}});
    auto one = s.call("GET", "/api/v1/events/1", Role::kAuditor);
    CHECK((json::parse(one.body)["payload"]["name"] == "Ann Smith") == sees);

    // The stream, with the token in the query.
    test::WsClient ws("127.0.0.1", s.port(),
                      "/api/v1/stream?after=0&token=" + s.secret(Role::kAuditor));
    auto msg = ws.read(5s);
    REQUIRE(msg);
    CHECK((json::parse(*msg)["payload"]["name"] == "Ann Smith") == sees);
  }
}

TEST_CASE("WebSocket upgrades need a token of a role with the right", "[auth]") {
  AuthServer s;
  CHECK_THROWS_WITH(test::WsClient("127.0.0.1", s.port(), "/api/v1/stream"),
                    Catch::Contains("401"));
  CHECK_THROWS_WITH(
      test::WsClient("127.0.0.1", s.port(), "/api/v1/stream?token=" + s.secret(Role::kRobot)),
      Catch::Contains("403"));
  test::WsOptions o;
  test::WsClient nav("127.0.0.1", s.port(),
                     "/api/v1/commands/stream?token=" + s.secret(Role::kNavigation), o);
  SUCCEED("navigation opened the command stream");
}

TEST_CASE("Failed attempts are rate-limited per address", "[auth]") {
  AuthServer s;
  int limited = 0;
  for (int i = 0; i < 12; ++i) {
    auto r = s.call("GET", "/api/v1/events", std::string("hri_wrong"));
    if (r.status == 429) ++limited;
  }
  CHECK(limited >= 1);
  // Even a good token is refused while the address is blocked.
  auto r = s.call("GET", "/api/v1/events", Role::kCaregiver);
  CHECK(r.status == 429);
  CHECK_FALSE(r.header("Retry-After").empty());
}

TEST_CASE("The token file holds hashes only, mode 0600, and survives a reopen", "[auth]") {
  test::TempDir dir;
  const std::string path = dir.file("tokens.json");
  std::string secret, id;
  {
    auto store = api::TokenStore::open(path);
    REQUIRE(store.ok());
    auto made = (*store)->create("nav", Role::kNavigation);
    REQUIRE(made.ok());
    secret = made->secret;
    id = made->info.id;
    CHECK_FALSE((*store)->has_admin());
  }
  struct stat st {};
  REQUIRE(::stat(path.c_str(), &st) == 0);
  CHECK((st.st_mode & 0777) == 0600);
  std::ifstream in(path);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  CHECK(text.find(secret) == std::string::npos);
  CHECK(text.find(secret.substr(4)) == std::string::npos);

  auto again = api::TokenStore::open(path);
  REQUIRE(again.ok());
  auto p = (*again)->authenticate(secret);
  REQUIRE(p.ok());
  CHECK(p->role == Role::kNavigation);
  CHECK(p->token_id == id);
  CHECK_FALSE((*again)->authenticate(secret + "x").ok());
  CHECK_FALSE((*again)->authenticate("").ok());
  REQUIRE((*again)->revoke(id).ok());
  auto third = api::TokenStore::open(path);
  REQUIRE(third.ok());
  CHECK_FALSE((*third)->authenticate(secret).ok());
}

TEST_CASE("Bearer parsing", "[auth]") {
  CHECK(api::bearer_secret("Bearer abc") == "abc");
  CHECK(api::bearer_secret("bearer  abc ") == "abc");
  CHECK(api::bearer_secret("Basic abc").empty());
  CHECK(api::bearer_secret("").empty());
}

namespace {

// A replay service with one job, "r1", whose feed holds `message` and never finishes (its stream
// stays open until the server closes it). push() adds a message to the last feed handed out.
class OneJobReplay final : public ReplayService {
 public:
  explicit OneJobReplay(json message) : message_(std::move(message)) {}
  Result<json> start(ReplayJobRequest) override {
    return Status::Unavailable("this test's replay service runs no jobs");
  }
  Result<json> job(const std::string& id) const override {
    if (id != "r1") return Status::NotFound("no replay " + id);
    return json{{"id", "r1"}, {"state", "running"}, {"result", message_}};
  }
  json jobs() const override { return {{"replays", json::array()}}; }
  Result<std::shared_ptr<ReplayFeed>> watch(const std::string& id) override {
    if (id != "r1") return Status::NotFound("no replay " + id);
    auto feed = std::make_shared<ReplayFeed>();
    feed->push(message_.dump());
    std::lock_guard lock(mu_);
    feed_ = feed;
    return feed;
  }
  void push(const json& m) {
    std::lock_guard lock(mu_);
    if (feed_) feed_->push(m.dump());
  }

 private:
  const json message_;
  std::mutex mu_;
  std::shared_ptr<ReplayFeed> feed_;  // GUARDED_BY(mu_)
};

// A new token of `role` made through the API by the admin: {id, secret}.
std::pair<std::string, std::string> new_token(AuthServer& s, const std::string& role) {
  auto made = s.call("POST", "/api/v1/tokens", Role::kAdmin,
                     json{{"name", role + "-revoked"}, {"role", role}}.dump());
  REQUIRE(made.status == 201);
  const json m = json::parse(made.body);
  return {m["id"], m["token"]};
}

// Reads `ws` until a message satisfies `want` (true) or the stream ends or 5 s pass (false).
template <typename Want>
bool read_until(test::WsClient& ws, Want want) {
  const auto until = std::chrono::steady_clock::now() + 5s;
  while (std::chrono::steady_clock::now() < until) {
    auto m = ws.read(200ms);
    if (m && want(json::parse(*m))) return true;
    if (ws.closed()) return false;
  }
  return false;
}

// Everything `ws` receives until it is closed, or nullopt when it is still open after `within`.
std::optional<std::vector<json>> read_to_close(test::WsClient& ws,
                                               std::chrono::milliseconds within) {
  std::vector<json> got;
  const auto until = std::chrono::steady_clock::now() + within;
  while (!ws.closed()) {
    const auto now = std::chrono::steady_clock::now();
    if (now >= until) return std::nullopt;
    auto m = ws.read(std::chrono::duration_cast<std::chrono::milliseconds>(until - now));
    if (m) got.push_back(json::parse(*m));
  }
  return got;
}

json speech_utterance(const std::vector<std::string>& words) {
  const Micros at = now_micros();
  json w = json::array();
  for (const std::string& t : words)
    w.push_back({{"text", t}, {"confidence", 0.9}, {"start", at}, {"end", at}});
  return {{"type", "speech.utterance"},
          {"session", "s1"},
          {"occurred_at", at},
          {"payload", {{"words", w}, {"start", at}, {"end", at}, {"source", "external"}}}};
}

bool wait_for_type(EventLog& log, const std::string& type) {
  const auto until = std::chrono::steady_clock::now() + 5s;
  while (std::chrono::steady_clock::now() < until) {
    Query q;
    q.types = {type};
    auto r = log.read(q);
    REQUIRE(r.ok());
    if (!r->empty()) return true;
    std::this_thread::sleep_for(20ms);
  }
  return false;
}

}  // namespace

TEST_CASE("Revoking a token closes the streams it opened at once, with 1008 token revoked",
          "[auth][revoke]") {
  auto replay = std::make_shared<OneJobReplay>(json{{"type", "progress"}, {"applied", 1}});
  AuthServer s(false, /*dialogue=*/true, replay);
  const auto [care_id, care] = new_token(s, "caregiver");
  const auto [nav_id, nav] = new_token(s, "navigation");
  const auto [audit_id, audit] = new_token(s, "auditor");
  test::WsClient events("127.0.0.1", s.port(), "/api/v1/stream?after=0&token=" + care);
  test::WsClient commands("127.0.0.1", s.port(), "/api/v1/commands/stream?token=" + nav);
  test::WsClient job("127.0.0.1", s.port(), "/api/v1/replays/r1/stream?token=" + audit);
  // Another caregiver's stream, whose token stays valid: it must keep flowing.
  test::WsClient other("127.0.0.1", s.port(),
                       "/api/v1/stream?after=0&token=" + s.secret(Role::kCaregiver));

  // Flowing before: a stop reaches the navigation stream, an event both event streams, the
  // replay's first message its stream.
  REQUIRE(s.call("POST", "/api/v1/commands/stop", Role::kCaregiver, "{}").status == 202);
  REQUIRE(read_until(commands, [](const json& m) { return m["type"] == "command.stop"; }));
  REQUIRE(s.call("POST", "/api/v1/events", Role::kRobot, sample(1).dump()).status == 201);
  auto is_sample = [](std::int64_t n) {
    return [n](const json& m) { return m["type"] == "test.sample" && m["payload"]["n"] == n; };
  };
  REQUIRE(read_until(events, is_sample(1)));
  REQUIRE(read_until(other, is_sample(1)));
  REQUIRE(read_until(job, [](const json& m) { return m["type"] == "progress"; }));

  const std::int64_t last_before = s.log().last_seq();
  for (const std::string& id : {care_id, nav_id, audit_id})
    REQUIRE(s.call("DELETE", "/api/v1/tokens/" + id, Role::kAdmin).status == 200);
  const auto revoked_at = std::chrono::steady_clock::now();
  // Posted after the revocation: none of it may reach a revoked token's stream.
  REQUIRE(s.call("POST", "/api/v1/events", Role::kRobot, sample(2).dump()).status == 201);
  REQUIRE(s.call("POST", "/api/v1/commands/stop", Role::kCaregiver, "{}").status == 202);
  replay->push({{"type", "progress"}, {"applied", 2}});

  for (test::WsClient* ws : {&events, &commands, &job}) {
    auto got = read_to_close(*ws, 1000ms);
    REQUIRE(got);
    INFO("closed " << ws->close_code() << " '" << ws->close_reason() << "' " << ws->error());
    CHECK(std::chrono::steady_clock::now() - revoked_at < 1s);
    CHECK(ws->close_code() == 1008);
    CHECK(ws->close_reason() == "token revoked");
    for (const json& m : *got) {
      INFO(m.dump());
      // A stop re-sent (its seq is older) may have been on its way; nothing newer.
      CHECK(m.value("seq", std::int64_t{0}) <= last_before);
      CHECK(m.value("applied", 0) != 2);
    }
  }
  CHECK(read_until(other, is_sample(2)));
  CHECK_FALSE(other.closed());
  // And a revoked token cannot open a new one.
  CHECK_THROWS_WITH(test::WsClient("127.0.0.1", s.port(), "/api/v1/commands/stream?token=" + nav),
                    Catch::Contains("401"));
}

TEST_CASE("Auditors read no word a person said: events, stream, decisions, projections",
          "[auth][personal]") {
  // "rotate write" is turn right to the robot (the generic word map hears "write" as "right");
  // "please" and "margaret" are no keywords (fusion.result's `ignored`). None of these is the
  // robot's own wording of the command ("turn right"), which auditors do read.
  const std::vector<std::string> words = {"rotate", "write", "please", "margaret"};
  for (bool sees : {false, true}) {
    INFO("auditor_sees_personal " << sees);
    AuthServer s(sees, /*dialogue=*/true);
    test::WsClient stream("127.0.0.1", s.port(),
                          "/api/v1/stream?after=0&token=" + s.secret(Role::kAuditor));
    REQUIRE(s.call("POST", "/api/v1/events", Role::kRobot, speech_utterance(words).dump()).status ==
            201);
    REQUIRE(wait_for_type(s.log(), "command.issued"));

    // Everything each role reads about it, as raw text.
    int explained = 0;  // the auditor's fusion.result explanations checked
    auto bodies = [&](Role role) {
      std::string all;
      auto events = s.call("GET", "/api/v1/events?after=0", role);
      REQUIRE(events.status == 200);
      all += events.body;
      const json listed = json::parse(events.body);
      for (const json& e : listed["events"]) {
        if (e["type"] != "fusion.result" && e["type"] != "command.issued" &&
            e["type"] != "dialogue.prompt")
          continue;
        auto d = s.call("GET", "/api/v1/decisions/" + std::to_string(e["seq"].get<int>()), role);
        REQUIRE(d.status == 200);
        all += d.body;
        if (role == Role::kAuditor && !sees && e["type"] == "fusion.result") {
          ++explained;
          const std::string lines = json::parse(d.body)["explanation"]["lines"].dump();
          CHECK(lines.find("heard: (hidden)") != std::string::npos);
          CHECK(lines.find("turn") != std::string::npos);  // the decision itself stays readable
        }
      }
      for (const std::string name : {"dialogue", "word_maps", "commands"}) {
        auto p = s.call("GET", "/api/v1/projections/" + name, role);
        const bool kept = role == Role::kAuditor && !sees && name != "commands";
        CHECK(p.status == (kept ? 403 : 200));
        if (p.status == 200) all += p.body;
      }
      return all;
    };
    std::string audited = bodies(Role::kAuditor);
    REQUIRE(read_until(stream, [&](const json& m) {
      audited += m.dump();
      return m["type"] == "command.issued";
    }));
    const std::string admin = bodies(Role::kAdmin);
    CHECK(explained == (sees ? 0 : 1));
    CHECK(audited.find("turn right") != std::string::npos);
    for (const std::string& w : words) {
      INFO(w);
      CHECK(admin.find(w) != std::string::npos);  // the words are there to be hidden
      CHECK((audited.find(w) != std::string::npos) == sees);
    }
  }
}

TEST_CASE("A replay's differences reach auditors with personal fields hidden", "[auth][personal]") {
  const json utterance = speech_utterance({"margaret"});
  const json result = {
      {"type", "result"},
      {"result",
       {{"differences",
         {{{"kind", "differ"}, {"seq", 1}, {"recorded", utterance}, {"replayed", utterance}}}}}}};
  for (bool sees : {false, true}) {
    AuthServer s(sees, false, std::make_shared<OneJobReplay>(result));
    test::WsClient ws("127.0.0.1", s.port(),
                      "/api/v1/replays/r1/stream?token=" + s.secret(Role::kAuditor));
    auto m = ws.read(5s);
    REQUIRE(m);
    auto job = s.call("GET", "/api/v1/replays/r1", Role::kAuditor);
    REQUIRE(job.status == 200);
    for (const std::string& body : {*m, job.body}) {
      INFO(body);
      CHECK((body.find("margaret") != std::string::npos) == sees);
    }
  }
}

TEST_CASE("A question's decision reads asked: (hidden) to an auditor, the question to an admin",
          "[auth][personal]") {
  AuthServer s(false, /*dialogue=*/true);
  // "grab" with no object: the robot asks for it (a dialogue.prompt, whose text is personal).
  REQUIRE(
      s.call("POST", "/api/v1/events", Role::kRobot, speech_utterance({"grab"}).dump()).status ==
      201);
  REQUIRE(wait_for_type(s.log(), "dialogue.prompt"));
  Query q;
  q.types = {"dialogue.prompt"};
  auto prompts = s.log().read(q);
  REQUIRE(prompts.ok());
  REQUIRE(prompts->size() == 1);
  const std::string target = "/api/v1/decisions/" + std::to_string(prompts->front().seq);
  const std::string text = prompts->front().payload["text"];
  auto audit = s.call("GET", target, Role::kAuditor);
  auto admin = s.call("GET", target, Role::kAdmin);
  REQUIRE(audit.status == 200);
  REQUIRE(admin.status == 200);
  CHECK(json::parse(audit.body)["explanation"]["summary"] == "asked: (hidden)");
  CHECK(audit.body.find(text) == std::string::npos);
  CHECK(json::parse(admin.body)["explanation"]["summary"] == "asked: " + text);
}
