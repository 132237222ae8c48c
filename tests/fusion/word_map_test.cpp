#include "fusion/word_map.h"

#include <catch2/catch.hpp>

#include "storage/events/catalogue.h"

using namespace hri;

namespace {

using Words = std::vector<std::string>;

Event word_map_event(const std::string& user, const ProfileWordMap& p, std::int64_t seq) {
  Event e;
  e.type = kProfileWordMap;
  e.seq = seq;
  e.source = "api";
  e.session = "s";
  e.occurred_at = 1000 * seq;
  if (!user.empty()) e.user_id = user;
  e.payload = p;
  return e;
}

ProfileWordMap set_entry(const std::string& heard, const std::string& intended, int count = 2,
                         int of = 2) {
  return {"set", heard, intended, count, of, "prompts"};
}

std::string ops(const std::vector<WordAlignment>& al) {
  std::string s;
  for (const auto& a : al) s += std::string(to_string(a.op)).substr(0, 1);
  return s;  // m s d i
}

TrainingPair pair(const std::string& prompt, const std::string& heard) {
  return {split_words(prompt), spoken_words(split_words(heard))};
}

const std::set<std::string> kKeywords = {"pick", "up", "cup", "red", "blue", "give", "that", "box"};

}  // namespace

TEST_CASE("AlignWordsFindsOneSubstitutionDeletionOrInsertion", "[fusion][word_map]") {
  // Substitution: cup heard as cop.
  auto al = align_words({"pick", "up", "the", "cup"}, {"pick", "up", "the", "cop"});
  CHECK(ops(al) == "mmms");
  CHECK(al[3].prompt == 3);
  CHECK(al[3].heard == 3);

  // Deletion: "the" not heard.
  al = align_words({"pick", "up", "the", "cup"}, {"pick", "up", "cup"});
  CHECK(ops(al) == "mmdm");
  CHECK(al[2].prompt == 2);
  CHECK(al[2].heard == -1);
  CHECK(al[3].heard == 2);

  // Insertion: an extra "uh" heard.
  al = align_words({"give", "cup"}, {"give", "uh", "cup"});
  CHECK(ops(al) == "mim");
  CHECK(al[1].prompt == -1);
  CHECK(al[1].heard == 1);
}

TEST_CASE("AlignWordsBreaksTiesBySimilarity", "[fusion][word_map]") {
  // "the cup" heard as "cop": two edits either way; cop is nearer cup than the.
  auto al = align_words({"the", "cup"}, {"cop"});
  REQUIRE(ops(al) == "ds");
  CHECK(al[1].prompt == 1);
  CHECK(al[1].heard == 0);
  // The other order of the same words.
  al = align_words({"cup", "the"}, {"cop"});
  REQUIRE(ops(al) == "sd");
  CHECK(al[0].prompt == 0);
  CHECK(word_similarity("cop", "cup") == Approx(2.0 / 3));
  CHECK(word_similarity("cop", "the") == 0);
  CHECK(align_words({}, {}).empty());
  CHECK(ops(align_words({}, {"a", "b"})) == "ii");
  CHECK(ops(align_words({"a", "b"}, {})) == "dd");
}

TEST_CASE("NormalizeAndSplitWords", "[fusion][word_map]") {
  CHECK(normalize_word("Read(2)") == "read");
  CHECK(normalize_word("(2)") == "(2)");
  CHECK(normalize_word("they're") == "they're");
  CHECK(split_words("Pick up, the RED cup!  they're") ==
        Words{"pick", "up", "the", "red", "cup", "they're"});
}

