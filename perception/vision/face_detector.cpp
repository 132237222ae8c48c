#include "perception/vision/face_detector.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <opencv2/imgproc.hpp>
#include <opencv2/objdetect.hpp>
#include <optional>

#include "perception/vision/vision_internal.h"

namespace hri {

using vision::overlap_small;
using vision::to_rect;

#ifndef HRI_OPENCV_DATA_DIR
#define HRI_OPENCV_DATA_DIR "/usr/share/opencv4"
#endif

std::string cascade_path(const std::string& name) {
  if (!name.empty() && name[0] == '/') return name;
  return std::string(HRI_OPENCV_DATA_DIR) + "/" + name;
}

namespace {

struct Cascade {
  std::string name;
  cv::CascadeClassifier classifier;
  cv::Size window;  // the cascade's training window, pixels
};

}  // namespace

struct FaceDetector::Impl {
  FaceDetectorOptions options;
  std::vector<Cascade> cascades;
  std::optional<SkinModel> own_skin;
  const SkinModel* skin = nullptr;
  cv::Ptr<cv::CLAHE> clahe;
  cv::Mat grey;                                     // this frame, full resolution
  std::vector<std::pair<double, cv::Mat>> pyramid;  // this frame, equalised, per scale

  void measure(const Frame& f, FaceCandidate& c) const {
    const cv::Rect r = to_rect(c.box) & cv::Rect(0, 0, f.width(), f.height());
    c.skin_fraction = vision::skin_fraction(*skin, f, r);
    c.depth_m = vision::median_depth_m(f, vision::inner_rect(r, 0.5));
    const double z = c.depth_m > 0 ? c.depth_m : 0;
    c.camera_position = f.camera.unproject(c.box.x + c.box.w / 2, c.box.y + c.box.h / 2, z);
  }

  // Which gate the measured candidate fails ("" when it passes all).
  std::string gate(const Frame& f, const FaceCandidate& c) const {
    const auto& o = options;
    if (c.skin_fraction < o.min_skin_fraction) return "skin";
    if (c.depth_m <= 0) return o.reject_missing_depth ? "depth" : "";
    if (c.depth_m < o.min_depth_m || c.depth_m > o.max_depth_m) return "depth";
    if (o.size_tolerance > 0) {
      const double expected = f.camera.fx * o.face_width_m / c.depth_m;
      if (c.box.w > expected * o.size_tolerance || c.box.w < expected / o.size_tolerance)
        return "size";
    }
    return "";
  }

  // Runs cascade c on `roi` (full-resolution pixels) of the grey image scaled by `scale`, for
  // faces between min_full_px and max_full_px wide (full resolution; max 0 = no limit).
  void run_cascade(Cascade& c, const cv::Mat& scaled, double scale, cv::Rect roi, int neighbours,
                   double min_full_px, double max_full_px, std::vector<FaceCandidate>& out) {
    cv::Rect r(static_cast<int>(roi.x * scale), static_cast<int>(roi.y * scale),
               static_cast<int>(roi.width * scale), static_cast<int>(roi.height * scale));
    r &= cv::Rect(0, 0, scaled.cols, scaled.rows);
    const int min_px = std::max(c.window.width, static_cast<int>(min_full_px * scale));
    const int max_px = max_full_px > 0 ? static_cast<int>(max_full_px * scale + 1) : 0;
    if (r.width < min_px || r.height < min_px || (max_px > 0 && max_px < min_px)) return;
    const cv::Size min_size(min_px, min_px * c.window.height / std::max(1, c.window.width));
    const cv::Size max_size = max_px > 0 ? cv::Size(max_px, max_px) : cv::Size();
    std::vector<cv::Rect> rects;
    std::vector<int> counts;
    c.classifier.detectMultiScale(scaled(r), rects, counts, options.scale_factor, neighbours, 0,
                                  min_size, max_size);
    for (std::size_t i = 0; i < rects.size(); ++i) {
      FaceCandidate k;
      k.box = {(rects[i].x + r.x) / scale, (rects[i].y + r.y) / scale, rects[i].width / scale,
               rects[i].height / scale};
      k.votes = i < counts.size() ? std::max(1, counts[i]) : 1;
      k.cascade = c.name;
      out.push_back(std::move(k));
    }
  }

  // The equalised grey image at `scale` (cached per frame).
  const cv::Mat& scaled_grey(double scale) {
    for (auto& [s, m] : pyramid)
      if (s == scale) return m;
    cv::Mat m;
    if (scale < 1.0)
      cv::resize(grey, m, cv::Size(), scale, scale, cv::INTER_AREA);
    else
      m = grey.clone();
    clahe->apply(m, m);
    pyramid.emplace_back(scale, m);
    return pyramid.back().second;
  }

