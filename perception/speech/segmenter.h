// Energy voice-activity segmentation: a continuous 16-bit mono stream (the live microphone) cut
// into utterances for the recogniser.
//
// The stream is high-passed at `highpass_hz` (first order: hum and the low rumble of room noise
// carry no speech) and analysed in frames of `frame_ms`; a frame's level is its mean square,
// smoothed over frames with time constant `smoothing_ms`, in dBFS (so noise levels scatter
// over ~2 dB, not the ~14 dB of raw 10 ms frames of pink noise). The noise
// floor is the lowest frame level over the last `floor_window_s` (minimum statistics, so it
// follows noise that rises or falls, and speech, which has pauses between words, does not pull
// it up), plus `floor_bias_db`, never below `min_floor_dbfs`. A frame is loud when its level is
// `start_db` over the floor (while no utterance is open) or `end_db` over it (while one is).
// An utterance opens after `start_ms` of consecutive loud frames (start hangover: a click does
// not open one) and starts `pre_roll_ms` before the first of them (the soft onset); it closes
// after `end_hangover_ms` of quiet frames and keeps `tail_ms` of audio after its last loud
// frame. An utterance that reaches `max_utterance_s` is cut there and the next piece starts at
// once (it is emitted only if something loud follows before the hangover ends).
//
// Pure and deterministic: the same samples give the same utterances however they are split into
// push() calls. Not thread-safe: one thread (the capture thread) owns a Segmenter.
#pragma once

#include <cstdint>
#include <deque>
#include <vector>

#include "perception/source.h"

namespace hri::speech {

struct SegmenterOptions {
  int sample_rate = 16000;       // Hz of the stream
  double frame_ms = 10;          // analysis frame
  double highpass_hz = 150;      // first-order high-pass before the level (0: none)
  double smoothing_ms = 30;      // time constant of the level's smoothing (0: none)
  double start_db = 10;          // dB over the noise floor that opens an utterance
  double end_db = 6;             // dB over the floor that keeps it open (hysteresis)
  double start_ms = 60;          // consecutive loud audio needed to open one
  double end_hangover_ms = 500;  // quiet audio that closes one
  double tail_ms = 150;          // audio kept after the last loud frame
  double pre_roll_ms = 250;      // audio kept before the first loud frame
  double max_utterance_s = 15;   // longer speech is cut into pieces this long
  double floor_window_s = 3;     // the noise floor's memory
  double floor_bias_db = 2;      // the window's minimum lies this much under the mean noise
  double min_floor_dbfs = -70;   // digital silence is not a floor of -inf
};

class Segmenter {
 public:
  struct Stats {
    std::int64_t samples = 0;     // pushed so far
    std::int64_t utterances = 0;  // emitted
    std::int64_t cut_at_max = 0;  // of them, cut at max_utterance_s
  };

  explicit Segmenter(SegmenterOptions options = {});

  // Feeds `n` samples; `first_sample_us` is the world time of samples[0] (µs since the epoch).
  // Times of earlier samples (the pre-roll) follow from the newest push's time and the sample
  // rate. Returns the utterances that closed, in order; each AudioClip has start_us = the world
  // time of its first sample and sample_rate = options.sample_rate.
  std::vector<AudioClip> push(const std::int16_t* samples, std::size_t n,
                              std::int64_t first_sample_us);
  // The end of the stream: an open utterance closes with what was heard so far.
  std::vector<AudioClip> flush();

  bool in_utterance() const { return open_; }
  double noise_floor_dbfs() const;  // as used for the last frame
  const Stats& stats() const { return stats_; }
  const SegmenterOptions& options() const { return options_; }

 private:
  void analyse_frame(std::vector<AudioClip>* out);
  void emit(std::int64_t end_sample, bool cut, std::vector<AudioClip>* out);
  std::int64_t time_of(std::int64_t sample) const;

  SegmenterOptions options_;
  int frame_len_ = 160;                                 // samples a frame
  int start_frames_ = 6;                                // loud frames that open an utterance
  int end_frames_ = 50;                                 // quiet frames that close one
  int block_frames_ = 30;                               // frames in one block of the floor's window
  std::size_t floor_blocks_ = 10;                       // blocks in the window
  std::int64_t pre_roll_ = 0, tail_ = 0, max_len_ = 0;  // samples

  std::deque<std::int16_t> buffer_;  // samples from buffer_start_ on (pre-roll + utterance)
  std::int64_t buffer_start_ = 0;    // stream index of buffer_[0]
  std::int64_t analysed_ = 0;        // stream index of the next frame to analyse
  std::int64_t anchor_sample_ = 0;   // stream index of the newest push's first sample
  std::int64_t anchor_us_ = 0;       // and its world time

  std::deque<double> block_minima_;  // completed blocks, oldest first
  double block_min_ = 1e9;           // the block being filled
  int block_count_ = 0;
  double floor_db_ = -1e9;
  double hp_alpha_ = 0;         // high-pass coefficient (0: off)
  double hp_x_ = 0, hp_y_ = 0;  // its last input and output
  double smooth_k_ = 0;         // the smoothing's weight of the previous level
  double smoothed_ = -1;        // smoothed mean square (-1: none yet)

  bool open_ = false;
  int loud_run_ = 0;                // consecutive loud frames
  int quiet_run_ = 0;               // consecutive quiet frames while open
  std::int64_t run_start_ = 0;      // stream index of the first frame of the loud run
  std::int64_t utt_start_ = 0;      // stream index of the open utterance's first sample
  std::int64_t last_loud_end_ = 0;  // stream index after the last loud frame
  Stats stats_;
};

}  // namespace hri::speech
