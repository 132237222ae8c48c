// `sim:SCENARIO`: the simulated RGB-D scene as a FrameSource. Frames are rendered on the calling
// thread inside next(); one thread (the perception thread that pulls frames) calls every method,
// as FrameSource requires. Deterministic: the same scenario and SourceOptions::seed give
// byte-identical colour and depth (and identical truth when the scenario sets start_time_us).
//
// Frame i has time_us = start + i·10⁶/30, where start is the scenario's start_time_us or the
// wall clock at open. With options.realtime next() paces frames at 30 per second from open;
// otherwise it renders as fast as asked. After duration_s it answers kNotFound, unless
// options.loop (then the script restarts, frame indices and times keep counting).
// Each frame carries Frame::truth_json (format in perception/sim/README.md).
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "perception/sim/render.h"
#include "perception/sim/scenario.h"
#include "perception/sim/script.h"
#include "perception/sim/speech.h"
#include "perception/source.h"

namespace hri::sim {

inline constexpr double kFrameRate = 30.0;

class SimSource final : public FrameSource {
 public:
  // `spec_name` is what name() reports (e.g. "sim:demo").
  SimSource(Scenario scenario, const SourceOptions& options, std::string spec_name);
  ~SimSource() override;

  std::string name() const override { return name_; }
  Mode mode() const override { return Mode::kSimulated; }
  Result<FramePtr> next(std::chrono::milliseconds timeout) override;
  // Clips of utterances that have ended by the last frame's time (the whole utterance is heard
  // before it is handed over), in time order; at the end of the scenario, all the rest.
  std::vector<AudioClip> take_audio() override;
  // `robot.say` events (payload.text) answer armed wait_for entries; other events are ignored.
  void observe(const Event& event) override;
  bool paced() const override { return options_.realtime; }

  const Scenario& scenario() const { return scenario_; }
  // The clean synthesis (before the noise) of the utterance whose clip starts at `start_us`;
  // empty with fast_speech or when unknown. Kept for a minute after the clip is handed over.
  std::vector<std::int16_t> clean_speech(std::int64_t start_us) const;
  std::int64_t frame_count() const { return frames_per_loop_; }

 private:
  struct Utterance {
    int entry = -1, person = 0;
    std::int64_t start_us = 0, end_us = 0;
    std::vector<SpokenWord> words;
    std::string error;  // synthesis failure, reported in the truth
    AudioClip clip;
    std::vector<std::int16_t> clean;
    bool delivered = false;
  };

  void restart();
  void start_utterance(const UtteranceStart& u);
  std::string truth(std::int64_t index, std::int64_t time_us, double t_s,
                    const std::vector<int>& pixels);
  std::int64_t time_of(std::int64_t index) const;

  Scenario scenario_;
  SourceOptions options_;
  std::string name_;
  Renderer renderer_;
  std::unique_ptr<ScriptPlayer> player_;
  std::int64_t start_us_ = 0;
  std::chrono::steady_clock::time_point opened_;
  std::int64_t index_ = 0;       // next frame's index
  std::int64_t loop_start_ = 0;  // index of the current loop's first frame
  std::int64_t loop_ = 0;
  std::int64_t frames_per_loop_ = 0;
  std::int64_t last_time_us_ = 0;  // time of the last frame returned
  bool ended_ = false;
  std::vector<Utterance> utterances_;
  struct Heard {
    std::string text;
    int matched;
  };
  std::vector<Heard> heard_;  // robot utterances observed since the last frame
};

// Opens `sim:SCENARIO` (a bundled name or a path) as a SimSource.
Result<std::unique_ptr<SimSource>> open_sim(const std::string& scenario,
                                            const SourceOptions& options);

}  // namespace hri::sim
