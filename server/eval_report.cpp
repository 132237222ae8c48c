#include "server/eval_report.h"

#include <sys/wait.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <exception>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

#include "server/eval.h"

namespace hri {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// What `hri eval all` runs for each task: the data it documents as its default and its split.
// A registered task with no row here runs once with no --data (its own default protocol).
struct PlanRow {
  const char* id;
  const char* task;
  const char* dataset;    // folder under the data root; "" when the task needs none
  const char* data;       // in words
  const char* split;      // which part fitted, which reported
  bool has_fast = false;  // the task has a quick protocol (--fast) that `all --fast` picks
  // The task's default run (no --data) reads `dataset` itself and does more than a --data run
  // (speech: the sentences too); the folder is only checked, under the data root.
  bool reads_default = false;
};

const PlanRow kPlan[] = {
    {"skin", "skin", "skin-segmentation", "UCI Skin Segmentation pixels (skin_nonskin.csv)",
     "seeded split of the pixels (--seed): the a-b histograms fitted on one part, precision and "
     "recall reported on the other"},
    {"faces", "faces", "ntu-kinect-hand-gestures", "NTU Kinect hand gestures, colour and depth",
     "nothing fitted; the frames are split into a tuning part (where the refinements were chosen) "
     "and a held-out part, both reported"},
    {"presence", "presence", "", "every bundled simulated scenario (hri-scenario/1)",
     "nothing fitted; scored against the scenarios' ground truth"},
    {"hands", "hands", "", "bundled simulated hands_* and gestures scenarios",
     "parameters chosen on seed 1 (perception/README.md); scored against the truth at --seed"},
    {"gestures", "gestures", "", "bundled simulated gestures and hands_short_sleeves scenarios",
     "generic definitions and templates, nothing fitted; scored against the truth at --seed"},
    {"motion", "motion", "msr-action3d-skeleton", "MSR Action3D skeletons",
     "split by subject (seed): definitions learnt on the fit subjects, reported on the others"},
    {"motion-utkinect", "motion", "utkinect-action3d-joints", "UTKinect-Action3D joints",
     "split by subject (seed): definitions learnt on the fit subjects, reported on the others; "
     "options chosen on MSR"},
    {"postures", "postures", "ntu-kinect-hand-gestures", "NTU Kinect hand gestures (10 postures)",
     "leave one subject out over P1-P4: templates from three subjects, the fourth reported"},
    {"postures-digits", "postures", "sign-language-digits", "sign-language digits 0-9",
     "seeded 70/30 split by image (not by person): templates from the 70 %, the 30 % reported"},
    {"pointing", "pointing", "", "simulated 5.5 protocol generated from --seed (90 gestures)",
     "seed 1 is the fitting seed (perception/README.md); other seeds are report seeds"},
    {"speech", "speech", "speech-commands-v0.01-mini",
     "Speech Commands mini (single words) and espeak-ng command sentences",
     "Speech Commands split by speaker (confidence fitted on one half, reported on the other); "
     "sentences: word map and confidence trained on three voices, reported on two others",
     false, true},
    {"identity", "identity", "orl-faces", "ORL faces (39 of its 40 people)",
     "10 seeded splits of the people: thresholds fitted on each fit half, rank-1 reported on "
     "the report halves pooled"},
    {"identity-sim", "identity", "", "simulated scenes: same face, different heights",
     "nothing fitted; the height cue's decisions against the truth"},
    {"multimodal", "multimodal", "", "the committed trial set tests/data/multimodal",
     "full mode: SNR fitted on the even-index trials, the odd-index trials reported; --fast: every "
     "trial, event-level errors from the thesis's rates",
     true},
    {"emotion", "emotion", "bandai-namco-motion-emotion", "Bandai Namco motion (38 shared clips)",
     "nested cross-validation: 5 outer folds of whole motion contents, every parameter and "
     "variant chosen inside each outer training part, each clip predicted once"},
};

std::string fmt_num(double v) {
  char b[64];
  if (std::fabs(v - std::round(v)) < 1e-9 && std::fabs(v) < 1e12)
    std::snprintf(b, sizeof b, "%.0f", v);
  else
    std::snprintf(b, sizeof b, "%.3f", v);
  return b;
}

std::string axis_label(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", v);
  return b;
}

std::string fmt_seconds(double s) {
  char b[64];
  if (s < 120)
    std::snprintf(b, sizeof b, "%.1f s", s);
  else
    std::snprintf(b, sizeof b, "%d min %02d s", static_cast<int>(s) / 60, static_cast<int>(s) % 60);
  return b;
}

const char* state_name(ReportEntry::State s) {
  switch (s) {
    case ReportEntry::State::kOk:
      return "ok";
    case ReportEntry::State::kSkipped:
      return "skipped";
    case ReportEntry::State::kFailed:
      return "failed";
  }
  return "?";
}

// A number or a short string at a JSON pointer of the details; nullopt when absent.
std::optional<std::string> details_value(const json& details, const std::string& pointer) {
  try {
    const json& v = details.at(json::json_pointer(pointer));
    if (v.is_number_integer()) return std::to_string(v.get<long long>());
    if (v.is_number()) {
      char b[64];
      std::snprintf(b, sizeof b, "%.3f", v.get<double>());
      return std::string(b);
    }
    if (v.is_string()) return v.get<std::string>();
    if (v.is_boolean()) return v.get<bool>() ? "true" : "false";
  } catch (const std::exception&) {
  }
  return std::nullopt;
}

// Our value for a thesis figure: a metric key, a details pointer, or "P / Q" of two pointers
// (written n/m).
std::optional<std::string> our_value(const ReportEntry& e, const std::string& ours) {
  if (ours.empty() || e.state != ReportEntry::State::kOk) return std::nullopt;
  if (ours[0] != '/') {
    for (const auto& [k, v] : e.outcome.metrics)
      if (k == ours) return v;
    return std::nullopt;
  }
  const auto slash = ours.find(" / ");
  if (slash == std::string::npos) return details_value(e.outcome.details, ours);
  auto n = details_value(e.outcome.details, ours.substr(0, slash));
  auto m = details_value(e.outcome.details, ours.substr(slash + 3));
  if (!n || !m) return std::nullopt;
  return *n + "/" + *m;
}

std::vector<const ThesisFigure*> figures_of(const std::string& id) {
  std::vector<const ThesisFigure*> out;
  for (const auto& f : thesis_figures())
    if (f.entry == id) out.push_back(&f);
  return out;
}

std::string md_cell(std::string s) {
  std::string o;
  for (char c : s) {
    if (c == '|')
      o += "\\|";
    else if (c == '\n')
      o += ' ';
    else
      o += c;
  }
  return o;
}

// Text of a ReportPlot's title for a file name: "pointing-1".
std::string plot_file(const std::string& id, size_t n) {
  return "plots/" + id + "-" + std::to_string(n + 1) + ".svg";
}

// Shade from white to a blue for a share in [0, 1].
std::string shade(double share) {
  share = std::clamp(share, 0.0, 1.0);
  const int r = static_cast<int>(255 - share * (255 - 33));
  const int g = static_cast<int>(255 - share * (255 - 102));
  const int b = static_cast<int>(255 - share * (255 - 172));
  char buf[16];
  std::snprintf(buf, sizeof buf, "#%02x%02x%02x", r, g, b);
  return buf;
}

std::string svg_open(int w, int h, const std::string& title) {
  std::ostringstream s;
  s << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << w << "\" height=\"" << h
    << "\" viewBox=\"0 0 " << w << " " << h
    << "\" font-family=\"sans-serif\" font-size=\"11\" role=\"img\">"
    << "<title>" << html_escape(title) << "</title>"
    << "<text x=\"4\" y=\"14\" font-size=\"13\" font-weight=\"bold\">" << html_escape(title)
    << "</text>";
  return s.str();
}

// Confusion matrices found in a details object: "confusion" as truth → said → count (rows sorted,
// columns the rows' labels then any other), or rows of counts labelled by "classes".
void collect_confusions(const json& d, const std::string& where, std::vector<ReportPlot>* out) {
  if (!d.is_object()) return;
  auto it = d.find("confusion");
  if (it != d.end()) {
    std::vector<std::string> rows, cols;
    std::vector<std::vector<double>> cells;
    if (it->is_object() && !it->empty()) {
      std::set<std::string> extra;
      for (const auto& [r, m] : it->items()) {
        rows.push_back(r);
        if (m.is_object())
          for (const auto& [c, n] : m.items()) extra.insert(c);
      }
      cols = rows;
      for (const auto& c : extra)
        if (std::find(cols.begin(), cols.end(), c) == cols.end()) cols.push_back(c);
      for (const auto& r : rows) {
        std::vector<double> row;
        const json& m = (*it)[r];
        for (const auto& c : cols)
          row.push_back(m.is_object() && m.contains(c) && m[c].is_number() ? m[c].get<double>()
                                                                           : 0.0);
        cells.push_back(row);
      }
    } else if (it->is_array() && d.contains("classes") && d["classes"].is_array()) {
      for (const auto& c : d["classes"]) rows.push_back(c.is_string() ? c.get<std::string>() : "");
      cols = rows;
      for (const auto& r : *it) {
        std::vector<double> row;
        if (r.is_array())
          for (const auto& n : r) row.push_back(n.is_number() ? n.get<double>() : 0.0);
        row.resize(cols.size(), 0.0);
        cells.push_back(row);
      }
      cells.resize(rows.size(), std::vector<double>(cols.size(), 0.0));
    }
    if (!rows.empty()) {
      const std::string title =
          "confusion" + (where.empty() ? "" : " (" + where + ")") + ": rows truth, columns decided";
      out->push_back({title, confusion_svg(title, rows, cols, cells)});
    }
  }
  if (where.empty())  // one level down: details.commands.confusion and the like
    for (const auto& [k, v] : d.items())
      if (k != "confusion" && v.is_object()) collect_confusions(v, k, out);
}

// Angular errors per method in an array of per-gesture objects ({"eye_hand": {"err_deg": …}}).
void collect_angular_errors(const json& d, std::vector<ReportPlot>* out) {
  if (!d.is_object() || !d.contains("gestures") || !d["gestures"].is_array()) return;
  std::map<std::string, std::vector<double>> errs;
  for (const auto& g : d["gestures"]) {
    if (!g.is_object()) continue;
    for (const auto& [k, v] : g.items())
      if (v.is_object() && v.contains("err_deg") && v["err_deg"].is_number())
        errs[k].push_back(v["err_deg"].get<double>());
  }
  for (const auto& [method, values] : errs) {
    double sum = 0;
    for (double v : values) sum += v;
    const std::string title = "angular error, " + method + " (" + std::to_string(values.size()) +
                              " vectors, mean " +
                              fmt_num(values.empty() ? 0 : sum / values.size()) + "°)";
    out->push_back({title, histogram_svg(title, values, 2.5, "°")});
  }
}

// key=value tokens of a summary line.
std::vector<std::pair<std::string, std::string>> key_values(const std::string& line) {
  std::vector<std::pair<std::string, std::string>> kv;
  std::istringstream in(line);
  std::string tok;
  while (in >> tok) {
    const auto eq = tok.find('=');
    if (eq != std::string::npos && eq > 0) kv.emplace_back(tok.substr(0, eq), tok.substr(eq + 1));
  }
  return kv;
}

}  // namespace

