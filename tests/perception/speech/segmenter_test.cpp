// The voice-activity segmenter on real espeak-ng speech (perception/sim/speech.h: 16 kHz)
// between silences, mixed with seeded white and pink noise; and the live microphone's error for
// a capture device that does not exist (this machine has no microphone).
#include "perception/speech/segmenter.h"

#include <catch2/catch.hpp>
#include <cmath>

#include "perception/sim/speech.h"
#include "perception/sources/alsa_mic.h"

using namespace hri;
using namespace hri::speech;

namespace {

constexpr int kRate = 16000;
constexpr std::int64_t kT0 = 1'700'000'000'000'000;  // world time of the stream's first sample

struct Interval {
  double start_s, end_s;  // of the stream
};

// A stream of `lead_s` silence, then each sentence followed by `gap_s` of silence; *speech gets
// the span of each sentence's audible part (10 ms frames within 40 dB of the clip's peak).
std::vector<std::int16_t> sentences(const std::vector<std::string>& texts, double lead_s,
                                    double gap_s, std::vector<Interval>* speech) {
  std::vector<std::int16_t> out(static_cast<std::size_t>(lead_s * kRate), 0);
  for (const std::string& text : texts) {
    auto sp = sim::synthesize_speech(text, "en-us", 160);
    REQUIRE(sp.ok());
    double peak = 0;
    for (auto v : sp->samples) peak = std::max(peak, std::abs(static_cast<double>(v)));
    const std::size_t frame = kRate / 100;
    std::size_t first = sp->samples.size(), last = 0;
    for (std::size_t f = 0; f + frame <= sp->samples.size(); f += frame) {
      double e = 0;
      for (std::size_t i = f; i < f + frame; ++i) e += double(sp->samples[i]) * sp->samples[i];
      if (std::sqrt(e / frame) > peak * 0.01) {
        first = std::min(first, f);
        last = f + frame;
      }
    }
    REQUIRE(last > first);
    speech->push_back({static_cast<double>(out.size() + first) / kRate,
                       static_cast<double>(out.size() + last) / kRate});
    out.insert(out.end(), sp->samples.begin(), sp->samples.end());
    out.insert(out.end(), static_cast<std::size_t>(gap_s * kRate), 0);
  }
  return out;
}

// Runs the whole stream through a segmenter in pushes of `chunk` samples, dating each push.
std::vector<AudioClip> segment(const std::vector<std::int16_t>& stream, std::size_t chunk,
                               SegmenterOptions o = {}, Segmenter::Stats* stats = nullptr) {
  Segmenter seg(o);
  std::vector<AudioClip> out;
  for (std::size_t at = 0; at < stream.size(); at += chunk) {
    const std::size_t n = std::min(chunk, stream.size() - at);
    auto clips =
        seg.push(stream.data() + at, n, kT0 + static_cast<std::int64_t>(at) * 1000000 / kRate);
    out.insert(out.end(), clips.begin(), clips.end());
  }
  auto rest = seg.flush();
  out.insert(out.end(), rest.begin(), rest.end());
  if (stats) *stats = seg.stats();
  return out;
}

double start_s(const AudioClip& c) { return (c.start_us - kT0) / 1e6; }
double end_s(const AudioClip& c) {
  return start_s(c) + static_cast<double>(c.samples.size()) / c.sample_rate;
}

}  // namespace

