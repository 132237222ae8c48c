#include "storage/events/event.h"

#include <catch2/catch.hpp>
#include <set>

using namespace hri;

TEST_CASE("EventFromJsonNamesMissingAndMistypedFields", "[event]") {
  nlohmann::json j = {{"type", "test.sample"}, {"occurred_at", 5}, {"payload", {{"n", 1}}}};
  auto e = event_from_json(j);
  REQUIRE(e.ok());
  CHECK(e->mode == Mode::kLive);
  CHECK(e->schema_version == 1);

  auto bad = event_from_json({{"occurred_at", 5}});
  CHECK(bad.status().field() == "/type");
  bad = event_from_json({{"type", "a.b"}});
  CHECK(bad.status().field() == "/occurred_at");
  bad = event_from_json({{"type", "a.b"}, {"occurred_at", "soon"}});
  CHECK(bad.status().field() == "/occurred_at");
  CHECK_THAT(bad.status().message(), Catch::Contains("wrong type"));
  bad = event_from_json({{"type", "a.b"}, {"occurred_at", 1}, {"mode", "dream"}});
  CHECK(bad.status().field() == "/mode");
  bad = event_from_json({{"type", "a.b"}, {"occurred_at", 1}, {"id", "not-a-uuid"}});
  CHECK(bad.status().field() == "/id");
  bad = event_from_json({{"type", "a.b"}, {"occurred_at", 1}, {"payload", {1, 2}}});
  CHECK(bad.status().field() == "/payload");
  bad = event_from_json(nlohmann::json::array());
  CHECK(bad.status().code() == Status::Code::kInvalidArgument);
}

TEST_CASE("EnvelopeRoundTripsThroughJson", "[event]") {
  Event e;
  e.seq = 12;
  e.id = new_uuid_v7();
  e.mode = Mode::kSimulated;
  e.type = "speech.utterance";
  e.source = "asr";
  e.session = "s";
  e.user_id = "u1";
  e.occurred_at = 100;
  e.recorded_at = 200;
  e.caused_by = {3, 4};
  e.payload = {{"words", {"hi"}}};
  e.hash = std::string(64, 'a');
  auto back = stored_event_from_json(to_json(e));
  REQUIRE(back.ok());
  CHECK(to_json(*back) == to_json(e));
}

TEST_CASE("CanonicalEnvelopeIsStableAndCoversEveryField", "[event]") {
  Event e;
  e.seq = 1;
  e.id = "01890a5d-ac96-774b-bcce-b302099a8057";
  e.type = "t.x";
  e.occurred_at = 7;
  e.recorded_at = 8;
  std::string c = canonical_envelope(e, "{\"a\":1}");
  CHECK(c ==
        "{\"caused_by\":[],\"id\":\"01890a5d-ac96-774b-bcce-b302099a8057\",\"mode\":\"live\","
        "\"occurred_at\":7,"
        "\"recorded_at\":8,\"schema_version\":1,\"seq\":1,\"session\":\"\",\"source\":\"\","
        "\"type\":\"t.x\","
        "\"user_id\":null,\"payload\":{\"a\":1}}");
  Event f = e;
  f.user_id = "u";
  CHECK(canonical_envelope(f, "{\"a\":1}") != c);
  f = e;
  f.caused_by = {1};
  CHECK(canonical_envelope(f, "{\"a\":1}") != c);
}

TEST_CASE("GeneratedIdsAreTimeOrderedUuids", "[event]") {
  std::vector<std::string> ids;
  for (int i = 0; i < 5000; ++i) ids.push_back(new_uuid_v7());
  std::set<std::string> unique(ids.begin(), ids.end());
  CHECK(unique.size() == ids.size());
  CHECK(std::is_sorted(ids.begin(), ids.end()));
  CHECK(ids[0][14] == '7');
  auto b = uuid_to_bytes(ids[0]);
  REQUIRE(b.ok());
  CHECK(uuid_from_bytes(*b) == ids[0]);
  CHECK(name_uuid("a/b/0") == name_uuid("a/b/0"));
  CHECK(name_uuid("a/b/0") != name_uuid("a/b/1"));
  CHECK(name_uuid("x")[14] == '8');
}

