#include "perception/vision/vision_eval.h"

#include <algorithm>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "perception/vision/face_detector.h"
#include "perception/vision/ntu_dataset.h"
#include "perception/vision/skin_model.h"
#include "perception/vision/vision_internal.h"

namespace hri {

namespace {

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

std::string skin_csv_path(const std::string& dir_or_file) {
  std::error_code ec;
  if (std::filesystem::is_directory(dir_or_file, ec))
    return (std::filesystem::path(dir_or_file) / "skin_nonskin.csv").string();
  return dir_or_file;
}

std::string counts_table(const SkinCounts& c) {
  char b[512];
  std::snprintf(b, sizeof b,
                "                 said skin  said non-skin\n"
                "  skin          %10lld  %13lld\n"
                "  non-skin      %10lld  %13lld\n"
                "  precision=%.4f recall=%.4f F1=%.4f\n",
                static_cast<long long>(c.tp), static_cast<long long>(c.fn),
                static_cast<long long>(c.fp), static_cast<long long>(c.tn), c.precision(),
                c.recall(), c.f1());
  return b;
}

nlohmann::json counts_json(const SkinCounts& c) {
  return {{"tp", c.tp},
          {"fp", c.fp},
          {"tn", c.tn},
          {"fn", c.fn},
          {"precision", c.precision()},
          {"recall", c.recall()},
          {"f1", c.f1()}};
}

struct SkinSplit {
  std::vector<SkinSample> fit, held_out;
};
SkinSplit split_skin(const std::vector<SkinSample>& all, std::uint64_t seed) {
  SkinSplit s;
  for (std::size_t i = 0; i < all.size(); ++i)
    (skin_split_is_held_out(seed, all[i]) ? s.held_out : s.fit).push_back(all[i]);
  return s;
}

}  // namespace

Result<EvalOutcome> eval_skin(const EvalArgs& args) {
  if (!args.data)
    return Status::InvalidArgument(
        "skin needs --data DIR (a folder with skin_nonskin.csv, e.g. "
        "../shared/data/skin-segmentation)");
  auto data = read_skin_csv(skin_csv_path(*args.data));
  if (!data.ok()) return data.status();
  std::vector<SkinSample> fit_on, test_on;
  std::string split;
  if (args.train) {
    auto train = read_skin_csv(skin_csv_path(*args.train));
    if (!train.ok()) return train.status();
    fit_on = std::move(train.value());
    test_on = std::move(data.value());
    split = "fit on all of --train, evaluated on all of --data";
  } else {
    auto s = split_skin(*data, args.seed);
    fit_on = std::move(s.fit);
    test_on = std::move(s.held_out);
    split = "seeded split (seed " + std::to_string(args.seed) +
            ", 30% of the distinct colours held out): fit on part A, evaluated on part B";
  }
  auto model = SkinModel::fit(fit_on);
  if (!model.ok()) return model.status();
  const SkinCounts fit_counts = model->evaluate(fit_on);
  const SkinCounts test_counts = model->evaluate(test_on);
  EvalOutcome out;
  out.report = "skin colour model: CIE Lab a-b histograms, " + std::to_string(model->bins()) + "x" +
               std::to_string(model->bins()) + " bins, Gaussian sigma " +
               fmt("%.2g", model->sigma_bins()) +
               " bins; decision p(ab|skin)/p(ab|non-skin) >= " + fmt("%.4g", model->threshold()) +
               " (threshold maximising F1 on the fitting part)\n";
  out.report += split + "\n";
  out.report +=
      "fitting part: " + std::to_string(fit_on.size()) + " samples\n" + counts_table(fit_counts);
  out.report += "evaluated part: " + std::to_string(test_on.size()) + " samples\n" +
                counts_table(test_counts);
  out.metrics = {{"precision", fmt("%.4f", test_counts.precision())},
                 {"recall", fmt("%.4f", test_counts.recall())},
                 {"f1", fmt("%.4f", test_counts.f1())},
                 {"threshold", fmt("%.4g", model->threshold())},
                 {"evaluated", std::to_string(test_on.size())}};
  out.details = {{"split", split},
                 {"bins", model->bins()},
                 {"sigma_bins", model->sigma_bins()},
                 {"threshold", model->threshold()},
                 {"fit", counts_json(fit_counts)},
                 {"evaluated", counts_json(test_counts)}};
  return out;
}

int skin_model_command(const std::vector<std::string>& args) {
  std::string data, out_path;
  std::uint64_t seed = 1;
  SkinFitOptions o;
  for (std::size_t i = 0; i < args.size(); ++i) {
    auto value = [&]() -> const std::string* {
      if (i + 1 >= args.size()) {
        std::fprintf(stderr, "hri skin-model: %s needs a value\n", args[i].c_str());
        return nullptr;
      }
      return &args[++i];
    };
    const std::string& f = args[i];
    const std::string* v = nullptr;
    try {
      if (f == "--data" && (v = value())) {
        data = *v;
      } else if (f == "--out" && (v = value())) {
        out_path = *v;
      } else if (f == "--seed" && (v = value())) {
        seed = std::stoull(*v);
      } else if (f == "--bins" && (v = value())) {
        o.bins = std::stoi(*v);
      } else if (f == "--sigma" && (v = value())) {
        o.sigma_bins = std::stod(*v);
      } else if (!v) {
        if (f == "--data" || f == "--out" || f == "--seed" || f == "--bins" || f == "--sigma")
          return 2;
        std::fprintf(stderr, "hri skin-model: unknown option '%s'\n", f.c_str());
        return 2;
      }
    } catch (const std::exception&) {
      std::fprintf(stderr, "hri skin-model: bad value '%s' for %s\n", v->c_str(), f.c_str());
      return 2;
    }
  }
  if (data.empty() || out_path.empty()) {
    std::fprintf(stderr,
                 "usage: hri skin-model --data DIR --out FILE [--seed N] [--bins N] [--sigma S]\n"
                 "fits the skin colour model on part A of the seeded split of "
                 "DIR/skin_nonskin.csv\n");
    return 2;
  }
  auto all = read_skin_csv(skin_csv_path(data));
  if (!all.ok()) {
    std::fprintf(stderr, "hri skin-model: %s\n", all.status().to_string().c_str());
    return 1;
  }
  const SkinSplit s = split_skin(*all, seed);
  auto model = SkinModel::fit(s.fit, o);
  if (!model.ok()) {
    std::fprintf(stderr, "hri skin-model: %s\n", model.status().to_string().c_str());
    return 1;
  }
  const SkinCounts fc = model->evaluate(s.fit), hc = model->evaluate(s.held_out);
  const std::string cmd = "hri skin-model --data " + data + " --out " + out_path + " --seed " +
                          std::to_string(seed) + " --bins " + std::to_string(o.bins) + " --sigma " +
                          fmt("%g", o.sigma_bins);
  nlohmann::json prov = {
      {"data", "UCI Skin Segmentation, skin_nonskin.csv (header b,g,r,skin; 1 skin, 2 non-skin)"},
      {"rows", all->size()},
      {"split",
       "by colour: held out when splitmix64(seed*0x9E3779B97F4A7C15 + (b<<16|g<<8|r)) % 100 < 30"},
      {"seed", seed},
      {"fit_rows", s.fit.size()},
      {"held_out_rows", s.held_out.size()},
      {"threshold_rule", "maximises F1 on the fitting part"},
      {"fit", counts_json(fc)},
      {"held_out", counts_json(hc)},
      {"command", cmd}};
  std::ofstream out(out_path, std::ios::binary | std::ios::trunc);
  out << model->to_json(prov.dump());
  out.close();
  if (!out) {
    std::fprintf(stderr, "hri skin-model: cannot write '%s'\n", out_path.c_str());
    return 1;
  }
  std::printf("wrote %s: threshold %.4g; held-out precision=%.4f recall=%.4f (%zu samples)\n",
              out_path.c_str(), model->threshold(), hc.precision(), hc.recall(), s.held_out.size());
  return 0;
}

// ---------------------------------------------------------------------------------------------
// Faces

PersonRegion person_region(const Frame& f) {
  PersonRegion p;
  p.width = f.width();
  p.height = f.height();
  p.mask.assign(static_cast<std::size_t>(p.width) * p.height, 0);
  if (f.depth_mm.size() != p.mask.size()) return p;
  constexpr int kBinMm = 50, kBins = 8000 / kBinMm, kWindowBins = 300 / kBinMm;
  std::vector<int> hist(kBins, 0);
  for (std::uint16_t d : f.depth_mm)
    if (d > 0 && d < 8000) hist[d / kBinMm]++;
  const int need = static_cast<int>(0.04 * p.width * p.height);
  int layer = -1;
  for (int b = 0; b + kWindowBins <= kBins && layer < 0; ++b) {
    int sum = 0;
    for (int k = 0; k < kWindowBins; ++k) sum += hist[b + k];
    if (sum >= need) layer = b;
  }
  if (layer < 0) return p;
  const int lo = std::max(1, layer * kBinMm - 500), hi = layer * kBinMm + 300 + 600;
  const cv::Mat depth = vision::depth_mat(f);
  cv::Mat band = (depth >= lo) & (depth <= hi);
  // Bridge the Kinect's shadows (no reading beside a nearer hand or arm), then cut thin links.
  cv::morphologyEx(band, band, cv::MORPH_CLOSE,
                   cv::getStructuringElement(cv::MORPH_RECT, cv::Size(15, 15)));
  cv::morphologyEx(band, band, cv::MORPH_OPEN,
                   cv::getStructuringElement(cv::MORPH_RECT, cv::Size(5, 5)));
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(band, labels, stats, centroids, 8, CV_32S);
  int best = 0, best_area = 0;
  for (int i = 1; i < n; ++i)
    if (stats.at<int>(i, cv::CC_STAT_AREA) > best_area) {
      best = i;
      best_area = stats.at<int>(i, cv::CC_STAT_AREA);
    }
  if (best == 0) return p;
  cv::Mat region = labels == best;
  std::vector<std::uint16_t> ds;
  for (int y = 0; y < p.height; ++y) {
    const std::uint8_t* r = region.ptr<std::uint8_t>(y);
    for (int x = 0; x < p.width; ++x) {
      if (!r[x]) continue;
      p.mask[static_cast<std::size_t>(y) * p.width + x] = 1;
      if (p.bottom < p.top) p.top = y;
      p.bottom = y;
      if (const std::uint16_t d = f.depth_at(x, y)) ds.push_back(d);
    }
  }
  if (ds.empty()) return p;
  std::nth_element(ds.begin(), ds.begin() + static_cast<std::ptrdiff_t>(ds.size() / 2), ds.end());
  p.median_depth_m = ds[ds.size() / 2] / 1000.0;
  return p;
}

bool face_on_person(const PersonRegion& p, const Frame& f, double u, double v) {
  if (!p.found()) return false;
  const int x = static_cast<int>(u), y = static_cast<int>(v);
  if (x < 0 || y < 0 || x >= p.width || y >= p.height) return false;
  if (!p.mask[static_cast<std::size_t>(y) * p.width + x]) return false;
  if (y > p.top + (p.bottom - p.top) / 2) return false;
  std::vector<std::uint16_t> ds;
  for (int yy = std::max(0, y - 4); yy <= std::min(p.height - 1, y + 4); ++yy)
    for (int xx = std::max(0, x - 4); xx <= std::min(p.width - 1, x + 4); ++xx)
      if (p.mask[static_cast<std::size_t>(yy) * p.width + xx] && f.depth_at(xx, yy))
        ds.push_back(f.depth_at(xx, yy));
  if (ds.empty()) return false;
  std::nth_element(ds.begin(), ds.begin() + static_cast<std::ptrdiff_t>(ds.size() / 2), ds.end());
  return std::abs(ds[ds.size() / 2] / 1000.0 - p.median_depth_m) <= 0.4;
}

namespace {

// CPU time of this thread: the cost on one core, whatever else the machine runs.
double thread_cpu_ms() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec * 1e3 + t.tv_nsec / 1e6;
}

struct FaceTally {
  int frames = 0, one = 0, several = 0, false_ = 0, missed = 0;
  std::vector<double> ms;
  void add(int reported, int on_person, double t_ms) {
    ++frames;
    ms.push_back(t_ms);
    if (reported == 0)
      ++missed;
    else if (on_person < reported)
      ++false_;
    else if (reported == 1)
      ++one;
    else
      ++several;
  }
  double rate(int n) const { return frames ? static_cast<double>(n) / frames : 0.0; }
  double median_ms() const {
    if (ms.empty()) return 0;
    std::vector<double> v = ms;
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
    return v[v.size() / 2];
  }
  std::string row(const std::string& name) const {
    char b[256];
    std::snprintf(b, sizeof b, "  %-30s %6d  %6.3f  %7.3f  %6.3f  %7.3f  %8.1f\n", name.c_str(),
                  frames, rate(one), rate(several), rate(false_), rate(missed), median_ms());
    return b;
  }
  nlohmann::json json() const {
    return {{"frames", frames},      {"one", rate(one)},       {"several", rate(several)},
            {"false", rate(false_)}, {"missed", rate(missed)}, {"median_ms", median_ms()}};
  }
};

}  // namespace

