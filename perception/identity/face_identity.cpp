#include "perception/identity/face_identity.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <map>
#include <mutex>
#include <opencv2/imgproc.hpp>
#include <opencv2/objdetect.hpp>
#include <optional>
#include <tuple>

#include "perception/base64.h"
#include "perception/vision/image_io.h"
#ifndef HRI_OPENCV_DATA_DIR
#define HRI_OPENCV_DATA_DIR "/usr/share/opencv4"
#endif

namespace hri {
namespace {

// The aligned face (see the header): 72 x 88 grey with the eyes at fixed points.
constexpr int kWidth = 72;
constexpr int kHeight = 88;
// Eyes 24 px apart at y = 38 leave the hair line and the chin in the crop (chosen on the fit
// people; 30 px apart, a tighter crop, lost about 2 points of rank-1).
const cv::Point2f kLeftEye(24.f, 38.f);  // the eye on the image's left
const cv::Point2f kRightEye(48.f, 38.f);
// Where a frontal-face cascade box has the eyes, as fractions of the box (measured on ORL faces
// where both the box and the eyes were found; used when the eyes are not).
constexpr float kBoxEyeX0 = 0.31f, kBoxEyeX1 = 0.69f, kBoxEyeY = 0.39f;

constexpr int kGrid = 8;   // cells per side
constexpr int kBins = 59;  // uniform LBP(8, r): 58 uniform patterns + one for the rest
constexpr int kRadii[] = {1, 2};
constexpr int kValues = kGrid * kGrid * kBins * static_cast<int>(std::size(kRadii));
// Byte-quantised sqrt-histograms: a cell's vector has unit L2 norm before quantising to 0..255,
// so two templates are at most sqrt(2 * cells * radii) * 255 apart; distances are scaled by that.
const double kDistanceScale = 255.0 * std::sqrt(2.0 * kGrid * kGrid * std::size(kRadii));
constexpr int kMaxCandidates = 5;
constexpr int kMinCropSide = 24;
constexpr const char* kPrefix = "hri-face-v";

struct Thresholds {
  double accept_distance, ambiguity_margin;
};

// The uniform-pattern bin of each 8-bit LBP code.
struct UniformTable {
  std::uint8_t bin[256];
  UniformTable() {
    int next = 0;
    for (int c = 0; c < 256; ++c) {
      int transitions = 0;
      for (int b = 0; b < 8; ++b) transitions += ((c >> b) & 1) != ((c >> ((b + 1) % 8)) & 1);
      bin[c] = static_cast<std::uint8_t>(transitions <= 2 ? next++ : kBins - 1);
    }
  }
};
const UniformTable& uniform_table() {
  static const UniformTable t;
  return t;
}

// The template of the mirrored face, computed from the template: mirroring the image maps
// neighbour k of LBP(8, r) (at angle 2 pi k / 8) to neighbour (4 - k) mod 8, so each uniform bin
// to another, and cell column gx to kGrid - 1 - gx. (The cells' pixel borders are not exactly
// symmetric, 8 or 9 px wide: close enough for a second view of the face.)
std::vector<float> mirror_values(const std::vector<float>& v) {
  if (v.size() != static_cast<size_t>(kValues)) return v;
  static const auto bin_of_mirror = [] {
    std::array<int, kBins> p{};
    const auto& t = uniform_table();
    for (int c = 0; c < 256; ++c) {
      int m = 0;
      for (int k = 0; k < 8; ++k) m |= ((c >> k) & 1) << ((12 - k) % 8);
      p[t.bin[c]] = t.bin[m];
    }
    return p;
  }();
  std::vector<float> out(v.size());
  const int per_radius = kGrid * kGrid * kBins;
  for (int r = 0; r < static_cast<int>(std::size(kRadii)); ++r)
    for (int gy = 0; gy < kGrid; ++gy)
      for (int gx = 0; gx < kGrid; ++gx)
        for (int b = 0; b < kBins; ++b)
          out[r * per_radius + (gy * kGrid + kGrid - 1 - gx) * kBins + bin_of_mirror[b]] =
              v[r * per_radius + (gy * kGrid + gx) * kBins + b];
  return out;
}

// Tan & Triggs (2010) light normalisation of a grey face, as floats.
cv::Mat tan_triggs(const cv::Mat& grey) {
  cv::Mat f;
  grey.convertTo(f, CV_32F, 1.0 / 255.0);
  cv::pow(f + 1e-3f, 0.2, f);
  cv::Mat g0, g1;
  cv::GaussianBlur(f, g0, cv::Size(0, 0), 1.0);
  cv::GaussianBlur(f, g1, cv::Size(0, 0), 2.0);
  f = g0 - g1;
  constexpr double kAlpha = 0.1, kTau = 10.0;
  cv::Mat a;
  cv::pow(cv::abs(f), kAlpha, a);
  f = f / std::pow(cv::mean(a)[0], 1.0 / kAlpha);
  cv::Mat m = cv::min(cv::abs(f), kTau);
  cv::pow(m, kAlpha, a);
  f = f / std::pow(cv::mean(a)[0], 1.0 / kAlpha);
  // tau * tanh(f / tau), elementwise
  for (int y = 0; y < f.rows; ++y) {
    auto* p = f.ptr<float>(y);
    for (int x = 0; x < f.cols; ++x) p[x] = static_cast<float>(kTau * std::tanh(p[x] / kTau));
  }
  return f;
}

// Uniform LBP(8, r) histograms on the grid, sqrt'd, unit norm per cell, quantised, appended.
void lbp_histograms(const cv::Mat& f, int r, std::vector<float>& out) {
  const auto& table = uniform_table();
  // Sample points on the circle, bilinear.
  float dx[8], dy[8];
  for (int k = 0; k < 8; ++k) {
    dx[k] = static_cast<float>(r * std::cos(2 * CV_PI * k / 8));
    dy[k] = static_cast<float>(-r * std::sin(2 * CV_PI * k / 8));
  }
  cv::Mat codes(f.rows, f.cols, CV_8U, cv::Scalar(0));
  for (int y = r; y < f.rows - r; ++y) {
    for (int x = r; x < f.cols - r; ++x) {
      const float c = f.at<float>(y, x);
      int code = 0;
      for (int k = 0; k < 8; ++k) {
        const float sx = x + dx[k], sy = y + dy[k];
        const int x0 = static_cast<int>(std::floor(sx)), y0 = static_cast<int>(std::floor(sy));
        const float ax = sx - x0, ay = sy - y0;
        const int x1 = std::min(x0 + 1, f.cols - 1), y1 = std::min(y0 + 1, f.rows - 1);
        const float v = (1 - ax) * (1 - ay) * f.at<float>(y0, x0) +
                        ax * (1 - ay) * f.at<float>(y0, x1) + (1 - ax) * ay * f.at<float>(y1, x0) +
                        ax * ay * f.at<float>(y1, x1);
        code |= (v >= c - 1e-4f) << k;
      }
      codes.at<std::uint8_t>(y, x) = table.bin[code];
    }
  }
  const int inner_w = f.cols - 2 * r, inner_h = f.rows - 2 * r;
  for (int gy = 0; gy < kGrid; ++gy) {
    for (int gx = 0; gx < kGrid; ++gx) {
      const int x0 = r + gx * inner_w / kGrid, x1 = r + (gx + 1) * inner_w / kGrid;
      const int y0 = r + gy * inner_h / kGrid, y1 = r + (gy + 1) * inner_h / kGrid;
      double h[kBins] = {};
      for (int y = y0; y < y1; ++y)
        for (int x = x0; x < x1; ++x) h[codes.at<std::uint8_t>(y, x)] += 1;
      double norm = 0;
      for (double& v : h) norm += v;  // sqrt'd values have squared norm = count
      norm = std::sqrt(std::max(norm, 1.0));
      for (double v : h) out.push_back(static_cast<float>(std::round(255.0 * std::sqrt(v) / norm)));
    }
  }
}

std::vector<float> describe(const cv::Mat& aligned) {
  const cv::Mat f = tan_triggs(aligned);
  std::vector<float> v;
  v.reserve(kValues);
  for (int r : kRadii) lbp_histograms(f, r, v);
  return v;
}

double template_distance(const std::vector<float>& a, const std::vector<float>& b) {
  double s = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    const double d = a[i] - b[i];
    s += d * d;
  }
  return std::sqrt(s) / kDistanceScale;
}

cv::Mat to_grey(const cv::Mat& m) {
  cv::Mat g;
  if (m.channels() == 3)
    cv::cvtColor(m, g, cv::COLOR_BGR2GRAY);
  else if (m.channels() == 4)
    cv::cvtColor(m, g, cv::COLOR_BGRA2GRAY);
  else
    g = m;
  if (g.depth() != CV_8U) {
    double lo, hi;
    cv::minMaxLoc(g, &lo, &hi);
    g.convertTo(g, CV_8U, hi > lo ? 255.0 / (hi - lo) : 1.0, hi > lo ? -lo * 255.0 / (hi - lo) : 0);
  }
  return g;
}

}  // namespace