TEST_CASE("AWordHeardWronglyThreeOfThreeTimesBecomesAMappingOneOfThreeDoesNot",
          "[fusion][word_map]") {
  std::vector<TrainingPair> pairs = {
      pair("pick up the cup", "pick up the cop"),   pair("give me that cup", "give me that cop"),
      pair("the red cup", "the red cop"),           pair("the blue box", "the blue fox"),
      pair("give me that box", "give me that box"), pair("pick up the box", "pick up the box"),
  };
  auto r = learn_word_map(pairs, kKeywords);
  REQUIRE(r.ok());
  REQUIRE(r->entries.size() == 1);
  const ProfileWordMap& e = r->entries[0];
  CHECK(e.op == "set");
  CHECK(e.heard == "cop");
  CHECK(e.intended == "cup");
  CHECK(e.count == 3);
  CHECK(e.of == 3);
  CHECK(e.trained_from == "prompts");
  // fox stood for box once in three prompts with box: no mapping.
  bool fox_counted = false;
  for (const auto& c : r->counts)
    if (c.heard == "fox") {
      fox_counted = true;
      CHECK(c.of == 1);
      CHECK(c.stood_for.at("box") == 1);
    }
  CHECK(fox_counted);
  // Keyword accuracy on the training data: 16 keyword occurrences, 3 cups and a box missed raw,
  // the box still missed with the map.
  CHECK(r->keywords == 16);
  CHECK(r->right_raw == 12);
  CHECK(r->right_mapped == 15);
  CHECK(r->pairs[0].right_raw == 2);
  CHECK(r->pairs[0].right_mapped == 3);

  // min_share: cop right for cup 2 of 3 times, once inserted as noise, passes 0.6 but not 0.7.
  std::vector<TrainingPair> noisy = {pair("the cup", "the cop"), pair("a cup", "a cop"),
                                     pair("give", "give cop")};
  auto r2 = learn_word_map(noisy, kKeywords);
  REQUIRE(r2.ok());
  REQUIRE(r2->entries.size() == 1);
  CHECK(r2->entries[0].count == 2);
  CHECK(r2->entries[0].of == 3);
  WordMapLearnOptions strict;
  strict.min_share = 0.7;
  CHECK(learn_word_map(noisy, kKeywords, strict)->entries.empty());
  WordMapLearnOptions many;
  many.min_count = 3;
  CHECK(learn_word_map(noisy, kKeywords, many)->entries.empty());
}

TEST_CASE("AKeywordHeardCorrectlyIsNeverRemapped", "[fusion][word_map]") {
  // "up" stood for "cup" twice but for itself once: the guard keeps it.
  std::vector<TrainingPair> pairs = {pair("the red cup", "the red up"), pair("that cup", "that up"),
                                     pair("pick up", "pick up")};
  auto r = learn_word_map(pairs, kKeywords);
  REQUIRE(r.ok());
  CHECK(r->entries.empty());
  WordMapLearnOptions always;
  always.keyword_remap = KeywordRemap::kAlways;
  auto r_always = learn_word_map(pairs, kKeywords, always);
  REQUIRE(r_always->entries.size() == 1);  // 2 of 3 >= 0.6
  CHECK(r_always->entries[0].heard == "up");

  // Without the correct "pick up", training never heard "up" for itself: the map is allowed...
  pairs.pop_back();
  r = learn_word_map(pairs, kKeywords);
  REQUIRE(r->entries.size() == 1);
  CHECK(r->entries[0].heard == "up");
  CHECK(r->entries[0].intended == "cup");
  // ... unless keywords are never remapped.
  WordMapLearnOptions never;
  never.keyword_remap = KeywordRemap::kNever;
  CHECK(learn_word_map(pairs, kKeywords, never)->entries.empty());
}

