// The robot's voice (thesis 6.2.5: status reports and questions spoken as synthetic audio): a
// robot.say rendered by espeak-ng (espeak.h) to a WAV file, with a bounded cache so the dashboard
// fetching the same utterance twice does not synthesise it twice, and playback of such audio on
// a local ALSA device (a robot with a speaker).
//
// Thread-safety: a Voice may be used by any number of threads at once (the cache has its own
// mutex; synthesis is serialised by espeak.h). play_on_device() blocks its caller until the
// audio has played or `stop` is requested; call it from a thread that may block.
#pragma once

#include <cstddef>
#include <cstdint>
#include <list>
#include <memory>
#include <mutex>
#include <stop_token>
#include <string>
#include <unordered_map>

#include "perception/speech/wav.h"
#include "storage/events/speech_events.h"
#include "storage/events/status.h"

namespace hri::speech {

struct VoiceOptions {
  std::string voice = "en-us";          // espeak-ng voice of a robot.say whose voice is ""
  int rate_wpm = 160;                   // words a minute of a robot.say whose rate_wpm is 0
  std::size_t cache_bytes = 16u << 20;  // rendered WAVs kept (least recently used dropped)
};

class Voice {
 public:
  struct Stats {
    std::int64_t syntheses = 0;   // renders that ran espeak-ng
    std::int64_t cache_hits = 0;  // renders answered from the cache
    std::size_t cache_bytes = 0;  // bytes held (WAVs and keys)
    std::size_t cache_items = 0;  // entries held
  };

  // Checks the defaults: InvalidArgument naming the option ("voice 'xx' ...", "rate_wpm ...")
  // when espeak-ng has no such voice or the rate is outside kMinRateWpm .. kMaxRateWpm;
  // Unavailable when espeak-ng cannot start.
  static Result<std::unique_ptr<Voice>> create(VoiceOptions options);

  // `say` spoken as a PCM 16-bit mono WAV file at espeak-ng's rate (22050 Hz). Errors:
  // InvalidArgument for empty text ("/text"), an unknown voice (naming it, "/voice") or a rate
  // outside espeak-ng's range ("/rate_wpm"); Unavailable when espeak-ng fails.
  Result<std::string> render(const RobotSay& say);

  const VoiceOptions& options() const { return options_; }
  Stats stats() const;

 private:
  explicit Voice(VoiceOptions options) : options_(std::move(options)) {}
  struct Entry {
    std::string key;
    std::string wav;
  };
  VoiceOptions options_;
  mutable std::mutex mutex_;
  std::list<Entry> lru_;  // GUARDED_BY(mutex_), most recently used first
  std::unordered_map<std::string, std::list<Entry>::iterator> index_;  // GUARDED_BY(mutex_)
  Stats stats_;                                                        // GUARDED_BY(mutex_)
};

// Plays `pcm` (mono 16-bit at its own rate) on the ALSA playback device `device` ("default",
// "hw:1,0", "plughw:CARD=...") from start to end, or until `stop` is requested (the rest is
// dropped). Opens the device for this call only, so a speaker plugged in later is found.
// Unavailable naming the device and ALSA's reason when it cannot be opened or configured;
// IoError when a write fails.
Status play_on_device(const std::string& device, const Pcm& pcm, std::stop_token stop = {});

}  // namespace hri::speech