std::string_view to_string(IdentifiedBy how) {
  switch (how) {
    case IdentifiedBy::kFace:
      return "face";
    case IdentifiedBy::kFaceAndHeight:
      return "face+height";
    case IdentifiedBy::kAmbiguous:
      return "ambiguous";
    case IdentifiedBy::kUnknown:
      break;
  }
  return "unknown";
}

FaceTemplate mirror_template(const FaceTemplate& t) {
  if (t.version != 1) return t;
  return FaceTemplate{t.version, mirror_values(t.values)};
}

std::string encode_template(const FaceTemplate& t) {
  std::vector<std::uint8_t> bytes;
  bytes.reserve(t.values.size());
  for (float v : t.values)
    bytes.push_back(static_cast<std::uint8_t>(std::clamp(std::lround(v), 0L, 255L)));
  return kPrefix + std::to_string(t.version) + ":" + base64_encode(bytes);
}

Result<FaceTemplate> decode_template(std::string_view text) {
  const std::string_view prefix(kPrefix);
  if (text.substr(0, prefix.size()) != prefix)
    return Status::InvalidArgument("not a face template (expected 'hri-face-v<N>:...')");
  const auto colon = text.find(':');
  if (colon == std::string_view::npos)
    return Status::InvalidArgument("not a face template (no ':' after the version)");
  const std::string_view ver = text.substr(prefix.size(), colon - prefix.size());
  if (ver.empty() || ver.size() > 6 ||
      !std::all_of(ver.begin(), ver.end(), [](char c) { return c >= '0' && c <= '9'; }))
    return Status::InvalidArgument("face template version is not a number");
  const int version = std::stoi(std::string(ver));
  if (version != 1)
    return Status::InvalidArgument("face template version " + std::to_string(version) +
                                   " is not supported (this build reads version 1): re-enrol "
                                   "the face");
  const auto decoded = base64_decode(text.substr(colon + 1));
  if (!decoded) return Status::InvalidArgument("face template is not valid base64");
  const std::vector<std::uint8_t>& bytes = *decoded;
  if (bytes.size() != static_cast<size_t>(kValues))
    return Status::InvalidArgument("face template has " + std::to_string(bytes.size()) +
                                   " values, version 1 has " + std::to_string(kValues));
  FaceTemplate t;
  t.version = version;
  t.values.assign(bytes.begin(), bytes.end());
  return t;
}