  // The search regions: per depth band, the 8x8-pixel cells where at least 20% of the sampled
  // pixels are skin with a depth in the band, grouped into connected blobs; each blob's box grows
  // by half the band's largest face. Bands split [min_depth_m, max_depth_m] geometrically.
  struct Search {
    cv::Rect roi;
    double min_px, max_px;  // face widths, full resolution
  };
  std::vector<Search> search_regions(const Frame& f) const {
    const auto& o = options;
    const double tol = o.size_tolerance > 0 ? o.size_tolerance : 2.0;
    const double face_px_m = f.camera.fx * o.face_width_m;  // width in px times depth in m
    std::vector<Search> out;
    const int w = f.width(), h = f.height();
    if (f.depth_mm.empty() || !o.reject_missing_depth) {
      out.push_back({cv::Rect(0, 0, w, h), static_cast<double>(o.full_res_below_px),
                     face_px_m * tol / o.min_depth_m});
      return out;
    }
    std::vector<double> edges{o.min_depth_m};
    while (edges.back() < o.max_depth_m)
      edges.push_back(std::min(o.max_depth_m, edges.back() * o.band_ratio));
    const int bands = static_cast<int>(edges.size()) - 1;
    constexpr int kCell = 8, kStep = 2;  // cell size, sampling step (pixels)
    const int gw = (w + kCell - 1) / kCell, gh = (h + kCell - 1) / kCell;
    std::vector<cv::Mat> count(bands);
    for (auto& m : count) m = cv::Mat::zeros(gh, gw, CV_16U);
    for (int y = 0; y < h; y += kStep) {
      const std::uint8_t* p = f.bgr.data() + static_cast<std::size_t>(y) * w * 3;
      const std::uint16_t* d = f.depth_mm.data() + static_cast<std::size_t>(y) * w;
      for (int x = 0; x < w; x += kStep) {
        if (!d[x]) continue;
        const double z = d[x] / 1000.0;
        if (z < edges.front() || z > edges.back()) continue;
        if (!skin->is_skin(p[3 * x], p[3 * x + 1], p[3 * x + 2])) continue;
        int b = 0;
        while (b + 1 < bands && z >= edges[b + 1]) ++b;
        count[b].at<std::uint16_t>(y / kCell, x / kCell)++;
      }
    }
    const int need = (kCell / kStep) * (kCell / kStep) / 5;
    for (int b = 0; b < bands; ++b) {
      const double min_px = std::max<double>(o.full_res_below_px, face_px_m / (edges[b + 1] * tol));
      const double max_px = face_px_m * tol / edges[b];
      if (min_px > max_px) continue;
      cv::Mat on = count[b] >= need, labels, stats, centroids;
      const int n = cv::connectedComponentsWithStats(on, labels, stats, centroids, 8, CV_32S);
      for (int i = 1; i < n; ++i) {
        if (stats.at<int>(i, cv::CC_STAT_AREA) < 2) continue;  // a lone cell: noise
        const int grow = static_cast<int>(max_px / 2);
        cv::Rect r(stats.at<int>(i, cv::CC_STAT_LEFT) * kCell - grow,
                   stats.at<int>(i, cv::CC_STAT_TOP) * kCell - grow,
                   stats.at<int>(i, cv::CC_STAT_WIDTH) * kCell + 2 * grow,
                   stats.at<int>(i, cv::CC_STAT_HEIGHT) * kCell + 2 * grow);
        r &= cv::Rect(0, 0, w, h);
        out.push_back({r, min_px, max_px});
      }
    }
    return out;
  }

