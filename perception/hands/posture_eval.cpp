#include "perception/hands/posture_eval.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <set>

#include "perception/hands/hand_depth.h"
#include "perception/hands/postures.h"
#include "perception/sim/sim_source.h"
#include "perception/vision/image_io.h"
#include "perception/vision/ntu_dataset.h"
#include "perception/vision/skin_model.h"

namespace hri {

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

struct Sample {
  std::string cls;      // label
  std::string subject;  // NTU subject, "" for the digits
  std::string id;       // file, for the report
  bool found = false;
  PostureShape shape;
  double shape_ms = 0;
  bool test = true;  // digits: which part of the split
};

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

std::uint64_t fnv1a(const std::string& s) {
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
  return h;
}

// Class labels in a natural order: G1 < G2 < G10.
bool natural_less(const std::string& a, const std::string& b) {
  auto num = [](const std::string& s) {
    std::size_t i = 0;
    while (i < s.size() && !std::isdigit(static_cast<unsigned char>(s[i]))) ++i;
    return std::make_pair(s.substr(0, i), i < s.size() ? std::stol(s.substr(i)) : -1L);
  };
  return num(a) < num(b);
}

// `subjects` empty: every subject under root; else only those (NotFound naming a missing one).
Result<std::vector<Sample>> ntu_samples(const std::string& root, const PostureOptions& o,
                                        const std::vector<std::string>& subjects) {
  Result<std::vector<NtuCase>> cases = list_ntu_cases(root);
  if (!cases.ok()) return cases.status();
  for (const std::string& want : subjects)
    if (std::none_of(cases->begin(), cases->end(),
                     [&](const NtuCase& c) { return c.subject == want; }))
      return Status::NotFound("postures: no subject '" + want + "' under '" + root + "'");
  std::vector<Sample> out;
  for (const NtuCase& c : *cases) {
    if (!subjects.empty() &&
        std::find(subjects.begin(), subjects.end(), c.subject) == subjects.end())
      continue;
    Result<Frame> f = load_ntu_frame(c);
    if (!f.ok()) return f.status();
    Sample s;
    s.cls = c.gesture;
    s.subject = c.subject;
    s.id = c.subject + "/" + c.gesture + "/" + std::to_string(c.variation);
    const auto t0 = Clock::now();
    Result<HandDetection> h = detect_hand_by_depth(*f);
    if (!h.ok()) return h.status();
    if (h->found) {
      Result<PostureShapeResult> r = extract_posture_shape(*f, {h->u, h->v, h->depth_m}, o);
      if (!r.ok()) return Status::InvalidArgument(s.id + ": " + r.status().message());
      s.found = r->found;
      s.shape = std::move(r->shape);
    }
    s.shape_ms = ms_since(t0);
    out.push_back(std::move(s));
  }
  return out;
}

bool is_digits_layout(const std::string& root) {
  std::error_code ec;
  for (int d = 0; d <= 9; ++d)
    if (fs::is_directory(fs::path(root) / std::to_string(d), ec)) return true;
  return false;
}

Result<std::vector<Sample>> digit_samples(const std::string& root, const PostureOptions& o,
                                          std::uint64_t seed, bool split) {
  Result<SkinModel> skin = SkinModel::builtin();
  if (!skin.ok()) return skin.status();
  std::vector<Sample> out;
  for (int d = 0; d <= 9; ++d) {
    const fs::path dir = fs::path(root) / std::to_string(d);
    std::error_code ec;
    if (!fs::is_directory(dir, ec)) continue;
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir)) {
      std::string ext = e.path().extension().string();
      std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
      if (ext == ".jpg" || ext == ".jpeg" || ext == ".png") files.push_back(e.path());
    }
    std::sort(files.begin(), files.end());
    for (const fs::path& p : files) {
      cv::Mat img = vision::read_image(p.string(), vision::ImageMode::kColour);
      if (img.empty()) return Status::InvalidArgument("cannot decode image '" + p.string() + "'");
      Sample s;
      s.cls = std::to_string(d);
      s.id = std::to_string(d) + "/" + p.filename().string();
      s.test = !split || splitmix64(seed * 0x9E3779B97F4A7C15ull + fnv1a(s.id)) % 100 < 30;
      const auto t0 = Clock::now();
      cv::Mat cont = img.isContinuous() ? img : img.clone();
      std::vector<std::uint8_t> mask(static_cast<std::size_t>(cont.cols) * cont.rows);
      skin->skin_mask(cont.data, cont.cols, cont.rows, static_cast<int>(cont.step), mask.data());
      cv::Mat m(cont.rows, cont.cols, CV_8U, mask.data());
      cv::morphologyEx(m, m, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_RECT, {3, 3}));
      cv::Mat labels, stats, cent;
      const int n = cv::connectedComponentsWithStats(m, labels, stats, cent, 8, CV_32S);
      int best = 0;
      for (int i = 1; i < n; ++i)
        if (!best || stats.at<int>(i, cv::CC_STAT_AREA) > stats.at<int>(best, cv::CC_STAT_AREA))
          best = i;
      if (best) {
        cv::Mat keep = labels == best;
        std::vector<std::uint8_t> km(keep.datastart, keep.dataend);
        Result<PostureShapeResult> r = posture_shape_from_mask(km, keep.cols, keep.rows, o);
        if (!r.ok()) return Status::InvalidArgument(s.id + ": " + r.status().message());
        s.found = r->found;
        s.shape = std::move(r->shape);
      }
      s.shape_ms = ms_since(t0);
      out.push_back(std::move(s));
    }
  }
  if (out.empty()) return Status::NotFound("no digit images under '" + root + "'");
  return out;
}