// What set_gallery builds and identify reads: every template with its owner, and the learned space.
// Immutable once built; set_gallery swaps in a new one, so identify never waits for learning.
struct Gallery {
  struct Stored {
    int user;  // index into users
    std::vector<float> values;
  };
  std::vector<GalleryEntry> users;  // templates moved into `stored`
  // With IdentityOptions::mirror_gallery, each enrolled template as a (mirror, original) pair of
  // adjacent entries in that order (mirrored_gram and gallery_size rely on it).
  std::vector<Stored> stored;
  // The gallery's whitened PCA (set_gallery; empty basis: plain Hellinger distances).
  cv::Mat mean;       // 1 x kValues, CV_32F (values / 255)
  cv::Mat basis;      // kValues x m, CV_32F, the whitening folded in
  cv::Mat projected;  // stored.size() x m, CV_32F, unit rows

  void learn(const IdentityOptions& options) {
    const int n = static_cast<int>(stored.size());
    std::vector<int> seen;
    for (const auto& s : stored)
      if (std::find(seen.begin(), seen.end(), s.user) == seen.end()) seen.push_back(s.user);
    // One template per person shows no within-person variation to whiten: Hellinger then.
    const int people = static_cast<int>(seen.size());
    // Counted without the mirrored views: a mirror shows too little of how a face varies.
    const int enrolled = options.mirror_gallery ? n / 2 : n;
    if (enrolled < options.learn_min_templates || people < options.learn_min_people ||
        enrolled < 2 * people)
      return;
    cv::Mat x(n, kValues, CV_32F);
    for (int i = 0; i < n; ++i)
      cv::Mat(1, kValues, CV_32F, stored[i].values.data()).copyTo(x.row(i));
    x /= 255.0;
    cv::reduce(x, mean, 0, cv::REDUCE_AVG);
    for (int i = 0; i < n; ++i) x.row(i) -= mean;
    const cv::Mat gram = options.mirror_gallery ? mirrored_gram(x) : cv::Mat(x * x.t());
    cv::Mat evals, evecs;
    cv::eigen(gram, evals, evecs);  // descending; rows are the eigenvectors
    const int keep = std::min(n - 1, static_cast<int>(std::lround(options.learn_keep * (n - 1))));
    std::vector<int> comps;
    for (int i = options.learn_skip; i < keep; ++i)
      if (evals.at<float>(i) > 1e-6f * evals.at<float>(0)) comps.push_back(i);
    if (comps.empty()) return;
    cv::Mat u(static_cast<int>(comps.size()), n, CV_32F);
    for (size_t j = 0; j < comps.size(); ++j) {
      const double lambda = evals.at<float>(comps[j]);
      cv::Mat row = evecs.row(comps[j]) * std::pow(lambda, -(1.0 + options.whiten_power) / 2);
      row.copyTo(u.row(static_cast<int>(j)));
    }
    // basis = x' u' and the templates' coordinates x basis = (x x') u' = gram u': the products
    // with the 7552 values (reference BLAS, seconds for 50 people) are the gram and the basis.
    cv::Mat weights = u.t();  // n x m
    projected = gram * weights;
    if (options.within_person_whitening > 0)
      weights = weights * whiten_within_person(seen, options);
    basis = x.t() * weights;  // kValues x m
    for (int i = 0; i < n; ++i) cv::normalize(projected.row(i), projected.row(i));
  }

