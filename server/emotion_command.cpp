#include "server/emotion_command.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <map>
#include <set>

#include "perception/emotion/classifier.h"
#include "perception/emotion/dataset.h"

namespace hri {

int emotion_command(const std::vector<std::string>& args) {
  const char* usage =
      "usage: hri emotion train --data DIR --out MODEL [--seed N] [--exclude STEM]...\n";
  if (args.empty() || args[0] != "train") {
    std::fputs(usage, stderr);
    return 2;
  }
  std::map<std::string, std::string> v;
  std::set<std::string> exclude;  // clips left out (a demo plays one the model never saw)
  for (std::size_t i = 1; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--exclude" && i + 1 < args.size()) {
      exclude.insert(args[++i]);
    } else if ((a == "--data" || a == "--out" || a == "--seed") && i + 1 < args.size()) {
      v[a] = args[++i];
    } else {
      std::fprintf(stderr, "hri emotion train: unknown or incomplete option '%s'\n%s", a.c_str(),
                   usage);
      return 2;
    }
  }
  for (const char* need : {"--data", "--out"}) {
    if (!v.count(need)) {
      std::fprintf(stderr, "hri emotion train: %s is required\n%s", need, usage);
      return 2;
    }
  }
  emotion::TrainOptions o;
  o.variants = emotion::default_variants();
  if (v.count("--seed")) {
    try {
      o.seed = std::stoull(v["--seed"]);
    } catch (const std::exception&) {
      std::fprintf(stderr, "hri emotion train: --seed needs a number\n");
      return 2;
    }
  }
  const auto t0 = std::chrono::steady_clock::now();
  auto set = emotion::load_clips(v["--data"]);
  if (!set.ok()) {
    std::fprintf(stderr, "hri emotion train: %s\n", set.status().to_string().c_str());
    return 1;
  }
  for (const std::string& stem : exclude) {
    auto it = std::find_if(set->clips.begin(), set->clips.end(),
                           [&](const emotion::Clip& c) { return c.stem == stem; });
    if (it == set->clips.end()) {
      std::fprintf(stderr, "hri emotion train: --exclude %s: no such clip in %s\n", stem.c_str(),
                   v["--data"].c_str());
      return 2;
    }
    set->clips.erase(it);
  }
  std::vector<emotion::Sample> samples;
  std::vector<std::string> contents;
  for (std::size_t c = 0; c < set->clips.size(); ++c)
    for (auto& s : emotion::clip_samples(set->clips[c], static_cast<int>(c), &contents))
      samples.push_back(std::move(s));
  emotion::TrainReport rep;
  auto model = emotion::Classifier::train(samples, emotion::emotion_classes(), o, &rep);
  if (!model.ok()) {
    std::fprintf(stderr, "hri emotion train: %s\n", model.status().to_string().c_str());
    return 1;
  }
  if (Status s = model->save(v["--out"]); !s.ok()) {
    std::fprintf(stderr, "hri emotion train: %s\n", s.to_string().c_str());
    return 1;
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf(
      "emotion model %s: %zu clips (%zu excluded), %zu frames, variant %s, C=%.3f sigma=%.3f "
      "cv_error=%.3f (%d folds, %d evaluations), %.1f s\n",
      v["--out"].c_str(), set->clips.size(), exclude.size(), samples.size(), rep.variant.c_str(),
      rep.c, rep.sigma, rep.cv_error, rep.folds, rep.evaluations, secs);
  return 0;
}

}  // namespace hri