  // Step 6: a face box for a depth head, confirmed by colour ("" when accepted).
  std::string confirm_head(const Frame& f, const DepthHead& head, FaceCandidate& c) const {
    const auto& o = options;
    const double z = head.depth_m, px_per_m = f.camera.fx / z;
    const double w = o.face_width_m * px_per_m;
    const double cu = head.top_u, cv_ = head.top_v + o.head_face_drop_m * f.camera.fy / z;
    c.box = {cu - w / 2, cv_ - w / 2, w, w};
    c.votes = 0;
    c.cascade = "depth-head";
    c.depth_m = z;
    c.camera_position = f.camera.unproject(cu, cv_, z);
    const int band_mm = static_cast<int>(o.head_depth_band_m * 1000);
    const int z_mm = static_cast<int>(z * 1000);
    // Pixels of r at the head's depth: how many, how many skin, their summed grey level.
    struct Tally {
      int total = 0, at_head = 0, skin = 0;
      double grey = 0;
    };
    auto tally = [&](cv::Rect r) {
      Tally t;
      r &= cv::Rect(0, 0, f.width(), f.height());
      for (int y = r.y; y < r.y + r.height; ++y)
        for (int x = r.x; x < r.x + r.width; ++x) {
          ++t.total;
          const int d = f.depth_at(x, y);
          if (!d || std::abs(d - z_mm) > band_mm) continue;
          ++t.at_head;
          const std::uint8_t* p = f.bgr.data() + (static_cast<std::size_t>(y) * f.width() + x) * 3;
          t.skin += skin->is_skin(p[0], p[1], p[2]);
          t.grey += (p[0] + p[1] + p[2]) / 3.0;
        }
      return t;
    };
    const Tally face = tally(vision::inner_rect(to_rect(c.box), 0.6));
    c.skin_fraction = face.at_head ? static_cast<double>(face.skin) / face.at_head : 0;
    if (face.at_head == 0 || c.skin_fraction < o.head_min_face_skin) return "head-skin";
    const double hw = 0.6 * head.width_px;
    const Tally hair = tally(cv::Rect(static_cast<int>(cu - hw / 2), static_cast<int>(head.top_v),
                                      std::max(1, static_cast<int>(hw)),
                                      std::max(1, static_cast<int>(o.head_hair_m * px_per_m))));
    if (hair.total == 0 || hair.at_head < o.head_min_hair_valid * hair.total) return "head-hair";
    if (hair.skin > o.head_max_hair_skin * hair.at_head) return "head-hair";
    if (o.head_hair_darker && hair.grey / hair.at_head >= face.grey / face.at_head)
      return "head-hair";
    return "";
  }