  // x x' for rows stored as (mirror, original) pairs: the mirror P is a permutation of the values
  // and the centre is symmetric, so <Pa, Pb> = <a, b> and <a, Pb> = <Pa, b>: two products of half
  // the rows (originals with originals, originals with mirrors) give every entry, half the work
  // of the full product.
  static cv::Mat mirrored_gram(const cv::Mat& x) {
    const int half = x.rows / 2;
    cv::Mat originals(half, x.cols, CV_32F), mirrors(half, x.cols, CV_32F);
    for (int i = 0; i < half; ++i) {
      x.row(2 * i).copyTo(mirrors.row(i));
      x.row(2 * i + 1).copyTo(originals.row(i));
    }
    const cv::Mat same = originals * originals.t(), cross = originals * mirrors.t();
    cv::Mat gram(x.rows, x.rows, CV_32F);
    for (int i = 0; i < half; ++i)
      for (int j = 0; j < half; ++j) {
        gram.at<float>(2 * i, 2 * j) = gram.at<float>(2 * i + 1, 2 * j + 1) = same.at<float>(i, j);
        gram.at<float>(2 * i + 1, 2 * j) = cross.at<float>(i, j);  // original i, mirror j
        gram.at<float>(2 * i, 2 * j + 1) = cross.at<float>(j, i);  // mirror i, original j
      }
    return gram;
  }

  // Within-class covariance normalisation: the scatter of each person's templates about their
  // mean in the whitened PCA, shrunk towards the identity by (1 - a) * S + a * I (S scaled to unit
  // mean variance), is whitened away, folded into the basis. Directions in which one person's
  // faces vary (expression, a turn of the head, the mirrored view) then count less than those in
  // which people differ. Returns the m x m transform (already applied to `projected`).
  cv::Mat whiten_within_person(const std::vector<int>& people, const IdentityOptions& options) {
    const int n = projected.rows, m = projected.cols;
    cv::Mat y;
    projected.convertTo(y, CV_64F);
    cv::Mat sw = cv::Mat::zeros(m, m, CV_64F);
    for (int person : people) {
      cv::Mat centre = cv::Mat::zeros(1, m, CV_64F);
      int count = 0;
      for (int i = 0; i < n; ++i)
        if (stored[i].user == person) {
          centre += y.row(i);
          ++count;
        }
      centre /= count;
      for (int i = 0; i < n; ++i)
        if (stored[i].user == person) {
          const cv::Mat d = y.row(i) - centre;
          sw += d.t() * d;
        }
    }
    const double mean_variance = cv::trace(sw)[0] / m;
    if (mean_variance <= 0) return cv::Mat::eye(m, m, CV_32F);
    const double a = std::clamp(options.within_person_whitening, 0.0, 1.0);
    sw = (1 - a) * sw / mean_variance + a * cv::Mat::eye(m, m, CV_64F);
    cv::Mat evals, evecs;
    cv::eigen(sw, evals, evecs);  // rows are the eigenvectors
    cv::Mat w(m, m, CV_64F);
    for (int i = 0; i < m; ++i)
      w.col(i) = evecs.row(i).t() / std::sqrt(std::max(evals.at<double>(i), 1e-9));
    cv::Mat w32;
    w.convertTo(w32, CV_32F);
    projected = projected * w32;
    return w32;
  }

