// The process's one espeak-ng engine (the robot's voice and the simulator's scripted speech).
// espeak-ng keeps global state (the current voice, rate and synthesis callback), so it is
// initialised once, on first use, and every call below is serialised by one process-wide mutex:
// any thread may call, and calls run one at a time (a synthesis takes a fraction of the speech's
// length).
//
// espeak-ng 1.51 is not bit-reproducible: state carried between calls makes the same text come
// out a few samples different each time (same words, same times to a few ms).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "storage/events/status.h"

namespace hri::speech {

// One word of the text with its place in the audio.
struct EspeakWord {
  std::string word;               // the text's own token (split at white space)
  double start_s = 0, end_s = 0;  // from the start of the audio
};

struct EspeakAudio {
  int sample_rate = 0;                // Hz, espeak-ng's own rate (22050)
  std::vector<std::int16_t> samples;  // mono, as espeak-ng made them (not normalised)
  std::vector<EspeakWord> words;      // from espeak-ng's word events
  double duration_s() const {
    return sample_rate > 0 ? static_cast<double>(samples.size()) / sample_rate : 0.0;
  }
};

struct EspeakVoice {
  std::string name;                    // "English_(America)"
  std::string identifier;              // the voice file, "gmw/en-US"
  std::vector<std::string> languages;  // "en-us", "en"; in espeak-ng's priority order
  std::string gender;                  // male | female | ""
};

inline constexpr int kMinRateWpm = 80;   // espeak-ng's slowest
inline constexpr int kMaxRateWpm = 450;  // and fastest

// Synthesises `text` with voice `voice` (a language such as "en-us", a voice name or file
// identifier, optionally with a variant "+f3") at `rate_wpm` words a minute. Errors:
// Unavailable when espeak-ng cannot start (no data files) or fails; InvalidArgument naming the
// voice when espeak-ng has no such voice. A rate outside kMinRateWpm ..
// kMaxRateWpm passes through (espeak-ng clamps it to its range); empty text gives no samples.
// Word times: espeak-ng's word events give each word's audio position and character position.
// It joins some short words to a neighbour ("on the"), so the text's own words are assigned to
// the event at or before them, and an event shared by several words is split between them in
// proportion to their length plus one. With no word events, `words` is empty.
Result<EspeakAudio> synthesize(const std::string& text, const std::string& voice, int rate_wpm);

// The installed voices (espeak_ListVoices). Unavailable when espeak-ng cannot start.
Result<std::vector<EspeakVoice>> voices();

// True when espeak-ng accepts `voice` for synthesize() (the same check it makes there).
bool has_voice(const std::string& voice);

// espeak-ng's phonemes of `text` in its ASCII mnemonics ("k'Et#@L" for "kettle"), words separated
// by spaces, as `voice` would say them. Unavailable when espeak-ng cannot start; InvalidArgument
// for an unknown voice.
Result<std::string> phonemes(const std::string& text, const std::string& voice);

}  // namespace hri::speech
