// RIFF WAVE reading and writing for speech: the recogniser takes 16 kHz mono signed 16-bit PCM,
// the robot's voice is served as WAV. Decoding checks everything a malformed upload can get wrong
// and says which part is wrong; it never reads past the buffer. Pure functions, any thread.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "storage/events/status.h"

namespace hri::speech {

inline constexpr int kRecogniserRate = 16000;  // Hz, what pocketsphinx's en-us model expects

struct Pcm {
  int sample_rate = 0;
  int channels = 0;                   // as stored; samples below are mixed down to mono
  std::vector<std::int16_t> samples;  // mono
  double duration_s() const {
    return sample_rate > 0 ? static_cast<double>(samples.size()) / sample_rate : 0.0;
  }
};

struct WavLimits {
  double max_duration_s = 60;  // longer: TooLarge (a 10-minute upload is refused, not decoded)
  int required_rate = kRecogniserRate;  // 0 = any rate
  bool allow_empty = false;             // no samples: InvalidArgument unless allowed
};

// Decodes a RIFF WAVE file in memory: PCM 16-bit (format 1, or WAVE_FORMAT_EXTENSIBLE with the
// PCM subformat), 1 or 2 channels (2 are averaged). Errors: not RIFF/WAVE, a chunk that runs past
// the end, no fmt or data chunk, another encoding or bit depth, a sample rate other than
// `limits.required_rate`, empty, or longer than `limits.max_duration_s`.
Result<Pcm> decode_wav(std::string_view bytes, const WavLimits& limits = {});

// Raw headerless signed 16-bit little-endian mono at `sample_rate` (pocketsphinx's .raw files).
Result<Pcm> decode_raw(std::string_view bytes, int sample_rate = kRecogniserRate,
                       const WavLimits& limits = {});

// Reads a file: ".raw" (or ".pcm") as raw 16 kHz, anything else as WAV.
Result<Pcm> read_audio_file(const std::string& path, const WavLimits& limits = {});

// A PCM 16-bit mono WAV file of `samples` at `sample_rate`.
std::string encode_wav(const std::vector<std::int16_t>& samples, int sample_rate);

}  // namespace hri::speech
