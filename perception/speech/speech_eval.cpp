#include "perception/speech/speech_eval.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <random>
#include <set>
#include <sstream>

#include "perception/sim/speech.h"
#include "perception/speech/recognizer.h"
#include "perception/speech/wav.h"

namespace hri::speech {
namespace {

namespace fs = std::filesystem;

constexpr const char* kDefaultCommands = "../shared/data/speech-commands-v0.01-mini";
constexpr const char* kTestData = "/usr/share/pocketsphinx/test/data";
const std::vector<std::string> kCommandWords = {
    "left", "right", "stop", "go",    "up",   "down", "yes", "no",    "on",    "off",
    "zero", "one",   "two",  "three", "four", "five", "six", "seven", "eight", "nine"};
const std::vector<std::string> kVoices = {"en", "en-us", "en-gb-scotland", "en+f3", "en+m7"};
const std::set<std::string> kMapperTrainVoices = {"en", "en-us", "en+f3"};
const std::vector<int> kRates = {140, 175, 210};
const std::vector<double> kSnrs = {20, 10, 5};

std::string fmt(const char* f, ...) {
  char buf[512];
  va_list ap;
  va_start(ap, f);
  std::vsnprintf(buf, sizeof buf, f, ap);
  va_end(ap);
  return buf;
}

std::string ratio(int n, int m) {
  return fmt("%.3f", m ? static_cast<double>(n) / m : 0.0) + fmt(" (%d/%d)", n, m);
}

// All hypothesised words of a recognition (accepted and rejected), in time order.
std::vector<RecognisedWord> hypothesis(const Recognition& r) {
  std::vector<RecognisedWord> all = r.words;
  all.insert(all.end(), r.rejected.begin(), r.rejected.end());
  std::stable_sort(all.begin(), all.end(),
                   [](const auto& a, const auto& b) { return a.start_s < b.start_s; });
  return all;
}

std::vector<std::string> accepted(const std::vector<RecognisedWord>& hyp,
                                  const ConfidenceModel* model) {
  std::vector<std::string> out;
  for (const auto& w : hyp)
    if (!model || model->confidence(w.llr_per_frame, w.acoustic_per_frame) >= model->threshold)
      out.push_back(w.text);
  return out;
}

std::vector<std::string> split_words(const std::string& text) {
  std::istringstream in(text);
  std::vector<std::string> out;
  std::string w;
  while (in >> w) out.push_back(w);
  return out;
}

// ---- commands part --------------------------------------------------------------------------

struct Clip {
  std::string label, speaker, path;
  std::vector<RecognisedWord> hyp;  // every hypothesised word
};

Result<std::vector<Clip>> list_clips(const std::string& root) {
  std::error_code ec;
  if (!fs::is_directory(root, ec))
    return Status::NotFound("speech commands folder '" + root + "' not found");
  std::vector<Clip> clips;
  for (const auto& d : fs::directory_iterator(root, ec)) {
    if (!d.is_directory()) continue;
    const std::string label = d.path().filename().string();
    if (label.empty() || label[0] == '_') continue;  // _background_noise_
    for (const auto& f : fs::directory_iterator(d.path(), ec)) {
      if (f.path().extension() != ".wav") continue;
      const std::string name = f.path().filename().string();
      const auto cut = name.find("_nohash_");
      clips.push_back(
          {label, cut == std::string::npos ? name : name.substr(0, cut), f.path().string(), {}});
    }
  }
  if (clips.empty())
    return Status::NotFound("no <word>/<file>.wav clips in '" + root +
                            "' (Speech Commands layout)");
  std::sort(clips.begin(), clips.end(),
            [](const Clip& a, const Clip& b) { return a.path < b.path; });
  return clips;
}

bool in_vocabulary(const std::string& w) {
  return std::find(kCommandWords.begin(), kCommandWords.end(), w) != kCommandWords.end();
}

Status decode_clips(Recognizer& rec, RecognitionMode mode, std::vector<Clip>* clips,
                    std::string* skipped) {
  for (auto& c : *clips) {
    auto pcm = read_audio_file(c.path);
    if (!pcm.ok()) {
      *skipped += "  skipped " + c.path + ": " + pcm.status().to_string() + "\n";
      continue;
    }
    auto r = rec.recognise(pcm->samples, mode);
    if (!r.ok()) {
      *skipped += "  skipped " + c.path + ": " + r.status().to_string() + "\n";
      continue;
    }
    c.hyp = hypothesis(*r);
  }
  return Status::Ok();
}

struct CommandScore {
  int keywords = 0, in_vocab = 0, rejected = 0, oov = 0;
  std::map<std::string, std::map<std::string, int>> confusion;  // label → outcome → count
  double keyword_rate() const { return in_vocab ? static_cast<double>(keywords) / in_vocab : 0; }
  double rejected_rate() const { return oov ? static_cast<double>(rejected) / oov : 0; }
};

CommandScore score_clips(const std::vector<const Clip*>& clips, const ConfidenceModel* model) {
  CommandScore s;
  for (const Clip* c : clips) {
    const auto acc = accepted(c->hyp, model);
    std::string outcome = acc.empty() ? "(nothing)" : acc.size() == 1 ? acc[0] : "(several)";
    if (in_vocabulary(c->label)) {
      ++s.in_vocab;
      s.keywords += acc.size() == 1 && acc[0] == c->label;
    } else {
      ++s.oov;
      s.rejected += acc.empty();
      if (!acc.empty()) outcome = "(accepted)";
    }
    ++s.confusion[c->label][outcome];
  }
  return s;
}

// Logistic regression of y (0/1) on x = (llr, acoustic, 1), by Newton's method with a small
// ridge; deterministic. The model's threshold is left at its default.
ConfidenceModel newton_logistic(const std::vector<std::array<double, 3>>& x,
                                const std::vector<double>& y) {
  double th[3] = {0, 0, 0};
  for (int it = 0; it < 30 && !x.empty(); ++it) {
    double g[3] = {0, 0, 0}, h[3][3] = {{1e-3, 0, 0}, {0, 1e-3, 0}, {0, 0, 1e-3}};
    for (size_t i = 0; i < x.size(); ++i) {
      const double z = th[0] * x[i][0] + th[1] * x[i][1] + th[2] * x[i][2];
      const double p = 1 / (1 + std::exp(-std::clamp(z, -30.0, 30.0)));
      for (int a = 0; a < 3; ++a) {
        g[a] += (p - y[i]) * x[i][a];
        for (int b = 0; b < 3; ++b) h[a][b] += p * (1 - p) * x[i][a] * x[i][b];
      }
    }
    for (int a = 0; a < 3; ++a) g[a] += 1e-3 * th[a];
    // Solve h · d = g (3x3, Gaussian elimination with partial pivoting).
    double m[3][4];
    for (int a = 0; a < 3; ++a) {
      for (int b = 0; b < 3; ++b) m[a][b] = h[a][b];
      m[a][3] = g[a];
    }
    for (int col = 0; col < 3; ++col) {
      int piv = col;
      for (int r = col + 1; r < 3; ++r)
        if (std::abs(m[r][col]) > std::abs(m[piv][col])) piv = r;
      std::swap(m[col], m[piv]);
      for (int r = 0; r < 3; ++r) {
        if (r == col || m[col][col] == 0) continue;
        const double f = m[r][col] / m[col][col];
        for (int k = col; k < 4; ++k) m[r][k] -= f * m[col][k];
      }
    }
    for (int a = 0; a < 3; ++a)
      if (m[a][a] != 0) th[a] -= m[a][3] / m[a][a];
  }
  ConfidenceModel cm;
  cm.llr_weight = th[0];
  cm.acoustic_weight = th[1];
  cm.offset = th[2];
  return cm;
}

// `cm` with the threshold in 0.05..0.95 (steps of 0.01) that scores best, the first on ties.
ConfidenceModel best_threshold(ConfidenceModel cm,
                               const std::function<double(const ConfidenceModel&)>& score) {
  double best = -1;
  ConfidenceModel c = cm;
  for (int k = 5; k <= 95; ++k) {
    c.threshold = k / 100.0;
    const double v = score(c);
    if (v > best) best = v, cm.threshold = c.threshold;
  }
  return cm;
}

// Logistic regression of "this hypothesised word is the clip's word" on (llr, acoustic), with
// the threshold that best meets both goals on the same clips.
ConfidenceModel fit_logistic(const std::vector<const Clip*>& clips) {
  std::vector<std::array<double, 3>> x;
  std::vector<double> y;
  for (const Clip* c : clips) {
    bool seen = false;
    for (const auto& w : c->hyp) {
      const bool right = !seen && w.text == c->label;
      seen = seen || right;
      x.push_back({w.llr_per_frame, w.acoustic_per_frame, 1.0});
      y.push_back(right ? 1.0 : 0.0);
    }
  }
  return best_threshold(newton_logistic(x, y), [&](const ConfidenceModel& c) {
    const auto s = score_clips(clips, &c);
    return std::min(s.keyword_rate() / 0.85, s.rejected_rate() / 0.60) +
           0.01 * (s.keyword_rate() + s.rejected_rate());
  });
}

std::string confusion_table(const CommandScore& s) {
  std::string out = fmt("  %-8s %5s  %s\n", "word", "right", "outcomes (accepted words → count)");
  for (const auto& [label, outcomes] : s.confusion) {
    int n = 0, right = 0;
    std::string list;
    for (const auto& [o, k] : outcomes) {
      n += k;
      if (o == label || (!in_vocabulary(label) && o == "(nothing)")) right += k;
      list += fmt(" %s:%d", o.c_str(), k);
    }
    out += fmt("  %-8s %2d/%-2d %s%s\n", label.c_str(), right, n, list.c_str(),
               in_vocabulary(label) ? "" : "   [oov]");
  }
  return out;
}

struct CommandsResult {
  bool ran = false;
  CommandScore scored, baseline;            // word mode (one word per clip)
  CommandScore loop_scored, loop_baseline;  // domain mode (the word loop), for comparison
  ConfidenceModel model, loop_model;
  std::string split;
};

Result<CommandsResult> run_commands(Recognizer& rec, const EvalArgs& args,
                                    const std::string& data_dir, std::string* report,
                                    nlohmann::json* details) {
  CommandsResult res;
  auto data = list_clips(data_dir);
  if (!data.ok()) return data.status();
  std::string skipped, loop_skipped;
  // Every clip in word mode (what is scored) and in domain mode (the word loop, the issue's
  // plain-grammar baseline, scored the same way for comparison).
  std::vector<Clip> loop_data = *data;
  decode_clips(rec, RecognitionMode::kWord, &*data, &skipped);
  decode_clips(rec, RecognitionMode::kDomain, &loop_data, &loop_skipped);
  std::vector<Clip> train_clips, loop_train;
  std::vector<const Clip*> fit, report_on, loop_fit, loop_report_on;
  if (args.train) {
    auto t = list_clips(*args.train);
    if (!t.ok()) return t.status();
    train_clips = std::move(*t);
    loop_train = train_clips;
    decode_clips(rec, RecognitionMode::kWord, &train_clips, &skipped);
    decode_clips(rec, RecognitionMode::kDomain, &loop_train, &loop_skipped);
    for (const auto& c : train_clips) fit.push_back(&c);
    for (const auto& c : loop_train) loop_fit.push_back(&c);
    for (const auto& c : *data) report_on.push_back(&c);
    for (const auto& c : loop_data) loop_report_on.push_back(&c);
    res.split = "fitted on --train " + *args.train + ", reported on all of " + data_dir;
  } else {
    std::vector<std::string> speakers;
    for (const auto& c : *data) speakers.push_back(c.speaker);
    std::sort(speakers.begin(), speakers.end());
    speakers.erase(std::unique(speakers.begin(), speakers.end()), speakers.end());
    std::mt19937_64 rng(args.seed);
    for (size_t i = speakers.size(); i > 1; --i) std::swap(speakers[i - 1], speakers[rng() % i]);
    const std::set<std::string> fit_speakers(speakers.begin(),
                                             speakers.begin() + speakers.size() / 2);
    for (const auto& c : *data) (fit_speakers.count(c.speaker) ? fit : report_on).push_back(&c);
    for (const auto& c : loop_data)
      (fit_speakers.count(c.speaker) ? loop_fit : loop_report_on).push_back(&c);
    res.split =
        fmt("seeded speaker split (seed %llu): fitted on %zu clips of %zu speakers, "
            "reported on %zu clips of the other %zu speakers",
            static_cast<unsigned long long>(args.seed), fit.size(), fit_speakers.size(),
            report_on.size(), speakers.size() - fit_speakers.size());
  }
  res.model = fit_logistic(fit);
  res.scored = score_clips(report_on, &res.model);
  res.baseline = score_clips(report_on, nullptr);
  const CommandScore fit_scored = score_clips(fit, &res.model);
  res.loop_model = fit_logistic(loop_fit);
  res.loop_scored = score_clips(loop_report_on, &res.loop_model);
  res.loop_baseline = score_clips(loop_report_on, nullptr);
  res.ran = true;
  if (!loop_skipped.empty()) skipped += "  in domain mode:\n" + loop_skipped;
  *report += "== Speech Commands: " + data_dir + "\n" + res.split + "\n" + skipped;
  *report +=
      fmt("word mode (one word per clip), confidence = logistic(%.3f·llr + %.3f·acoustic + %.3f), "
          "threshold %.2f\n",
          res.model.llr_weight, res.model.acoustic_weight, res.model.offset, res.model.threshold);
  *report += "  fit part:      keywords " + ratio(fit_scored.keywords, fit_scored.in_vocab) +
             "  oov_rejected " + ratio(fit_scored.rejected, fit_scored.oov) + "\n";
  *report += "  reported part: keywords " + ratio(res.scored.keywords, res.scored.in_vocab) +
             "  oov_rejected " + ratio(res.scored.rejected, res.scored.oov) + "\n";
  *report += "  baseline (one-word grammar, every word accepted), same clips: keywords " +
             ratio(res.baseline.keywords, res.baseline.in_vocab) + "  oov_rejected " +
             ratio(res.baseline.rejected, res.baseline.oov) + "\n";
  *report += fmt("domain mode (word loop) for comparison, confidence fitted the same way "
                 "(logistic(%.3f·llr + %.3f·acoustic + %.3f), threshold %.2f):\n",
                 res.loop_model.llr_weight, res.loop_model.acoustic_weight, res.loop_model.offset,
                 res.loop_model.threshold) +
             "  reported part: keywords " +
             ratio(res.loop_scored.keywords, res.loop_scored.in_vocab) + "  oov_rejected " +
             ratio(res.loop_scored.rejected, res.loop_scored.oov) + "\n" +
             "  baseline (plain loop grammar, every word accepted): keywords " +
             ratio(res.loop_baseline.keywords, res.loop_baseline.in_vocab) + "  oov_rejected " +
             ratio(res.loop_baseline.rejected, res.loop_baseline.oov) + "\n";
  *report += "per word, reported part, with the confidence:\n" + confusion_table(res.scored);
  *report += "per word, reported part, baseline:\n" + confusion_table(res.baseline);
  nlohmann::json clips = nlohmann::json::array();
  for (const Clip* c : report_on) {
    nlohmann::json words = nlohmann::json::array();
    for (const auto& w : c->hyp)
      words.push_back(
          {{"text", w.text},
           {"start_s", w.start_s},
           {"end_s", w.end_s},
           {"llr", w.llr_per_frame},
           {"acoustic", w.acoustic_per_frame},
           {"confidence", res.model.confidence(w.llr_per_frame, w.acoustic_per_frame)}});
    clips.push_back({{"path", c->path}, {"label", c->label}, {"words", words}});
  }
  (*details)["commands"] = {{"split", res.split},
                            {"model",
                             {{"llr_weight", res.model.llr_weight},
                              {"acoustic_weight", res.model.acoustic_weight},
                              {"offset", res.model.offset},
                              {"threshold", res.model.threshold}}},
                            {"keywords", res.scored.keyword_rate()},
                            {"oov_rejected", res.scored.rejected_rate()},
                            {"baseline_keywords", res.baseline.keyword_rate()},
                            {"baseline_oov_rejected", res.baseline.rejected_rate()},
                            {"loop_keywords", res.loop_scored.keyword_rate()},
                            {"loop_oov_rejected", res.loop_scored.rejected_rate()},
                            {"loop_baseline_keywords", res.loop_baseline.keyword_rate()},
                            {"confusion", res.scored.confusion},  // reported part: label → outcome
                            {"clips", clips}};
  return res;
}

// ---- testdata part --------------------------------------------------------------------------

struct TestRecording {
  std::string path, transcript;
};

// "<s> ten of clubs </s> (001)" lines → (id, words).
std::map<std::string, std::string> read_transcription(const std::string& path) {
  std::map<std::string, std::string> out;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    const auto open = line.rfind('('), close = line.rfind(')');
    if (open == std::string::npos || close == std::string::npos || close < open) continue;
    std::string words;
    for (const auto& w : split_words(line.substr(0, open)))
      if (w != "<s>" && w != "</s>") words += (words.empty() ? "" : " ") + w;
    out[line.substr(open + 1, close - open - 1)] = words;
  }
  return out;
}

std::vector<TestRecording> test_recordings() {
  std::vector<TestRecording> out;
  const std::string root = kTestData;
  std::error_code ec;
  if (fs::is_regular_file(root + "/goforward.raw", ec))
    out.push_back({root + "/goforward.raw", "go forward ten meters"});
  for (const char* set : {"cards/cards.transcription", "librivox/transcription"})
    for (const auto& [id, words] : read_transcription(root + "/" + set)) {
      const std::string wav = (fs::path(root + "/" + set).parent_path() / (id + ".wav")).string();
      if (fs::is_regular_file(wav, ec)) out.push_back({wav, words});
    }
  return out;
}

// ---- sentences part -------------------------------------------------------------------------

struct Trial {
  std::string prompt, voice;
  int rate_wpm = 0;
  double snr_db = 0, actual_snr_db = 0;
  std::vector<std::string> prompt_words, keywords;
  std::vector<RecognisedWord> heard;      // accepted
  std::vector<RecognisedWord> hyp;        // accepted and rejected, in time order
  std::vector<std::string> hypothesised;  // their texts
};

// Which of `got` line up with a word of `want` in a longest common subsequence.
std::vector<bool> lcs_matched(const std::vector<std::string>& want,
                              const std::vector<std::string>& got) {
  std::vector<std::vector<int>> l(want.size() + 1, std::vector<int>(got.size() + 1, 0));
  for (size_t i = 1; i <= want.size(); ++i)
    for (size_t j = 1; j <= got.size(); ++j)
      l[i][j] =
          want[i - 1] == got[j - 1] ? l[i - 1][j - 1] + 1 : std::max(l[i - 1][j], l[i][j - 1]);
  std::vector<bool> out(got.size(), false);
  for (size_t i = want.size(), j = got.size(); i > 0 && j > 0;) {
    if (want[i - 1] == got[j - 1]) {
      out[j - 1] = true;
      --i, --j;
    } else if (l[i - 1][j] >= l[i][j - 1]) {
      --i;
    } else {
      --j;
    }
  }
  return out;
}

// The domain search's confidence fitted on sentence trials (a hypothesised word is right when it
// lines up with a prompt word), its threshold the one with the best F1 of the accepted words
// against the prompts, both on `fit` alone.
ConfidenceModel fit_sentence_confidence(const std::vector<const Trial*>& fit) {
  std::vector<std::array<double, 3>> x;
  std::vector<double> y;
  for (const Trial* t : fit) {
    const auto right = lcs_matched(t->prompt_words, t->hypothesised);
    for (size_t i = 0; i < t->hyp.size(); ++i) {
      x.push_back({t->hyp[i].llr_per_frame, t->hyp[i].acoustic_per_frame, 1.0});
      y.push_back(right[i] ? 1.0 : 0.0);
    }
  }
  return best_threshold(newton_logistic(x, y), [&](const ConfidenceModel& c) {
    int matched = 0, accepted = 0, wanted = 0;
    for (const Trial* t : fit) {
      std::vector<std::string> got;
      for (const auto& w : t->hyp)
        if (c.confidence(w.llr_per_frame, w.acoustic_per_frame) >= c.threshold)
          got.push_back(w.text);
      matched += aligned_matches(t->prompt_words, got);
      accepted += static_cast<int>(got.size());
      wanted += static_cast<int>(t->prompt_words.size());
    }
    return accepted + wanted ? 2.0 * matched / (accepted + wanted) : 0.0;
  });
}

}  // namespace

