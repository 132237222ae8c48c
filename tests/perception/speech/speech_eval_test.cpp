#include "perception/speech/speech_eval.h"

#include <algorithm>
#include <catch2/catch.hpp>
#include <sstream>

#include "perception/speech/vocabulary.h"

using hri::speech::aligned_matches;
using hri::speech::word_errors;

TEST_CASE("Keywords count when heard in order", "[speech][eval]") {
  CHECK(aligned_matches({"pick", "up", "red", "cup"}, {"pick", "up", "the", "red", "cop"}) == 3);
  CHECK(aligned_matches({"cup", "red"}, {"red", "cup"}) == 1);
  CHECK(aligned_matches({"stop"}, {}) == 0);
  CHECK(aligned_matches({}, {"stop"}) == 0);
}

TEST_CASE("Word errors are substitutions, deletions and insertions", "[speech][eval]") {
  CHECK(word_errors({"go", "forward", "ten", "meters"}, {"go", "forward", "ten", "meters"}) == 0);
  CHECK(word_errors({"four", "queen", "of", "clubs"}, {"for", "queen", "of", "clubs"}) == 1);
  CHECK(word_errors({"a", "b"}, {"a", "x", "b", "y"}) == 2);
  CHECK(word_errors({"a", "b", "c"}, {}) == 3);
}

TEST_CASE("Every default sentence uses only words of the bundled vocabulary", "[speech][eval]") {
  auto v = hri::speech::Vocabulary::builtin();
  REQUIRE(v.ok());
  const auto words = v->words();
  for (const auto& s : hri::speech::default_sentences()) {
    std::istringstream in(s);
    std::string w;
    while (in >> w) {
      INFO(s);
      CHECK(std::binary_search(words.begin(), words.end(), w));
    }
  }
}