std::vector<std::string> report_plan_ids() {
  std::vector<std::string> ids;
  for (const auto& row : kPlan) ids.push_back(row.id);
  return ids;
}

const std::vector<ThesisFigure>& thesis_figures() {
  static const std::vector<ThesisFigure> figures = {
      // Table 4-1: five trajectories performed 10 times each, the thesis's own hand tracker,
      // online.
      {"motion", "Table 4-1", "overall recognition rate of the motion gestures", "0.88 (44/50)",
       "accuracy",
       "thesis: 5 gestures x 10 by its own tracker; ours: mean recall of the gestures MSR holds, "
       "test subjects"},
      {"motion", "Table 4-1", "wave hand", "0.90 (9/10)", "/recall/wave_hand", ""},
      {"motion", "Table 4-1", "draw triangle", "0.80 (8/10)", "/recall/draw_triangle", ""},
      {"motion", "Table 4-1", "come here", "1.00 (10/10)", "/recall/come_here", ""},
      {"motion", "Table 4-1", "pick up", "0.70 (7/10)", "/recall/pick_up", ""},
      {"motion", "Table 4-1", "put down", "1.00 (10/10)", "/recall/put_down", ""},
      {"motion-utkinect", "Table 4-1", "overall recognition rate of the motion gestures",
       "0.88 (44/50)", "accuracy", "ours: UTKinect's waveHands and pickUp, test subjects"},
      {"motion-utkinect", "Table 4-1", "wave hand", "0.90 (9/10)", "/recall/wave_hand", ""},
      {"motion-utkinect", "Table 4-1", "pick up", "0.70 (7/10)", "/recall/pick_up", ""},
      {"gestures", "Table 4-1", "overall recognition rate of the motion gestures", "0.88 (44/50)",
       "motion_recall", "ours: simulated people through face, presence and the hands stage"},
      {"gestures", "Table 4-2", "posture error rate", "0.038 (27/705; the text says under 3 %)",
       "posture_error", "ours: simulated holds, stable posture events"},
      // Table 4-2: 11 postures, 705 images; its diagonal sums to 678.
      {"postures", "Table 4-2", "posture accuracy", "0.962 (678/705; the text: error under 3 %)",
       "accuracy", "thesis: 11 postures of its own; ours: NTU's 10, leave one subject out"},
      {"postures-digits", "Table 4-2", "posture accuracy",
       "0.962 (678/705; the text: error under 3 %)", "accuracy",
       "ours: sign-language digits, split by image"},
      // Tables 5-1 (PMD) and 5-2 (Kinect): correct / false selections, mis-detections, error.
      {"pointing", "Table 5-2", "eye/face-hand line: correct selections (Kinect)", "76/90",
       "eye_hand_cs", "ours: simulated Kinect, nearest-angle rule as the table's"},
      {"pointing", "Table 5-2", "eye/face-hand line: mis-detections", "6", "eye_hand_md", ""},
      {"pointing", "Table 5-2", "eye/face-hand line: mean angular error", "12°", "eye_hand_err",
       ""},
      {"pointing", "Table 5-2", "forearm: correct selections (Kinect)", "62/90", "forearm_cs", ""},
      {"pointing", "Table 5-2", "forearm: mis-detections", "10", "forearm_md", ""},
      {"pointing", "Table 5-2", "forearm: mean angular error", "20°", "forearm_err", ""},
      {"pointing", "Table 5-1", "eye/face-hand line: correct selections (PMD)", "99/134",
       "eye_hand_cs", "PMD camera; our simulation models the Kinect"},
      {"pointing", "Table 5-1", "eye/face-hand line: mean angular error (PMD)", "15°",
       "eye_hand_err", ""},
      {"pointing", "Table 5-1", "forearm: correct selections (PMD)", "78/134", "forearm_cs", ""},
      {"pointing", "Table 5-1", "forearm: mean angular error (PMD)", "23°", "forearm_err", ""},
      {"pointing", "Table 5-4", "eye-hand : forearm preference, far / high (Kinect)",
       "0.9231 : 0.0769", "",
       "an input here, not a measurement: the simulated people choose their method by Table 5-4"},
      {"pointing", "Table 5-4", "eye-hand : forearm preference, near / medium (Kinect)",
       "0.5657 : 0.4343", "", "as above"},
      {"pointing", "Table 5-3", "eye-hand : forearm preference, far / high (PMD)",
       "0.8889 : 0.1111", "", "not measured: no PMD data"},
      // 6.3.2.1: 594 keywords in 100 sentences.
      {"speech", "6.3.2.1", "keywords right after word mapping", "0.736 (437/594)",
       "keywords_mapped",
       "thesis: real speakers, per-user maps; ours: espeak-ng sentences, held-out voices, 10 dB"},
      {"speech", "6.3.2.1", "keywords right, raw ASR", "0.498 (296/594)",
       "sentence_keywords_test_10db", "ours: held-out voices, 10 dB, before the map"},
      // 6.3's three conditions: first-cycle success.
      {"multimodal", "6.3.2.1", "speech only: commands understood", "48/100", "speech", ""},
      {"multimodal", "6.3.2.2", "natural: commands understood", "106/151", "natural", ""},
      {"multimodal", "6.3.2.2", "natural: object-requesting commands understood", "96/140",
       "/conditions/natural/object/first_cycle / /conditions/natural/object/trials", ""},
      {"multimodal", "6.3.2.3", "deliberate: commands understood", "125/148", "deliberate", ""},
      {"multimodal", "6.3.2.1", "keywords heard right after word mapping", "437/594",
       "/keywords_right / /keywords", "full mode only (recognised speech); --fast injects errors"},
      // Tables 7-2 (UCLIC, 4 classes with fearful) and 7-3 (Kinect + hand gestures).
      {"emotion", "Table 7-3", "correct classification (Kinect joints + hand shape)",
       "0.838 (57/68)", "accuracy",
       "classes differ: thesis angry/fearful/happy/sad; ours angry/happy/neutral/sad, per clip"},
      {"emotion", "Table 7-2", "correct classification (UCLIC postures)", "0.769", "accuracy",
       "UCLIC: 183 postures, 10 random 90/10 splits"},
  };
  return figures;
}