TEST_CASE("LearningIsDeterministicAndCanClearFirst", "[fusion][word_map]") {
  std::vector<TrainingPair> pairs = {pair("red cup", "rid cop"), pair("red box", "rid box"),
                                     pair("cup", "cop")};
  WordMapLearnOptions o;
  o.clear_first = true;
  auto a = learn_word_map(pairs, kKeywords, o);
  auto b = learn_word_map(pairs, kKeywords, o);
  REQUIRE(a.ok());
  CHECK(a->to_json() == b->to_json());
  REQUIRE(a->entries.size() == 3);
  CHECK(a->entries[0].op == "clear");
  CHECK(a->entries[1].heard == "cop");  // ordered by heard
  CHECK(a->entries[2].heard == "rid");
  CHECK(a->entries[2].intended == "red");
  const auto j = a->to_json();
  CHECK(j["pairs"][0]["alignment"][0]["op"] == "substitute");
  CHECK(j["pairs"][0]["alignment"][0]["heard"] == "rid");
  CHECK(j["accuracy_raw"] == Approx(1.0 / 5));
  CHECK(j["accuracy_mapped"] == 1.0);

  // Low-confidence words are aligned but not counted.
  std::vector<TrainingPair> low = pairs;
  for (auto& p : low)
    for (auto& w : p.heard) w.confidence = 0.2;
  WordMapLearnOptions conf;
  conf.min_confidence = 0.5;
  auto c = learn_word_map(low, kKeywords, conf);
  CHECK(c->entries.empty());
  CHECK(c->counts.empty());

  WordMapLearnOptions bad;
  bad.min_count = 0;
  CHECK(learn_word_map(pairs, kKeywords, bad).status().code() == Status::Code::kInvalidArgument);
  bad = {};
  bad.min_share = 1.5;
  CHECK(learn_word_map(pairs, kKeywords, bad).status().code() == Status::Code::kInvalidArgument);
}

TEST_CASE("ApplyKeepsTimesAndConfidencesDropsNonKeywordsAndMarksMappedWords",
          "[fusion][word_map]") {
  std::vector<SpokenWordEvent> heard = {{"please", 0.9, 100, 200}, {"give", 0.8, 210, 300},
                                        {"me", 0.7, 310, 350},     {"the", 0.6, 360, 400},
                                        {"Cop", 0.5, 410, 600},    {"thanks", 0.4, 610, 700}};
  WordMap map = word_map_from_entries({set_entry("cop", "cup")});
  const auto r = apply_word_map(heard, map, kKeywords);
  REQUIRE(r.words.size() == 2);
  CHECK(r.words[0].text == "give");
  CHECK(r.words[0].mapped_from.empty());
  CHECK(r.words[0].map.empty());
  CHECK(r.words[0].confidence == 0.8);
  CHECK(r.words[0].start == 210);
  CHECK(r.words[0].end == 300);
  CHECK(r.words[0].heard == 1);
  CHECK(r.words[1].text == "cup");
  CHECK(r.words[1].mapped_from == "cop");
  CHECK(r.words[1].map == "person");
  CHECK(r.words[1].confidence == 0.5);
  CHECK(r.words[1].start == 410);
  CHECK(r.words[1].end == 600);
  CHECK(r.words[1].heard == 4);
  CHECK(r.mapped == 1);
  REQUIRE(r.ignored.size() == 4);
  CHECK(r.ignored[0].text == "please");
  CHECK(r.ignored[3].text == "thanks");
  CHECK(r.ignored[3].start == 610);
  CHECK(interpreted_texts(r) == Words{"give", "cup"});
  CHECK(r.to_json()["words"][1]["mapped_from"] == "cop");

  // A map entry whose keyword left the vocabulary is passed over.
  std::set<std::string> no_cup = kKeywords;
  no_cup.erase("cup");
  CHECK(interpreted_texts(apply_word_map(heard, map, no_cup)) == Words{"give"});
}

TEST_CASE("APersonsMapOverridesTheGenericTable", "[fusion][word_map]") {
  WordMap generic = word_map_from_entries({set_entry("cop", "cup"), set_entry("rid", "red")});
  WordMap person = word_map_from_entries({set_entry("cop", "box"), set_entry("up", "cup")});
  const auto heard = spoken_words({"cop", "rid", "up", "red"});
  auto r = apply_word_maps(heard, &person, generic, kKeywords);
  REQUIRE(interpreted_texts(r) == Words{"box", "red", "cup", "red"});
  CHECK(r.words[0].map == "person");
  CHECK(r.words[1].map == "generic");
  CHECK(r.words[2].map == "person");  // the person's map may remap a keyword
  CHECK(r.words[3].map.empty());
  // Unknown people: the generic table alone, which never overrides a heard keyword.
  WordMap generic_up = generic;
  generic_up["up"] = {"cup", 0, 0, "generic", 0, 0};
  r = apply_word_maps(heard, nullptr, generic_up, kKeywords);
  CHECK(interpreted_texts(r) == Words{"cup", "red", "up", "red"});
}

