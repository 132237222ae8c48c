// The live microphone: ALSA capture (16 kHz mono S16_LE, `snd_pcm_*`) on its own thread, cut
// into utterances by the voice-activity segmenter (perception/speech/segmenter.h). Each
// utterance is handed to `on_utterance` as an AudioClip with the world time of its first sample
// (DESIGN "Time": word times are the utterance's start plus the recogniser's offsets).
//
// Time: the first sample of each read is dated now − (frames read + frames still buffered) /
// rate; the stream keeps the sound card's own clock between reads and is re-dated when it drifts
// more than 20 ms from the system clock or after an overrun.
//
// Thread-safety: open() and stop() from one thread (server/'s main); stats() from any thread.
// `on_utterance` runs on the capture thread: keep it short (queue the clip) or the card
// overruns (counted, and the stream re-dated). A device that goes away mid-stream is reopened
// every second; its state and last error are in stats().
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "perception/source.h"
#include "perception/speech/segmenter.h"
#include "storage/events/status.h"

namespace hri {

struct MicOptions {
  std::string device = "default";      // ALSA capture device ("default", "hw:1,0", "plughw:…")
  int period_ms = 20;                  // audio read at a time
  speech::SegmenterOptions segmenter;  // its sample_rate is the capture rate (16 kHz)
};

class AlsaMic {
 public:
  using OnUtterance = std::function<void(AudioClip)>;

  struct Stats {
    std::string device;
    std::string state;            // capturing | lost | stopped
    std::string error;            // the last device error ("" if none)
    std::int64_t samples = 0;     // captured
    std::int64_t utterances = 0;  // handed to on_utterance
    std::int64_t overruns = 0;    // the card's buffer overflowed (audio lost, stream re-dated)
    double noise_floor_dbfs = 0;  // the segmenter's current floor
  };

  // Opens `options.device` for capture and starts the capture thread. Unavailable naming the
  // device and ALSA's reason when it does not exist or refuses 16-bit mono at the segmenter's
  // rate; InvalidArgument for a bad period.
  static Result<std::unique_ptr<AlsaMic>> open(const MicOptions& options, OnUtterance on_utterance);
  ~AlsaMic();  // stop()
  AlsaMic(const AlsaMic&) = delete;
  AlsaMic& operator=(const AlsaMic&) = delete;

  // Stops capture; an utterance in progress is handed over with what was heard. Idempotent.
  void stop();
  Stats stats() const;

  struct Device;  // the ALSA handle (alsa_mic.cpp)

 private:
  AlsaMic(MicOptions options, OnUtterance on_utterance, std::unique_ptr<Device> device);
  void run(std::stop_token st);

  MicOptions options_;
  OnUtterance on_utterance_;
  std::unique_ptr<Device> device_;  // touched by the capture thread only once it runs
  mutable std::mutex mutex_;
  Stats stats_;  // GUARDED_BY(mutex_)
  std::jthread thread_;
};

}  // namespace hri