TEST_CASE("Sentences between silences come out one utterance each, in noise",
          "[speech][segmenter]") {
  std::vector<Interval> truth;
  const auto clean = sentences(
      {"bring me that cup", "turn left", "do you want me to go to the kitchen"}, 1.5, 1.5, &truth);
  // mix_noise sets the SNR over the whole stream (speech and silence), so the noise is louder
  // against the speech than the figure says.
  for (const auto& [snr, noise] :
       {std::pair{30.0, "white"}, std::pair{20.0, "pink"}, std::pair{10.0, "white"},
        std::pair{10.0, "pink"}, std::pair{5.0, "pink"}}) {
    INFO(noise << " noise at " << snr << " dB");
    const auto mix = sim::mix_noise(clean, snr, noise, 7, nullptr);
    const auto clips = segment(mix, 320);
    REQUIRE(clips.size() == truth.size());
    const SegmenterOptions o;
    for (std::size_t i = 0; i < clips.size(); ++i) {
      INFO("utterance " << i << ": " << start_s(clips[i]) << ".." << end_s(clips[i])
                        << " s, speech " << truth[i].start_s << ".." << truth[i].end_s);
      CHECK(clips[i].sample_rate == kRate);
      // The whole sentence is inside, with the pre-roll before it and the tail after (in low
      // noise the segmenter also hears the decay below the -40 dB that `truth` ends at).
      CHECK(start_s(clips[i]) <= truth[i].start_s);
      CHECK(start_s(clips[i]) >= truth[i].start_s - o.pre_roll_ms / 1000 - 0.1);
      CHECK(end_s(clips[i]) >= truth[i].end_s - 0.05);
      CHECK(end_s(clips[i]) <= truth[i].end_s + o.tail_ms / 1000 + 0.3);
      // The samples are the stream's own, from its start time on.
      const auto at = static_cast<std::size_t>(std::llround(start_s(clips[i]) * kRate));
      CHECK(std::equal(clips[i].samples.begin(), clips[i].samples.end(), mix.begin() + at));
    }
  }
}

TEST_CASE("Noise alone, and a click, open no utterance", "[speech][segmenter]") {
  std::vector<std::int16_t> quiet(20 * kRate, 0);
  // Noise of a fixed level (as mix_noise makes it against a reference tone) for 20 s.
  std::vector<std::int16_t> tone(quiet.size());
  for (std::size_t i = 0; i < tone.size(); ++i)
    tone[i] = static_cast<std::int16_t>(3000 * std::sin(i * 0.05));
  for (const char* noise : {"white", "pink"}) {
    INFO(noise);
    auto mix = sim::mix_noise(tone, 0.0, noise, 11, nullptr);
    for (std::size_t i = 0; i < mix.size(); ++i)
      mix[i] = static_cast<std::int16_t>(mix[i] - tone[i]);
    CHECK(segment(mix, 512).empty());
    // A 20 ms click 10 dB over the noise at 10 s.
    for (std::size_t i = 10 * kRate; i < 10 * kRate + 320; ++i)
      mix[i] = static_cast<std::int16_t>(std::clamp(mix[i] * 4, -32768, 32767));
    CHECK(segment(mix, 512).empty());
  }
}

TEST_CASE("The noise floor follows a noise that gets louder", "[speech][segmenter]") {
  std::vector<Interval> truth;
  auto clean = sentences({"stop", "go to the kitchen"}, 8.0, 8.0, &truth);
  // Noise 12 dB louder from 3 s on: the floor takes up to its window to rise, so at most one
  // utterance of about that length is heard in the step; the sentences are still found.
  std::vector<std::int16_t> ref(clean.size());
  for (std::size_t i = 0; i < ref.size(); ++i)
    ref[i] = static_cast<std::int16_t>(2000 * std::sin(i * 0.05));
  auto noise = sim::mix_noise(ref, 20.0, "pink", 5, nullptr);
  std::vector<std::int16_t> stream(clean.size());
  for (std::size_t i = 0; i < stream.size(); ++i) {
    const double n = (noise[i] - ref[i]) * (i >= 3u * kRate ? 4.0 : 1.0);
    stream[i] = static_cast<std::int16_t>(std::clamp(clean[i] + n, -32768.0, 32767.0));
  }
  const auto clips = segment(stream, 1000);
  REQUIRE(clips.size() >= 2);
  REQUIRE(clips.size() <= 3);
  if (clips.size() == 3) {
    CHECK(start_s(clips[0]) >= 2.5);
    CHECK(end_s(clips[0]) <= 3.0 + SegmenterOptions().floor_window_s + 1.0);
  }
  const AudioClip& last = clips.back();
  const AudioClip& before = clips[clips.size() - 2];
  CHECK(start_s(before) <= truth[0].start_s);
  CHECK(end_s(before) >= truth[0].end_s - 0.05);
  CHECK(start_s(last) <= truth[1].start_s);
  CHECK(end_s(last) >= truth[1].end_s - 0.05);
}

