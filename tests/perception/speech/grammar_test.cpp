// The command grammar generated from the Vocabulary (vocabulary.h grammar_jsgf()) in the real
// pocketsphinx decoder: it compiles, it follows the vocabulary, a synthesised command decodes to
// exactly its words, and a sentence outside the templates still gives its keywords through the
// free word loop. Synthesis is espeak-ng (en-us voice, clean); the clips were not picked, the
// sentences are the brief's.
#include <algorithm>
#include <catch2/catch.hpp>
#include <memory>
#include <string>
#include <vector>

#include "perception/sim/speech.h"
#include "perception/speech/recognizer.h"
#include "perception/speech/speech_eval.h"
#include "perception/speech/vocabulary.h"

namespace {

using hri::speech::RecognitionMode;
using hri::speech::Recognizer;
using hri::speech::Vocabulary;

bool contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

// All hypothesised words (accepted and rejected), in time order: these tests check the search,
// not the confidence threshold.
std::vector<std::string> all_words(const hri::speech::Recognition& r) {
  auto all = r.words;
  all.insert(all.end(), r.rejected.begin(), r.rejected.end());
  std::stable_sort(all.begin(), all.end(),
                   [](const auto& a, const auto& b) { return a.start_s < b.start_s; });
  std::vector<std::string> out;
  for (const auto& w : all) out.push_back(w.text);
  return out;
}

}  // namespace

TEST_CASE("The bundled grammar has templates over classes and no word loop", "[speech][grammar]") {
  auto v = Vocabulary::builtin();
  REQUIRE(v.ok());
  REQUIRE_FALSE(v->grammar.empty());
  auto jsgf = v->grammar_jsgf();
  REQUIRE(jsgf.ok());
  CHECK(contains(*jsgf, "public <utterance> = <sentence>;"));
  CHECK_FALSE(contains(*jsgf, "<loop>"));
  Vocabulary looped = *v;
  looped.grammar.loop = true;
  CHECK(contains(*looped.grammar_jsgf(), "public <utterance> = <sentence> | <loop>;"));
  CHECK(looped.id() != v->id());
  CHECK(contains(*jsgf, "pick up <r_object>"));
  CHECK(contains(*jsgf, "<c_objects> = cup | mug"));
  CHECK_FALSE(contains(*jsgf, "kettle"));
  // A registered object type reaches every template through <objects>.
  Vocabulary more = *v;
  REQUIRE(more.add("objects", "kettle").ok());
  auto jsgf2 = more.grammar_jsgf();
  REQUIRE(jsgf2.ok());
  CHECK(contains(*jsgf2,
                 "<c_objects> = cup | mug | box | bottle | book | ball | plate | bowl | "
                 "glass | apple | phone | remote | spoon | chair | kettle;"));
  CHECK(more.id() != v->id());
  // People is empty in the bundled file: its fragment and the <place> alternative are dropped,
  // not emitted as an empty rule.
  CHECK_FALSE(contains(*jsgf, "c_people"));
  REQUIRE(more.add("people", "alice").ok());
  CHECK(contains(*more.grammar_jsgf(), "<c_people> = alice;"));
}

TEST_CASE("Without templates the grammar is the plain word loop", "[speech][grammar]") {
  Vocabulary v;
  REQUIRE(v.add("directions", "left").ok());
  REQUIRE(v.add("directions", "right").ok());
  auto jsgf = v.grammar_jsgf();
  REQUIRE(jsgf.ok());
  CHECK(*jsgf ==
        "#JSGF V1.0;\ngrammar hri;\npublic <utterance> = <word>+;\n<word> = left | right;\n");
}

TEST_CASE("Unknown words drop what needs them; bad templates are clear errors",
          "[speech][grammar]") {
  Vocabulary v;
  REQUIRE(v.add("objects", "cup").ok());
  REQUIRE(v.add("objects", "zorbl").ok());
  v.grammar.commands = {"pick up <objects>", "fetch <objects>", "go [zorbl] home"};
  auto jsgf = v.grammar_jsgf([](const std::string& w) { return w != "zorbl" && w != "fetch"; });
  REQUIRE(jsgf.ok());
  CHECK(contains(*jsgf, "<c_objects> = cup;"));
  CHECK(contains(*jsgf, "<r_command> = (pick up <c_objects>) | (go home);"));
  CHECK_FALSE(contains(*jsgf, "fetch"));

  Vocabulary bad = v;
  bad.grammar.commands = {"pick up <thing>"};
  auto e1 = bad.grammar_jsgf();
  REQUIRE_FALSE(e1.ok());
  CHECK(contains(e1.status().message(), "<thing>"));
  bad.grammar.commands = {"pick up [<objects>"};
  CHECK(contains(bad.grammar_jsgf().status().message(), "missing ']'"));
  bad.grammar.commands = {"pick up | "};
  CHECK(contains(bad.grammar_jsgf().status().message(), "empty alternative"));
  bad.grammar.commands = {"Pick up"};
  CHECK_FALSE(bad.grammar_jsgf().ok());
  bad.grammar.commands = {"go <loop_a>"};
  bad.grammar.rules = {{"loop_a", "a <loop_a>"}};
  CHECK(contains(bad.grammar_jsgf().status().message(), "refers to itself"));

  auto file = Vocabulary::from_json(
      R"({"format": "hri-speech-vocabulary/1", "objects": ["cup"],
          "grammar": {"commands": ["pick up <objekts>"]}})",
      "t.json");
  REQUIRE_FALSE(file.ok());
  CHECK(contains(file.status().message(), "t.json"));
  CHECK(contains(file.status().message(), "<objekts>"));
  auto opt = Vocabulary::from_json(
      R"({"format": "hri-speech-vocabulary/1", "grammar": {"decoder": {"-hmm": "x"}}})", "t.json");
  REQUIRE_FALSE(opt.ok());
  CHECK(contains(opt.status().message(), "-hmm"));
}