const std::vector<std::string>& default_sentences() {
  static const std::vector<std::string> s = {"bring me that cup",
                                             "pick up the red cup",
                                             "turn left",
                                             "turn right",
                                             "go to the kitchen",
                                             "put down the box",
                                             "stop",
                                             "yes",
                                             "no",
                                             "move the blue box to the table",
                                             "give me the green bottle",
                                             "pick up that book",
                                             "go to the bedroom",
                                             "put down the ball here",
                                             "bring the plate to the table",
                                             "turn around",
                                             "go forward",
                                             "go back",
                                             "pick up cup number one",
                                             "put down the mug there",
                                             "move this chair to the door",
                                             "bring me the yellow ball",
                                             "pick up the white bowl",
                                             "go to the living room",
                                             "follow me",
                                             "wait here",
                                             "open the door",
                                             "take the orange apple",
                                             "find my phone",
                                             "bring me the remote please",
                                             "give me box number two",
                                             "stop now"};
  return s;
}

int aligned_matches(const std::vector<std::string>& want, const std::vector<std::string>& got) {
  std::vector<std::vector<int>> l(want.size() + 1, std::vector<int>(got.size() + 1, 0));
  for (size_t i = 1; i <= want.size(); ++i)
    for (size_t j = 1; j <= got.size(); ++j)
      l[i][j] =
          want[i - 1] == got[j - 1] ? l[i - 1][j - 1] + 1 : std::max(l[i - 1][j], l[i][j - 1]);
  return l[want.size()][got.size()];
}

