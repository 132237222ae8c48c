// bench_speech: real-time factor of the pocketsphinx recogniser (perception/speech/recognizer.h),
// one thread, the decoder loaded once (its load time printed once).
//
// Clips: every Speech Commands clip (../shared/data/speech-commands-v0.01-mini, 1 s each; skipped
// loudly when absent) and pocketsphinx-testdata's goforward.raw, cards/*.wav and librivox/*.wav
// (2-14 s). RTF = decode time / audio duration per clip (a decode is the word search plus the
// phone loop of the confidence); medians per mode and clip set:
//   domain   the bundled vocabulary's command grammar (Vocabulary::grammar_jsgf)
//   word     one word of the bundled vocabulary (RecognitionMode::kWord)
//   general  en-us.lm.bin
// Goal: domain RTF <= 0.2. Flags: --quick (every 6th Speech Commands clip).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "perception/speech/recognizer.h"
#include "perception/speech/wav.h"
#include "tests/bench/bench_stats.h"

namespace {

namespace fs = std::filesystem;
using hri::bench::Clock;

using hri::bench::median;

}  // namespace

int main(int argc, char** argv) {
  int every = 1;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--quick")) {
      every = 6;
    } else {
      std::printf("usage: bench_speech [--quick]\n");
      return std::strcmp(argv[i], "--help") ? 2 : 0;
    }
  }
  auto vocab = hri::speech::Vocabulary::builtin();
  if (!vocab.ok()) {
    std::fprintf(stderr, "bench_speech: %s\n", vocab.status().to_string().c_str());
    return 1;
  }
  auto rec = hri::speech::Recognizer::open({}, *vocab);
  if (!rec.ok()) {
    std::fprintf(stderr, "bench_speech: %s\n", rec.status().to_string().c_str());
    return 1;
  }
  std::printf(
      "decoder load (acoustic model, dictionary, phone loop, general LM, grammar): "
      "%.2f s\n",
      (*rec)->load_seconds());

  struct Set {
    std::string name;
    std::vector<std::string> paths;
  };
  std::vector<Set> sets(2);
  sets[0].name = "speech-commands (1 s)";
  sets[1].name = "pocketsphinx-testdata (2-14 s)";
  const std::string commands = HRI_SOURCE_DIR "/../shared/data/speech-commands-v0.01-mini";
  std::error_code ec;
  if (fs::is_directory(commands, ec)) {
    for (const auto& d : fs::recursive_directory_iterator(commands, ec))
      if (d.path().extension() == ".wav") sets[0].paths.push_back(d.path().string());
    std::sort(sets[0].paths.begin(), sets[0].paths.end());
    std::vector<std::string> kept;
    for (size_t i = 0; i < sets[0].paths.size(); i += every) kept.push_back(sets[0].paths[i]);
    sets[0].paths = kept;
  } else {
    std::printf("SKIPPED speech-commands: %s not found\n", commands.c_str());
  }
  const std::string td = "/usr/share/pocketsphinx/test/data";
  if (fs::is_regular_file(td + "/goforward.raw", ec))
    sets[1].paths.push_back(td + "/goforward.raw");
  for (const char* sub : {"/cards", "/librivox"})
    if (fs::is_directory(td + sub, ec))
      for (const auto& f : fs::directory_iterator(td + sub, ec))
        if (f.path().extension() == ".wav") sets[1].paths.push_back(f.path().string());
  std::sort(sets[1].paths.begin(), sets[1].paths.end());
  if (sets[1].paths.empty()) std::printf("SKIPPED pocketsphinx-testdata: %s empty\n", td.c_str());

  std::printf("%-32s %-8s %6s %10s %10s %10s\n", "clips", "mode", "n", "median_rtf", "max_rtf",
              "audio_s");
  double domain_rtf = -1;
  for (const auto& set : sets) {
    if (set.paths.empty()) continue;
    for (auto mode : {hri::speech::RecognitionMode::kDomain, hri::speech::RecognitionMode::kWord,
                      hri::speech::RecognitionMode::kGeneral}) {
      std::vector<double> rtf;
      double audio = 0;
      for (const auto& p : set.paths) {
        auto pcm = hri::speech::read_audio_file(p);
        if (!pcm.ok()) continue;
        const auto t0 = Clock::now();
        auto r = (*rec)->recognise(pcm->samples, mode);
        const double s = std::chrono::duration<double>(Clock::now() - t0).count();
        if (!r.ok()) continue;
        rtf.push_back(s / pcm->duration_s());
        audio += pcm->duration_s();
      }
      const double med = median(rtf);
      if (mode == hri::speech::RecognitionMode::kDomain && &set == &sets[0]) domain_rtf = med;
      std::printf("%-32s %-8s %6zu %10.3f %10.3f %10.1f\n", set.name.c_str(),
                  hri::speech::mode_name(mode), rtf.size(), med,
                  rtf.empty() ? 0.0 : *std::max_element(rtf.begin(), rtf.end()), audio);
    }
  }
  if (domain_rtf >= 0) {
    std::printf("goal: domain median RTF on speech-commands <= 0.2: %s (%.3f)\n",
                domain_rtf <= 0.2 ? "met" : "NOT met", domain_rtf);
    std::printf("bench_speech: domain_rtf=%.3f goal_rtf=0.2 %s\n", domain_rtf,
                domain_rtf <= 0.2 ? "met" : "missed");
  }
  return 0;
}
