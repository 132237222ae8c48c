#include "perception/speech/voice.h"

#include <alsa/asoundlib.h>

#include <algorithm>
#include <cctype>

#include "perception/speech/alsa_util.h"
#include "perception/speech/espeak.h"

namespace hri::speech {
namespace {

Status check_rate(int rate_wpm, const std::string& field) {
  if (rate_wpm < kMinRateWpm || rate_wpm > kMaxRateWpm)
    return Status::InvalidArgument(
        "rate_wpm " + std::to_string(rate_wpm) + " is outside espeak-ng's range " +
            std::to_string(kMinRateWpm) + ".." + std::to_string(kMaxRateWpm),
        field);
  return Status::Ok();
}

// Closes the PCM however play_on_device() leaves.
struct PcmCloser {
  snd_pcm_t* pcm = nullptr;
  ~PcmCloser() {
    if (pcm) snd_pcm_close(pcm);
  }
};

}  // namespace

Result<std::unique_ptr<Voice>> Voice::create(VoiceOptions options) {
  if (Status s = check_rate(options.rate_wpm, "/rate_wpm"); !s.ok()) return s;
  auto list = voices();
  if (!list.ok()) return list.status();
  if (!has_voice(options.voice))
    return Status::InvalidArgument(
        "voice '" + options.voice + "' is not an espeak-ng voice (see `espeak-ng --voices`)",
        "/voice");
  return std::unique_ptr<Voice>(new Voice(std::move(options)));
}

Result<std::string> Voice::render(const RobotSay& say) {
  const bool blank = std::all_of(say.text.begin(), say.text.end(),
                                 [](unsigned char c) { return std::isspace(c) != 0; });
  if (blank) return Status::InvalidArgument("robot.say has no text to speak", "/text");
  const std::string voice = say.voice.empty() ? options_.voice : say.voice;
  const int rate = say.rate_wpm == 0 ? options_.rate_wpm : say.rate_wpm;
  if (Status s = check_rate(rate, "/rate_wpm"); !s.ok()) return s;
  // Text, voice and rate, separated by bytes that cannot occur in a voice name or a number.
  std::string key = voice + '\x1f' + std::to_string(rate) + '\x1f' + say.text;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (auto it = index_.find(key); it != index_.end()) {
      lru_.splice(lru_.begin(), lru_, it->second);
      ++stats_.cache_hits;
      return it->second->wav;
    }
  }
  auto audio = synthesize(say.text, voice, rate);
  if (!audio.ok()) return audio.status();
  std::string wav = encode_wav(audio->samples, audio->sample_rate);
  std::lock_guard<std::mutex> lock(mutex_);
  ++stats_.syntheses;
  const std::size_t bytes = key.size() + wav.size();
  // Another thread may have rendered the same sentence meanwhile: keep one copy.
  if (index_.count(key) == 0 && bytes <= options_.cache_bytes) {
    lru_.push_front({key, wav});
    index_.emplace(std::move(key), lru_.begin());
    stats_.cache_bytes += bytes;
    while (stats_.cache_bytes > options_.cache_bytes) {
      const Entry& last = lru_.back();
      stats_.cache_bytes -= last.key.size() + last.wav.size();
      index_.erase(last.key);
      lru_.pop_back();
    }
    stats_.cache_items = lru_.size();
  }
  return wav;
}

Voice::Stats Voice::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stats_;
}

Status play_on_device(const std::string& device, const Pcm& pcm, std::stop_token stop) {
  if (pcm.sample_rate <= 0) return Status::InvalidArgument("audio to play has no sample rate");
  quiet_alsa_errors();
  PcmCloser h;
  int err = snd_pcm_open(&h.pcm, device.c_str(), SND_PCM_STREAM_PLAYBACK, 0);
  if (err < 0) {
    h.pcm = nullptr;
    return Status::Unavailable("cannot open ALSA playback device '" + device +
                               "': " + snd_strerror(err));
  }
  err = snd_pcm_set_params(h.pcm, SND_PCM_FORMAT_S16_LE, SND_PCM_ACCESS_RW_INTERLEAVED, 1,
                           static_cast<unsigned>(pcm.sample_rate), /*soft_resample=*/1,
                           /*latency_us=*/200000);
  if (err < 0)
    return Status::Unavailable("ALSA playback device '" + device + "' refuses mono 16-bit at " +
                               std::to_string(pcm.sample_rate) + " Hz: " + snd_strerror(err));
  // 50 ms chunks, so a stop request is seen quickly.
  const std::size_t chunk = static_cast<std::size_t>(std::max(1, pcm.sample_rate / 20));
  std::size_t at = 0;
  while (at < pcm.samples.size()) {
    if (stop.stop_requested()) {
      snd_pcm_drop(h.pcm);
      return Status::Ok();
    }
    const std::size_t n = std::min(chunk, pcm.samples.size() - at);
    const snd_pcm_sframes_t w =
        snd_pcm_writei(h.pcm, pcm.samples.data() + at, static_cast<snd_pcm_uframes_t>(n));
    if (w < 0) {
      // An underrun (the thread was late) is recovered and the chunk written again.
      if (snd_pcm_recover(h.pcm, static_cast<int>(w), /*silent=*/1) < 0)
        return Status::IoError("ALSA playback on '" + device +
                               "' failed: " + snd_strerror(static_cast<int>(w)));
      continue;
    }
    at += static_cast<std::size_t>(w);
  }
  snd_pcm_drain(h.pcm);
  return Status::Ok();
}

}  // namespace hri::speech