const std::vector<ThesisMatrix>& thesis_matrices() {
  static const std::vector<ThesisMatrix> matrices = [] {
    std::vector<ThesisMatrix> m;
    const std::vector<std::string> postures = {"one",
                                               "two",
                                               "three",
                                               "four",
                                               "five",
                                               "turn right (a)",
                                               "turn right (b)",
                                               "turn left (a)",
                                               "turn left (b)",
                                               "stop (a)",
                                               "stop (b)"};
    m.push_back({"postures",
                 "Table 4-2",
                 "thesis Table 4-2: hand shape confusion (its 11 postures)",
                 postures,
                 postures,
                 {{82, 0, 1, 0, 2, 2, 0, 0, 0, 0, 0},
                  {0, 76, 3, 0, 2, 0, 0, 0, 0, 0, 0},
                  {0, 3, 64, 3, 0, 0, 0, 0, 0, 0, 0},
                  {0, 0, 0, 57, 3, 0, 0, 0, 0, 0, 0},
                  {0, 0, 0, 0, 59, 0, 0, 0, 0, 0, 0},
                  {0, 0, 3, 1, 1, 45, 0, 0, 0, 0, 0},
                  {0, 0, 0, 0, 0, 0, 51, 0, 0, 0, 0},
                  {0, 0, 0, 0, 0, 0, 0, 47, 0, 0, 0},
                  {0, 0, 0, 0, 0, 0, 0, 1, 59, 0, 0},
                  {0, 0, 0, 0, 0, 2, 0, 0, 0, 68, 0},
                  {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 70}}});
    const std::vector<std::string> emotions = {"angry", "fearful", "happy", "sad"};
    m.push_back({"emotion",
                 "Table 7-3",
                 "thesis Table 7-3: emotion confusion (Kinect joints + hand gestures)",
                 emotions,
                 emotions,
                 {{16, 2, 1, 0}, {2, 17, 0, 2}, {1, 1, 16, 0}, {0, 2, 0, 8}}});
    m.push_back({"emotion",
                 "Table 7-2",
                 "thesis Table 7-2: emotion confusion (UCLIC, ten runs)",
                 emotions,
                 emotions,
                 {{40, 2, 11, 0}, {1, 35, 4, 3}, {9, 2, 38, 0}, {4, 6, 1, 30}}});
    return m;
  }();
  return matrices;
}

std::string html_escape(std::string_view s) {
  std::string o;
  o.reserve(s.size());
  for (char c : s) {
    switch (c) {
      case '&':
        o += "&amp;";
        break;
      case '<':
        o += "&lt;";
        break;
      case '>':
        o += "&gt;";
        break;
      case '"':
        o += "&quot;";
        break;
      case '\'':
        o += "&#39;";
        break;
      default:
        o += c;
    }
  }
  return o;
}