TEST_CASE("TheBuiltinGenericTableMapsNonKeywordsToKeywords", "[fusion][word_map]") {
  const WordMap& g = builtin_generic_word_map();
  REQUIRE(g.size() >= 3);
  CHECK(g.at("cop").intended == "cup");
  CHECK(g.at("copy").intended == "cup");
  CHECK(g.at("write").intended == "right");
  const auto keywords = default_keywords();
  for (const auto& [heard, e] : g) {
    INFO(heard << " -> " << e.intended);
    CHECK(keywords.count(e.intended) == 1);
    CHECK(keywords.count(heard) == 0);
    CHECK(e.trained_from == "generic");
  }
  for (const char* w : {"pick", "cup", "red", "left", "that", "yes", "seven", "kitchen"})
    CHECK(keywords.count(w) == 1);
  for (const char* w : {"please", "thanks", "the", "me"}) CHECK(keywords.count(w) == 0);
}

TEST_CASE("ParseWordMapTableNamesWhatIsWrong", "[fusion][word_map]") {
  auto ok = parse_word_map_table(
      R"({"format":"hri-word-map/1","entries":[{"heard":"Cop","intended":"cup","why":"x"}]})", "t");
  REQUIRE(ok.ok());
  CHECK(ok->at("cop").intended == "cup");
  auto bad = [](const char* text) { return parse_word_map_table(text, "table.json").status(); };
  CHECK(bad("{").message().find("table.json") != std::string::npos);
  CHECK(bad(R"({"format":"other","entries":[]})").field() == "/format");
  CHECK(bad(R"({"format":"hri-word-map/1"})").field() == "/entries");
  CHECK(bad(R"({"format":"hri-word-map/1","entries":[{"heard":"a"}]})").field() ==
        "/entries/0/intended");
  CHECK(bad(R"({"format":"hri-word-map/1","entries":[{"heard":"a b","intended":"c"}]})").field() ==
        "/entries/0/heard");
  CHECK(bad(R"({"format":"hri-word-map/1","entries":[{"heard":"a","intended":"A"}]})").field() ==
        "/entries/0");
  const auto dup = bad(R"({"format":"hri-word-map/1","entries":[{"heard":"a","intended":"b"},)"
                       R"({"heard":"a","intended":"c"}]})");
  CHECK(dup.field() == "/entries/1/heard");
  CHECK(dup.code() == Status::Code::kInvalidArgument);
}