Result<EvalOutcome> eval_faces(const EvalArgs& args) {
  if (args.train)
    return Status::InvalidArgument(
        "faces fits nothing, so --train is not used: its thresholds were tuned on subjects "
        "P1-P2, which are reported as the tuning split");
  if (!args.data)
    return Status::InvalidArgument(
        "faces needs --data DIR (NTU Kinect hand gesture layout, e.g. "
        "../shared/data/ntu-kinect-hand-gestures)");
  auto cases = list_ntu_cases(*args.data);
  if (!cases.ok()) return cases.status();
  cv::setNumThreads(1);  // one core: the times are per frame on one core (thread CPU time)
  if (cases->empty()) return Status::NotFound("no frames under '" + *args.data + "'");
  // Detectors: 0 raw, 1 refined with the cascades as the only candidate source, 2 refined with
  // the depth heads as a second source (the default detector).
  constexpr int kDetectors = 3;
  FaceDetectorOptions opts[kDetectors];
  opts[0].refine = false;
  opts[1].depth_heads = false;
  std::unique_ptr<FaceDetector> detectors[kDetectors];
  for (int d = 0; d < kDetectors; ++d) {
    auto det = FaceDetector::create(opts[d]);
    if (!det.ok()) return det.status();
    detectors[d] = std::move(det.value());
  }
  // [detector][split]: split 0 tuning, 1 held out.
  FaceTally tally[kDetectors][2];
  std::map<std::string, int> sources;  // accepted faces of the default detector, per source
  std::map<std::string, int> rejected;
  int no_person = 0;
  nlohmann::json per_frame = nlohmann::json::array();
  for (const auto& c : *cases) {
    auto frame = load_ntu_frame(c);
    if (!frame.ok()) return frame.status();
    const PersonRegion person = person_region(*frame);
    if (!person.found()) ++no_person;
    const bool tuning = std::find(kFaceTuningSubjects.begin(), kFaceTuningSubjects.end(),
                                  c.subject) != kFaceTuningSubjects.end();
    nlohmann::json fj = {{"case", c.subject + "/" + c.gesture + "/" + std::to_string(c.variation)}};
    for (int d = 0; d < kDetectors; ++d) {
      FaceDetector& det = *detectors[d];
      const double t0 = thread_cpu_ms();
      auto r = det.detect_all(*frame);
      const double ms = thread_cpu_ms() - t0;
      if (!r.ok()) return r.status();
      int on = 0;
      nlohmann::json boxes = nlohmann::json::array();
      for (const auto& face : r->faces) {
        const bool ok = face_on_person(person, *frame, face.box.x + face.box.w / 2,
                                       face.box.y + face.box.h / 2);
        on += ok;
        boxes.push_back({face.box.x, face.box.y, face.box.w, face.box.h, ok});
      }
      if (d == kDetectors - 1) {
        for (const auto& k : r->candidates)
          if (!k.rejected_by.empty()) rejected[k.rejected_by]++;
        for (const auto& face : r->faces)
          sources[face.cascade == "depth-head" ? "depth-head" : "cascade"]++;
      }
      tally[d][tuning ? 0 : 1].add(static_cast<int>(r->faces.size()), on, ms);
      fj[d == 0 ? "raw" : d == 1 ? "cascades" : "refined"] = boxes;
    }
    per_frame.push_back(fj);
  }
  EvalOutcome out;
  out.report =
      "faces on " + *args.data + " (" + std::to_string(cases->size()) +
      " frames, one seated person each)\n"
      "raw = haarcascade_frontalface_alt2 alone (scale 1.1, 3 neighbours, 40 px, equalised grey)\n"
      "cascades = alt2 + lbp frontal in skin/depth search regions (half size; full size where\n"
      "  the depth band's faces are small), CLAHE, skin and depth [1, 4] m gates, size from\n"
      "  depth, merged, one face per person\n"
      "refined = cascades + depth heads (top of a depth silhouette, confirmed by face skin and\n"
      "  hair above it) where no cascade face is on that person; the default detector\n"
      "ms/frame = median thread CPU time of a detection (one core)\n"
      "tuning split = subjects P1, P2 (thresholds chosen there); held out = the others\n"
      "  detector / split                frames     one  several   false   missed  ms/frame\n";
  const char* names[kDetectors] = {"raw", "cascades", "refined"};
  const char* splits[2] = {"tuning (P1-P2)", "held out"};
  for (int d = 0; d < kDetectors; ++d)
    for (int s = 0; s < 2; ++s)
      if (tally[d][s].frames)
        out.report += tally[d][s].row(std::string(names[d]) + " " + splits[s]);
  out.report += "refined candidates rejected:";
  for (const auto& [why, n] : rejected) out.report += " " + why + "=" + std::to_string(n);
  out.report += "\nrefined faces by source:";
  for (const auto& [why, n] : sources) out.report += " " + why + "=" + std::to_string(n);
  out.report += "\nframes without a person region in depth: " + std::to_string(no_person) + "\n";
  const int s = tally[1][1].frames ? 1 : 0;
  const FaceTally& t = tally[kDetectors - 1][s];
  out.metrics = {{"one", fmt("%.3f", t.rate(t.one))},
                 {"false", fmt("%.3f", t.rate(t.false_))},
                 {"missed", fmt("%.3f", t.rate(t.missed))},
                 {"several", fmt("%.3f", t.rate(t.several))},
                 {"split", s ? "held_out" : "tuning"},
                 {"frames", std::to_string(t.frames)},
                 {"raw_one", fmt("%.3f", tally[0][s].rate(tally[0][s].one))},
                 {"cascades_one", fmt("%.3f", tally[1][s].rate(tally[1][s].one))},
                 {"ms", fmt("%.1f", t.median_ms())}};
  out.details = {{"raw", {{"tuning", tally[0][0].json()}, {"held_out", tally[0][1].json()}}},
                 {"cascades", {{"tuning", tally[1][0].json()}, {"held_out", tally[1][1].json()}}},
                 {"refined", {{"tuning", tally[2][0].json()}, {"held_out", tally[2][1].json()}}},
                 {"sources", sources},
                 {"rejected", rejected},
                 {"frames", per_frame}};
  return out;
}

}  // namespace hri