int word_errors(const std::vector<std::string>& ref, const std::vector<std::string>& hyp) {
  std::vector<std::vector<int>> d(ref.size() + 1, std::vector<int>(hyp.size() + 1, 0));
  for (size_t i = 0; i <= ref.size(); ++i) d[i][0] = static_cast<int>(i);
  for (size_t j = 0; j <= hyp.size(); ++j) d[0][j] = static_cast<int>(j);
  for (size_t i = 1; i <= ref.size(); ++i)
    for (size_t j = 1; j <= hyp.size(); ++j)
      d[i][j] = std::min(
          {d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + (ref[i - 1] == hyp[j - 1] ? 0 : 1)});
  return d[ref.size()][hyp.size()];
}

// ---- names part -----------------------------------------------------------------------------

// Names that are not in the bundled list: what the name search does with a stranger's name.
const std::vector<std::string> kUnlistedNames = {
    "zoe",   "igor",  "priya", "kwame",  "yuki",   "fatima",  "lars",     "mehmet",
    "aisha", "bjorn", "tariq", "ingrid", "rafael", "hiroshi", "svetlana", "ngozi"};
const std::vector<std::string> kNameFrames = {"my name is %s", "i am %s", "%s", "call me %s"};

struct NamesResult {
  int listed = 0, listed_right = 0, general_right = 0;  // listed names: name mode, general mode
  int hypothesised_right = 0, general_hypothesised_right = 0;  // the same, threshold off
  int unlisted = 0, unlisted_rejected = 0;                     // no listed name accepted
};