// The chain covers these bytes: the hand-written form must stay what nlohmann's dump() of the
// same sorted object gives, for every kind of character, or old logs would stop verifying.
TEST_CASE("CanonicalEnvelopeMatchesJsonDumpForAwkwardStrings", "[event]") {
  const std::string awkward[] = {"plain",
                                 "quote\" back\\slash",
                                 "tab\t nl\n cr\r bs\b ff\f",
                                 std::string("nul\0 unit\x1f del\x7f", 16),
                                 "caf\xc3\xa9 \xe2\x82\xac",
                                 "\xf0\x9f\x98\x80 /slash"};
  for (const auto& s : awkward) {
    Event e;
    e.seq = 9223372036854775807LL;
    e.id = "01890a5d-ac96-774b-bcce-b302099a8057";
    e.type = s;
    e.source = s;
    e.session = s;
    e.user_id = s;
    e.occurred_at = -1;
    e.recorded_at = 0;
    e.caused_by = {1, 22, 333};
    nlohmann::json head = {{"caused_by", e.caused_by},
                           {"id", e.id},
                           {"mode", "live"},
                           {"occurred_at", e.occurred_at},
                           {"recorded_at", 0},
                           {"schema_version", 1},
                           {"seq", e.seq},
                           {"session", s},
                           {"source", s},
                           {"type", s},
                           {"user_id", s}};
    std::string expect = head.dump();
    expect.pop_back();
    expect += ",\"payload\":{}}";
    CHECK(canonical_envelope(e, "{}") == expect);
  }
}

TEST_CASE("DumpJsonWritesWhatNlohmannWrites", "[event]") {
  const std::vector<nlohmann::json> values = {
      nlohmann::json::object(),
      nlohmann::json::array(),
      {{"b", 1}, {"a", {1, 2.5, -3, true, false, nullptr}}, {"c", "x\"y\\z\n\t\x01"}},
      {{"big", 9223372036854775807LL},
       {"neg", -9223372036854775807LL - 1},
       {"u", 18446744073709551615ULL}},
      {{"f", 0.1}, {"g", 1e-7}, {"h", 123456.789}, {"i", -0.0}, {"j", 1e300}, {"k", 2.0}},
      {{"caf\xc3\xa9", "\xe2\x82\xac\xf0\x9f\x98\x80"},
       {"nested", {{"deep", {{"deeper", {1, {{"x", "y"}}}}}}}}},
  };
  for (const auto& v : values) {
    auto mine = dump_json(v);
    REQUIRE(mine);
    CHECK(*mine == v.dump());
    CHECK(nlohmann::json::parse(*mine) == v);
  }
  CHECK(*dump_json(std::nan("")) == "null");
  CHECK_FALSE(dump_json({{"s", std::string("\xff")}}));
  CHECK_FALSE(dump_json({{std::string("k\xc3"), 1}}));
  CHECK_FALSE(dump_json({"ok", std::string("\xed\xa0\x80")}));  // a UTF-16 surrogate
}

TEST_CASE("IntegersOutOfRangeAreRefusedNotUndefined", "[event]") {
  CHECK(json_int(nlohmann::json(7)) == 7);
  CHECK(json_int(nlohmann::json(7.0)) == 7);
  CHECK_FALSE(json_int(nlohmann::json(7.5)));
  CHECK_FALSE(json_int(nlohmann::json(6.66667e54)));
  CHECK_FALSE(json_int(nlohmann::json(18446744073709551615ULL)));
  CHECK_FALSE(json_int(nlohmann::json("7")));
  auto bad = event_from_json({{"type", "a.b"}, {"occurred_at", 6.66667e54}});
  CHECK(bad.status().field() == "/occurred_at");
  bad = event_from_json({{"type", "a.b"}, {"occurred_at", 1}, {"caused_by", {1, 1e300}}});
  CHECK(bad.status().field() == "/caused_by");
  bad = event_from_json({{"type", "a.b"}, {"occurred_at", 1}, {"schema_version", 4294967296LL}});
  CHECK(bad.status().field() == "/schema_version");
  // Floats print as nlohmann prints them, exponent rules included.
  CHECK(*dump_json(122222222222222222.2222) == nlohmann::json(122222222222222222.2222).dump());
}