std::string confusion_svg(const std::string& title, const std::vector<std::string>& rows,
                          const std::vector<std::string>& cols,
                          const std::vector<std::vector<double>>& cells) {
  size_t label = 0;
  for (const auto& r : rows) label = std::max(label, r.size());
  size_t col_label = 0;
  for (const auto& c : cols) col_label = std::max(col_label, c.size());
  const int cell = 30;
  const int left = 10 + static_cast<int>(std::min<size_t>(label, 28)) * 7;
  const int top = 28 + static_cast<int>(std::min<size_t>(col_label, 28)) * 6;
  const int w = std::max(left + cell * static_cast<int>(cols.size()) + 10, 320);
  const int h = top + cell * static_cast<int>(rows.size()) + 10;
  std::ostringstream s;
  s << svg_open(w, h, title);
  for (size_t c = 0; c < cols.size(); ++c) {
    const int x = left + static_cast<int>(c) * cell + cell / 2;
    s << "<text transform=\"translate(" << x + 4 << "," << top - 4
      << ") rotate(-60)\" class=\"col\">" << html_escape(cols[c]) << "</text>";
  }
  for (size_t r = 0; r < rows.size(); ++r) {
    const int y = top + static_cast<int>(r) * cell;
    s << "<text x=\"" << left - 4 << "\" y=\"" << y + cell / 2 + 4
      << "\" text-anchor=\"end\" class=\"row\">" << html_escape(rows[r]) << "</text>";
    double total = 0;
    for (size_t c = 0; c < cols.size(); ++c)
      total += r < cells.size() && c < cells[r].size() ? cells[r][c] : 0;
    for (size_t c = 0; c < cols.size(); ++c) {
      const double v = r < cells.size() && c < cells[r].size() ? cells[r][c] : 0;
      const double share = total > 0 ? v / total : 0;
      const int x = left + static_cast<int>(c) * cell;
      s << "<rect class=\"cell\" x=\"" << x << "\" y=\"" << y << "\" width=\"" << cell
        << "\" height=\"" << cell << "\" fill=\"" << shade(share) << "\" stroke=\""
        << (r == c && rows[r] == cols[c] ? "#333" : "#ccc") << "\"><title>"
        << html_escape(rows[r] + " → " + cols[c] + ": " + fmt_num(v)) << "</title></rect>";
      if (v != 0)
        s << "<text x=\"" << x + cell / 2 << "\" y=\"" << y + cell / 2 + 4
          << "\" text-anchor=\"middle\" fill=\"" << (share > 0.55 ? "#fff" : "#000") << "\">"
          << fmt_num(v) << "</text>";
    }
  }
  s << "</svg>";
  return s.str();
}

