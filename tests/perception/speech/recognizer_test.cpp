// The pocketsphinx recogniser on real recordings. Honest accuracy is `hri eval speech`'s job;
// these check behaviour on clips picked because the fitted confidence gets them right (noted at
// each), so a change that breaks decoding, times or the confidence shows here.
#include "perception/speech/recognizer.h"

#include <algorithm>
#include <catch2/catch.hpp>
#include <filesystem>
#include <memory>
#include <optional>

#include "perception/sim/speech.h"
#include "perception/speech/wav.h"

namespace {

using hri::speech::RecognitionMode;
using hri::speech::Recognizer;
using hri::speech::Vocabulary;

const std::string kTestData = "/usr/share/pocketsphinx/test/data";
const std::string kCommands = HRI_SOURCE_DIR "/../shared/data/speech-commands-v0.01-mini";

Vocabulary command_words() {
  Vocabulary v;
  for (const char* w :
       {"left", "right", "stop", "go",    "up",   "down", "yes", "no",    "on",    "off",
        "zero", "one",   "two",  "three", "four", "five", "six", "seven", "eight", "nine"})
    REQUIRE(v.add("directions", w).ok());
  return v;
}

// One decoder for the whole file (loading is what the bench times, not what tests check).
Recognizer* shared_recognizer() {
  static std::unique_ptr<Recognizer> rec = [] {
    auto r = Recognizer::open({}, command_words());
    REQUIRE(r.ok());
    return std::move(*r);
  }();
  return rec.get();
}

std::vector<std::string> all_words(const hri::speech::Recognition& r) {
  std::vector<std::string> out = r.accepted_text();
  for (const auto& w : r.rejected) out.push_back(w.text);
  return out;
}

// pocketsphinx-testdata's goforward.raw ("go forward ten meters"); nullopt, said, without it.
std::optional<hri::speech::Pcm> goforward() {
  if (!std::filesystem::exists(kTestData + "/goforward.raw")) {
    WARN("SKIPPED: " << kTestData << "/goforward.raw missing (pocketsphinx-testdata)");
    return std::nullopt;
  }
  auto pcm = hri::speech::read_audio_file(kTestData + "/goforward.raw");
  REQUIRE(pcm.ok());
  return *pcm;
}

}  // namespace

TEST_CASE("goforward.raw gives go forward ten meters with increasing times in general mode",
          "[speech][recognizer]") {
  auto pcm = goforward();
  if (!pcm) return;
  Recognizer* rec = shared_recognizer();
  auto r = rec->recognise(pcm->samples, RecognitionMode::kGeneral);
  REQUIRE(r.ok());
  std::vector<hri::speech::RecognisedWord> words = r->words;
  words.insert(words.end(), r->rejected.begin(), r->rejected.end());
  std::sort(words.begin(), words.end(),
            [](const auto& a, const auto& b) { return a.start_s < b.start_s; });
  std::vector<std::string> text;
  for (const auto& w : words) text.push_back(w.text);
  CHECK(text == std::vector<std::string>{"go", "forward", "ten", "meters"});
  for (size_t i = 0; i < words.size(); ++i) {
    CHECK(words[i].start_s < words[i].end_s);
    CHECK(words[i].end_s <= pcm->duration_s() + 0.011);
    CHECK(words[i].confidence >= 0);
    CHECK(words[i].confidence <= 1);
    if (i) CHECK(words[i].start_s >= words[i - 1].end_s - 0.011);
  }
  CHECK(r->vocabulary_id.empty());
  CHECK(r->mode == RecognitionMode::kGeneral);
}

TEST_CASE("The general LM is loaded by the first general-mode clip, not before",
          "[speech][recognizer]") {
  auto pcm = goforward();
  if (!pcm) return;
  auto rec = Recognizer::open({}, command_words());
  REQUIRE(rec.ok());
  CHECK_FALSE((*rec)->general_loaded());
  auto domain = (*rec)->recognise(pcm->samples, RecognitionMode::kDomain);
  REQUIRE(domain.ok());
  CHECK_FALSE((*rec)->general_loaded());
  auto general = (*rec)->recognise(pcm->samples, RecognitionMode::kGeneral);
  REQUIRE(general.ok());
  CHECK((*rec)->general_loaded());
  CHECK(all_words(*general).size() == 4);  // "go forward ten meters", as the test above

  hri::speech::RecognizerOptions no_lm;
  no_lm.lm_path.clear();
  auto without = Recognizer::open(no_lm, command_words());
  REQUIRE(without.ok());
  auto refused = (*without)->recognise(pcm->samples, RecognitionMode::kGeneral);
  CHECK(refused.status().code() == hri::Status::Code::kNotSupported);
  CHECK_FALSE((*without)->general_loaded());
}

