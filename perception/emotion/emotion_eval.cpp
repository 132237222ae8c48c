#include "perception/emotion/emotion_eval.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <sstream>

#include "perception/emotion/classifier.h"
#include "perception/emotion/dataset.h"

namespace hri {
namespace {

using namespace emotion;

std::string fmt(double v, int digits = 3) {
  char b[32];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

struct Tally {
  std::vector<std::vector<int>> confusion;  // [label][decided]
  int clips = 0, right = 0, frames = 0, frames_right = 0;
  explicit Tally(int n) : confusion(n, std::vector<int>(n, 0)) {}
};

// Predicts the clips of `test` (indices into set.clips) with `model` and adds them to `t`.
void score(const Classifier& model, const std::vector<std::vector<Sample>>& per_clip,
           const std::vector<int>& test, Tally* t, nlohmann::json* clips_json, const ClipSet& set) {
  const int n = static_cast<int>(emotion_classes().size());
  for (int c : test) {
    std::vector<int> decisions;
    for (const Sample& s : per_clip[c]) {
      const int d = model.predict(s.x);
      decisions.push_back(d);
      t->frames_right += d == s.label;
      ++t->frames;
    }
    const int decided = vote(decisions, n);
    const int label = set.clips[c].label;
    if (decided >= 0) ++t->confusion[label][decided];
    ++t->clips;
    t->right += decided == label;
    clips_json->push_back({{"clip", set.clips[c].stem},
                           {"label", emotion_classes()[label]},
                           {"decided", decided >= 0 ? emotion_classes()[decided] : ""},
                           {"frames", decisions.size()}});
  }
}

std::string confusion_table(const Tally& t) {
  const auto& cls = emotion_classes();
  std::ostringstream o;
  o << "Confusion per clip (rows: labelled, columns: decided by the system)\n";
  o << "  labelled   ";
  for (const auto& c : cls) o << " " << c << std::string(12 - c.size(), ' ');
  o << "\n";
  for (std::size_t r = 0; r < cls.size(); ++r) {
    int row = 0;
    for (int v : t.confusion[r]) row += v;
    o << "  " << cls[r] << std::string(11 - cls[r].size(), ' ');
    for (int v : t.confusion[r]) {
      const std::string cell =
          std::to_string(v) + " (" + std::to_string(row ? (100 * v + row / 2) / row : 0) + "%)";
      o << " " << cell << std::string(cell.size() < 12 ? 12 - cell.size() : 1, ' ');
    }
    o << "\n";
  }
  return o.str();
}

}  // namespace

Result<EvalOutcome> eval_emotion(const EvalArgs& args) {
  if (!args.data)
    return Status::InvalidArgument(
        "emotion needs --data DIR (../shared/data/bandai-namco-motion-emotion)");
  auto data = load_clips(*args.data);
  if (!data.ok()) return data.status();
  const auto t0 = std::chrono::steady_clock::now();
  const int n = static_cast<int>(emotion_classes().size());
  TrainOptions topt;
  topt.seed = args.seed;
  topt.variants = default_variants();
  std::vector<std::string> contents;
  std::vector<std::vector<Sample>> per_clip;
  const SamplingOptions so;
  for (std::size_t c = 0; c < data->clips.size(); ++c)
    per_clip.push_back(clip_samples(data->clips[c], static_cast<int>(c), &contents, so));
  Tally tally(n);
  EvalOutcome out;
  nlohmann::json clips_json = nlohmann::json::array(), folds_json = nlohmann::json::array();
  std::ostringstream rep;
  std::string mode;
  if (args.train) {
    mode = "trained on --train, reported on --data";
    auto train = load_clips(*args.train);
    if (!train.ok()) return train.status();
    std::vector<Sample> samples;
    std::vector<std::string> tcontents;
    for (std::size_t c = 0; c < train->clips.size(); ++c)
      for (auto& s : clip_samples(train->clips[c], static_cast<int>(c), &tcontents))
        samples.push_back(std::move(s));
    TrainReport tr;
    auto model = Classifier::train(samples, emotion_classes(), topt, &tr);
    if (!model.ok()) return model.status();
    std::vector<int> all(data->clips.size());
    for (std::size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
    score(*model, per_clip, all, &tally, &clips_json, *data);
    rep << "Training: " << train->clips.size() << " clips, " << samples.size()
        << " frames; C=" << fmt(tr.c) << " sigma=" << fmt(tr.sigma)
        << " cv_error=" << fmt(tr.cv_error) << " variant=" << tr.variant << " (" << tr.evaluations
        << " evaluations)\n";
    folds_json.push_back(
        {{"C", tr.c}, {"sigma", tr.sigma}, {"cv_error", tr.cv_error}, {"variant", tr.variant}});
  } else {
    mode = "nested cross-validation: 5 outer folds by motion content";
    std::vector<int> clip_groups;
    for (const auto& pc : per_clip) clip_groups.push_back(pc.empty() ? -1 : pc[0].group);
    const std::vector<int> outer = group_folds(clip_groups, 5, args.seed);
    const int k = *std::max_element(outer.begin(), outer.end()) + 1;
    rep << "Outer fold  test contents                              C        sigma   inner "
           "cv_error  clips right  variant\n";
    for (int f = 0; f < k; ++f) {
      std::vector<Sample> samples;
      std::vector<int> test;
      std::string names;
      std::vector<std::string> seen;
      for (std::size_t c = 0; c < per_clip.size(); ++c) {
        if (outer[c] == f) {
          test.push_back(static_cast<int>(c));
          if (std::find(seen.begin(), seen.end(), data->clips[c].content) == seen.end()) {
            seen.push_back(data->clips[c].content);
            names += (names.empty() ? "" : " ") + data->clips[c].content;
          }
        } else {
          samples.insert(samples.end(), per_clip[c].begin(), per_clip[c].end());
        }
      }
      TrainReport tr;
      auto model = Classifier::train(samples, emotion_classes(), topt, &tr);
      if (!model.ok()) return model.status().with_context("outer fold " + std::to_string(f));
      const int before = tally.right;
      score(*model, per_clip, test, &tally, &clips_json, *data);
      char line[320];
      std::snprintf(line, sizeof line, "  %d         %-40s %8.3f %8.3f %8.3f        %d/%-9zu %s\n",
                    f, names.c_str(), tr.c, tr.sigma, tr.cv_error, tally.right - before,
                    test.size(), tr.variant.c_str());
      rep << line;
      folds_json.push_back({{"fold", f},
                            {"contents", names},
                            {"C", tr.c},
                            {"sigma", tr.sigma},
                            {"cv_error", tr.cv_error},
                            {"variant", tr.variant},
                            {"variant_errors", tr.variant_errors},
                            {"right", tally.right - before},
                            {"clips", test.size()}});
    }
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  rep << "\n" << confusion_table(tally);
  rep << "Mode: " << mode << "; a clip is decided by the majority vote of its frames\n";
  rep << "Data: " << data->clips.size() << " clips (" << data->skipped
      << " of other styles skipped), " << tally.frames << " expressive frames; " << fmt(secs, 1)
      << " s\n";
  const double acc = tally.clips ? static_cast<double>(tally.right) / tally.clips : 0;
  const double facc = tally.frames ? static_cast<double>(tally.frames_right) / tally.frames : 0;
  double inner = 0;
  for (const auto& f : folds_json) inner += f.at("cv_error").get<double>() / folds_json.size();
  out.report = rep.str();
  std::string classes;
  for (const auto& c : emotion_classes()) classes += (classes.empty() ? "" : ",") + c;
  out.metrics = {{"accuracy", fmt(acc)},
                 {"clips", std::to_string(tally.right) + "/" + std::to_string(tally.clips)},
                 {"frame_accuracy", fmt(facc)},
                 {"inner_cv_error", fmt(inner)},
                 {"classes", classes},
                 {"mode", args.train ? "train" : "nested_cv"}};
  out.details = {{"confusion", tally.confusion},
                 {"classes", emotion_classes()},
                 {"clips", clips_json},
                 {"folds", folds_json},
                 {"seconds", secs}};
  return out;
}

}  // namespace hri
