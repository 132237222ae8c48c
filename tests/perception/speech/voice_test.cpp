// The robot's voice: real espeak-ng synthesis of robot.say sentences to WAV, the byte-bounded
// LRU cache, the errors a bad voice, rate or text gets, and playback on a device that is absent.
#include "perception/speech/voice.h"

#include <catch2/catch.hpp>
#include <cmath>

#include "perception/speech/espeak.h"
#include "perception/speech/wav.h"

using namespace hri;
using namespace hri::speech;

namespace {

std::unique_ptr<Voice> make_voice(VoiceOptions o = {}) {
  auto v = Voice::create(std::move(o));
  REQUIRE(v.ok());
  return std::move(*v);
}

RobotSay say(std::string text, std::string voice = "", int rate = 0) {
  RobotSay s;
  s.text = std::move(text);
  s.kind = "status";
  s.voice = std::move(voice);
  s.rate_wpm = rate;
  return s;
}

Pcm decode_voice_wav(const std::string& wav) {
  WavLimits limits;
  limits.required_rate = 22050;
  auto pcm = decode_wav(wav, limits);
  INFO(pcm.status().to_string());
  REQUIRE(pcm.ok());
  return std::move(*pcm);
}

double rms(const std::vector<std::int16_t>& s) {
  double e = 0;
  for (auto v : s) e += static_cast<double>(v) * v;
  return s.empty() ? 0 : std::sqrt(e / s.size());
}

}  // namespace

TEST_CASE("espeak-ng lists its voices and gives word times in order", "[speech][voice]") {
  auto list = voices();
  REQUIRE(list.ok());
  bool en_us = false;
  for (const auto& v : *list)
    for (const auto& l : v.languages) en_us = en_us || l == "en-us";
  CHECK(en_us);
  CHECK(has_voice("en-us"));
  CHECK_FALSE(has_voice("no-such-voice"));

  auto audio = synthesize("waiting for a command", "en-us", 160);
  REQUIRE(audio.ok());
  CHECK(audio->sample_rate == 22050);
  REQUIRE(audio->words.size() == 4);
  CHECK(audio->words[0].word == "waiting");
  CHECK(audio->words[3].word == "command");
  for (std::size_t i = 1; i < audio->words.size(); ++i)
    CHECK(audio->words[i].start_s > audio->words[i - 1].start_s);
  CHECK(audio->words.back().end_s <= audio->duration_s() + 1e-9);
}

TEST_CASE("A robot.say renders to a WAV whose length grows with the text", "[speech][voice]") {
  auto voice = make_voice();
  auto short_wav = voice->render(say("task finished"));
  REQUIRE(short_wav.ok());
  auto long_wav =
      voice->render(say("do you want me to pick up the red cup from the kitchen table"));
  REQUIRE(long_wav.ok());
  const Pcm a = decode_voice_wav(*short_wav);
  const Pcm b = decode_voice_wav(*long_wav);
  CHECK(a.sample_rate == 22050);
  CHECK(a.channels == 1);
  CHECK(a.duration_s() > 0.4);
  CHECK(b.duration_s() > 2 * a.duration_s());
  CHECK(rms(a.samples) > 300);  // speech, not silence
  CHECK(rms(b.samples) > 300);
  // Slower speech lasts longer.
  auto slow = voice->render(say("task finished", "", 90));
  REQUIRE(slow.ok());
  CHECK(decode_voice_wav(*slow).duration_s() > 1.3 * a.duration_s());
}