std::string histogram_svg(const std::string& title, const std::vector<double>& values,
                          double bin_width, const std::string& unit) {
  if (bin_width <= 0) bin_width = 1;
  double lo = 0, hi = bin_width;
  for (double v : values) {
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  lo = std::floor(lo / bin_width) * bin_width;
  const size_t bins =
      std::max<size_t>(1, static_cast<size_t>(std::floor((hi - lo) / bin_width)) + 1);
  std::vector<int> count(std::min<size_t>(bins, 400), 0);
  for (double v : values)
    ++count[std::min(count.size() - 1, static_cast<size_t>((v - lo) / bin_width))];
  const int most = std::max(1, *std::max_element(count.begin(), count.end()));
  const int left = 36, top = 24, plot_h = 150,
            bar = std::max(4, 480 / static_cast<int>(count.size()));
  const int w = left + bar * static_cast<int>(count.size()) + 20, h = top + plot_h + 34;
  std::ostringstream s;
  s << svg_open(std::max(w, 320), h, title);
  s << "<line x1=\"" << left << "\" y1=\"" << top + plot_h << "\" x2=\"" << w - 10 << "\" y2=\""
    << top + plot_h << "\" stroke=\"#333\"/>";
  s << "<text x=\"" << left - 4 << "\" y=\"" << top + 10 << "\" text-anchor=\"end\">" << most
    << "</text><text x=\"" << left - 4 << "\" y=\"" << top + plot_h
    << "\" text-anchor=\"end\">0</text>";
  const size_t label_every = std::max<size_t>(1, (60 + bar - 1) / bar);  // >= 60 px apart
  for (size_t i = 0; i < count.size(); ++i) {
    const int x = left + static_cast<int>(i) * bar;
    const int bh = count[i] * plot_h / most;
    const double from = lo + i * bin_width;
    s << "<rect class=\"bar\" x=\"" << x << "\" y=\"" << top + plot_h - bh << "\" width=\""
      << bar - 1 << "\" height=\"" << bh << "\" fill=\"#2166ac\"><title>"
      << html_escape(fmt_num(from) + "–" + fmt_num(from + bin_width) + unit + ": " +
                     std::to_string(count[i]))
      << "</title></rect>";
    if (i % label_every == 0)
      s << "<text x=\"" << x << "\" y=\"" << top + plot_h + 14 << "\">"
        << html_escape(axis_label(from) + unit) << "</text>";
  }
  s << "</svg>";
  return s.str();
}

std::string bars_svg(const std::string& title,
                     const std::vector<std::pair<std::string, double>>& values,
                     const std::string& unit) {
  double most = 0;
  for (const auto& [k, v] : values) most = std::max(most, v);
  if (most <= 0) most = 1;
  const int left = 110, top = 24, row = 20, plot_w = 300;
  const int h = top + row * static_cast<int>(values.size()) + 10;
  std::ostringstream s;
  s << svg_open(left + plot_w + 90, h, title);
  for (size_t i = 0; i < values.size(); ++i) {
    const int y = top + static_cast<int>(i) * row;
    const int bw = static_cast<int>(values[i].second / most * plot_w);
    s << "<text x=\"" << left - 4 << "\" y=\"" << y + 13 << "\" text-anchor=\"end\">"
      << html_escape(values[i].first) << "</text>"
      << "<rect class=\"bar\" x=\"" << left << "\" y=\"" << y + 2 << "\" width=\"" << bw
      << "\" height=\"" << row - 5 << "\" fill=\"#b2182b\"/>"
      << "<text x=\"" << left + bw + 4 << "\" y=\"" << y + 13 << "\">"
      << html_escape(fmt_num(values[i].second) + " " + unit) << "</text>";
  }
  s << "</svg>";
  return s.str();
}

std::vector<ReportPlot> entry_plots(const ReportEntry& e) {
  std::vector<ReportPlot> out;
  if (e.state == ReportEntry::State::kOk) {
    collect_confusions(e.outcome.details, "", &out);
    collect_angular_errors(e.outcome.details, &out);
  }
  for (const auto& m : thesis_matrices())
    if (m.entry == e.id) out.push_back({m.title, confusion_svg(m.title, m.rows, m.cols, m.cells)});
  return out;
}

std::vector<ReportPlot> bench_plots(const std::vector<BenchEntry>& benches) {
  std::vector<ReportPlot> out;
  for (const auto& b : benches)
    for (const auto& line : b.lines) {
      std::vector<std::pair<std::string, double>> pct;
      std::string unit = "ms", label;
      for (const auto& [k, v] : key_values(line)) {
        // p50_ms=0.8, p99=3.2ms, post_p99_ms=…: a percentile of a latency distribution.
        bool pct_key = false;  // not a goal (goal_p99_ms=20)
        for (size_t at = 0; at + 1 < k.size(); ++at)
          if (k[at] == 'p' && (at == 0 || k[at - 1] == '_') && std::isdigit(k[at + 1]))
            pct_key = k.rfind("goal", 0) != 0;
        if (!pct_key) {
          if (k != "goal" && pct.empty()) label += (label.empty() ? "" : " ") + k + "=" + v;
          continue;
        }
        try {
          pct.emplace_back(k, std::stod(v));
        } catch (const std::exception&) {
        }
      }
      if (pct.size() >= 1) {
        const std::string title = b.name + " latency percentiles" +
                                  (label.empty() ? "" : " (" + label.substr(0, 60) + ")");
        out.push_back({title, bars_svg(title, pct, unit)});
      }
    }
  return out;
}

nlohmann::json report_json(const EvalReport& r) {
  json tasks = json::array();
  for (const auto& e : r.entries) {
    json metrics = json::object(), ordered = json::array();
    for (const auto& [k, v] : e.outcome.metrics) {
      metrics[k] = v;
      ordered.push_back({k, v});
    }
    json thesis = json::array();
    for (const auto* f : figures_of(e.id)) {
      auto v = our_value(e, f->ours);
      thesis.push_back({{"table", f->table},
                        {"measure", f->measure},
                        {"thesis", f->thesis},
                        {"ours_key", f->ours},
                        {"ours", v ? json(*v) : json()},
                        {"note", f->note}});
    }
    tasks.push_back(
        {{"id", e.id},
         {"task", e.task},
         {"state", state_name(e.state)},
         {"reason", e.reason},
         {"command", e.command},
         {"data", e.data},
         {"split", e.split},
         {"seconds", e.seconds},
         {"summary",
          e.state == ReportEntry::State::kOk ? eval_summary_line(e.task, e.outcome.metrics) : ""},
         {"metrics", metrics},
         {"metric_order", ordered},
         {"thesis", thesis},
         {"details", e.outcome.details},
         {"report", e.outcome.report}});
  }
  json speed = {{"ran", r.bench_dir.has_value()}};
  if (r.bench_dir) {
    speed["dir"] = *r.bench_dir;
    json benches = json::array();
    for (const auto& b : r.benches) {
      json lines = json::array();
      for (const auto& l : b.lines) {
        json kv = json::object();
        for (const auto& [k, v] : key_values(l)) kv[k] = v;
        lines.push_back({{"line", l}, {"values", kv}});
      }
      benches.push_back({{"name", b.name},
                         {"command", b.command},
                         {"exit_code", b.exit_code},
                         {"seconds", b.seconds},
                         {"lines", lines},
                         {"tail", b.tail}});
    }
    speed["benches"] = benches;
  }
  return {{"command", r.command},   {"started", r.started},     {"mode", r.fast ? "fast" : "full"},
          {"seed", r.seed},         {"data_root", r.data_root}, {"seconds", r.seconds},
          {"complete", r.complete}, {"tasks", tasks},           {"speed", speed}};
}

std::string report_markdown(const EvalReport& r) {
  std::ostringstream md;
  int ok = 0, skipped = 0, failed = 0;
  for (const auto& e : r.entries)
    (e.state == ReportEntry::State::kOk        ? ok
     : e.state == ReportEntry::State::kSkipped ? skipped
                                               : failed)++;
  md << "# hri evaluation report\n\n"
     << "- command: `" << r.command << "`\n"
     << "- started " << r.started << ", took " << fmt_seconds(r.seconds) << "\n"
     << "- mode: **" << (r.fast ? "fast" : "full") << "** ("
     << (r.fast ? "each task's quick protocol where it has one: multimodal --fast"
                : "every task's default protocol")
     << "), seed " << r.seed << ", data root `" << r.data_root << "`\n"
     << "- tasks: " << ok << " ok, " << skipped << " skipped, " << failed << " failed\n";
  if (!r.complete)
    md << "- **incomplete**: written after entry " << r.entries.size()
       << "; the run was still going (or was stopped)\n";
  md << "\n";
  md << "| task | state | time | summary |\n|---|---|---|---|\n";
  for (const auto& e : r.entries)
    md << "| [" << e.id << "](#" << e.id << ") | " << state_name(e.state) << " | "
       << fmt_seconds(e.seconds) << " | "
       << md_cell(e.state == ReportEntry::State::kOk
                      ? "`" + eval_summary_line(e.task, e.outcome.metrics) + "`"
                      : e.reason)
       << " |\n";
  for (const auto& e : r.entries) {
    md << "\n## " << e.id << "\n\n";
    if (!e.description.empty()) md << e.description << ".\n\n";
    md << "- state: **" << state_name(e.state) << "**";
    if (!e.reason.empty()) md << ": " << e.reason;
    md << " (" << fmt_seconds(e.seconds) << ")\n"
       << "- command: `" << e.command << "`\n"
       << "- data: " << e.data << "\n"
       << "- split: " << e.split << "\n";
    if (e.state == ReportEntry::State::kOk)
      md << "- summary: `" << eval_summary_line(e.task, e.outcome.metrics) << "`\n";
    const auto figs = figures_of(e.id);
    if (!figs.empty()) {
      md << "\n| thesis | measure | thesis value | ours | our key | note |\n"
            "|---|---|---|---|---|---|\n";
      for (const auto* f : figs) {
        auto v = our_value(e, f->ours);
        md << "| " << f->table << " | " << md_cell(f->measure) << " | " << md_cell(f->thesis)
           << " | "
           << (v ? md_cell(*v)
                 : (f->ours.empty()                      ? "not measured"
                    : e.state == ReportEntry::State::kOk ? "not in our data"
                                                         : "-"))
           << " | " << md_cell(f->ours.empty() ? "" : "`" + f->ours + "`") << " | "
           << md_cell(f->note) << " |\n";
      }
    }
    if (e.state == ReportEntry::State::kOk && !e.outcome.metrics.empty()) {
      md << "\n| metric | value |\n|---|---|\n";
      for (const auto& [k, v] : e.outcome.metrics) md << "| " << k << " | " << md_cell(v) << " |\n";
    }
    const auto plots = entry_plots(e);
    for (size_t i = 0; i < plots.size(); ++i)
      md << "\n![" << md_cell(plots[i].title) << "](" << plot_file(e.id, i) << ")\n";
    if (!e.outcome.report.empty())
      md << "\n<details><summary>the task's own tables</summary>\n\n```\n"
         << e.outcome.report << (e.outcome.report.back() == '\n' ? "" : "\n") << "```\n\n"
         << "</details>\n";
  }
  md << "\n## Speed\n\n";
  if (!r.bench_dir) {
    md << "Not run: no `--bench-dir` was given (e.g. `--bench-dir build/tests/bench`).\n";
  } else {
    md << "Every `bench_*` executable in `" << *r.bench_dir
       << "`, each with `--quick` (benchmarks without a quick mode ignore it); medians as each "
          "prints them (tests/bench/README.md).\n\n"
       << "| bench | exit | time | figures |\n|---|---|---|---|\n";
    for (const auto& b : r.benches) {
      std::string figs;
      for (const auto& l : b.lines) figs += (figs.empty() ? "" : "<br>") + ("`" + l + "`");
      if (b.lines.empty()) figs = "no summary line";
      md << "| " << b.name << " | " << b.exit_code << " | " << fmt_seconds(b.seconds) << " | "
         << md_cell(figs) << " |\n";
    }
    const auto plots = bench_plots(r.benches);
    for (size_t i = 0; i < plots.size(); ++i)
      md << "\n![" << md_cell(plots[i].title) << "](" << plot_file("speed", i) << ")\n";
  }
  return md.str();
}

std::string report_html(const EvalReport& r) {
  std::ostringstream h;
  h << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
    << "<title>hri evaluation report</title><style>"
    << "body{font-family:sans-serif;max-width:1100px;margin:1em auto;padding:0 1em;color:#222}"
    << "table{border-collapse:collapse;margin:.6em 0}td,th{border:1px solid #ccc;padding:3px 7px;"
    << "text-align:left;vertical-align:top}td:first-child{white-space:nowrap}th{background:#f0f0f0}"
       "code,pre{font-size:12px}"
    << "pre{background:#f7f7f7;padding:.6em;overflow-x:auto}.ok{color:#1a7f37}"
    << ".skipped{color:#9a6700;font-weight:bold}.failed{color:#cf222e;font-weight:bold}"
    << ".plots{display:flex;flex-wrap:wrap;gap:1em}section{border-top:2px solid #ddd;"
    << "margin-top:1.5em}</style></head><body>\n";
  h << "<h1>hri evaluation report</h1><ul><li>command: <code>" << html_escape(r.command)
    << "</code></li><li>started " << html_escape(r.started) << ", took "
    << html_escape(fmt_seconds(r.seconds)) << "</li><li>mode: <b>" << (r.fast ? "fast" : "full")
    << "</b>, seed " << r.seed << ", data root <code>" << html_escape(r.data_root) << "</code></li>"
    << (r.complete ? "" : "<li><b>incomplete</b>: the run was still going (or was stopped)</li>")
    << "</ul>\n";
  h << "<table><tr><th>task</th><th>state</th><th>time</th><th>summary</th></tr>\n";
  for (const auto& e : r.entries)
    h << "<tr><td><a href=\"#" << html_escape(e.id) << "\">" << html_escape(e.id)
      << "</a></td><td class=\"" << state_name(e.state) << "\">" << state_name(e.state)
      << "</td><td>" << html_escape(fmt_seconds(e.seconds)) << "</td><td>"
      << (e.state == ReportEntry::State::kOk
              ? "<code>" + html_escape(eval_summary_line(e.task, e.outcome.metrics)) + "</code>"
              : html_escape(e.reason))
      << "</td></tr>\n";
  h << "</table>\n";
  for (const auto& e : r.entries) {
    h << "<section id=\"" << html_escape(e.id) << "\"><h2>" << html_escape(e.id) << "</h2>";
    if (!e.description.empty()) h << "<p>" << html_escape(e.description) << ".</p>";
    h << "<ul><li>state: <span class=\"" << state_name(e.state) << "\">" << state_name(e.state)
      << "</span>" << (e.reason.empty() ? "" : ": " + html_escape(e.reason)) << " ("
      << html_escape(fmt_seconds(e.seconds)) << ")</li><li>command: <code>"
      << html_escape(e.command) << "</code></li><li>data: " << html_escape(e.data)
      << "</li><li>split: " << html_escape(e.split) << "</li></ul>\n";
    const auto figs = figures_of(e.id);
    if (!figs.empty()) {
      h << "<table><tr><th>thesis</th><th>measure</th><th>thesis value</th><th>ours</th>"
           "<th>our key</th><th>note</th></tr>\n";
      for (const auto* f : figs) {
        auto v = our_value(e, f->ours);
        h << "<tr><td>" << html_escape(f->table) << "</td><td>" << html_escape(f->measure)
          << "</td><td>" << html_escape(f->thesis) << "</td><td><b>"
          << html_escape(v ? *v
                           : (f->ours.empty()                      ? "not measured"
                              : e.state == ReportEntry::State::kOk ? "not in our data"
                                                                   : "-"))
          << "</b></td><td><code>" << html_escape(f->ours) << "</code></td><td>"
          << html_escape(f->note) << "</td></tr>\n";
      }
      h << "</table>\n";
    }
    if (e.state == ReportEntry::State::kOk && !e.outcome.metrics.empty()) {
      h << "<table><tr><th>metric</th><th>value</th></tr>";
      for (const auto& [k, v] : e.outcome.metrics)
        h << "<tr><td>" << html_escape(k) << "</td><td>" << html_escape(v) << "</td></tr>";
      h << "</table>\n";
    }
    const auto plots = entry_plots(e);
    if (!plots.empty()) {
      h << "<div class=\"plots\">";
      for (const auto& p : plots) h << "<figure>" << p.svg << "</figure>";
      h << "</div>\n";
    }
    if (!e.outcome.report.empty())
      h << "<details><summary>the task's own tables</summary><pre>" << html_escape(e.outcome.report)
        << "</pre></details>";
    h << "</section>\n";
  }
  h << "<section id=\"speed\"><h2>Speed</h2>";
  if (!r.bench_dir) {
    h << "<p>Not run: no <code>--bench-dir</code> was given.</p>";
  } else {
    h << "<p>Every <code>bench_*</code> in <code>" << html_escape(*r.bench_dir)
      << "</code>, each with <code>--quick</code>.</p><table><tr><th>bench</th><th>exit</th>"
         "<th>time</th><th>figures</th></tr>\n";
    for (const auto& b : r.benches) {
      h << "<tr><td>" << html_escape(b.name) << "</td><td>" << b.exit_code << "</td><td>"
        << html_escape(fmt_seconds(b.seconds)) << "</td><td>";
      for (const auto& l : b.lines) h << "<code>" << html_escape(l) << "</code><br>";
      if (b.lines.empty()) h << "no summary line<pre>" << html_escape(b.tail) << "</pre>";
      h << "</td></tr>\n";
    }
    h << "</table><div class=\"plots\">";
    for (const auto& p : bench_plots(r.benches)) h << "<figure>" << p.svg << "</figure>";
    h << "</div>";
  }
  h << "</section></body></html>\n";
  return h.str();
}

Status write_report(const EvalReport& r, const std::string& dir) {
  std::error_code ec;
  fs::create_directories(fs::path(dir) / "plots", ec);
  if (ec) return Status::IoError("cannot create " + dir + "/plots: " + ec.message());
  auto write = [&](const fs::path& p, const std::string& text) -> Status {
    std::ofstream f(p, std::ios::binary);
    f << text;
    f.close();
    if (!f) return Status::IoError("cannot write " + p.string());
    return Status::Ok();
  };
  for (const auto& e : r.entries) {
    const auto plots = entry_plots(e);
    for (size_t i = 0; i < plots.size(); ++i)
      if (Status s = write(fs::path(dir) / plot_file(e.id, i), plots[i].svg + "\n"); !s.ok())
        return s;
  }
  const auto bplots = bench_plots(r.benches);
  for (size_t i = 0; i < bplots.size(); ++i)
    if (Status s = write(fs::path(dir) / plot_file("speed", i), bplots[i].svg + "\n"); !s.ok())
      return s;
  if (Status s = write(fs::path(dir) / "report.md", report_markdown(r)); !s.ok()) return s;
  if (Status s = write(fs::path(dir) / "report.html", report_html(r)); !s.ok()) return s;
  return write(fs::path(dir) / "results.json", report_json(r).dump(2) + "\n");
}

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

std::string shell_quote(const std::string& s) {
  std::string o = "'";
  for (char c : s) o += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return o + "'";
}

// Runs one benchmark with --quick under `timeout`, keeping its summary lines: those that start
// with its name and hold two or more key=value figures (a header line may hold one by chance).
BenchEntry run_bench(const fs::path& exe, int timeout_s) {
  BenchEntry b;
  b.name = exe.filename().string();
  b.command = exe.string() + " --quick";
  const std::string cmd =
      "timeout " + std::to_string(timeout_s) + " " + shell_quote(exe.string()) + " --quick 2>&1";
  const auto t0 = std::chrono::steady_clock::now();
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) {
    b.exit_code = -1;
    b.tail = "could not start";
    return b;
  }
  std::string out;
  char buf[4096];
  while (size_t n = fread(buf, 1, sizeof buf, p)) out.append(buf, n);
  const int st = pclose(p);
  b.exit_code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  b.seconds = seconds_since(t0);
  std::istringstream in(out);
  std::string line;
  std::vector<std::string> all;
  while (std::getline(in, line)) {
    all.push_back(line);
    if (line.rfind(b.name + ":", 0) == 0 &&
        (key_values(line).size() >= 2 || line.find("skipped") != std::string::npos))
      b.lines.push_back(line);
  }
  if (b.lines.empty() || b.exit_code != 0)
    for (size_t i = all.size() > 8 ? all.size() - 8 : 0; i < all.size(); ++i)
      b.tail += all[i] + "\n";
  return b;
}