  // A probe's unit vector in the learned space.
  cv::Mat project(const std::vector<float>& values) const {
    cv::Mat p = cv::Mat(1, kValues, CV_32F, const_cast<float*>(values.data())) / 255.0 - mean;
    cv::Mat y = p * basis;
    cv::normalize(y, y);
    return y;
  }
};

struct FaceIdentifier::Impl {
  IdentityOptions options;
  // CascadeClassifier::detectMultiScale is not const: the const methods share the cascades
  // behind this mutex (detection is a few milliseconds on a crop).
  mutable std::mutex cascade_mutex;
  mutable cv::CascadeClassifier face, eye, eye_glasses;
  // The current gallery: replaced whole by set_gallery, read through a copy of the pointer.
  mutable std::mutex gallery_mutex;
  std::shared_ptr<const Gallery> gallery = std::make_shared<Gallery>();
  std::shared_ptr<const Gallery> current() const {
    std::lock_guard lock(gallery_mutex);
    return gallery;
  }

  Result<EncodedFace> encode(const cv::Mat& crop, bool search_eyes) const;

  // The largest frontal face in `grey` at least `min_frac` of its smaller side (padded so that a
  // face filling the image is found; searched at about 96 px so that a crop costs little).
  std::optional<cv::Rect> find_face(const cv::Mat& grey, double min_frac) const {
    const double scale = std::min(1.0, 96.0 / std::min(grey.cols, grey.rows));
    cv::Mat small;
    cv::resize(grey, small, cv::Size(), scale, scale, cv::INTER_AREA);
    const int pad = small.cols / 4;
    cv::Mat padded;
    cv::copyMakeBorder(small, padded, pad, pad, pad, pad, cv::BORDER_REPLICATE);
    const int min_side =
        std::max(24, static_cast<int>(min_frac * std::min(small.cols, small.rows)));
    std::vector<cv::Rect> faces;
    {
      std::lock_guard lock(cascade_mutex);
      face.detectMultiScale(padded, faces, 1.15, 3, 0, cv::Size(min_side, min_side));
    }
    if (faces.empty()) return std::nullopt;
    const cv::Rect b =
        *std::max_element(faces.begin(), faces.end(),
                          [](const auto& a, const auto& c) { return a.area() < c.area(); });
    return cv::Rect(static_cast<int>((b.x - pad) / scale), static_cast<int>((b.y - pad) / scale),
                    static_cast<int>(b.width / scale), static_cast<int>(b.height / scale));
  }

