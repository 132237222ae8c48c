// WAV and raw decoding: every way an upload can be malformed gets an error that names it.
#include "perception/speech/wav.h"

#include <catch2/catch.hpp>
#include <fstream>

#include "tests/test_util.h"

using hri::Status;
using namespace hri::speech;

namespace {

std::vector<std::int16_t> ramp(std::size_t n) {
  std::vector<std::int16_t> s(n);
  for (std::size_t i = 0; i < n; ++i) s[i] = static_cast<std::int16_t>((i * 37) % 2000 - 1000);
  return s;
}

// Overwrites a little-endian field of a WAV made by encode_wav.
void poke16(std::string* wav, std::size_t at, std::uint16_t v) {
  (*wav)[at] = static_cast<char>(v & 0xff);
  (*wav)[at + 1] = static_cast<char>(v >> 8);
}
void poke32(std::string* wav, std::size_t at, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) (*wav)[at + i] = static_cast<char>((v >> (8 * i)) & 0xff);
}

}  // namespace

TEST_CASE("encode_wav and decode_wav round-trip 16 kHz mono") {
  const auto samples = ramp(16000);
  const std::string wav = encode_wav(samples, 16000);
  REQUIRE(wav.size() == 44 + 2 * samples.size());
  auto pcm = decode_wav(wav);
  REQUIRE(pcm.ok());
  CHECK(pcm->sample_rate == 16000);
  CHECK(pcm->channels == 1);
  CHECK(pcm->samples == samples);
  CHECK(pcm->duration_s() == Approx(1.0));
}

TEST_CASE("decode_wav mixes stereo down and skips unknown chunks") {
  std::string wav = encode_wav({100, 300, -200, -400}, 16000);  // read as 2 stereo frames
  poke16(&wav, 22, 2);                                          // channels
  // A LIST chunk before the data.
  std::string list = "LIST";
  list += std::string("\x03\x00\x00\x00", 4) + "abc" + std::string(1, '\0');  // odd size: padded
  wav.insert(36, list);
  poke32(&wav, 4, static_cast<std::uint32_t>(wav.size() - 8));
  auto pcm = decode_wav(wav);
  REQUIRE(pcm.ok());
  CHECK(pcm->channels == 2);
  CHECK(pcm->samples == std::vector<std::int16_t>{200, -300});
}

TEST_CASE("decode_wav refuses what is not a usable WAV, naming the problem") {
  const std::string good = encode_wav(ramp(1600), 16000);

  auto r = decode_wav("hello, this is not audio at all");
  CHECK(r.status().code() == Status::Code::kInvalidArgument);
  CHECK_THAT(r.status().message(), Catch::Contains("not a WAV"));

  r = decode_wav(good.substr(0, 30));  // header cut inside the fmt chunk
  CHECK_FALSE(r.ok());
  CHECK_THAT(r.status().message(), Catch::Contains("fmt"));

  std::string bad_fmt = good;
  poke32(&bad_fmt, 16, 1000000);  // fmt chunk claims to be huge
  r = decode_wav(bad_fmt);
  CHECK(r.status().code() == Status::Code::kCorruption);
  CHECK_THAT(r.status().message(), Catch::Contains("runs past the end"));

  std::string rate = encode_wav(ramp(800), 8000);
  r = decode_wav(rate);
  CHECK(r.status().code() == Status::Code::kInvalidArgument);
  CHECK_THAT(r.status().message(), Catch::Contains("8000 Hz"));
  WavLimits any;
  any.required_rate = 0;
  CHECK(decode_wav(rate, any).ok());

  std::string eight_bit = good;
  poke16(&eight_bit, 34, 8);
  r = decode_wav(eight_bit);
  CHECK_THAT(r.status().message(), Catch::Contains("8-bit"));

  std::string float_wav = good;
  poke16(&float_wav, 20, 3);  // IEEE float
  r = decode_wav(float_wav);
  CHECK_THAT(r.status().message(), Catch::Contains("encoding 3"));

  r = decode_wav(encode_wav({}, 16000));
  CHECK(r.status().code() == Status::Code::kInvalidArgument);
  CHECK_THAT(r.status().message(), Catch::Contains("empty"));

  // Ten minutes of audio is refused as too large (the limit is a minute by default).
  WavLimits limits;
  r = decode_wav(encode_wav(std::vector<std::int16_t>(16000 * 600), 16000), limits);
  CHECK(r.status().code() == Status::Code::kTooLarge);
  CHECK_THAT(r.status().message(), Catch::Contains("600 s"));
}

TEST_CASE("a data chunk whose size overstates the file is read to the end") {
  std::string wav = encode_wav(ramp(100), 16000);
  poke32(&wav, 40, 0xffffffffu);  // a stream written without seeking back
  auto pcm = decode_wav(wav);
  REQUIRE(pcm.ok());
  CHECK(pcm->samples.size() == 100);
}

TEST_CASE("raw files and read_audio_file") {
  hri::test::TempDir dir;
  const auto samples = ramp(320);
  std::string raw;
  for (std::int16_t s : samples) {
    raw.push_back(static_cast<char>(s & 0xff));
    raw.push_back(static_cast<char>((s >> 8) & 0xff));
  }
  {
    std::ofstream(dir.path() + "/a.raw", std::ios::binary) << raw;
    std::ofstream(dir.path() + "/a.wav", std::ios::binary) << encode_wav(samples, 16000);
  }
  auto a = read_audio_file(dir.path() + "/a.raw");
  REQUIRE(a.ok());
  CHECK(a->samples == samples);
  auto b = read_audio_file(dir.path() + "/a.wav");
  REQUIRE(b.ok());
  CHECK(b->samples == samples);
  auto missing = read_audio_file(dir.path() + "/none.wav");
  CHECK(missing.status().code() == Status::Code::kNotFound);
  CHECK(decode_raw(raw, 8000).status().code() == Status::Code::kInvalidArgument);
}