TEST_CASE("A Speech Commands stop is accepted and an out-of-vocabulary bird gives nothing",
          "[speech][recognizer]") {
  // Picked: the seed-1 fitted confidence accepts this "stop" (0.86) and rejects everything in
  // this "bird" (its one hypothesis, "three", scores 0.00).
  const std::string stop = kCommands + "/stop/988e2f9a_nohash_0.wav";
  const std::string bird = kCommands + "/bird/65f2531f_nohash_1.wav";
  if (!std::filesystem::exists(stop) || !std::filesystem::exists(bird)) {
    WARN("SKIPPED: Speech Commands clips missing under " << kCommands);
    return;
  }
  Recognizer* rec = shared_recognizer();
  auto s = hri::speech::read_audio_file(stop);
  REQUIRE(s.ok());
  auto rs = rec->recognise(s->samples, RecognitionMode::kDomain);
  REQUIRE(rs.ok());
  REQUIRE(rs->accepted_text() == std::vector<std::string>{"stop"});
  CHECK(rs->words[0].confidence >= rec->confidence_model().threshold);
  CHECK(rs->vocabulary_id == command_words().id());

  auto b = hri::speech::read_audio_file(bird);
  REQUIRE(b.ok());
  auto rb = rec->recognise(b->samples, RecognitionMode::kDomain);
  REQUIRE(rb.ok());
  CHECK(rb->words.empty());
  CHECK_FALSE(rb->rejected.empty());  // the grammar did answer; the confidence said no
  for (const auto& w : rb->rejected) CHECK(w.confidence < rec->confidence_model().threshold);

  SECTION(
      "decoding the same clip again, after another, gives the same words, times and "
      "confidences") {
    auto again = rec->recognise(s->samples, RecognitionMode::kDomain);
    REQUIRE(again.ok());
    REQUIRE(again->words.size() == rs->words.size());
    CHECK(again->words[0].start_s == rs->words[0].start_s);
    CHECK(again->words[0].end_s == rs->words[0].end_s);
    CHECK(again->words[0].confidence == rs->words[0].confidence);
  }
}

TEST_CASE("set_vocabulary with a new object word makes it recognisable", "[speech][recognizer]") {
  auto speech = hri::sim::synthesize_speech("pick up the kettle", "en-us", 175);
  if (!speech.ok()) {
    WARN("SKIPPED: espeak-ng unavailable: " << speech.status().to_string());
    return;
  }
  auto base = Vocabulary::builtin();
  REQUIRE(base.ok());
  auto opened = Recognizer::open({}, *base);
  REQUIRE(opened.ok());
  Recognizer& rec = **opened;
  const auto noisy = hri::sim::mix_noise(speech->samples, 20, "white", 7, nullptr);
  auto before = rec.recognise(noisy, RecognitionMode::kDomain);
  REQUIRE(before.ok());
  const auto b = all_words(*before);
  CHECK(std::find(b.begin(), b.end(), "kettle") == b.end());

  Vocabulary more = *base;
  REQUIRE(more.add("objects", "kettle").ok());
  REQUIRE(rec.set_vocabulary(more).ok());
  CHECK(rec.vocabulary_id() == more.id());
  CHECK(rec.vocabulary_id() != base->id());
  auto after = rec.recognise(noisy, RecognitionMode::kDomain);
  REQUIRE(after.ok());
  const auto a = all_words(*after);
  CHECK(std::find(a.begin(), a.end(), "kettle") != a.end());
  CHECK(after->vocabulary_id == more.id());
}

TEST_CASE("Bad input gets a clear error and the recogniser keeps working", "[speech][recognizer]") {
  Recognizer* rec = shared_recognizer();
  auto empty = rec->recognise({}, RecognitionMode::kDomain);
  REQUIRE_FALSE(empty.ok());
  CHECK(empty.status().code() == hri::Status::Code::kInvalidArgument);
  CHECK(empty.status().message().find("empty") != std::string::npos);
  CHECK_FALSE(rec->recognise(std::vector<std::int16_t>(100, 0), RecognitionMode::kDomain).ok());

  // A WAV at 8 kHz never reaches the recogniser: the WAV layer names the rate.
  auto wav8k =
      hri::speech::decode_wav(hri::speech::encode_wav(std::vector<std::int16_t>(8000, 0), 8000));
  REQUIRE_FALSE(wav8k.ok());
  CHECK(wav8k.status().message().find("8000") != std::string::npos);

  // Silence decodes (to whatever, possibly nothing) without an error.
  CHECK(rec->recognise(std::vector<std::int16_t>(16000, 0), RecognitionMode::kDomain).ok());
}