struct Tally {
  std::vector<std::string> classes;
  std::map<std::string, std::map<std::string, int>> confusion;  // truth -> said -> count
  std::vector<double> ms;
  int correct = 0, total = 0;
};

// Tests `test` against templates made from `train` (every found shape).
Status run_fold(const std::vector<const Sample*>& train, const std::vector<const Sample*>& test,
                const PostureOptions& o, Tally& t, std::size_t& templates_used) {
  std::vector<PostureTemplate> tmpl;
  for (const Sample* s : train)
    if (s->found) tmpl.push_back({s->cls, s->id, kGenericOwner, s->shape.edges});
  if (tmpl.empty()) return Status::InvalidArgument("postures: no training shapes");
  templates_used = std::max(templates_used, tmpl.size());
  PostureRecognizer rec(o);
  Status st = rec.set_templates(std::move(tmpl));
  if (!st.ok()) return st;
  for (const Sample* s : test) {
    std::string said = "none";
    double ms = s->shape_ms;
    if (s->found) {
      const auto t0 = Clock::now();
      Result<PostureResult> r = rec.recognize_shape(s->shape);
      ms += ms_since(t0);
      if (!r.ok()) return r.status();
      if (r->hand_found) said = r->name;
    }
    t.ms.push_back(ms);
    ++t.confusion[s->cls][said];
    ++t.total;
    if (said == s->cls) ++t.correct;
  }
  return Status::Ok();
}

