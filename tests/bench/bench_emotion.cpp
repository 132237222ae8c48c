// bench_emotion: the body-posture emotion classifier (perception/emotion/classifier.h) on the
// shared Bandai Namco clips. (1) Classifying one frame (frame_features + standardise + LDA + SVM)
// against a baseline in the same run that only computes the features. (2) Training with the
// Nelder-Mead search (Classifier::train as `hri emotion train` runs it: the 4 default variants,
// each 5 starts x 40 evaluations x 3 folds) against one fit of the chosen variant at its C and
// sigma (Classifier::fit) in the same run. Goals: <= 0.5 ms a frame, <= 60 s a
// training.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <vector>

#include "perception/emotion/classifier.h"
#include "perception/emotion/dataset.h"
#include "tests/bench/bench_stats.h"

using namespace hri;
using namespace hri::emotion;
using hri::bench::median;

int main() {
  const std::string dir = HRI_SOURCE_DIR "/../shared/data/bandai-namco-motion-emotion";
  if (!std::filesystem::exists(dir)) {
    std::printf("bench_emotion: skipped, %s is absent\n", dir.c_str());
    return 0;
  }
  auto set = load_clips(dir);
  if (!set.ok()) {
    std::fprintf(stderr, "bench_emotion: %s\n", set.status().to_string().c_str());
    return 1;
  }
  std::vector<Sample> samples;
  std::vector<std::string> contents;
  for (std::size_t c = 0; c < set->clips.size(); ++c)
    for (auto& s : clip_samples(set->clips[c], static_cast<int>(c), &contents))
      samples.push_back(std::move(s));
  using Clock = std::chrono::steady_clock;
  std::vector<double> train_s, fit_s;
  std::optional<Classifier> model;
  TrainOptions options;
  options.variants = default_variants();
  for (int rep = 0; rep < 3; ++rep) {
    TrainReport tr;
    const auto t0 = Clock::now();
    auto m = Classifier::train(samples, emotion_classes(), options, &tr);
    const auto t1 = Clock::now();
    TrainOptions chosen;
    for (const auto& v : options.variants)
      if (v.name == tr.variant) chosen.variants = {v};
    auto f = Classifier::fit(samples, emotion_classes(), tr.c, tr.sigma, chosen);
    const auto t2 = Clock::now();
    if (!m.ok() || !f.ok()) return 1;
    train_s.push_back(std::chrono::duration<double>(t1 - t0).count());
    fit_s.push_back(std::chrono::duration<double>(t2 - t1).count());
    model = *m;
  }
  std::printf(
      "bench_emotion: task=train clips=%zu frames=%zu train_s=%.2f baseline_fit_s=%.3f "
      "ratio=%.1f\n",
      set->clips.size(), samples.size(), median(train_s), median(fit_s),
      median(train_s) / median(fit_s));
  // Frames of every clip, each classified with its +-0.5 s window.
  std::vector<double> classify_us, features_us;
  double sink = 0;
  for (int rep = 0; rep < 5; ++rep) {
    int n = 0;
    const auto t0 = Clock::now();
    for (const auto& clip : set->clips)
      for (std::size_t f = 0; f < clip.frames.size(); f += 3, ++n)
        sink += model->predict(frame_features(clip.frames, static_cast<int>(f), clip.dt_s, 15));
    const auto t1 = Clock::now();
    for (const auto& clip : set->clips)
      for (std::size_t f = 0; f < clip.frames.size(); f += 3)
        sink += frame_features(clip.frames, static_cast<int>(f), clip.dt_s, 15)[0];
    const auto t2 = Clock::now();
    classify_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count() / n);
    features_us.push_back(std::chrono::duration<double, std::micro>(t2 - t1).count() / n);
  }
  std::printf(
      "bench_emotion: task=classify ms_per_frame=%.4f baseline_features_ms=%.4f ratio=%.2f "
      "(sink %g)\n",
      median(classify_us) / 1000, median(features_us) / 1000,
      median(classify_us) / median(features_us), sink != 0 ? 1.0 : 0.0);
  return 0;
}