  Result<FaceDetection> detect_all(const Frame& f) {
    if (Status s = vision::check_frame(f); !s.ok()) return s;
    const auto& o = options;
    FaceDetection out;
    std::vector<FaceCandidate>& all = out.candidates;
    cv::cvtColor(vision::bgr_mat(f), grey, cv::COLOR_BGR2GRAY);
    pyramid.clear();
    if (!o.refine) {
      cv::equalizeHist(grey, grey);
      run_cascade(cascades.front(), grey, 1.0, cv::Rect(0, 0, f.width(), f.height()),
                  o.raw_min_neighbours, o.raw_min_size_px, 0, all);
      for (auto& c : all) measure(f, c);
      out.faces = all;
      return out;
    }
    for (const Search& region : search_regions(f))
      for (auto& c : cascades)
        run_cascade(c, scaled_grey(o.detect_scale), o.detect_scale, region.roi, o.min_neighbours,
                    region.min_px, region.max_px, all);
    // Far faces (narrower than full_res_below_px) at full resolution, around the depth heads
    // only: the far bands of a room are mostly walls, and a wall is no head.
    std::vector<DepthHead> heads;
    if (!f.depth_mm.empty() && o.reject_missing_depth &&
        (o.depth_heads || o.min_size_px < o.full_res_below_px)) {
      DepthHeadOptions ho = o.heads;
      ho.min_depth_m = o.min_depth_m;
      ho.max_depth_m = o.max_depth_m;
      heads = find_depth_heads(f, ho);
    }
    const double tol = o.size_tolerance > 0 ? o.size_tolerance : 2.0;
    for (const DepthHead& head : heads) {
      const double expected = f.camera.fx * o.face_width_m / head.depth_m;
      const double lo = std::max<double>(o.min_size_px, expected / tol);
      const double hi = std::min<double>(o.full_res_below_px, expected * tol);
      if (lo >= hi) continue;
      const double cv_ = head.top_v + o.head_face_drop_m * f.camera.fy / head.depth_m;
      const cv::Rect roi(static_cast<int>(head.top_u - 1.5 * expected),
                         static_cast<int>(cv_ - 1.5 * expected), static_cast<int>(3 * expected),
                         static_cast<int>(3 * expected));
      for (auto& c : cascades)
        run_cascade(c, scaled_grey(1.0), 1.0, roi, o.min_neighbours, lo, hi, all);
    }
    std::vector<FaceCandidate> kept;
    for (auto& c : all) {
      measure(f, c);
      c.rejected_by = gate(f, c);
      if (c.rejected_by.empty()) kept.push_back(c);
    }
    // Merge overlapping survivors, strongest first.
    std::stable_sort(kept.begin(), kept.end(), [](const FaceCandidate& a, const FaceCandidate& b) {
      return a.votes > b.votes;
    });
    struct Cluster {
      FaceBox first;
      double sx = 0, sy = 0, sw = 0, sh = 0;
      int votes = 0;
      std::string cascade;
    };
    std::vector<Cluster> clusters;
    for (const auto& c : kept) {
      Cluster* home = nullptr;
      for (auto& k : clusters)
        if (overlap_small(k.first, c.box) >= 0.5) {
          home = &k;
          break;
        }
      if (!home) {
        clusters.push_back({c.box, 0, 0, 0, 0, 0, c.cascade});
        home = &clusters.back();
      }
      home->sx += c.votes * c.box.x;
      home->sy += c.votes * c.box.y;
      home->sw += c.votes * c.box.w;
      home->sh += c.votes * c.box.h;
      home->votes += c.votes;
    }
    std::vector<FaceCandidate> merged;
    for (const auto& k : clusters) {
      FaceCandidate m;
      m.box = {k.sx / k.votes, k.sy / k.votes, k.sw / k.votes, k.sh / k.votes};
      m.votes = k.votes;
      m.cascade = k.cascade;
      measure(f, m);
      merged.push_back(m);
    }
    std::stable_sort(
        merged.begin(), merged.end(),
        [](const FaceCandidate& a, const FaceCandidate& b) { return a.votes > b.votes; });
    // Depth heads after the cascades' faces (0 votes): the one-per-person rule below keeps a
    // head only where no cascade face is on that person.
    if (o.depth_heads) {
      for (const DepthHead& head : heads) {
        FaceCandidate c;
        c.rejected_by = confirm_head(f, head, c);
        (c.rejected_by.empty() ? merged : all).push_back(std::move(c));
      }
    }
    // One face per person.
    std::vector<FaceCandidate>& faces = out.faces;
    for (auto& m : merged) {
      bool same = false;
      for (const auto& k : faces) {
        if (m.depth_m > 0 && k.depth_m > 0) {
          same = norm(m.camera_position - k.camera_position) < o.same_person_m;
        } else {
          const double dx = (m.box.x + m.box.w / 2) - (k.box.x + k.box.w / 2);
          const double dy = (m.box.y + m.box.h / 2) - (k.box.y + k.box.h / 2);
          same = std::hypot(dx, dy) < std::max(m.box.w, k.box.w);
        }
        if (same) break;
      }
      if (same) {
        m.rejected_by = "person";
        all.push_back(m);
      } else {
        faces.push_back(m);
      }
    }
    return out;
  }
};

FaceDetector::FaceDetector(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
FaceDetector::~FaceDetector() = default;

Result<std::unique_ptr<FaceDetector>> FaceDetector::create(const FaceDetectorOptions& options,
                                                           const SkinModel* skin) {
  auto impl = std::make_unique<Impl>();
  impl->options = options;
  impl->clahe = cv::createCLAHE(options.clahe_clip, cv::Size(8, 8));
  if (options.cascades.empty())
    return Status::InvalidArgument("face detector: no cascade files configured");
  if (options.scale_factor <= 1.0)
    return Status::InvalidArgument("face detector: scale_factor must be > 1");
  if (options.band_ratio <= 1.0)
    return Status::InvalidArgument("face detector: band_ratio must be > 1");
  if (options.min_depth_m <= 0 || options.max_depth_m <= options.min_depth_m)
    return Status::InvalidArgument("face detector: depth gate must satisfy 0 < min < max");
  for (const auto& name : options.cascades) {
    Cascade c;
    c.name = name;
    const std::string path = cascade_path(name);
    std::error_code ec;
    if (!std::filesystem::exists(path, ec))
      return Status::NotFound("face cascade file '" + path +
                              "' does not exist (Debian package opencv-data)");
    try {
      if (!c.classifier.load(path) || c.classifier.empty())
        return Status::InvalidArgument("face cascade file '" + path + "' could not be loaded");
    } catch (const cv::Exception& e) {
      return Status::InvalidArgument("face cascade file '" + path + "': " + e.what());
    }
    c.window = c.classifier.getOriginalWindowSize();
    if (c.window.width <= 0) c.window = {20, 20};
    impl->cascades.push_back(std::move(c));
  }
  if (skin) {
    impl->skin = skin;
  } else {
    auto b = SkinModel::builtin();
    if (!b.ok()) return b.status();
    impl->own_skin.emplace(std::move(b.value()));
    impl->skin = &*impl->own_skin;
  }
  return std::unique_ptr<FaceDetector>(new FaceDetector(std::move(impl)));
}

Result<FaceDetection> FaceDetector::detect_all(const Frame& frame) {
  return impl_->detect_all(frame);
}

Result<std::vector<FaceCandidate>> FaceDetector::detect(const Frame& frame) {
  auto all = impl_->detect_all(frame);
  if (!all.ok()) return all.status();
  return std::move(all->faces);
}

const FaceDetectorOptions& FaceDetector::options() const { return impl_->options; }
const SkinModel& FaceDetector::skin_model() const { return *impl_->skin; }

}  // namespace hri