// Whether the accepted words of `r` (with `all`: every hypothesised word) contain the words of
// `name` in order.
bool heard_name(const Recognition& r, const std::string& name, bool all = false) {
  const auto want = split_words(name);
  std::vector<std::string> got = r.accepted_text();
  if (all) {
    got.clear();
    for (const auto& w : hypothesis(r)) got.push_back(w.text);
  }
  return aligned_matches(want, got) == static_cast<int>(want.size());
}

// Every listed name once (voices, rates and phrasings cycled), white noise at 20 dB SNR (a quiet
// room), decoded in name mode and, for comparison, in general mode; then the unlisted names in
// name mode.
Result<NamesResult> run_names(Recognizer& rec, const Vocabulary& vocab, std::uint64_t seed,
                              std::string* report, nlohmann::json* details) {
  NamesResult n;
  nlohmann::json rows = nlohmann::json::array();
  std::set<std::string> listed_words;
  for (const auto& e : vocab.name_entries())
    for (const auto& w : split_words(e)) listed_words.insert(w);
  std::vector<std::pair<std::string, bool>> names;  // (name, listed)
  for (const auto& e : vocab.name_entries()) names.emplace_back(e, true);
  for (const auto& e : kUnlistedNames)
    if (!listed_words.count(e)) names.emplace_back(e, false);
  std::string problems;
  for (size_t i = 0; i < names.size(); ++i) {
    const auto& [name, listed] = names[i];
    const std::string& frame = kNameFrames[i % kNameFrames.size()];
    const std::string text = fmt(frame.c_str(), name.c_str());
    const std::string& voice = kVoices[i % kVoices.size()];
    const int rate = kRates[(i / kVoices.size()) % kRates.size()];
    auto speech = hri::sim::synthesize_speech(text, voice, rate);
    if (!speech.ok()) {
      problems += "  " + text + " (" + voice + "): " + speech.status().to_string() + "\n";
      continue;
    }
    double actual = 0;
    const auto noisy = hri::sim::mix_noise(speech->samples, 20, "white", seed * 7919 + i, &actual);
    auto r = rec.recognise(noisy, RecognitionMode::kName);
    if (!r.ok()) return r.status();
    nlohmann::json row = {{"text", text},
                          {"voice", voice},
                          {"rate_wpm", rate},
                          {"listed", listed},
                          {"name_mode", r->accepted_text()}};
    if (listed) {
      ++n.listed;
      const bool right = heard_name(*r, name);
      n.listed_right += right;
      n.hypothesised_right += heard_name(*r, name, true);
      auto g = rec.recognise(noisy, RecognitionMode::kGeneral);
      if (!g.ok()) return g.status();
      const bool general = heard_name(*g, name);
      n.general_right += general;
      n.general_hypothesised_right += heard_name(*g, name, true);
      row["general_mode"] = g->accepted_text();
      row["right"] = right;
      row["general_right"] = general;
    } else {
      ++n.unlisted;
      bool any = false;
      for (const auto& w : r->accepted_text()) any |= listed_words.count(w) > 0;
      n.unlisted_rejected += !any;
      row["rejected"] = !any;
    }
    rows.push_back(std::move(row));
  }
  if (n.listed == 0) return Status::Unavailable("espeak-ng synthesised no name:\n" + problems);
  *report += fmt(
      "== Names: the answer to \"What is your name?\": %d listed names (the bundled vocabulary's "
      "`names`) and %d unlisted, phrasings cycled over \"my name is X\", \"i am X\", \"X\", "
      "\"call me X\", 5 voices, white noise at 20 dB SNR\n",
      n.listed, n.unlisted);
  if (!problems.empty()) *report += "  espeak-ng problems:\n" + problems;
  *report +=
      fmt("  listed names heard, name mode:    %s\n", ratio(n.listed_right, n.listed).c_str());
  *report +=
      fmt("  listed names heard, general mode: %s\n", ratio(n.general_right, n.listed).c_str());
  *report += fmt("  threshold off (every hypothesised word): name mode %s, general mode %s\n",
                 ratio(n.hypothesised_right, n.listed).c_str(),
                 ratio(n.general_hypothesised_right, n.listed).c_str());
  *report += fmt("  unlisted names with no listed name accepted (name mode): %s\n",
                 ratio(n.unlisted_rejected, n.unlisted).c_str());
  std::string misheard;
  int shown = 0;
  for (const auto& row : rows) {
    if (!row.value("listed", false) || row.value("right", false) || shown++ >= 12) continue;
    std::string heard;
    for (const auto& w : row["name_mode"])
      heard += (heard.empty() ? "" : " ") + w.get<std::string>();
    misheard += " \"" + row.value("text", std::string()) + "\" as \"" + heard + "\"";
  }
  *report +=
      "  misheard listed names (first 12):" + (shown ? misheard : std::string(" none")) + "\n";
  (*details)["names"] = {{"trials", rows}};
  return n;
}