std::string confusion_table(const Tally& t) {
  std::string out = "truth \\ said";
  char b[64];
  for (const std::string& c : t.classes) {
    std::snprintf(b, sizeof b, " %5s", c.c_str());
    out += b;
  }
  out += "  none  recall\n";
  for (const std::string& r : t.classes) {
    std::snprintf(b, sizeof b, "%-12s", r.c_str());
    out += b;
    int row = 0, ok = 0;
    auto it = t.confusion.find(r);
    for (const std::string& c : t.classes) {
      const int n = it == t.confusion.end() || !it->second.count(c) ? 0 : it->second.at(c);
      row += n;
      if (c == r) ok = n;
      std::snprintf(b, sizeof b, " %5d", n);
      out += b;
    }
    const int none =
        it == t.confusion.end() || !it->second.count("none") ? 0 : it->second.at("none");
    row += none;
    std::snprintf(b, sizeof b, " %5d  %.3f\n", none, row ? static_cast<double>(ok) / row : 0.0);
    out += b;
  }
  return out;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// ---- Simulated holds ----

struct SimPerson {
  double height_m = 1.75;
  const char* build = "average";
  const char* skin = "medium";
  double x = 1.6, y = 0;
};

struct SimHold {
  std::string name, variant;
  bool left = false;
};

const std::vector<SimHold>& sim_holds() {
  static const std::vector<SimHold> h = [] {
    std::vector<SimHold> v;
    for (const std::string& n : kGenericPostureNames)
      v.push_back({n, n == "stop" ? "a" : "", false});
    v.push_back({"stop", "b", true});  // the same flat hand, the left one: the mirror image
    return v;
  }();
  return h;
}

std::string sim_scenario_json(const SimPerson& p, double hold_s) {
  nlohmann::json script = nlohmann::json::array();
  for (const SimHold& h : sim_holds()) {
    nlohmann::json e = {{"id", h.name + (h.variant.empty() ? "" : "_" + h.variant)},
                        {"action", "hold_posture"},
                        {"posture", h.name},
                        {"duration_s", hold_s},
                        {"hand", h.left ? "left" : "right"}};
    if (script.empty())
      e["t"] = 0.5;
    else
      e["delay_s"] = 0.5;
    script.push_back(e);
  }
  const double dur = 0.5 + static_cast<double>(sim_holds().size()) * (hold_s + 1.5) + 0.5;
  nlohmann::json j = {{"format", "hri-scenario/1"},
                      {"name", "postures"},
                      {"duration_s", dur},
                      {"start_time_us", 1700000000000000},
                      {"people",
                       {{{"id", "p"},
                         {"height_m", p.height_m},
                         {"build", p.build},
                         {"skin", p.skin},
                         {"start", {{"x", p.x}, {"y", p.y}, {"facing_deg", 180}}}}}},
                      {"script", script}};
  return j.dump();
}

struct SimHoldFrame {
  std::string name, variant;
  int hold_index = 0;  // frame within the hold
  FramePtr frame;
  HandObservation hand;
};

// Every frame of every hold phase, with the hand's pixel and depth from the truth (palm centre
// projected; its depth reading, or its z when the pixel has none).
Result<std::vector<SimHoldFrame>> render_sim_holds(const SimPerson& p, std::uint64_t seed,
                                                   double hold_s) {
  SourceOptions so;
  so.realtime = false;
  so.fast_speech = true;
  so.seed = seed;
  const std::string path =
      (fs::temp_directory_path() /
       ("hri-postures-" + std::to_string(::getpid()) + "-" + std::to_string(seed) + ".json"))
          .string();
  {
    std::ofstream f(path);
    f << sim_scenario_json(p, hold_s);
  }
  auto src = sim::open_sim(path, so);
  std::error_code ec;
  fs::remove(path, ec);
  if (!src.ok()) return src.status();
  std::vector<SimHoldFrame> out;
  std::map<std::string, int> seen;
  for (;;) {
    Result<FramePtr> fr = (*src)->next(std::chrono::milliseconds(1000));
    if (!fr.ok()) {
      if (fr.status().code() == Status::Code::kNotFound) break;
      return fr.status();
    }
    const nlohmann::json t = nlohmann::json::parse((*fr)->truth_json);
    const nlohmann::json& person = t["people"][0];
    for (const nlohmann::json& a : person["actions"]) {
      if (a.value("phase", "") != "hold" || !a.contains("id")) continue;
      const std::string id = a["id"];
      for (const SimHold& h : sim_holds()) {
        if (id != h.name + (h.variant.empty() ? "" : "_" + h.variant)) continue;
        const nlohmann::json& pos = person["hands"][h.left ? "left" : "right"]["position"];
        const Vec3 room{pos[0].get<double>(), pos[1].get<double>(), pos[2].get<double>()};
        const Vec3 c = (*fr)->camera.to_camera(room);
        if (c.z <= 0) continue;
        const auto px = (*fr)->camera.project(c);
        const int u = static_cast<int>(std::lround(px[0])),
                  v = static_cast<int>(std::lround(px[1]));
        if (u < 0 || v < 0 || u >= (*fr)->width() || v >= (*fr)->height()) continue;
        const std::uint16_t d = (*fr)->depth_at(u, v);
        out.push_back({h.name, h.variant, seen[id]++, *fr, {px[0], px[1], d ? d / 1000.0 : c.z}});
      }
    }
  }
  return out;
}

const SimPerson kTemplatePerson{1.75, "average", "medium", 1.6, 0};
constexpr std::uint64_t kTemplateSeed = 1;
constexpr double kTemplateHold = 1.5;

// The people and seeds of the simulated evaluation: none is the template person.
const std::vector<std::pair<SimPerson, std::uint64_t>>& sim_test_people() {
  static const std::vector<std::pair<SimPerson, std::uint64_t>> v = {
      {{1.62, "slim", "light", 1.4, 0.1}, 11},
      {{1.90, "broad", "dark", 1.9, -0.15}, 12},
      {{1.70, "average", "medium_dark", 1.7, 0.2}, 13},
  };
  return v;
}

Result<EvalOutcome> eval_postures_sim(const EvalArgs& args, const PostureOptions& o) {
  std::vector<PostureTemplate> templates = generic_posture_templates();
  if (templates.empty()) return generic_posture_templates_status();
  PostureRecognizer rec(o);
  Status st = rec.set_templates(templates);
  if (!st.ok()) return st;
  Tally t;
  for (const std::string& n : kGenericPostureNames) t.classes.push_back(n);
  int stable_ok = 0, stable_total = 0;
  for (const auto& [person, seed] : sim_test_people()) {
    Result<std::vector<SimHoldFrame>> frames =
        render_sim_holds(person, seed + 1000 * (args.seed - 1), 2.0);
    if (!frames.ok()) return frames.status();
    for (const SimHoldFrame& f : *frames) {
      if (f.hold_index == 0) rec.reset();
      const auto t0 = Clock::now();
      Result<PostureResult> r = rec.recognize(*f.frame, f.hand);
      t.ms.push_back(ms_since(t0));
      if (!r.ok()) return r.status();
      const std::string said = r->hand_found ? r->name : "none";
      ++t.confusion[f.name][said];
      ++t.total;
      t.correct += said == f.name;
      if (r->stable) {
        ++stable_total;
        stable_ok += said == f.name;
      }
    }
  }
  EvalOutcome out;
  const double acc = t.total ? static_cast<double>(t.correct) / t.total : 0.0;
  char b[256];
  std::snprintf(b, sizeof b,
                "dataset: simulated holds (3 people and seeds not used for the templates)\n"
                "stable results: %d, of which correct %d\n",
                stable_total, stable_ok);
  out.report = b + confusion_table(t);
  auto f = [&](const char* fmt, double v) {
    std::snprintf(b, sizeof b, fmt, v);
    return std::string(b);
  };
  out.metrics = {{"accuracy", f("%.4f", acc)},
                 {"error", f("%.4f", 1 - acc)},
                 {"ms_per_frame", f("%.2f", median(t.ms))},
                 {"frames", std::to_string(t.total)},
                 {"templates", std::to_string(templates.size())}};
  out.details = {{"dataset", "sim"}, {"accuracy", acc}, {"confusion", t.confusion}};
  return out;
}

}  // namespace