TEST_CASE("Segmentation does not depend on how the stream is split", "[speech][segmenter]") {
  std::vector<Interval> truth;
  auto clean = sentences({"pick up the red cup", "yes"}, 0.7, 0.9, &truth);
  const auto mix = sim::mix_noise(clean, 15.0, "pink", 3, nullptr);
  const auto whole = segment(mix, mix.size());
  REQUIRE(whole.size() == 2);
  for (std::size_t chunk : {std::size_t{1}, std::size_t{7}, std::size_t{160}, std::size_t{4096}}) {
    INFO("chunk " << chunk);
    const auto pieces = segment(mix, chunk);
    REQUIRE(pieces.size() == whole.size());
    for (std::size_t i = 0; i < whole.size(); ++i) {
      // Each push is dated to the µs, so a time between pushes may differ by one µs.
      CHECK(std::llabs(pieces[i].start_us - whole[i].start_us) <= 1);
      CHECK(pieces[i].samples == whole[i].samples);
    }
  }
}

TEST_CASE("Long speech is cut at the maximum length without losing audio", "[speech][segmenter]") {
  std::vector<Interval> truth;
  auto clean = sentences({"the robot is waiting for a command and will bring the cup to the "
                          "kitchen table after it has turned left twice"},
                         1.0, 1.0, &truth);
  const auto mix = sim::mix_noise(clean, 20.0, "white", 9, nullptr);
  SegmenterOptions o;
  o.max_utterance_s = 1.5;
  o.end_hangover_ms = 800;  // the sentence's pauses do not end it
  Segmenter::Stats st;
  const auto clips = segment(mix, 320, o, &st);
  REQUIRE(clips.size() >= 3);
  CHECK(st.cut_at_max >= 2);
  CHECK(st.utterances == static_cast<std::int64_t>(clips.size()));
  for (std::size_t i = 0; i < clips.size(); ++i) {
    CHECK(clips[i].samples.size() <= static_cast<std::size_t>(o.max_utterance_s * kRate));
    // After a piece cut at the maximum, the next starts at the cut, or it is a new utterance
    // after a pause longer than the hangover (the cut fell in a pause that then went on).
    if (i + 1 < clips.size() &&
        clips[i].samples.size() == static_cast<std::size_t>(o.max_utterance_s * kRate)) {
      const std::int64_t cut =
          clips[i].start_us + static_cast<std::int64_t>(clips[i].samples.size()) * 1000000 / kRate;
      INFO("piece " << i << " cut at " << (cut - kT0) / 1e6 << " s, next at "
                    << start_s(clips[i + 1]));
      CHECK((clips[i + 1].start_us == cut ||
             clips[i + 1].start_us >= cut + (o.end_hangover_ms - o.pre_roll_ms) * 1000));
    }
  }
  CHECK(start_s(clips.front()) <= truth[0].start_s);
  CHECK(end_s(clips.back()) >= truth[0].end_s - 0.05);
}

TEST_CASE("An utterance still open at the end of the stream is flushed", "[speech][segmenter]") {
  std::vector<Interval> truth;
  auto clean = sentences({"hello robot"}, 0.5, 0.0, &truth);
  Segmenter seg;
  CHECK(seg.push(clean.data(), clean.size(), kT0).empty());
  CHECK(seg.in_utterance());
  auto rest = seg.flush();
  REQUIRE(rest.size() == 1);
  CHECK(start_s(rest[0]) <= truth[0].start_s);
  CHECK_FALSE(seg.in_utterance());
  CHECK(seg.flush().empty());
}

TEST_CASE("A microphone that does not exist is Unavailable naming it", "[speech][mic]") {
  MicOptions o;
  o.device = "hri_no_such_microphone";
  auto mic = AlsaMic::open(o, [](AudioClip) {});
  REQUIRE_FALSE(mic.ok());
  CHECK(mic.status().code() == Status::Code::kUnavailable);
  CHECK(mic.status().message().find("hri_no_such_microphone") != std::string::npos);
  o.period_ms = 0;
  CHECK(AlsaMic::open(o, [](AudioClip) {}).status().code() == Status::Code::kInvalidArgument);
}