TEST_CASE("Vocabulary words missing from the dictionary are pronounced by espeak-ng",
          "[speech][recognizer]") {
  Vocabulary v = command_words();
  REQUIRE(v.add("objects", "zyxquorp").ok());
  auto opened = Recognizer::open({}, v);
  REQUIRE(opened.ok());
  // Not in cmudict: espeak-ng's letter-to-sound rules give it phones, so it joins the grammar.
  CHECK((*opened)->missing_words().empty());
  CHECK((*opened)->pronounced_words().count("zyxquorp") == 1);
  // A vocabulary with no word at all is refused, and the previous grammar stays.
  const auto id = (*opened)->vocabulary_id();
  const auto s = (*opened)->set_vocabulary(Vocabulary{});
  CHECK(s.code() == hri::Status::Code::kInvalidArgument);
  CHECK((*opened)->vocabulary_id() == id);
  hri::speech::RecognizerOptions bad;
  bad.hmm_dir = "/nonexistent/model";
  auto none = Recognizer::open(bad, v);
  REQUIRE_FALSE(none.ok());
  CHECK(none.status().message().find("/nonexistent/model") != std::string::npos);
}

TEST_CASE("Word mode gives at most one vocabulary word, scored by the word-mode confidence",
          "[speech][recognizer]") {
  // Picked: the seed-1 word-mode confidence accepts this "stop" (0.92) and rejects this "bird"
  // (its one hypothesis, "three", scores 0.01).
  const std::string stop = kCommands + "/stop/988e2f9a_nohash_0.wav";
  const std::string bird = kCommands + "/bird/65f2531f_nohash_1.wav";
  if (!std::filesystem::exists(stop) || !std::filesystem::exists(bird) ||
      !std::filesystem::exists(kTestData + "/goforward.raw")) {
    WARN("SKIPPED: Speech Commands clips under " << kCommands << " or " << kTestData
                                                 << "/goforward.raw missing");
    return;
  }
  Recognizer* rec = shared_recognizer();
  const auto word_model = rec->word_confidence_model();
  CHECK(word_model.llr_weight != rec->confidence_model().llr_weight);  // fitted apart

  auto s = hri::speech::read_audio_file(stop);
  REQUIRE(s.ok());
  auto rs = rec->recognise(s->samples, RecognitionMode::kWord);
  REQUIRE(rs.ok());
  REQUIRE(rs->accepted_text() == std::vector<std::string>{"stop"});
  CHECK(rs->rejected.empty());
  CHECK(rs->mode == RecognitionMode::kWord);
  CHECK(std::string(hri::speech::mode_name(rs->mode)) == "word");
  CHECK(rs->vocabulary_id == command_words().id());
  const auto& w = rs->words[0];
  CHECK(w.confidence == word_model.confidence(w.llr_per_frame, w.acoustic_per_frame));
  CHECK(w.confidence >= word_model.threshold);
  CHECK(w.start_s > 0);  // the silence before the word is a filler, not part of it
  CHECK(w.end_s <= s->duration_s() + 0.011);

  auto b = hri::speech::read_audio_file(bird);
  REQUIRE(b.ok());
  auto rb = rec->recognise(b->samples, RecognitionMode::kWord);
  REQUIRE(rb.ok());
  CHECK(rb->words.empty());
  REQUIRE(rb->rejected.size() == 1);
  CHECK(rb->rejected[0].confidence < word_model.threshold);

  // Four spoken words: still one hypothesis (the word loop would give several).
  auto g = hri::speech::read_audio_file(kTestData + "/goforward.raw");
  REQUIRE(g.ok());
  Vocabulary v;
  for (const char* word : {"go", "forward", "ten", "meters"})
    REQUIRE(v.add("directions", word).ok());
  auto opened = Recognizer::open({}, v);
  REQUIRE(opened.ok());
  auto loop = (*opened)->recognise(g->samples, RecognitionMode::kDomain);
  REQUIRE(loop.ok());
  CHECK(all_words(*loop).size() > 1);
  auto one = (*opened)->recognise(g->samples, RecognitionMode::kWord);
  REQUIRE(one.ok());
  CHECK(all_words(*one).size() == 1);

  SECTION("the word search follows set_vocabulary") {
    Vocabulary yes_no;
    REQUIRE(yes_no.add("yes_no", "yes").ok());
    REQUIRE(yes_no.add("yes_no", "no").ok());
    REQUIRE((*opened)->set_vocabulary(yes_no).ok());
    auto again = (*opened)->recognise(g->samples, RecognitionMode::kWord);
    REQUIRE(again.ok());
    const auto words = all_words(*again);
    REQUIRE(words.size() == 1);
    CHECK((words[0] == "yes" || words[0] == "no"));
    CHECK(again->vocabulary_id == yes_no.id());
  }
}