std::string utc_now() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char b[32];
  std::strftime(b, sizeof b, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return b;
}

void usage_all(std::FILE* f) {
  std::fprintf(
      f,
      "usage: hri eval all --out DIR [--fast] [--only a,b] [--bench-dir DIR] [--seed N]\n"
      "                    [--data-root DIR] [--bench-timeout S]\n"
      "Runs every registered task on its default data (--data-root, default "
      "../shared/data,\n"
      "and the simulated protocols) and writes DIR/report.md, DIR/report.html and\n"
      "DIR/results.json. --only keeps those tasks or entries (e.g. skin,motion-utkinect);\n"
      "--fast runs each task's quick protocol (multimodal --fast); --bench-dir runs every\n"
      "bench_* there with --quick (each at most --bench-timeout s, default 900).\n"
      "Exit 0, 1 when a task failed, 2 for bad usage.\n");
}

}  // namespace

int run_eval_all(const std::vector<std::string>& args) {
  std::optional<std::string> out_dir, bench_dir;
  std::string data_root = "../shared/data";
  std::vector<std::string> only;
  bool fast = false;
  std::uint64_t seed = 1;
  int bench_timeout = 900;
  std::string command = "hri eval all";
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& f = args[i];
    command += " " + f;
    auto value = [&]() -> std::optional<std::string> {
      if (i + 1 >= args.size()) {
        std::fprintf(stderr, "hri eval all: %s needs a value\n", f.c_str());
        return std::nullopt;
      }
      command += " " + args[i + 1];
      return args[++i];
    };
    if (f == "--help" || f == "-h") {
      usage_all(stdout);
      return 0;
    } else if (f == "--fast") {
      fast = true;
    } else if (f == "--out") {
      if (!(out_dir = value())) return 2;
    } else if (f == "--bench-dir") {
      if (!(bench_dir = value())) return 2;
    } else if (f == "--data-root") {
      auto v = value();
      if (!v) return 2;
      data_root = *v;
    } else if (f == "--only") {
      auto v = value();
      if (!v) return 2;
      std::stringstream ss(*v);
      std::string item;
      while (std::getline(ss, item, ','))
        if (!item.empty()) only.push_back(item);
    } else if (f == "--seed" || f == "--bench-timeout") {
      auto v = value();
      if (!v) return 2;
      try {
        size_t used = 0;
        const unsigned long long n = std::stoull(*v, &used);
        if (used != v->size()) throw std::invalid_argument(*v);
        if (f == "--seed")
          seed = n;
        else
          bench_timeout = static_cast<int>(std::min<unsigned long long>(n, 86400));
      } catch (const std::exception&) {
        std::fprintf(stderr, "hri eval all: %s takes a whole number, not '%s'\n", f.c_str(),
                     v->c_str());
        return 2;
      }
    } else {
      std::fprintf(stderr, "hri eval all: unknown option '%s'\n", f.c_str());
      usage_all(stderr);
      return 2;
    }
  }
  if (!out_dir) {
    std::fprintf(stderr, "hri eval all: --out DIR is required\n");
    usage_all(stderr);
    return 2;
  }

  // The entries to run: the plan's rows of every registered task, in the table's order, then
  // any task without a row, with its own default.
  struct Planned {
    std::string id, dataset, data, split;
    const EvalTask* task;
    bool has_fast, reads_default;
  };
  std::vector<Planned> planned;
  const auto& tasks = eval_tasks();
  for (const auto& t : tasks) {
    bool any = false;
    for (const auto& row : kPlan)
      if (row.task == t.name) {
        planned.push_back(
            {row.id, row.dataset, row.data, row.split, &t, row.has_fast, row.reads_default});
        any = true;
      }
    if (!any)
      planned.push_back({t.name, "", "the task's default (" + t.data_format + ")",
                         "as the task documents (no plan row in server/eval_report.cpp)", &t, false,
                         false});
  }
  if (!only.empty()) {
    for (const auto& o : only) {
      const bool known = std::any_of(planned.begin(), planned.end(), [&](const Planned& p) {
        return p.id == o || p.task->name == o;
      });
      if (!known) {
        std::string names;
        for (const auto& p : planned) names += (names.empty() ? "" : ", ") + p.id;
        std::fprintf(stderr, "hri eval all: --only names '%s', which is no task or entry (%s)\n",
                     o.c_str(), names.c_str());
        return 2;
      }
    }
    planned.erase(std::remove_if(planned.begin(), planned.end(),
                                 [&](const Planned& p) {
                                   return std::none_of(only.begin(), only.end(), [&](auto& o) {
                                     return p.id == o || p.task->name == o;
                                   });
                                 }),
                  planned.end());
  }

  EvalReport report;
  report.command = command;
  report.started = utc_now();
  report.fast = fast;
  report.seed = seed;
  report.data_root = data_root;
  report.complete = false;
  const auto t0 = std::chrono::steady_clock::now();
  bool any_failed = false;
  for (size_t i = 0; i < planned.size(); ++i) {
    const Planned& p = planned[i];
    ReportEntry e;
    e.id = p.id;
    e.task = p.task->name;
    e.description = p.task->description;
    e.data = p.data;
    e.split = p.split;
    EvalArgs a;
    a.task = p.task->name;
    a.seed = seed;
    a.fast = fast && p.has_fast;
    e.command = "hri eval " + a.task;
    std::optional<std::string> folder;  // the data folder that must exist
    if (!p.dataset.empty()) {
      folder = (fs::path(data_root) / p.dataset).string();
      e.data += " (" + *folder + (p.reads_default ? ", the task's own default path" : "") + ")";
      if (!p.reads_default) {
        a.data = folder;
        e.command += " --data " + *a.data;
      }
    }
    if (a.fast) e.command += " --fast";
    e.command += " --seed " + std::to_string(seed);
    std::fprintf(stderr, "hri eval all: [%zu/%zu] %s: %s (elapsed %.0f s)\n", i + 1, planned.size(),
                 e.id.c_str(), e.command.c_str(), seconds_since(t0));
    std::error_code ec;
    const auto t1 = std::chrono::steady_clock::now();
    if (folder && !fs::is_directory(*folder, ec)) {
      e.state = ReportEntry::State::kSkipped;
      e.reason = "data folder " + *folder + " is missing";
      std::fprintf(stderr, "hri eval all: [%zu/%zu] %s SKIPPED: %s\n", i + 1, planned.size(),
                   e.id.c_str(), e.reason.c_str());
    } else {
      try {
        auto res = p.task->run(a);
        if (res.ok()) {
          e.outcome = std::move(*res);
        } else {
          e.state = ReportEntry::State::kFailed;
          e.reason = res.status().to_string();
        }
      } catch (const std::exception& ex) {
        e.state = ReportEntry::State::kFailed;
        e.reason = std::string("exception: ") + ex.what();
      }
      e.seconds = seconds_since(t1);
      if (e.state == ReportEntry::State::kFailed) {
        any_failed = true;
        std::fprintf(stderr, "hri eval all: [%zu/%zu] %s FAILED: %s\n", i + 1, planned.size(),
                     e.id.c_str(), e.reason.c_str());
      } else {
        std::fprintf(stderr, "hri eval all: [%zu/%zu] %s\n", i + 1, planned.size(),
                     eval_summary_line(e.task, e.outcome.metrics).c_str());
      }
    }
    for (const char* k : {"split", "protocol", "subset"})
      if (e.outcome.details.is_object() && e.outcome.details.contains(k) &&
          e.outcome.details[k].is_string())
        e.split += "; the task says: " + e.outcome.details[k].get<std::string>();
    report.entries.push_back(std::move(e));
    report.seconds = seconds_since(t0);
    if (Status s = write_report(report, *out_dir); !s.ok())
      std::fprintf(stderr, "hri eval all: %s\n", s.to_string().c_str());
  }

  if (bench_dir) {
    report.bench_dir = bench_dir;
    std::vector<fs::path> exes;
    std::error_code ec;
    for (const auto& d : fs::directory_iterator(*bench_dir, ec)) {
      const auto name = d.path().filename().string();
      if (name.rfind("bench_", 0) == 0 && d.is_regular_file(ec) &&
          (d.status(ec).permissions() & fs::perms::owner_exec) != fs::perms::none)
        exes.push_back(d.path());
    }
    std::sort(exes.begin(), exes.end());
    if (ec || exes.empty())
      std::fprintf(stderr, "hri eval all: no bench_* executables in %s\n", bench_dir->c_str());
    for (size_t i = 0; i < exes.size(); ++i) {
      std::fprintf(stderr, "hri eval all: bench [%zu/%zu] %s --quick (elapsed %.0f s)\n", i + 1,
                   exes.size(), exes[i].filename().c_str(), seconds_since(t0));
      report.benches.push_back(run_bench(exes[i], bench_timeout));
      for (const auto& l : report.benches.back().lines)
        std::fprintf(stderr, "hri eval all:   %s\n", l.c_str());
      report.seconds = seconds_since(t0);
      if (Status s = write_report(report, *out_dir); !s.ok())
        std::fprintf(stderr, "hri eval all: %s\n", s.to_string().c_str());
    }
  }
  report.seconds = seconds_since(t0);
  report.complete = true;
  if (Status s = write_report(report, *out_dir); !s.ok()) {
    std::fprintf(stderr, "hri eval all: %s\n", s.to_string().c_str());
    return 1;
  }
  int skipped = 0;
  for (const auto& e : report.entries) skipped += e.state == ReportEntry::State::kSkipped;
  std::printf("hri eval all: %zu entries (%d skipped%s) in %.0f s, %s mode; report in %s\n",
              report.entries.size(), skipped, any_failed ? ", some FAILED" : "", report.seconds,
              fast ? "fast" : "full", (fs::path(*out_dir) / "report.html").c_str());
  return any_failed ? 1 : 0;
}

}  // namespace hri
