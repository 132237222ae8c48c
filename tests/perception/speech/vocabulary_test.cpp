#include "perception/speech/vocabulary.h"

#include <algorithm>
#include <catch2/catch.hpp>

using hri::speech::Vocabulary;

TEST_CASE("The bundled vocabulary loads and has every class of the command table",
          "[speech][vocabulary]") {
  auto v = Vocabulary::builtin();
  REQUIRE(v.ok());
  for (const char* w :
       {"pick", "up", "cup", "red", "kitchen", "left", "that", "yes", "one", "stop"}) {
    const auto words = v->words();
    INFO(w);
    CHECK(std::binary_search(words.begin(), words.end(), std::string(w)));
  }
  const auto kw = v->keywords();
  CHECK_FALSE(std::binary_search(kw.begin(), kw.end(), std::string("the")));
  CHECK(std::binary_search(kw.begin(), kw.end(), std::string("cup")));
}

TEST_CASE("Vocabulary id depends on content, not on insertion order", "[speech][vocabulary]") {
  Vocabulary a, b;
  REQUIRE(a.add("objects", "cup").ok());
  REQUIRE(a.add("objects", "kettle").ok());
  REQUIRE(b.add("objects", "Kettle").ok());
  REQUIRE(b.add("objects", "cup").ok());
  CHECK(a.id() == b.id());
  CHECK(a.id().size() == 12);
  REQUIRE(b.add("colours", "red").ok());
  CHECK(a.id() != b.id());
  a.merge(b);
  CHECK(a.id() == b.id());
}

TEST_CASE("Vocabulary entries are normalised and phrases split into words",
          "[speech][vocabulary]") {
  Vocabulary v;
  REQUIRE(v.add("places", "  Living   Room ").ok());
  REQUIRE(v.places == std::vector<std::string>{"living room"});
  CHECK(v.words() == std::vector<std::string>{"living", "room"});
  CHECK(v.add("places", "living room").ok());
  CHECK(v.places.size() == 1);
}

TEST_CASE("Vocabulary rejects unknown classes, bad entries and bad files", "[speech][vocabulary]") {
  Vocabulary v;
  CHECK(v.add("animals", "cat").code() == hri::Status::Code::kInvalidArgument);
  CHECK(v.add("objects", "cup2").code() == hri::Status::Code::kInvalidArgument);
  CHECK(v.add("objects", "").code() == hri::Status::Code::kInvalidArgument);
  CHECK_FALSE(Vocabulary::from_json("{", "t").ok());
  CHECK_FALSE(Vocabulary::from_json(R"({"objects": ["cup"]})", "t").ok());  // no format
  auto bad = Vocabulary::from_json(R"({"format": "hri-speech-vocabulary/1", "animals": ["cat"]})",
                                   "t.json");
  REQUIRE_FALSE(bad.ok());
  CHECK(bad.status().message().find("animals") != std::string::npos);
  auto round = Vocabulary::from_json(Vocabulary::builtin()->to_json(), "round trip");
  REQUIRE(round.ok());
  CHECK(round->id() == Vocabulary::builtin()->id());
}
