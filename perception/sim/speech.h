// Scripted speech for the simulator: espeak-ng synthesis (perception/speech/espeak.h, 22050 Hz)
// resampled to 16 kHz mono, and seeded noise mixed at a stated SNR. espeak-ng keeps global
// state, so synthesis is serialised by a process-wide mutex; any thread may call.
// espeak-ng 1.51 is not bit-reproducible: state carried between calls makes the same text come
// out a few samples different each time (same words, same times to a few ms). The noise is
// seeded; the synthesis is not.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "storage/events/status.h"

namespace hri::sim {

struct SpokenWord {
  std::string word;
  double start_s = 0, end_s = 0;  // from the start of the clip
};

struct Speech {
  std::vector<std::int16_t> samples;  // 16 kHz mono, the clean synthesis (peak-normalised)
  std::vector<SpokenWord> words;      // from espeak-ng's word events (README "speech")
  double duration_s = 0;
};

inline constexpr int kSpeechRate = 16000;  // Hz

// Synthesises `text` with espeak-ng voice `voice` at `rate_wpm`. Unavailable when espeak-ng
// cannot start (no data files) or the voice does not exist.
Result<Speech> synthesize_speech(const std::string& text, const std::string& voice, int rate_wpm);

// Clean speech plus white or pink ("pink") Gaussian noise at `snr_db`, seeded. Returns the mix;
// `actual_snr_db` receives 10·log10(Σ clean² / Σ (mix − clean)²) after rounding and clipping.
std::vector<std::int16_t> mix_noise(const std::vector<std::int16_t>& clean, double snr_db,
                                    const std::string& noise, std::uint64_t seed,
                                    double* actual_snr_db);

// Word timings estimated from the text alone (fast_speech mode): the estimated duration split
// over the words in proportion to their length plus one.
std::vector<SpokenWord> estimate_words(const std::string& text, double duration_s);

}  // namespace hri::sim