Result<EvalOutcome> eval_speech_with(const EvalArgs& args, const WordMapper* mapper) {
  const bool sentences_only = args.data && *args.data == "sentences";
  const bool names_only = args.data && *args.data == "names";
  const bool default_run = !args.data;
  Vocabulary commands_vocab;
  for (const auto& w : kCommandWords) (void)commands_vocab.add("directions", w);
  auto opened = Recognizer::open(RecognizerOptions{}, commands_vocab);
  if (!opened.ok()) return opened.status();
  Recognizer& rec = **opened;
  EvalOutcome out;
  std::string report =
      fmt("recogniser: pocketsphinx 5prealpha en-us, loaded in %.2f s\n", rec.load_seconds());
  std::vector<std::pair<std::string, std::string>> metrics;
  std::vector<std::pair<std::string, std::string>> tail;

  // Commands.
  CommandsResult commands;
  if (!sentences_only && !names_only) {
    const std::string dir = args.data ? *args.data : kDefaultCommands;
    auto r = run_commands(rec, args, dir, &report, &out.details);
    if (!r.ok()) {
      if (!default_run) return r.status();
      report += "== Speech Commands: SKIPPED: " + r.status().to_string() + "\n";
    } else {
      commands = std::move(*r);
      rec.set_word_confidence(commands.model);
      rec.set_confidence(commands.loop_model);  // the sentences are decoded in domain mode
    }
  }

  // Testdata (general mode).
  if (default_run) {
    const auto recs = test_recordings();
    if (recs.empty()) {
      report += std::string(
                    "== pocketsphinx-testdata: SKIPPED: no recordings with transcripts "
                    "under ") +
                kTestData + " (Debian package pocketsphinx-testdata)\n";
    } else {
      report += "== pocketsphinx-testdata, general mode (all hypothesised words)\n";
      int n = 0, errors = 0;
      nlohmann::json j = nlohmann::json::array();
      for (const auto& t : recs) {
        auto pcm = read_audio_file(t.path);
        if (!pcm.ok()) {
          report += "  skipped " + t.path + ": " + pcm.status().to_string() + "\n";
          continue;
        }
        auto r = rec.recognise(pcm->samples, RecognitionMode::kGeneral);
        if (!r.ok()) {
          report += "  skipped " + t.path + ": " + r.status().to_string() + "\n";
          continue;
        }
        std::vector<std::string> hyp;
        for (const auto& w : hypothesis(*r)) hyp.push_back(w.text);
        const auto ref = split_words(t.transcript);
        const int e = word_errors(ref, hyp);
        n += static_cast<int>(ref.size());
        errors += e;
        std::string hyp_text;
        for (const auto& w : hyp) hyp_text += (hyp_text.empty() ? "" : " ") + w;
        report += fmt("  %-48s errors %2d/%-2d  heard: %s\n",
                      fs::path(t.path).filename().string().c_str(), e, static_cast<int>(ref.size()),
                      hyp_text.c_str());
        j.push_back({{"path", t.path}, {"reference", t.transcript}, {"heard", hyp_text}});
      }
      const double acc = n ? 1.0 - static_cast<double>(errors) / n : 0;
      report += fmt("  word accuracy %.3f (%d errors in %d words)\n", acc, errors, n);
      out.details["testdata"] = {{"recordings", j}, {"word_accuracy", acc}};
      tail.emplace_back("testdata_word_accuracy", fmt("%.3f", acc));
    }
  }

  // Sentences.
  std::map<double, std::pair<int, int>> raw_by_snr, test_by_snr, mapped_by_snr, unthresholded;
  if (default_run || sentences_only) {
    auto vocab = Vocabulary::builtin();
    if (!vocab.ok()) return vocab.status();
    if (Status s = rec.set_vocabulary(*vocab); !s.ok()) return s;
    const auto keyword_list = vocab->keywords();
    const std::set<std::string> keywords(keyword_list.begin(), keyword_list.end());
    std::vector<Trial> trials;
    std::string synth_problems;
    int index = 0;
    for (size_t p = 0; p < default_sentences().size(); ++p)
      for (size_t v = 0; v < kVoices.size(); ++v) {
        const std::string& prompt = default_sentences()[p];
        const int rate = kRates[(p + v) % kRates.size()];
        auto speech = hri::sim::synthesize_speech(prompt, kVoices[v], rate);
        if (!speech.ok()) {
          synth_problems += "  " + kVoices[v] + ": " + speech.status().to_string() + "\n";
          continue;
        }
        for (double snr : kSnrs) {
          Trial t;
          t.prompt = prompt;
          t.voice = kVoices[v];
          t.rate_wpm = rate;
          t.snr_db = snr;
          t.prompt_words = split_words(prompt);
          for (const auto& w : t.prompt_words)
            if (keywords.count(w)) t.keywords.push_back(w);
          const auto noisy = hri::sim::mix_noise(speech->samples, snr, "white",
                                                 args.seed * 100003 + index++, &t.actual_snr_db);
          auto r = rec.recognise(noisy, RecognitionMode::kDomain);
          if (!r.ok()) return r.status();
          t.hyp = hypothesis(*r);
          for (const auto& w : t.hyp) t.hypothesised.push_back(w.text);
          trials.push_back(std::move(t));
        }
      }
    if (trials.empty())
      return Status::Unavailable("espeak-ng synthesised no sentence:\n" + synth_problems);
    // Sentences are decoded in the domain mode, whose confidence is fitted here on the training
    // voices' sentences (the word map's training voices too); the test voices never take part.
    std::vector<const Trial*> fit_trials;
    for (const auto& t : trials)
      if (kMapperTrainVoices.count(t.voice)) fit_trials.push_back(&t);
    const ConfidenceModel sentence_model = fit_sentence_confidence(fit_trials);
    for (auto& t : trials) {
      t.heard.clear();
      for (RecognisedWord w : t.hyp) {
        w.confidence = sentence_model.confidence(w.llr_per_frame, w.acoustic_per_frame);
        if (w.confidence >= sentence_model.threshold) t.heard.push_back(w);
      }
    }
    rec.set_confidence(sentence_model);
    out.details["sentence_confidence"] = {{"llr_weight", sentence_model.llr_weight},
                                          {"acoustic_weight", sentence_model.acoustic_weight},
                                          {"offset", sentence_model.offset},
                                          {"threshold", sentence_model.threshold}};
    auto heard_text = [](const Trial& t) {
      std::vector<std::string> h;
      for (const auto& w : t.heard) h.push_back(w.text);
      return h;
    };
    if (mapper && mapper->train) {
      std::vector<std::pair<std::vector<std::string>, std::vector<std::string>>> pairs;
      for (const auto& t : trials)
        if (kMapperTrainVoices.count(t.voice)) pairs.emplace_back(t.prompt_words, heard_text(t));
      mapper->train(pairs);
    }
    nlohmann::json jt = nlohmann::json::array();
    for (const auto& t : trials) {
      const auto heard = heard_text(t);
      const int right = aligned_matches(t.keywords, heard);
      const int n = static_cast<int>(t.keywords.size());
      raw_by_snr[t.snr_db].first += right;
      raw_by_snr[t.snr_db].second += n;
      nlohmann::json words = nlohmann::json::array();
      for (const auto& w : t.heard)
        words.push_back({{"text", w.text},
                         {"confidence", w.confidence},
                         {"start_s", w.start_s},
                         {"end_s", w.end_s}});
      nlohmann::json rec_json = {{"prompt", t.prompt},
                                 {"voice", t.voice},
                                 {"rate_wpm", t.rate_wpm},
                                 {"snr_db", t.snr_db},
                                 {"actual_snr_db", t.actual_snr_db},
                                 {"keywords", t.keywords},
                                 {"heard", words},
                                 {"keywords_right", right}};
      if (!kMapperTrainVoices.count(t.voice)) {
        test_by_snr[t.snr_db].first += right;
        test_by_snr[t.snr_db].second += n;
        // What the confidence threshold costs in sentences.
        const int all_right = aligned_matches(t.keywords, t.hypothesised);
        unthresholded[t.snr_db].first += all_right;
        unthresholded[t.snr_db].second += n;
        rec_json["keywords_right_unthresholded"] = all_right;
        if (mapper && mapper->apply) {
          const auto mapped = mapper->apply(heard);
          const int mr = aligned_matches(t.keywords, mapped);
          mapped_by_snr[t.snr_db].first += mr;
          mapped_by_snr[t.snr_db].second += n;
          rec_json["mapped"] = mapped;
          rec_json["keywords_right_mapped"] = mr;
        }
      }
      jt.push_back(rec_json);
    }
    report +=
        fmt("== Sentences: %zu prompts x %zu voices (rates cycled over 140/175/210 wpm) x "
            "white noise at 20/10/5 dB SNR = %zu trials, domain mode, bundled vocabulary "
            "%s (%s)\n",
            default_sentences().size(), kVoices.size(), trials.size(), vocab->id().c_str(),
            vocab->grammar.empty() ? "free word loop" : "command grammar");
    if (!synth_problems.empty()) report += "  espeak-ng problems:\n" + synth_problems;
    report +=
        fmt("  domain confidence fitted on the voices en, en-us, en+f3: logistic(%.3f llr + %.3f "
            "acoustic + %.3f) >= %.2f\n",
            sentence_model.llr_weight, sentence_model.acoustic_weight, sentence_model.offset,
            sentence_model.threshold);
    report += "  keyword accuracy (keywords reported in order, accepted words only):\n";
    report += fmt("  %-8s %-22s %-22s %-22s %s\n", "snr_db", "all voices", "en-gb-scotland,en+m7",
                  mapper ? "mapped (same voices)" : "", "same, threshold off");
    for (double snr : kSnrs) {
      const auto a = raw_by_snr[snr], b = test_by_snr[snr], c = mapped_by_snr[snr],
                 d = unthresholded[snr];
      report +=
          fmt("  %-8.0f %-22s %-22s %-22s %s\n", snr, ratio(a.first, a.second).c_str(),
              ratio(b.first, b.second).c_str(), mapper ? ratio(c.first, c.second).c_str() : "",
              ratio(d.first, d.second).c_str());
    }
    report +=
        "  (threshold off: every hypothesised word, accepted or not; not what a deployed system "
        "reports)\n";
    if (mapper) report += "  word map trained on the voices en, en-us, en+f3\n";
    out.details["sentences"] = {{"trials", jt}, {"vocabulary", vocab->id()}};
    auto rate = [](std::pair<int, int> p) {
      return fmt("%.3f", p.second ? static_cast<double>(p.first) / p.second : 0.0);
    };
    for (double snr : kSnrs)
      tail.emplace_back(fmt("sentence_keywords_%.0fdb", snr), rate(raw_by_snr[snr]));
    for (double snr : kSnrs)
      tail.emplace_back(fmt("sentence_keywords_test_%.0fdb", snr), rate(test_by_snr[snr]));
    if (mapper) tail.emplace_back("sentence_keywords_mapped_10db", rate(mapped_by_snr[10]));
    tail.emplace_back("sentence_keywords_test_unthresholded_10db", rate(unthresholded[10]));
    if (sentences_only) {
      metrics.emplace_back("keywords", rate(raw_by_snr[10]));
      if (mapper) metrics.emplace_back("keywords_mapped", rate(mapped_by_snr[10]));
    }
  }

  // Names (name mode).
  if (default_run || names_only) {
    auto vocab = Vocabulary::builtin();
    if (!vocab.ok()) return vocab.status();
    if (Status s = rec.set_vocabulary(*vocab); !s.ok()) return s;
    auto n = run_names(rec, *vocab, args.seed, &report, &out.details);
    if (!n.ok()) return n.status();
    auto rate = [](int a, int b) { return fmt("%.3f", b ? static_cast<double>(a) / b : 0.0); };
    auto& into = names_only ? metrics : tail;
    into.emplace_back("names", rate(n->listed_right, n->listed));
    into.emplace_back("names_general", rate(n->general_right, n->listed));
    into.emplace_back("names_unlisted_rejected", rate(n->unlisted_rejected, n->unlisted));
  }

  if (commands.ran) {
    metrics.emplace_back("keywords", fmt("%.3f", commands.scored.keyword_rate()));
    if (mapper && default_run)
      metrics.emplace_back("keywords_mapped", fmt("%.3f", [&] {
                             const auto c = mapped_by_snr[10];
                             return c.second ? static_cast<double>(c.first) / c.second : 0.0;
                           }()));
    metrics.emplace_back("oov_rejected", fmt("%.3f", commands.scored.rejected_rate()));
    metrics.emplace_back("baseline_keywords", fmt("%.3f", commands.baseline.keyword_rate()));
    metrics.emplace_back("baseline_oov_rejected", fmt("%.3f", commands.baseline.rejected_rate()));
    metrics.emplace_back("loop_keywords", fmt("%.3f", commands.loop_scored.keyword_rate()));
    metrics.emplace_back("loop_oov_rejected", fmt("%.3f", commands.loop_scored.rejected_rate()));
  }
  metrics.insert(metrics.end(), tail.begin(), tail.end());
  out.report = report;
  out.metrics = metrics;
  return out;
}

}  // namespace hri::speech
