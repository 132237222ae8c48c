#include "perception/speech/segmenter.h"

#include <algorithm>
#include <cmath>

namespace hri::speech {
namespace {

int at_least_one(double v) { return std::max(1, static_cast<int>(std::lround(v))); }

}  // namespace

Segmenter::Segmenter(SegmenterOptions options) : options_(options) {
  const double rate = std::max(1, options_.sample_rate);
  frame_len_ = at_least_one(rate * options_.frame_ms / 1000.0);
  const double frame_ms = 1000.0 * frame_len_ / rate;
  start_frames_ = at_least_one(options_.start_ms / frame_ms);
  end_frames_ = at_least_one(options_.end_hangover_ms / frame_ms);
  // The floor's window in ten blocks: its minimum is the smallest block minimum, and the oldest
  // block leaves as a new one completes.
  floor_blocks_ = 10;
  block_frames_ = at_least_one(options_.floor_window_s * 1000.0 / frame_ms / floor_blocks_);
  pre_roll_ = std::llround(rate * std::max(0.0, options_.pre_roll_ms) / 1000.0);
  tail_ = std::llround(rate * std::max(0.0, options_.tail_ms) / 1000.0);
  max_len_ = std::max<std::int64_t>(frame_len_, std::llround(rate * options_.max_utterance_s));
  constexpr double kPi = 3.14159265358979323846;
  if (options_.highpass_hz > 0) hp_alpha_ = 1.0 / (1.0 + 2 * kPi * options_.highpass_hz / rate);
  if (options_.smoothing_ms > 0) smooth_k_ = std::exp(-frame_ms / options_.smoothing_ms);
}

double Segmenter::noise_floor_dbfs() const { return floor_db_; }

std::int64_t Segmenter::time_of(std::int64_t sample) const {
  return anchor_us_ +
         static_cast<std::int64_t>(std::llround(static_cast<double>(sample - anchor_sample_) * 1e6 /
                                                std::max(1, options_.sample_rate)));
}

std::vector<AudioClip> Segmenter::push(const std::int16_t* samples, std::size_t n,
                                       std::int64_t first_sample_us) {
  std::vector<AudioClip> out;
  if (n == 0) return out;
  anchor_sample_ = stats_.samples;
  anchor_us_ = first_sample_us;
  buffer_.insert(buffer_.end(), samples, samples + n);
  stats_.samples += static_cast<std::int64_t>(n);
  while (analysed_ + frame_len_ <= stats_.samples) analyse_frame(&out);
  // Keep what a future utterance may need: the open one, or the pre-roll before a loud run that
  // may yet open one.
  std::int64_t keep = open_ ? utt_start_ : (loud_run_ > 0 ? run_start_ : analysed_) - pre_roll_;
  keep = std::max(keep, buffer_start_);
  buffer_.erase(buffer_.begin(), buffer_.begin() + (keep - buffer_start_));
  buffer_start_ = keep;
  return out;
}

std::vector<AudioClip> Segmenter::flush() {
  std::vector<AudioClip> out;
  if (open_) emit(std::min(stats_.samples, last_loud_end_ + tail_), false, &out);
  open_ = false;
  loud_run_ = 0;
  quiet_run_ = 0;
  return out;
}

void Segmenter::analyse_frame(std::vector<AudioClip>* out) {
  const std::int64_t frame = analysed_;
  const std::int64_t frame_end = frame + frame_len_;
  double energy = 0;
  for (std::int64_t i = frame; i < frame_end; ++i) {
    const double x = buffer_[static_cast<std::size_t>(i - buffer_start_)];
    double v = x;
    if (hp_alpha_ > 0) {
      v = hp_alpha_ * (hp_y_ + x - hp_x_);
      hp_x_ = x;
      hp_y_ = v;
    }
    energy += v * v;
  }
  energy /= frame_len_;
  smoothed_ = smoothed_ < 0 ? energy : smooth_k_ * smoothed_ + (1 - smooth_k_) * energy;
  const double level = smoothed_ > 0 ? 10 * std::log10(smoothed_ / (32768.0 * 32768.0)) : -120.0;

  // The floor from the frames before this one (the first frame has only itself).
  double window_min = block_count_ > 0 ? block_min_ : 1e9;
  for (double m : block_minima_) window_min = std::min(window_min, m);
  if (window_min > 1e8) window_min = level;
  floor_db_ = std::max(options_.min_floor_dbfs, window_min + options_.floor_bias_db);
  block_min_ = block_count_ == 0 ? level : std::min(block_min_, level);
  if (++block_count_ == block_frames_) {
    block_minima_.push_back(block_min_);
    if (block_minima_.size() > floor_blocks_) block_minima_.pop_front();
    block_count_ = 0;
  }

  const bool loud = level > floor_db_ + (open_ ? options_.end_db : options_.start_db);
  if (!open_) {
    if (loud) {
      if (loud_run_ == 0) run_start_ = frame;
      if (++loud_run_ >= start_frames_) {
        open_ = true;
        utt_start_ = std::max(buffer_start_, run_start_ - pre_roll_);
        last_loud_end_ = frame_end;
        quiet_run_ = 0;
      }
    } else {
      loud_run_ = 0;
    }
  } else if (loud) {
    quiet_run_ = 0;
    last_loud_end_ = frame_end;
  } else if (++quiet_run_ >= end_frames_) {
    // A piece begun at a cut that heard nothing loud was the hangover's silence: not speech.
    if (last_loud_end_ > utt_start_) emit(std::min(frame_end, last_loud_end_ + tail_), false, out);
    open_ = false;
    loud_run_ = 0;
  }
  if (open_ && frame_end - utt_start_ >= max_len_) {
    // The next piece starts where this one was cut (loud, or in a pause the hangover spans).
    emit(frame_end, true, out);
    utt_start_ = frame_end;
  }
  analysed_ = frame_end;
}

void Segmenter::emit(std::int64_t end_sample, bool cut, std::vector<AudioClip>* out) {
  AudioClip clip;
  clip.sample_rate = options_.sample_rate;
  clip.start_us = time_of(utt_start_);
  const auto from = buffer_.begin() + (utt_start_ - buffer_start_);
  const auto to = buffer_.begin() + (end_sample - buffer_start_);
  clip.samples.assign(from, to);
  out->push_back(std::move(clip));
  ++stats_.utterances;
  if (cut) ++stats_.cut_at_max;
}

}  // namespace hri::speech
