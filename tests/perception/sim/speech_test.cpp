// Scripted speech: real espeak-ng synthesis at 16 kHz, noise mixed at the stated SNR, word
// times in the truth.
#include "perception/sim/speech.h"

#include <catch2/catch.hpp>
#include <cmath>
#include <nlohmann/json.hpp>
#include <sstream>

#include "perception/sim/sim_source.h"
#include "sim_test_util.h"

using nlohmann::json;
using namespace hri;
using namespace hri::sim;

namespace {

double snr_db(const std::vector<std::int16_t>& clean, const std::vector<std::int16_t>& mix) {
  double s = 0, n = 0;
  for (std::size_t i = 0; i < clean.size(); ++i) {
    s += static_cast<double>(clean[i]) * clean[i];
    const double e = static_cast<double>(mix[i]) - clean[i];
    n += e * e;
  }
  return 10 * std::log10(s / n);
}

json speaking_scenario(double snr, const std::string& noise, const std::string& text) {
  json j = simtest::base_scenario(4);
  j["people"] = json::array({simtest::standing_person(2.0)});
  j["speech"] = {{"snr_db", snr}, {"noise", noise}};
  j["script"] = json::array({{{"t", 0.5}, {"action", "say"}, {"text", text}}});
  return j;
}

}  // namespace

TEST_CASE("espeak-ng synthesis gives 16 kHz speech with word times", "[sim][speech]") {
  auto sp = synthesize_speech("bring me that cup", "en", 160);
  REQUIRE(sp.ok());
  CHECK(sp->duration_s > 0.6);
  CHECK(sp->duration_s < 3.0);
  CHECK(sp->samples.size() == static_cast<std::size_t>(std::lround(sp->duration_s * kSpeechRate)));
  REQUIRE(sp->words.size() == 4);
  const char* expect[] = {"bring", "me", "that", "cup"};
  for (std::size_t i = 0; i < 4; ++i) {
    CHECK(sp->words[i].word == expect[i]);
    CHECK(sp->words[i].end_s >= sp->words[i].start_s);
    if (i) CHECK(sp->words[i].start_s > sp->words[i - 1].start_s);
  }
  CHECK(sp->words.back().end_s <= sp->duration_s + 1e-9);
  // Energy lies inside the words, not in silence.
  double peak = 0;
  for (auto v : sp->samples) peak = std::max(peak, std::abs(static_cast<double>(v)));
  CHECK(peak > 5000);
  // espeak-ng 1.51 is not bit-reproducible, but the same text gives the same speech to within a
  // few milliseconds.
  auto again = synthesize_speech("bring me that cup", "en", 160);
  REQUIRE(again.ok());
  CHECK(std::abs(again->duration_s - sp->duration_s) < 0.1);
  CHECK(again->words.size() == sp->words.size());
}

TEST_CASE("A say action yields a clip mixed at the stated SNR", "[sim][speech]") {
  for (const auto& [snr, noise] : {std::pair{20.0, "pink"}, std::pair{5.0, "white"}}) {
    INFO(noise << " at " << snr << " dB");
    SourceOptions o = simtest::fast_options();
    o.fast_speech = false;
    auto src = simtest::source_from(speaking_scenario(snr, noise, "put the book on the table"), o);
    std::vector<AudioClip> clips;
    std::int64_t say_frame_us = 0;
    json speech;
    for (;;) {
      auto f = src->next(std::chrono::milliseconds(100));
      if (!f.ok()) break;
      const json t = simtest::truth_of(**f);
      if (!t["people"][0]["speech"].is_null()) {
        if (!say_frame_us) say_frame_us = (*f)->time_us;
        speech = t["people"][0]["speech"];
      }
      for (auto& c : src->take_audio()) clips.push_back(std::move(c));
    }
    REQUIRE(clips.size() == 1);
    const AudioClip& c = clips[0];
    CHECK(c.sample_rate == 16000);
    CHECK(c.text == "put the book on the table");
    CHECK(c.speaker == "p");
    CHECK(c.start_us == say_frame_us);  // the frame at which speaking started
    CHECK(c.start_us == speech["start_us"].get<std::int64_t>());
    const std::vector<std::int16_t> clean = src->clean_speech(c.start_us);
    REQUIRE(clean.size() == c.samples.size());
    REQUIRE(c.samples.size() > 8000);
    const double measured = snr_db(clean, c.samples);
    CHECK(measured == Approx(snr).margin(0.1));
    CHECK(c.snr_db == Approx(measured).margin(0.01));
    REQUIRE(speech["words"].size() == 6);
    CHECK(speech["words"][0]["word"] == "put");
    CHECK(speech["end_us"].get<std::int64_t>() - c.start_us ==
          std::llround(c.samples.size() * 1e6 / 16000));
  }
}

TEST_CASE("fast_speech passes the words as text with no samples", "[sim][speech]") {
  auto src = simtest::source_from(speaking_scenario(20, "pink", "stop"));
  std::vector<AudioClip> clips;
  for (;;) {
    auto f = src->next(std::chrono::milliseconds(100));
    if (!f.ok()) break;
    for (auto& c : src->take_audio()) clips.push_back(std::move(c));
  }
  REQUIRE(clips.size() == 1);
  CHECK(clips[0].text == "stop");
  CHECK(clips[0].samples.empty());
}
