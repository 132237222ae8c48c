#include "server/eval.h"

#include <algorithm>
#include <cstdio>
#include <iostream>
#include <stdexcept>
#include <string>

#include "fusion/selection.h"
#include "fusion/word_map.h"
#include "fusion/world.h"
#include "perception/emotion/emotion_eval.h"
#include "perception/hands/gestures_eval.h"
#include "perception/hands/hands_eval.h"
#include "perception/hands/motion_eval.h"
#include "perception/hands/posture_eval.h"
#include "perception/identity/identity_eval.h"
#include "perception/pointing/pointing_eval.h"
#include "perception/presence_eval.h"
#include "perception/speech/speech_eval.h"
#include "perception/vision/vision_eval.h"
#include "server/eval_report.h"
#include "server/multimodal_eval.h"
#include "server/speech_training.h"
#include "storage/events/pointing_events.h"

namespace hri {
namespace {

// hri eval speech with fusion's word maps plugged into the sentence trials: learned on the
// training voices (then the generic table), applied to the held-out voices.
Result<EvalOutcome> eval_speech_mapped(const EvalArgs& args) {
  auto vocabulary = speech::Vocabulary::builtin();
  if (!vocabulary.ok()) return vocabulary.status();
  LearnedWordMapper mapper(vocabulary_keywords(*vocabulary), {}, &builtin_generic_word_map());
  speech::WordMapper wm{[&](const auto& pairs) { mapper.train(pairs); },
                        [&](const auto& heard) { return mapper.apply(heard); }};
  auto out = speech::eval_speech_with(args, &wm);
  if (out.ok()) out->details["word_map"] = mapper.learning().to_json();
  return out;
}

// hri eval pointing. The 5.6 column is fusion's selection (fusion/selection.h): pointing_prs
// with the person's preferences (5.4) learned, as the robot would, from their earlier gestures
// whose object a confirmation settled; a person's first gestures use the generic Table 5-4.
// It uses fusion's own SelectionParams, so the figure is what the server would select. (A helper
// measured that scales fitted on seed 1, 12°/8.5°, the methods' errors here, select 83/90 on
// seed 2; they are not the server's defaults, which follow the thesis's Table 5-2: 12°/20°.)
std::optional<std::string> select_by_fusion(const std::vector<PointingVector>& gesture,
                                            const PointingEvalScene& scene) {
  WorldState world;
  for (const auto& o : scene.objects) {
    Event e;
    e.type = kObjectRegistered;
    e.payload = o;
    world.apply(e);
  }
  PointingProfiles prefs;
  for (const auto& [vectors, object] : scene.confirmed) {
    for (const auto& lp : learn_from_confirmation(vectors, world, scene.person, object)) {
      Event e;
      e.type = kProfilePointing;
      e.user_id = scene.user;
      e.payload = lp;
      prefs.apply(e);
    }
  }
  const SelectionResult sel =
      pointing_prs(gesture, world, scene.person, prefs.counts_for(scene.user));
  if (sel.top.empty() || sel.top.front().prs <= 0) return std::nullopt;
  return sel.top.front().object_id;
}

Result<EvalOutcome> eval_pointing_task(const EvalArgs& args) {
  return eval_pointing(args, select_by_fusion, "fusion pointing_prs (5.6) with learned 5.4");
}

}  // namespace

const std::vector<EvalTask>& eval_tasks() {
  // Each recogniser's issue adds its task here: {name, description, data format, function}.
  static const std::vector<EvalTask> tasks = {
      {"skin", "skin colour model (Lab a-b histograms): precision and recall of the decision",
       "skin-segmentation (skin_nonskin.csv)", eval_skin},
      {"faces", "face detection, raw cascade vs skin+depth refined: one face per frame",
       "ntu-kinect-hand-gestures (Image/, Depth/)", eval_faces},
      {"presence",
       "face tracking and person presence on simulated sequences against their ground truth",
       "a folder of hri-scenario/1 files (default: every bundled scenario)", eval_presence},
      {"hands", "two-hand particle-filter tracking on simulated sequences against their truth",
       "a folder of hri-scenario/1 files (default: bundled hands_* and gestures)", eval_hands},
      {"gestures",
       "motion gestures and postures end to end (face, presence, hands stage) on simulated "
       "sequences against their truth",
       "a folder of hri-scenario/1 files (default: bundled gestures, hands_short_sleeves)",
       eval_gestures},
      {"motion", "FSM motion gestures (4.3): recall and false positives on real skeletons",
       "msr-action3d-skeleton or utkinect-action3d-joints", eval_motion},
      {"postures", "static hand postures by chamfer matching (thesis 4.4): confusion, accuracy",
       "ntu-kinect-hand-gestures (Image/, Depth/) or sign-language-digits (0..9/)", eval_postures},
      {"pointing",
       "pointing vectors (eye/face-hand line, forearm by PCA + RANSAC) on the simulated 5.5 "
       "protocol: correct / false selections, missed detections, angular error",
       "a folder of hri-scenario/1 files with point_at actions (default: generated, --seed)",
       eval_pointing_task},
      {"speech", "pocketsphinx words with phone-loop confidence; espeak-ng command sentences",
       "speech-commands-v0.01-mini (<word>/<file>.wav), or 'sentences'", eval_speech_mapped},
      {"identity",
       "face identification (Tan-Triggs, LBP, a whitened space learned from large galleries) with "
       "open-set rejection and the height cue",
       "orl-faces (<person>/<image>)", eval_identity},
      {"multimodal",
       "first-cycle command understanding in the three conditions of thesis 6.3 (default: "
       "rendered frames into perception, espeak-ng speech into pocketsphinx; --fast: "
       "event-level error injection)",
       "a folder of hri-multimodal-trials/1 files (default: tests/data/multimodal)",
       eval_multimodal},
      {"emotion",
       "body-posture emotion (thesis 7): LDA + RBF-SVM tuned by Nelder-Mead, per-clip vote",
       "bandai-namco-motion-emotion (data/*.bvh + *.json, cfg/)", eval_emotion},
  };
  return tasks;
}

std::string eval_summary_line(const std::string& task,
                              const std::vector<std::pair<std::string, std::string>>& metrics) {
  std::string line = task + ":";
  for (const auto& [k, v] : metrics) {
    line += " " + k + "=";
    line += v.find(' ') == std::string::npos ? v : "\"" + v + "\"";
  }
  return line;
}

static void usage(std::FILE* f) {
  std::fprintf(
      f,
      "usage: hri eval TASK [--train DIR] [--data DIR] [--train-subjects LIST] [--data-subjects "
      "LIST]\n"
      "                     [--json] [--seed N] [--fast] [--every K] [--limit N] [--snr DB]\n"
      "                     [--fit-snr] [--no-postures]\n"
      "       hri eval list\n"
      "       hri eval all --out DIR [--fast] [--only a,b] [--bench-dir DIR] [--seed N]\n"
      "--train is where templates, definitions or models are fitted; without it the task uses\n"
      "its documented seeded split of --data. --train-subjects / --data-subjects "
      "(comma-separated,\n"
      "e.g. P1,P2) keep only those subjects of a dataset with subject ids.\n"
      "--every, --limit, --snr, --fit-snr and --no-postures are multimodal's "
      "(server/README.md).\n"
      "The last line is `TASK: key=value ...`.\n");
}

int run_eval_command(const std::vector<std::string>& args) {
  if (args.empty() || args[0] == "--help" || args[0] == "-h") {
    usage(args.empty() ? stderr : stdout);
    return args.empty() ? 2 : 0;
  }
  if (args[0] == "all") return run_eval_all({args.begin() + 1, args.end()});
  const auto& tasks = eval_tasks();
  if (args[0] == "list") {
    if (tasks.empty()) std::printf("no evaluation tasks are registered in this build yet\n");
    for (const auto& t : tasks)
      std::printf("%-14s %s (data: %s)\n", t.name.c_str(), t.description.c_str(),
                  t.data_format.c_str());
    return 0;
  }
  EvalArgs a;
  a.task = args[0];
  for (size_t i = 1; i < args.size(); ++i) {
    const std::string& f = args[i];
    auto value = [&](const char* name) -> std::optional<std::string> {
      if (i + 1 >= args.size()) {
        std::fprintf(stderr, "hri eval: %s needs a value\n", name);
        return std::nullopt;
      }
      return args[++i];
    };
    if (f == "--json") {
      a.json = true;
    } else if (f == "--fast") {
      a.fast = true;
    } else if (f == "--fit-snr") {
      a.fit = true;
    } else if (f == "--no-postures") {
      a.no_postures = true;
    } else if (f == "--every" || f == "--limit") {
      auto v = value(f.c_str());
      if (!v) return 2;
      int n = -1;
      try {
        n = std::stoi(*v);
      } catch (const std::exception&) {
      }
      if (n < (f == "--every" ? 1 : 0) || std::to_string(n) != *v) {
        std::fprintf(stderr, "hri eval: %s takes a whole number%s, not '%s'\n", f.c_str(),
                     f == "--every" ? " >= 1" : "", v->c_str());
        return 2;
      }
      (f == "--every" ? a.every : a.limit) = n;
    } else if (f == "--snr") {
      auto v = value("--snr");
      if (!v) return 2;
      try {
        size_t used = 0;
        a.snr_db = std::stod(*v, &used);
        if (used != v->size()) throw std::invalid_argument(*v);
      } catch (const std::exception&) {
        std::fprintf(stderr, "hri eval: --snr takes a number of dB, not '%s'\n", v->c_str());
        return 2;
      }
    } else if (f == "--train") {
      if (!(a.train = value("--train"))) return 2;
    } else if (f == "--data") {
      if (!(a.data = value("--data"))) return 2;
    } else if (f == "--train-subjects" || f == "--data-subjects") {
      auto v = value(f.c_str());
      if (!v) return 2;
      auto& list = f == "--train-subjects" ? a.train_subjects : a.data_subjects;
      std::size_t start = 0;
      while (start <= v->size()) {
        const std::size_t comma = std::min(v->find(',', start), v->size());
        if (comma > start) list.push_back(v->substr(start, comma - start));
        start = comma + 1;
      }
      if (list.empty()) {
        std::fprintf(stderr, "hri eval: %s needs a list such as P1,P2\n", f.c_str());
        return 2;
      }
    } else if (f == "--seed") {
      auto v = value("--seed");
      if (!v) return 2;
      try {
        a.seed = std::stoull(*v);
      } catch (const std::exception&) {
        std::fprintf(stderr, "hri eval: --seed takes a whole number, not '%s'\n", v->c_str());
        return 2;
      }
    } else {
      std::fprintf(stderr, "hri eval: unknown option '%s'\n", f.c_str());
      usage(stderr);
      return 2;
    }
  }
  const EvalTask* task = nullptr;
  for (const auto& t : tasks)
    if (t.name == a.task) task = &t;
  if (!task) {
    std::string names;
    for (const auto& t : tasks) names += (names.empty() ? "" : ", ") + t.name;
    std::fprintf(stderr, "hri eval: unknown task '%s'; tasks in this build: %s\n", a.task.c_str(),
                 names.empty() ? "(none yet)" : names.c_str());
    return 2;
  }
  auto r = task->run(a);
  if (!r.ok()) {
    std::fprintf(stderr, "hri eval %s: %s\n", a.task.c_str(), r.status().to_string().c_str());
    return 1;
  }
  if (a.json) {
    nlohmann::json m = nlohmann::json::object();
    for (const auto& [k, v] : r->metrics) m[k] = v;
    std::cout << nlohmann::json{{"task", a.task}, {"metrics", m}, {"details", r->details}}.dump(2)
              << "\n";
  } else {
    std::cout << r->report;
    if (!r->report.empty() && r->report.back() != '\n') std::cout << "\n";
  }
  std::cout << eval_summary_line(a.task, r->metrics) << std::endl;
  return 0;
}

}  // namespace hri
