#include "storage/events/catalogue.h"

#include <catch2/catch.hpp>
#include <fstream>
#include <sstream>

#include "storage/events/foundation_events.h"
#include "tests/test_util.h"

using namespace hri;

TEST_CASE("BuiltinCatalogueHasTheFoundationTypes", "[catalogue]") {
  const Catalogue& c = Catalogue::builtin();
  for (const char* t : {kServerStarted, kServerStopped, kLogCheckpoint, kClockTick}) {
    const EventType* et = c.latest(t);
    REQUIRE(et != nullptr);
    CHECK(et->derived);
    CHECK(et->owner == "Foundation");
  }
  auto d = c.describe();
  REQUIRE(d["types"].is_array());
  CHECK(d["types"].size() >= 4);
}

TEST_CASE("ValidationNamesTheOffendingField", "[catalogue]") {
  const Catalogue& c = test::catalogue();
  Event e = test::sample(3);
  CHECK(c.validate(e).ok());

  e.payload = {{"n", "three"}};
  Status s = c.validate(e);
  CHECK(s.code() == Status::Code::kInvalidArgument);
  CHECK(s.field() == "/payload/n");
  CHECK_THAT(s.message(), Catch::Contains("must be integer"));

  e.payload = nlohmann::json::object();
  s = c.validate(e);
  CHECK(s.field() == "/payload/n");
  CHECK_THAT(s.message(), Catch::Contains("missing required field 'n'"));

  e.payload = {{"n", 1}, {"colour", "red"}};
  s = c.validate(e);
  CHECK(s.field() == "/payload/colour");
  CHECK_THAT(s.message(), Catch::Contains("unknown field"));

  e.payload = {{"n", 1}, {"tags", {"a", 2}}};
  s = c.validate(e);
  CHECK(s.field() == "/payload/tags/1");
}

TEST_CASE("SchemaKeywordsOfTheSubsetAreEnforced", "[catalogue]") {
  nlohmann::json schema = {{"type", "object"},
                           {"properties",
                            {{"mode", {{"enum", {"a", "b"}}}},
                             {"p", {{"type", "number"}, {"exclusiveMinimum", 0}, {"maximum", 1}}},
                             {"name", {{"type", "string"}, {"minLength", 2}}},
                             {"xs", {{"type", "array"}, {"maxItems", 2}}}}}};
  CHECK(validate_json(schema, {{"mode", "a"}, {"p", 0.5}}, "").ok());
  CHECK(validate_json(schema, {{"mode", "c"}}, "").field() == "/mode");
  CHECK(validate_json(schema, {{"p", 0}}, "").field() == "/p");
  CHECK(validate_json(schema, {{"p", 1.5}}, "").field() == "/p");
  CHECK(validate_json(schema, {{"name", "x"}}, "").field() == "/name");
  CHECK(validate_json(schema, {{"xs", {1, 2, 3}}}, "").field() == "/xs");
  CHECK(validate_json(schema, nlohmann::json::array(), "").field() == "/");
}

TEST_CASE("PersonalFieldsAreReadFromTheSchema", "[catalogue]") {
  const EventType* t = test::catalogue().latest("test.personal");
  REQUIRE(t != nullptr);
  CHECK(t->personal == std::vector<std::string>{"name"});
  CHECK_FALSE(t->derived);
  CHECK(test::catalogue().latest("test.decision")->derived);
}

TEST_CASE("OldPayloadVersionsAreUpgradedOnRead", "[catalogue]") {
  Catalogue c;
  REQUIRE(c.add_schema("x.thing", 1,
                       {{"type", "object"}, {"properties", {{"len_cm", {{"type", "number"}}}}}})
              .ok());
  REQUIRE(c.add_schema("x.thing", 2,
                       {{"type", "object"}, {"properties", {{"len_m", {{"type", "number"}}}}}})
              .ok());
  c.add_upgrade("x.thing", 1, [](nlohmann::json* p) {
    (*p)["len_m"] = p->value("len_cm", 0.0) / 100.0;
    p->erase("len_cm");
    return Status::Ok();
  });
  Event e;
  e.type = "x.thing";
  e.schema_version = 1;
  e.payload = {{"len_cm", 250}};
  REQUIRE(c.upgrade(&e).ok());
  CHECK(e.schema_version == 2);
  CHECK(e.payload["len_m"] == 2.5);
  e.schema_version = 3;
  CHECK(c.upgrade(&e).code() == Status::Code::kNotSupported);
  CHECK_FALSE(c.add_schema("x.thing", 2, {{"type", "object"}}).ok());
}

// Checked-in samples of every version of the Foundation's types must keep decoding.
TEST_CASE("CheckedInSamplesOfEachVersionDecode", "[catalogue][samples]") {
  const std::string dir = std::string(HRI_SOURCE_DIR) + "/tests/storage/samples/";
  auto load = [&](const std::string& name) {
    std::ifstream in(dir + name);
    REQUIRE(in);
    std::stringstream ss;
    ss << in.rdbuf();
    auto e = stored_event_from_json(nlohmann::json::parse(ss.str()));
    REQUIRE(e.ok());
    REQUIRE(Catalogue::builtin().validate(*e).ok());
    return *e;
  };
  auto started = load("server.started.v1.json").payload.get<ServerStarted>();
  CHECK(started.version == "0.1.0");
  CHECK(started.config_hash.size() == 64);
  auto stopped = load("server.stopped.v1.json").payload.get<ServerStopped>();
  CHECK(stopped.reason == "SIGTERM");
  auto cp = load("log.checkpoint.v1.json").payload.get<LogCheckpoint>();
  CHECK(cp.head_seq == 41);
  auto tick = load("clock.tick.v1.json").payload.get<ClockTick>();
  CHECK(tick.waiting == std::vector<std::string>{"alignment"});
}
