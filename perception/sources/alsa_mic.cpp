#include "perception/sources/alsa_mic.h"

#include <alsa/asoundlib.h>

#include <chrono>
#include <cstdlib>
#include <vector>

#include "perception/speech/alsa_util.h"
#include "storage/events/event.h"

namespace hri {

struct AlsaMic::Device {
  snd_pcm_t* pcm = nullptr;
  ~Device() {
    if (pcm) snd_pcm_close(pcm);
  }
};

namespace {

constexpr std::int64_t kRedateUs = 20000;  // re-date the stream when it drifts this far

Result<std::unique_ptr<AlsaMic::Device>> open_device(const std::string& name, int rate,
                                                     int period_ms) {
  speech::quiet_alsa_errors();
  auto d = std::make_unique<AlsaMic::Device>();
  int err = snd_pcm_open(&d->pcm, name.c_str(), SND_PCM_STREAM_CAPTURE, 0);
  if (err < 0) {
    d->pcm = nullptr;
    return Status::Unavailable("cannot open ALSA capture device '" + name +
                               "': " + snd_strerror(err));
  }
  // The buffer holds ten periods: a late capture thread loses nothing for that long.
  err = snd_pcm_set_params(d->pcm, SND_PCM_FORMAT_S16_LE, SND_PCM_ACCESS_RW_INTERLEAVED, 1,
                           static_cast<unsigned>(rate), /*soft_resample=*/1,
                           static_cast<unsigned>(period_ms) * 10000u);
  if (err < 0)
    return Status::Unavailable("ALSA capture device '" + name + "' refuses mono 16-bit at " +
                               std::to_string(rate) + " Hz: " + snd_strerror(err));
  return d;
}

}  // namespace

Result<std::unique_ptr<AlsaMic>> AlsaMic::open(const MicOptions& options,
                                               OnUtterance on_utterance) {
  if (options.period_ms < 5 || options.period_ms > 500)
    return Status::InvalidArgument("the microphone's period_ms must be 5..500, got " +
                                   std::to_string(options.period_ms));
  if (options.segmenter.sample_rate <= 0)
    return Status::InvalidArgument("the microphone's sample rate must be positive");
  auto d = open_device(options.device, options.segmenter.sample_rate, options.period_ms);
  if (!d.ok()) return d.status();
  std::unique_ptr<AlsaMic> mic(new AlsaMic(options, std::move(on_utterance), std::move(*d)));
  mic->thread_ = std::jthread([m = mic.get()](std::stop_token st) { m->run(st); });
  return mic;
}

AlsaMic::AlsaMic(MicOptions options, OnUtterance on_utterance, std::unique_ptr<Device> device)
    : options_(std::move(options)),
      on_utterance_(std::move(on_utterance)),
      device_(std::move(device)) {
  stats_.device = options_.device;
  stats_.state = "capturing";
}

AlsaMic::~AlsaMic() { stop(); }

void AlsaMic::stop() {
  if (thread_.joinable()) {
    thread_.request_stop();
    thread_.join();
  }
  std::lock_guard<std::mutex> lock(mutex_);
  stats_.state = "stopped";
}

AlsaMic::Stats AlsaMic::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stats_;
}

void AlsaMic::run(std::stop_token st) {
  const int rate = options_.segmenter.sample_rate;
  speech::Segmenter seg(options_.segmenter);
  std::vector<std::int16_t> buf(static_cast<std::size_t>(rate * options_.period_ms / 1000));
  std::int64_t next_us = 0;  // world time of the next sample by the card's clock (0: undated)
  auto deliver = [this](std::vector<AudioClip> clips) {
    for (AudioClip& c : clips) {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        ++stats_.utterances;
      }
      if (on_utterance_) on_utterance_(std::move(c));
    }
  };
  auto lost = [this, &seg, &deliver, &next_us](const std::string& why) {
    deliver(seg.flush());
    device_.reset();
    next_us = 0;
    std::lock_guard<std::mutex> lock(mutex_);
    stats_.state = "lost";
    stats_.error = why;
  };
  while (!st.stop_requested()) {
    if (!device_) {
      auto d = open_device(options_.device, rate, options_.period_ms);
      if (!d.ok()) {
        {
          std::lock_guard<std::mutex> lock(mutex_);
          stats_.error = d.status().message();
        }
        for (int i = 0; i < 10 && !st.stop_requested(); ++i)
          std::this_thread::sleep_for(std::chrono::milliseconds(100));
        continue;
      }
      device_ = std::move(*d);
      std::lock_guard<std::mutex> lock(mutex_);
      stats_.state = "capturing";
    }
    // Wait at most 100 ms, so a stop request is seen.
    const int ready = snd_pcm_wait(device_->pcm, 100);
    if (ready == 0) continue;
    snd_pcm_sframes_t n = ready < 0 ? ready
                                    : snd_pcm_readi(device_->pcm, buf.data(),
                                                    static_cast<snd_pcm_uframes_t>(buf.size()));
    if (n == -EAGAIN) continue;
    if (n < 0) {
      if (n == -EPIPE) {
        std::lock_guard<std::mutex> lock(mutex_);
        ++stats_.overruns;
      }
      if (snd_pcm_recover(device_->pcm, static_cast<int>(n), /*silent=*/1) < 0) {
        lost(std::string("ALSA capture on '") + options_.device +
             "' failed: " + snd_strerror(static_cast<int>(n)));
      } else {
        next_us = 0;  // audio was lost: the stream is re-dated
      }
      continue;
    }
    if (n == 0) continue;
    snd_pcm_sframes_t delay = 0;
    if (snd_pcm_delay(device_->pcm, &delay) < 0 || delay < 0) delay = 0;
    const std::int64_t measured = now_micros() - (static_cast<std::int64_t>(n) + delay) *
                                                     1'000'000 / static_cast<std::int64_t>(rate);
    if (next_us == 0 || std::llabs(measured - next_us) > kRedateUs) next_us = measured;
    deliver(seg.push(buf.data(), static_cast<std::size_t>(n), next_us));
    next_us += static_cast<std::int64_t>(n) * 1'000'000 / rate;
    std::lock_guard<std::mutex> lock(mutex_);
    stats_.samples += n;
    stats_.noise_floor_dbfs = seg.noise_floor_dbfs();
  }
  deliver(seg.flush());
}

}  // namespace hri