Result<EvalOutcome> eval_postures(const EvalArgs& args) {
  const PostureOptions o;
  if (!args.data) {
    if (!args.train_subjects.empty() || !args.data_subjects.empty())
      return Status::InvalidArgument("postures: --train-subjects / --data-subjects need --data");
    if (args.train)
      return Status::InvalidArgument(
          "postures: the simulated protocol uses the generic templates; "
          "--train needs --data");
    return eval_postures_sim(args, o);
  }
  const std::string& data = *args.data;
  std::error_code ec;
  const bool ntu = fs::is_directory(fs::path(data) / "Image", ec);
  if (!ntu && !is_digits_layout(data))
    return Status::InvalidArgument("postures: '" + data +
                                   "' is neither the NTU layout (Image/, Depth/) nor digit "
                                   "folders 0..9");
  if (!ntu && (!args.train_subjects.empty() || !args.data_subjects.empty()))
    return Status::InvalidArgument(
        "postures: the sign-language digits carry no subject ids; drop --train-subjects / "
        "--data-subjects");
  Result<std::vector<Sample>> samples = ntu ? ntu_samples(data, o, args.data_subjects)
                                            : digit_samples(data, o, args.seed, !args.train);
  if (!samples.ok()) return samples.status();
  std::vector<Sample> train_samples;
  if (args.train) {
    Result<std::vector<Sample>> tr = ntu ? ntu_samples(*args.train, o, args.train_subjects)
                                         : digit_samples(*args.train, o, args.seed, false);
    if (!tr.ok()) return tr.status();
    train_samples = std::move(*tr);
  }

  Tally t;
  std::set<std::string> cls;
  for (const Sample& s : *samples) cls.insert(s.cls);
  t.classes.assign(cls.begin(), cls.end());
  std::sort(t.classes.begin(), t.classes.end(), natural_less);
  std::size_t templates_used = 0;
  std::string protocol;
  int found = 0, tested = 0;

  auto count_found = [&](const std::vector<const Sample*>& test) {
    for (const Sample* s : test) {
      ++tested;
      found += s->found;
    }
  };
  if (args.train) {
    std::set<std::string> train_subjects;
    std::vector<const Sample*> tr, te;
    for (const Sample& s : train_samples) {
      tr.push_back(&s);
      train_subjects.insert(s.subject);
    }
    for (const Sample& s : *samples)
      if (!ntu || !train_subjects.count(s.subject)) te.push_back(&s);
    if (te.empty())
      return Status::InvalidArgument("postures: every --data subject is also in --train");
    count_found(te);
    Status st = run_fold(tr, te, o, t, templates_used);
    if (!st.ok()) return st;
    protocol = ntu ? "templates from --train subjects, tested on the --data subjects not among them"
                   : "templates from all of --train, tested on all of --data";
  } else if (ntu) {
    std::set<std::string> subjects;
    for (const Sample& s : *samples) subjects.insert(s.subject);
    if (subjects.size() < 2)
      return Status::InvalidArgument("postures: leave-one-subject-out needs two subjects");
    for (const std::string& held : subjects) {
      std::vector<const Sample*> tr, te;
      for (const Sample& s : *samples) (s.subject == held ? te : tr).push_back(&s);
      count_found(te);
      Status st = run_fold(tr, te, o, t, templates_used);
      if (!st.ok()) return st;
    }
    protocol = "leave-one-subject-out over " + std::to_string(subjects.size()) + " subjects";
  } else {
    std::vector<const Sample*> tr, te;
    for (const Sample& s : *samples) (s.test ? te : tr).push_back(&s);
    count_found(te);
    Status st = run_fold(tr, te, o, t, templates_used);
    if (!st.ok()) return st;
    protocol = "seeded 70/30 split by image (seed " + std::to_string(args.seed) +
               "); no subject ids, so test people may also appear among the templates";
  }

  EvalOutcome out;
  const double acc = t.total ? static_cast<double>(t.correct) / t.total : 0.0;
  const double ms = median(t.ms);
  char b[256];
  out.report =
      std::string(ntu ? "dataset: NTU Kinect hand gestures" : "dataset: sign language digits") +
      "\nprotocol: " + protocol + "\n";
  std::snprintf(b, sizeof b, "hand found in %d of %d test frames; templates per fold: up to %zu\n",
                found, tested, templates_used);
  out.report += b;
  out.report += confusion_table(t);
  auto f = [&](const char* fmt, double v) {
    std::snprintf(b, sizeof b, fmt, v);
    return std::string(b);
  };
  out.metrics = {{"accuracy", f("%.4f", acc)},
                 {"ms_per_frame", f("%.2f", ms)},
                 {"frames", std::to_string(t.total)},
                 {"templates", std::to_string(templates_used)}};
  out.details = {{"dataset", ntu ? "ntu" : "digits"},
                 {"protocol", protocol},
                 {"accuracy", acc},
                 {"ms_per_frame", ms},
                 {"frames", t.total},
                 {"hand_found", found},
                 {"confusion", t.confusion}};
  return out;
}

}  // namespace hri