  // The two eyes (image left, image right) in `region` of `grey`, or nullopt.
  std::optional<std::pair<cv::Point2f, cv::Point2f>> find_eyes(const cv::Mat& grey,
                                                               cv::Rect region) const {
    region &= cv::Rect(0, 0, grey.cols, grey.rows);
    if (region.width < kMinCropSide || region.height < kMinCropSide) return std::nullopt;
    // Upper part of the face, upscaled so that ORL-sized eyes (about 15 px) suit the cascade.
    cv::Rect upper(region.x, region.y + region.height / 8, region.width, region.height * 9 / 16);
    upper &= cv::Rect(0, 0, grey.cols, grey.rows);
    const double scale = 140.0 / region.width;
    cv::Mat roi;
    cv::resize(grey(upper), roi, cv::Size(), scale, scale, cv::INTER_LINEAR);
    cv::equalizeHist(roi, roi);
    std::vector<cv::Rect> found, more;
    const int min_eye = std::max(8, static_cast<int>(region.width * scale * 0.12));
    const int max_eye = static_cast<int>(region.width * scale * 0.4);
    {
      std::lock_guard lock(cascade_mutex);
      eye.detectMultiScale(roi, found, 1.15, 3, 0, cv::Size(min_eye, min_eye),
                           cv::Size(max_eye, max_eye));
      // Glasses defeat the plain eye cascade more often: the eyeglasses one (slower) as a fallback.
      if (found.size() < 2)
        eye_glasses.detectMultiScale(roi, more, 1.15, 3, 0, cv::Size(min_eye, min_eye),
                                     cv::Size(max_eye, max_eye));
    }
    found.insert(found.end(), more.begin(), more.end());
    std::vector<cv::Point2f> centres;
    for (const auto& r : found)
      centres.emplace_back(upper.x + (r.x + r.width / 2.f) / scale,
                           upper.y + (r.y + r.height / 2.f) / scale);
    // The pair nearest the expected eye positions of a face box, level and plausibly spaced.
    const cv::Point2f e0(region.x + kBoxEyeX0 * region.width, region.y + kBoxEyeY * region.height);
    const cv::Point2f e1(region.x + kBoxEyeX1 * region.width, region.y + kBoxEyeY * region.height);
    double best = 1e18;
    std::optional<std::pair<cv::Point2f, cv::Point2f>> out;
    for (const auto& a : centres) {
      for (const auto& b : centres) {
        const float dx = b.x - a.x, dy = b.y - a.y;
        if (dx < 0.25f * region.width || dx > 0.65f * region.width) continue;
        if (std::abs(dy) > 0.25f * dx) continue;
        const double cost = cv::norm(a - e0) + cv::norm(b - e1);
        if (cost < best) {
          best = cost;
          out = std::make_pair(a, b);
        }
      }
    }
    return out;
  }
};

Result<EncodedFace> FaceIdentifier::Impl::encode(const cv::Mat& crop, bool search_eyes) const {
  if (crop.empty() || crop.cols < kMinCropSide || crop.rows < kMinCropSide)
    return Status::InvalidArgument("face crop is empty or smaller than " +
                                   std::to_string(kMinCropSide) + " px");
  const cv::Mat grey = to_grey(crop);
  EncodedFace out;
  // The face box inside the crop: the cascade's when it finds one covering most of the crop,
  // else the crop itself (it is a detector's box already).
  cv::Rect box(0, 0, grey.cols, grey.rows);
  if (auto f = find_face(grey, 0.5)) box = *f;
  // The eye cascades cost most of an encoding: only when they align or encode_image asks.
  std::optional<std::pair<cv::Point2f, cv::Point2f>> eyes;
  if (search_eyes) {
    eyes = find_eyes(grey, box);
    if (!eyes && box != cv::Rect(0, 0, grey.cols, grey.rows))
      eyes = find_eyes(grey, cv::Rect(0, 0, grey.cols, grey.rows));
  }
  cv::Point2f l, r;
  out.eyes_found = eyes.has_value();
  if (eyes && options.align_by_eyes) {
    std::tie(l, r) = *eyes;
  } else {
    l = {box.x + kBoxEyeX0 * box.width, box.y + kBoxEyeY * box.height};
    r = {box.x + kBoxEyeX1 * box.width, box.y + kBoxEyeY * box.height};
  }
  // Similarity transform taking (l, r) to (kLeftEye, kRightEye).
  const cv::Point2f d = r - l, D = kRightEye - kLeftEye;
  const double s = std::hypot(D.x, D.y) / std::max(1e-3, static_cast<double>(std::hypot(d.x, d.y)));
  const double angle = std::atan2(d.y, d.x) - std::atan2(D.y, D.x);
  const double c = s * std::cos(-angle), sn = s * std::sin(-angle);
  cv::Mat m = (cv::Mat_<double>(2, 3) << c, -sn, 0, sn, c, 0);
  m.at<double>(0, 2) = kLeftEye.x - (c * l.x - sn * l.y);
  m.at<double>(1, 2) = kLeftEye.y - (sn * l.x + c * l.y);
  cv::warpAffine(grey, out.aligned, m, cv::Size(kWidth, kHeight), cv::INTER_LINEAR,
                 cv::BORDER_REPLICATE);
  out.box = box;
  out.face.values = describe(out.aligned);
  return out;
}