TEST_CASE("WordMapsFoldsSetRemoveClearAndUserErased", "[fusion][word_map]") {
  WordMaps maps(word_map_from_entries({set_entry("cop", "cup")}));
  std::vector<Event> out;
  std::int64_t seq = 0;
  auto apply = [&](const std::string& user, const ProfileWordMap& p) {
    Event e = word_map_event(user, p, ++seq);
    REQUIRE(Catalogue::builtin().validate(e).ok());
    maps.apply(e, &out);
  };
  apply("ann", set_entry("up", "cup", 3, 3));
  apply("ann", set_entry("rid", "red"));
  apply("ann", set_entry("up", "box"));  // replaces up -> cup
  apply("bob", set_entry("fox", "box"));
  CHECK(out.empty());
  REQUIRE(maps.map_for("ann").size() == 2);
  CHECK(maps.map_for("ann").at("up").intended == "box");
  CHECK(maps.map_for("ann").at("up").seq == 3);
  CHECK(maps.map_for("ann").at("up").at == 3000);
  CHECK(maps.map_for("nobody").empty());
  CHECK(maps.changes() == 4);

  // Interpretation through the projection: the person's map, then the generic one.
  const auto heard = spoken_words({"up", "cop", "fox"});
  CHECK(interpreted_texts(maps.interpret("ann", heard, kKeywords)) == Words{"box", "cup"});
  CHECK(interpreted_texts(maps.interpret("bob", heard, kKeywords)) == Words{"up", "cup", "box"});
  CHECK(interpreted_texts(maps.interpret("", heard, kKeywords)) == Words{"up", "cup"});

  // Snapshot round trip; the generic table is served but not restored.
  const auto snap = maps.snapshot();
  CHECK(snap["users"]["ann"]["entries"][0]["heard"] == "rid");
  CHECK(snap["generic"]["entries"][0]["intended"] == "cup");
  WordMaps copy(word_map_from_entries({set_entry("cop", "cup")}));
  REQUIRE(copy.restore(snap).ok());
  CHECK(copy.snapshot() == snap);
  CHECK(copy.restore(nlohmann::json::object()).code() == Status::Code::kCorruption);
  CHECK(copy.snapshot() == snap);  // a failed restore changes nothing

  // remove, then clear.
  apply("ann", {"remove", "rid", "", 0, 0, ""});
  CHECK(maps.map_for("ann").count("rid") == 0);
  const auto before = maps.changes();
  apply("ann", {"remove", "never", "", 0, 0, ""});
  CHECK(maps.changes() == before);
  apply("ann", {"clear", "", "", 0, 0, "prompts"});
  CHECK(maps.map_for("ann").empty());
  CHECK(maps.users().count("ann") == 0);

  // user.erased drops the person; others stay.
  Event erased;
  erased.type = "user.erased";
  erased.seq = ++seq;
  erased.user_id = "bob";
  maps.apply(erased, &out);
  CHECK(maps.map_for("bob").empty());
  CHECK(maps.users().empty());
  CHECK(maps.user_json("bob")["entries"].empty());
}

TEST_CASE("WordMapsIgnoresEntriesWithoutAPersonOrAWord", "[fusion][word_map]") {
  WordMaps maps(WordMap{});
  std::vector<Event> out;
  maps.apply(word_map_event("", set_entry("cop", "cup"), 1), &out);
  maps.apply(word_map_event("ann", set_entry("", "cup"), 2), &out);
  maps.apply(word_map_event("ann", set_entry("cup", "cup"), 3), &out);
  Event foreign = word_map_event("ann", set_entry("cop", "cup"), 4);
  foreign.payload = {{"op", 7}};
  maps.apply(foreign, &out);
  CHECK(maps.users().empty());
  CHECK(maps.ignored() == 4);
  CHECK(maps.changes() == 0);
  // Schema: an unknown op is refused at the log's door.
  Event bad = word_map_event("ann", set_entry("cop", "cup"), 5);
  bad.payload["op"] = "rename";
  CHECK(Catalogue::builtin().validate(bad).field() == "/payload/op");
}

TEST_CASE("ReplayingTheSameEventsGivesTheSameSnapshot", "[fusion][word_map]") {
  std::vector<Event> log;
  std::int64_t seq = 0;
  auto learned = learn_word_map(
      {pair("the red cup", "the rid cop"), pair("a cup", "a cop"), pair("red box", "rid box")},
      kKeywords, {});
  REQUIRE(learned.ok());
  for (const auto& e : learned->entries) log.push_back(word_map_event("ann", e, ++seq));
  log.push_back(word_map_event("bob", set_entry("fox", "box"), ++seq));
  log.push_back(word_map_event("ann", {"remove", "rid", "", 0, 0, ""}, ++seq));
  auto run = [&] {
    WordMaps m;
    std::vector<Event> out;
    for (const auto& e : log) m.apply(e, &out);
    return m.snapshot();
  };
  const auto a = run();
  CHECK(a == run());
  CHECK(a["users"]["ann"]["entries"].size() == 1);
  CHECK(a["users"]["ann"]["entries"][0]["heard"] == "cop");
  CHECK(a["users"]["ann"]["entries"][0]["count"] == 2);
  // Restoring half-way and applying the rest gives the same state as a full replay.
  WordMaps first;
  std::vector<Event> out;
  for (std::size_t i = 0; i < 2; ++i) first.apply(log[i], &out);
  WordMaps resumed;
  REQUIRE(resumed.restore(first.snapshot()).ok());
  for (std::size_t i = 2; i < log.size(); ++i) resumed.apply(log[i], &out);
  CHECK(resumed.snapshot() == a);
}