TEST_CASE("An empty template list is an empty rule, not an unknown one", "[speech][grammar]") {
  auto v = Vocabulary::builtin();
  REQUIRE(v.ok());
  v->grammar.commands.clear();
  auto jsgf = v->grammar_jsgf();
  REQUIRE(jsgf.ok());
  CHECK_FALSE(contains(*jsgf, "r_command"));
  CHECK(contains(*jsgf, "<sentence> = [<r_polite>] (<r_fragment>) [<r_thanks>];"));
}

TEST_CASE("The grammar round-trips through JSON", "[speech][grammar]") {
  auto v = Vocabulary::builtin();
  REQUIRE(v.ok());
  auto round = Vocabulary::from_json(v->to_json(), "round trip");
  REQUIRE(round.ok());
  CHECK(round->id() == v->id());
  CHECK(*round->grammar_jsgf() == *v->grammar_jsgf());
}

TEST_CASE("The command grammar compiles in pocketsphinx and decodes commands and sentences",
          "[speech][grammar]") {
  auto base = Vocabulary::builtin();
  REQUIRE(base.ok());
  Vocabulary v = *base;
  REQUIRE(v.add("objects", "kettle").ok());
  auto opened = Recognizer::open({}, v);
  REQUIRE(opened.ok());
  Recognizer& rec = **opened;
  CHECK(rec.missing_words().empty());
  CHECK(rec.vocabulary_id() == v.id());

  auto cup = hri::sim::synthesize_speech("pick up the red cup", "en-us", 175);
  if (!cup.ok()) {
    WARN("SKIPPED: espeak-ng unavailable: " << cup.status().to_string());
    return;
  }
  auto r = rec.recognise(cup->samples, RecognitionMode::kDomain);
  REQUIRE(r.ok());
  CHECK(all_words(*r) == std::vector<std::string>{"pick", "up", "the", "red", "cup"});

  // The added type is in the templates: "bring me the kettle".
  auto kettle = hri::sim::synthesize_speech("bring me the kettle", "en-us", 175);
  REQUIRE(kettle.ok());
  auto rk = rec.recognise(kettle->samples, RecognitionMode::kDomain);
  REQUIRE(rk.ok());
  // (espeak-ng's "the" is heard as "that" here; the keywords are what matters.)
  CHECK(hri::speech::aligned_matches({"bring", "me", "kettle"}, all_words(*rk)) == 3);

  // Outside every template (a question): with the loop alternative on, the loop gives the
  // keywords; the templates alone force it onto a command ("wait please" when last run). The
  // bundled file has the loop off: README "Speech recognition".
  Vocabulary looped = *base;
  looped.grammar.loop = true;
  REQUIRE(rec.set_vocabulary(looped).ok());
  auto odd = hri::sim::synthesize_speech("where is my red cup", "en-us", 175);
  REQUIRE(odd.ok());
  auto ro = rec.recognise(odd->samples, RecognitionMode::kDomain);
  REQUIRE(ro.ok());
  const auto words = all_words(*ro);
  INFO("heard: " << [&] {
    std::string s;
    for (const auto& w : words) s += w + " ";
    return s;
  }());
  CHECK(hri::speech::aligned_matches({"red", "cup"}, words) == 2);
}

TEST_CASE("Repetition: * and + after a rule or a group", "[speech][grammar]") {
  Vocabulary v;
  REQUIRE(v.add("objects", "cup").ok());
  REQUIRE(v.add("objects", "box").ok());
  v.grammar.commands = {"take <objects> (and <objects>)*", "go <objects>+"};
  auto jsgf = v.grammar_jsgf();
  REQUIRE(jsgf.ok());
  CHECK(contains(*jsgf, "(take <c_objects> (and <c_objects>)*) | (go <c_objects>+)"));
  v.grammar.commands = {"take cup*"};
  CHECK(contains(v.grammar_jsgf().status().message(), "must follow"));
}