FaceIdentifier::FaceIdentifier(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
FaceIdentifier::~FaceIdentifier() = default;

Result<std::unique_ptr<FaceIdentifier>> FaceIdentifier::create(const IdentityOptions& o) {
  auto impl = std::make_unique<Impl>();
  impl->options = o;
  const std::string dir =
      o.cascade_dir.empty() ? std::string(HRI_OPENCV_DATA_DIR) + "/haarcascades" : o.cascade_dir;
  const std::pair<cv::CascadeClassifier*, const char*> files[] = {
      {&impl->face, "haarcascade_frontalface_default.xml"},
      {&impl->eye, "haarcascade_eye.xml"},
      {&impl->eye_glasses, "haarcascade_eye_tree_eyeglasses.xml"}};
  for (const auto& [cascade, name] : files) {
    const std::string path = dir + "/" + name;
    if (!cascade->load(path))
      return Status::NotFound("face identification needs " + path +
                              " (Debian package opencv-data)");
  }
  return std::unique_ptr<FaceIdentifier>(new FaceIdentifier(std::move(impl)));
}

const IdentityOptions& FaceIdentifier::options() const { return impl_->options; }

Result<EncodedFace> FaceIdentifier::encode_crop(const cv::Mat& crop) const {
  return impl_->encode(crop, impl_->options.align_by_eyes);
}

Result<EncodedFace> FaceIdentifier::encode_image(std::string_view bytes) const {
  const cv::Mat img = vision::decode_image(bytes, vision::ImageMode::kColour);
  if (img.empty()) return Status::InvalidArgument("not an image (PNG, JPEG or binary PNM)");
  const cv::Mat grey = to_grey(img);
  if (grey.cols < kMinCropSide || grey.rows < kMinCropSide)
    return Status::NotFound("no face in the image");
  std::vector<cv::Rect> faces;
  {
    std::lock_guard lock(impl_->cascade_mutex);
    impl_->face.detectMultiScale(grey, faces, 1.1, 4, 0, cv::Size(kMinCropSide, kMinCropSide));
  }
  if (!faces.empty()) {
    const cv::Rect best =
        *std::max_element(faces.begin(), faces.end(),
                          [](const auto& a, const auto& b) { return a.area() < b.area(); });
    // A margin around the box so that the crop looks like a detector's box with some context.
    const int mx = best.width / 5, my = best.height / 5;
    const cv::Rect wide =
        cv::Rect(best.x - mx, best.y - my, best.width + 2 * mx, best.height + 2 * my) &
        cv::Rect(0, 0, grey.cols, grey.rows);
    auto enc = encode_crop(grey(wide));
    if (!enc.ok()) return enc.status();
    enc->box = cv::Rect(enc->box.x + wide.x, enc->box.y + wide.y, enc->box.width, enc->box.height);
    return enc;
  }
  // Already a tight face crop (ORL-like): face-sized and both eyes found in it.
  const double aspect = static_cast<double>(grey.cols) / grey.rows;
  if (std::max(grey.cols, grey.rows) <= 400 && aspect >= 0.6 && aspect <= 1.2) {
    auto enc = impl_->encode(grey, /*search_eyes=*/true);
    if (enc.ok() && enc->eyes_found) return enc;
  }
  return Status::NotFound("no face in the image");
}

void FaceIdentifier::set_gallery(std::vector<GalleryEntry> gallery) {
  auto next = std::make_shared<Gallery>();
  for (auto& g : gallery) {
    const int index = static_cast<int>(next->users.size());
    for (auto& t : g.templates)
      if (t.version == 1 && t.values.size() == static_cast<size_t>(kValues)) {
        if (impl_->options.mirror_gallery) next->stored.push_back({index, mirror_values(t.values)});
        next->stored.push_back({index, std::move(t.values)});
      }
    g.templates.clear();
    next->users.push_back(std::move(g));
  }
  next->learn(impl_->options);
  std::lock_guard lock(impl_->gallery_mutex);
  impl_->gallery = std::move(next);
}

size_t FaceIdentifier::gallery_size() const {
  const size_t n = impl_->current()->stored.size();
  return impl_->options.mirror_gallery ? n / 2 : n;
}
bool FaceIdentifier::gallery_learned() const { return !impl_->current()->basis.empty(); }

IdentityDecision FaceIdentifier::identify(const std::vector<FaceTemplate>& probe,
                                          double height_m) const {
  IdentityDecision out;
  const std::shared_ptr<const Gallery> gallery = impl_->current();
  const auto& users = gallery->users;
  std::vector<double> best(users.size(), 1e9);
  bool any = false;
  const bool learned = !gallery->basis.empty();
  for (const auto& p : probe) {
    if (p.version != 1 || p.values.size() != static_cast<size_t>(kValues)) continue;
    if (learned) {
      // Cosine distance in the gallery's whitened space, scaled to 0..1.
      const cv::Mat pr = gallery->project(p.values);
      const cv::Mat sims = gallery->projected * pr.t();
      for (size_t i = 0; i < gallery->stored.size(); ++i) {
        const double d = std::clamp((1.0 - sims.at<float>(static_cast<int>(i))) / 2, 0.0, 1.0);
        auto& b = best[gallery->stored[i].user];
        b = std::min(b, d);
        any = true;
      }
      continue;
    }
    for (const auto& s : gallery->stored) {
      best[s.user] = std::min(best[s.user], template_distance(p.values, s.values));
      any = true;
    }
  }
  if (!any) return out;
  if (learned) {
    // Score normalisation for the open set: each person's distance as the probe's z-score among
    // every enrolled person's (0.5 + z / 20, clamped to 0..1), so that one threshold suits probes
    // that are near everyone and probes that are far from everyone.
    double sum = 0, sq = 0;
    int n = 0;
    for (double b : best)
      if (b < 1e9) {
        sum += b;
        sq += b * b;
        ++n;
      }
    const double mu = sum / n, sd = std::sqrt(std::max(1e-12, sq / n - mu * mu));
    for (double& b : best)
      if (b < 1e9) b = std::clamp(0.5 + (b - mu) / sd / 20, 0.0, 1.0);
  }
  // One candidate per user id (two entries may share an id).
  std::map<std::string, std::pair<double, int>> per_user;
  for (size_t i = 0; i < users.size(); ++i) {
    if (best[i] >= 1e9) continue;
    auto [it, fresh] = per_user.try_emplace(users[i].user_id, best[i], static_cast<int>(i));
    if (!fresh && best[i] < it->second.first) it->second = {best[i], static_cast<int>(i)};
  }
  std::vector<std::pair<double, int>> ranked;
  for (const auto& [id, v] : per_user) ranked.push_back(v);
  std::sort(ranked.begin(), ranked.end());
  for (size_t i = 0; i < ranked.size() && i < kMaxCandidates; ++i) {
    const double d = ranked[i].first;
    out.candidates.push_back({users[ranked[i].second].user_id, std::clamp(1.0 - d, 0.0, 1.0), d});
  }
  const auto& opt = impl_->options;
  const Thresholds o = learned ? Thresholds{opt.accept_distance, opt.ambiguity_margin}
                               : Thresholds{opt.plain_accept_distance, opt.plain_ambiguity_margin};
  const double d1 = ranked[0].first;
  out.score = out.candidates[0].score;
  if (d1 > o.accept_distance) {
    out.how = IdentifiedBy::kUnknown;
    return out;
  }
  if (ranked.size() == 1 || ranked[1].first - d1 >= o.ambiguity_margin) {
    out.how = IdentifiedBy::kFace;
    out.user_id = out.candidates[0].user_id;
    return out;
  }
  // Close scores: the height cue (thesis 3.3) among the candidates within the margin.
  std::vector<int> close;
  for (const auto& [d, i] : ranked)
    if (d - d1 < o.ambiguity_margin && d <= o.accept_distance) close.push_back(i);
  if (height_m > 0) {
    int fits = 0, fit = -1;
    bool all_known = true;
    for (int i : close) {
      if (users[i].height_m <= 0) all_known = false;
      if (users[i].height_m > 0 &&
          std::abs(users[i].height_m - height_m) <= opt.height_tolerance_m) {
        ++fits;
        fit = i;
      }
    }
    if (all_known && fits == 1) {
      out.how = IdentifiedBy::kFaceAndHeight;
      out.user_id = users[fit].user_id;
      for (const auto& c : out.candidates)
        if (c.user_id == out.user_id) out.score = c.score;
      return out;
    }
  }
  out.how = IdentifiedBy::kAmbiguous;
  return out;
}

}  // namespace hri