TEST_CASE("EvaluateWordMapTrainsOnOneSplitAndMeasuresTheOther", "[fusion][word_map]") {
  // One "voice" hears cup as cop and red as rid; the test trials repeat the errors in other
  // sentences, plus one error training never saw (blue as glue).
  std::vector<WordTrial> train = {
      {{"pick", "up", "the", "cup"}, {"pick", "up", "the", "cop"}},
      {{"give", "me", "the", "red", "cup"}, {"give", "me", "the", "rid", "cop"}},
      {{"the", "red", "box"}, {"the", "rid", "box"}}};
  std::vector<WordTrial> test = {
      {{"give", "me", "that", "cup"}, {"give", "me", "that", "cop"}},
      {{"pick", "up", "the", "red", "box"}, {"pick", "up", "the", "rid", "box"}},
      {{"the", "blue", "cup"}, {"the", "glue", "cop"}},
      {{"give", "box"}, {"box", "give"}}};
  auto r = evaluate_word_map(train, test, kKeywords);
  REQUIRE(r.ok());
  // Train: keywords pick up cup / give red cup / red box = 8; raw 4 (pick up give box).
  CHECK(r->train.keywords == 8);
  CHECK(r->train.right_raw == 4);
  CHECK(r->train.right_mapped == 8);
  // Test: give that cup / pick up red box / blue cup / give box = 11 keywords. Raw: give that,
  // pick up box, -, one of give/box (order-aligned) = 6. Mapped: + cup, red, cup = 9.
  CHECK(r->test.keywords == 11);
  CHECK(r->test.right_raw == 6);
  CHECK(r->test.right_mapped == 9);
  CHECK(r->test.mapped() == Approx(9.0 / 11));
  const auto j = r->to_json();
  CHECK(j["learned"].size() == 2);
  CHECK(j["test"]["right_mapped"] == 9);
  // The generic table adds what the person's map lacks.
  WordMap generic = word_map_from_entries({set_entry("glue", "blue")});
  auto g = evaluate_word_map(train, test, kKeywords, {}, &generic);
  CHECK(g->test.right_mapped == 10);
  CHECK(g->test.right_raw == 6);
  // keywords_right directly.
  CHECK(keywords_right({"give", "me", "that", "cup"}, {"cup", "that"}, kKeywords) == 1);
  CHECK(keywords_right({"cup", "cup"}, {"cup"}, kKeywords) == 1);
  CHECK(keywords_right({"please"}, {"please"}, kKeywords) == 0);
}

TEST_CASE("LearnedWordMapperTrainsThenApplies", "[fusion][word_map]") {
  LearnedWordMapper m(kKeywords);
  CHECK(m.apply({"the", "cop"}) == Words{});
  m.train({{{"the", "cup"}, {"the", "cop"}}, {{"a", "cup"}, {"a", "cop"}}});
  REQUIRE(m.status().ok());
  CHECK(m.map().at("cop").intended == "cup");
  CHECK(m.apply({"please", "give", "the", "cop"}) == Words{"give", "cup"});
  m.train({});  // retraining replaces the map
  CHECK(m.map().empty());
  WordMapLearnOptions bad;
  bad.min_count = 0;
  LearnedWordMapper b(kKeywords, bad);
  b.train({{{"cup"}, {"cop"}}});
  CHECK(b.status().code() == Status::Code::kInvalidArgument);
  CHECK(b.map().empty());
}