namespace hri {

int posture_templates_command(const std::vector<std::string>& args) {
  std::string out_path;
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--out" && i + 1 < args.size()) {
      out_path = args[++i];
    } else {
      std::fprintf(stderr, "usage: hri posture-templates --out FILE\n");
      return 2;
    }
  }
  if (out_path.empty()) {
    std::fprintf(stderr, "usage: hri posture-templates --out FILE\n");
    return 2;
  }
  Result<std::vector<SimHoldFrame>> frames =
      render_sim_holds(kTemplatePerson, kTemplateSeed, kTemplateHold);
  if (!frames.ok()) {
    std::fprintf(stderr, "hri posture-templates: %s\n", frames.status().message().c_str());
    return 1;
  }
  // Per hold: the shapes of frames 10, 20, 30 of the hold; the medoid is the template.
  std::vector<PostureTemplate> out;
  for (const SimHold& h : sim_holds()) {
    std::vector<std::vector<std::uint8_t>> shapes;
    for (const SimHoldFrame& f : *frames) {
      if (f.name != h.name || f.variant != h.variant || f.hold_index % 10 != 0 || f.hold_index == 0)
        continue;
      Result<PostureShapeResult> s = extract_posture_shape(*f.frame, f.hand);
      if (s.ok() && s->found) shapes.push_back(s->shape.edges);
    }
    Result<PostureTemplate> m = medoid_posture_template(shapes, h.name, h.variant, kGenericOwner);
    if (!m.ok()) {
      std::fprintf(stderr, "hri posture-templates: %s\n", m.status().message().c_str());
      return 1;
    }
    out.push_back(*m);
  }
  const nlohmann::json prov = {
      {"made_by", "hri posture-templates"},
      {"source", "simulator (perception/sim), hold_posture of every generic posture"},
      {"person",
       {{"height_m", kTemplatePerson.height_m},
        {"build", kTemplatePerson.build},
        {"skin", kTemplatePerson.skin},
        {"x", kTemplatePerson.x}}},
      {"seed", kTemplateSeed},
      {"frames", "medoid of hold frames 10, 20, 30 (30 fps)"},
      {"stop_b", "the left hand"}};
  std::ofstream f(out_path);
  f << posture_templates_to_json(out, prov);
  if (!f) {
    std::fprintf(stderr, "hri posture-templates: cannot write '%s'\n", out_path.c_str());
    return 1;
  }
  std::printf("wrote %zu templates to %s\n", out.size(), out_path.c_str());
  return 0;
}

}  // namespace hri