TEST_CASE("The same sentence twice is synthesised once", "[speech][voice]") {
  auto voice = make_voice();
  auto first = voice->render(say("which cup do you want me to pick up"));
  REQUIRE(first.ok());
  auto second = voice->render(say("which cup do you want me to pick up"));
  REQUIRE(second.ok());
  // espeak-ng is not bit-reproducible, so equal bytes come from the cache.
  CHECK(*first == *second);
  Voice::Stats st = voice->stats();
  CHECK(st.syntheses == 1);
  CHECK(st.cache_hits == 1);
  CHECK(st.cache_items == 1);
  CHECK(st.cache_bytes > first->size());
  // Another voice or rate is another rendering; the default voice named explicitly is the same.
  REQUIRE(voice->render(say("which cup do you want me to pick up", "en+f3")).ok());
  REQUIRE(voice->render(say("which cup do you want me to pick up", "", 200)).ok());
  REQUIRE(voice->render(say("which cup do you want me to pick up", "en-us", 160)).ok());
  st = voice->stats();
  CHECK(st.syntheses == 3);
  CHECK(st.cache_hits == 2);
}

TEST_CASE("The cache keeps the most recently used renderings within its bytes", "[speech][voice]") {
  // One short sentence is ~40-60 kB of WAV at 22050 Hz: room for two, not three.
  auto probe = make_voice();
  auto one = probe->render(say("hello"));
  REQUIRE(one.ok());
  VoiceOptions o;
  o.cache_bytes = 2 * one->size() + one->size() / 2;
  auto voice = make_voice(o);
  REQUIRE(voice->render(say("hello")).ok());
  REQUIRE(voice->render(say("hallo")).ok());
  REQUIRE(voice->render(say("hello")).ok());   // hit: hello is now the most recent
  REQUIRE(voice->render(say("yellow")).ok());  // evicts hallo
  Voice::Stats st = voice->stats();
  CHECK(st.syntheses == 3);
  CHECK(st.cache_hits == 1);
  CHECK(st.cache_bytes <= o.cache_bytes);
  REQUIRE(voice->render(say("hello")).ok());  // still there
  CHECK(voice->stats().cache_hits == 2);
  REQUIRE(voice->render(say("hallo")).ok());  // was evicted: synthesised again
  CHECK(voice->stats().syntheses == 4);
  // A rendering larger than the whole budget is served, not kept.
  VoiceOptions tiny;
  tiny.cache_bytes = 100;
  auto none = make_voice(tiny);
  REQUIRE(none->render(say("hello")).ok());
  CHECK(none->stats().cache_items == 0);
  CHECK(none->stats().cache_bytes == 0);
}

TEST_CASE("Bad voices, rates and empty text are refused by name", "[speech][voice]") {
  auto voice = make_voice();
  auto r = voice->render(say("hello", "klingon-xx"));
  REQUIRE_FALSE(r.ok());
  CHECK(r.status().code() == Status::Code::kInvalidArgument);
  CHECK(r.status().message().find("klingon-xx") != std::string::npos);
  CHECK(r.status().field() == "/voice");

  r = voice->render(say("   "));
  REQUIRE_FALSE(r.ok());
  CHECK(r.status().code() == Status::Code::kInvalidArgument);
  CHECK(r.status().field() == "/text");

  r = voice->render(say("hello", "", 1000));
  REQUIRE_FALSE(r.ok());
  CHECK(r.status().field() == "/rate_wpm");
  CHECK(voice->stats().syntheses == 0);

  VoiceOptions bad;
  bad.voice = "no-such-voice";
  auto v = Voice::create(bad);
  REQUIRE_FALSE(v.ok());
  CHECK(v.status().code() == Status::Code::kInvalidArgument);
  CHECK(v.status().message().find("no-such-voice") != std::string::npos);
  VoiceOptions slow;
  slow.rate_wpm = 10;
  CHECK(Voice::create(slow).status().field() == "/rate_wpm");
}

TEST_CASE("Playing on a device that does not exist is Unavailable naming it", "[speech][voice]") {
  Pcm pcm;
  pcm.sample_rate = 22050;
  pcm.channels = 1;
  pcm.samples.assign(2205, 0);
  Status s = play_on_device("hri_no_such_speaker", pcm);
  CHECK(s.code() == Status::Code::kUnavailable);
  CHECK(s.message().find("hri_no_such_speaker") != std::string::npos);
}
