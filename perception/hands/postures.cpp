#include "perception/hands/postures.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>

#include "perception/base64.h"

namespace hri {

struct EmbeddedFile {
  const char* name;
  const char* text;
};
extern const EmbeddedFile kEmbeddedModels[];

namespace {

constexpr const char* kGenericFile = "postures_generic.json";
constexpr int kShapePixels = kPostureWidth * kPostureHeight;

Status check_template(const PostureTemplate& t, const std::string& where) {
  if (t.name.empty()) return Status::InvalidArgument(where + ": empty posture name");
  if (t.edges.size() != static_cast<std::size_t>(kShapePixels))
    return Status::InvalidArgument(where + ": template '" + t.name + "' has " +
                                   std::to_string(t.edges.size()) + " edge values, not " +
                                   std::to_string(kPostureWidth) + "x" +
                                   std::to_string(kPostureHeight));
  return Status::Ok();
}

std::vector<std::uint16_t> edge_indices(const std::vector<std::uint8_t>& e) {
  std::vector<std::uint16_t> idx;
  for (std::size_t i = 0; i < e.size(); ++i)
    if (e[i]) idx.push_back(static_cast<std::uint16_t>(i));
  return idx;
}

double rms_over(const std::vector<std::uint16_t>& idx, const std::vector<std::uint16_t>& dt) {
  if (idx.empty()) return kDtInfinity / 3.0;
  double sum = 0;
  for (std::uint16_t i : idx) {
    const double d = dt[i] / 3.0;
    sum += d * d;
  }
  return std::sqrt(sum / static_cast<double>(idx.size()));
}

// Eigen-decomposition of a symmetric 2x2 [a b; b c].
void eig2(double a, double b, double c, double& l1, double& l2, double v1[2]) {
  const double tr = a + c, det = a * c - b * b;
  const double disc = std::sqrt(std::max(0.0, tr * tr / 4 - det));
  l1 = tr / 2 + disc;
  l2 = tr / 2 - disc;
  double x, y;
  if (std::abs(b) > 1e-12) {
    x = l1 - c;
    y = b;
  } else if (a >= c) {
    x = 1;
    y = 0;
  } else {
    x = 0;
    y = 1;
  }
  const double n = std::hypot(x, y);
  v1[0] = x / n;
  v1[1] = y / n;
}

double fold_angle_deg(double vx, double vy) {
  double a = std::atan2(vy, vx) * 180.0 / M_PI;  // (-180, 180]
  if (a > 90) a -= 180;
  if (a <= -90) a += 180;
  return a;
}

PrincipalAxes axes_of(const std::vector<cv::Point>& pts) {
  PrincipalAxes p;
  double sx = 0, sy = 0;
  for (const cv::Point& q : pts) {
    sx += q.x;
    sy += q.y;
  }
  const double n = static_cast<double>(pts.size());
  p.mean[0] = sx / n;
  p.mean[1] = sy / n;
  double xx = 0, xy = 0, yy = 0;
  for (const cv::Point& q : pts) {
    const double dx = q.x - p.mean[0], dy = q.y - p.mean[1];
    xx += dx * dx;
    xy += dx * dy;
    yy += dy * dy;
  }
  eig2(xx / n, xy / n, yy / n, p.lambda1, p.lambda2, p.v1);
  p.angle_deg = fold_angle_deg(p.v1[0], p.v1[1]);
  return p;
}

struct Gauss {
  double lw, mx, my, ixx, ixy, iyy;  // log(π / (2π sqrt|Σ|)), mean, inverse covariance
};

Gauss prepare(const Gaussian2& g) {
  // A quarter pixel^2 on the diagonal keeps a thin component (a finger) invertible.
  const double xx = g.cov[0] + 0.25, xy = g.cov[1], yy = g.cov[2] + 0.25;
  const double det = std::max(1e-9, xx * yy - xy * xy);
  return {std::log(std::max(1e-300, g.weight / (2 * M_PI * std::sqrt(det)))),
          g.mean[0],
          g.mean[1],
          yy / det,
          -xy / det,
          xx / det};
}

// log(π_k N(x, y)): comparing two components needs no exp.
double log_density(const Gauss& g, double x, double y) {
  const double dx = x - g.mx, dy = y - g.my;
  const double m = dx * dx * g.ixx + 2 * dx * dy * g.ixy + dy * dy * g.iyy;
  return g.lw - 0.5 * m;
}

// Largest 8-connected component of a 0/255 mask, in place. Returns its size.
int keep_largest(cv::Mat& mask) {
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
  int best = 0, best_area = 0;
  for (int i = 1; i < n; ++i)
    if (stats.at<int>(i, cv::CC_STAT_AREA) > best_area) {
      best_area = stats.at<int>(i, cv::CC_STAT_AREA);
      best = i;
    }
  if (best == 0) {
    mask.setTo(0);
    return 0;
  }
  mask = (labels == best);
  return best_area;
}

std::vector<cv::Point> points_of(const cv::Mat& mask) {
  std::vector<cv::Point> pts;
  cv::findNonZero(mask, pts);
  return pts;
}

// The region rotated by `rot` degrees (cv::getRotationMatrix2D's sense), its bounding box fitted
// into 96x128 keeping the aspect ratio, centred; the edges are the mask's contour. False when
// the rotation leaves nothing.
bool normalised_edges(const cv::Mat& mask, const std::vector<cv::Point>& pts, double rot,
                      std::vector<std::uint8_t>& edges) {
  const cv::Rect box = cv::boundingRect(pts);
  cv::Mat crop = mask(box);
  cv::Mat upright;
  if (std::abs(rot) > 0.5) {
    const double diag = std::hypot(box.width, box.height);
    const int side = static_cast<int>(std::ceil(diag)) + 2;
    cv::Mat m = cv::getRotationMatrix2D(cv::Point2f(box.width / 2.0f, box.height / 2.0f), rot, 1.0);
    m.at<double>(0, 2) += (side - box.width) / 2.0;
    m.at<double>(1, 2) += (side - box.height) / 2.0;
    cv::warpAffine(crop, upright, m, cv::Size(side, side), cv::INTER_NEAREST, cv::BORDER_CONSTANT,
                   0);
    std::vector<cv::Point> rp = points_of(upright);
    if (rp.empty()) return false;
    upright = upright(cv::boundingRect(rp)).clone();
  } else {
    upright = crop.clone();
  }

  // Fit into 96x128 keeping the aspect ratio, centred.
  const double s = std::min(static_cast<double>(kPostureWidth) / upright.cols,
                            static_cast<double>(kPostureHeight) / upright.rows);
  const int nw = std::clamp(static_cast<int>(std::lround(upright.cols * s)), 1, kPostureWidth);
  const int nh = std::clamp(static_cast<int>(std::lround(upright.rows * s)), 1, kPostureHeight);
  cv::Mat scaled;
  cv::resize(upright, scaled, cv::Size(nw, nh), 0, 0, s < 1 ? cv::INTER_AREA : cv::INTER_LINEAR);
  cv::Mat canvas = cv::Mat::zeros(kPostureHeight, kPostureWidth, CV_8U);
  const int ox = (kPostureWidth - nw) / 2, oy = (kPostureHeight - nh) / 2;
  cv::Mat roi = canvas(cv::Rect(ox, oy, nw, nh));
  cv::threshold(scaled, roi, 127, 255, cv::THRESH_BINARY);

  edges.assign(kShapePixels, 0);
  for (int y = 0; y < kPostureHeight; ++y) {
    const std::uint8_t* row = canvas.ptr<std::uint8_t>(y);
    for (int x = 0; x < kPostureWidth; ++x) {
      if (!row[x]) continue;
      const bool edge = x == 0 || y == 0 || x == kPostureWidth - 1 || y == kPostureHeight - 1 ||
                        !row[x - 1] || !row[x + 1] || !canvas.at<std::uint8_t>(y - 1, x) ||
                        !canvas.at<std::uint8_t>(y + 1, x);
      if (edge) edges[static_cast<std::size_t>(y) * kPostureWidth + x] = 1;
    }
  }
  return true;
}

// Where the arm enters the region: the mean of its pixels on the region image's border; none when
// the region does not touch the border.
std::optional<cv::Point2d> arm_entry(const std::vector<cv::Point>& pts, const cv::Mat& mask) {
  double bx = 0, by = 0;
  int nb = 0;
  for (const cv::Point& q : pts)
    if (q.x == 0 || q.y == 0 || q.x == mask.cols - 1 || q.y == mask.rows - 1) {
      bx += q.x;
      by += q.y;
      ++nb;
    }
  if (nb == 0) return std::nullopt;
  return cv::Point2d(bx / nb, by / nb);
}

// The palm cut (PostureOptions::palm_cut) in place; true when pixels were dropped.
bool cut_at_palm(cv::Mat& mask, std::vector<cv::Point>& pts, const PostureOptions& o) {
  const auto entry = arm_entry(pts, mask);
  if (!entry) return false;
  cv::Mat padded, dist;
  // Pad so the window border is not a boundary of the region's distance transform: the arm
  // runs on beyond it.
  cv::copyMakeBorder(mask, padded, 1, 1, 1, 1, cv::BORDER_REPLICATE);
  cv::distanceTransform(padded, dist, cv::DIST_L2, cv::DIST_MASK_5);
  double r = 0;
  cv::Point c;
  cv::minMaxLoc(dist(cv::Rect(1, 1, mask.cols, mask.rows)), nullptr, &r, nullptr, &c);
  const double ax = entry->x - c.x, ay = entry->y - c.y, an = std::hypot(ax, ay);
  if (an < 1e-6 || r < 1) return false;
  const double ux = ax / an, uy = ay / an, lim = o.palm_cut * r;
  cv::Mat kept = cv::Mat::zeros(mask.size(), CV_8U);
  int dropped = 0;
  for (const cv::Point& q : pts) {
    if ((q.x - c.x) * ux + (q.y - c.y) * uy > lim)
      ++dropped;
    else
      kept.at<std::uint8_t>(q) = 255;
  }
  if (dropped == 0) return false;
  cv::Mat labels;
  cv::connectedComponents(kept, labels, 8, CV_32S);
  const int lab = labels.at<int>(c);
  if (lab == 0) return false;
  cv::Mat region = labels == lab;
  std::vector<cv::Point> rp = points_of(region);
  if (static_cast<int>(rp.size()) < o.min_pixels) return false;
  mask = region;
  pts = std::move(rp);
  return true;
}

// Steps 2-4 on a 0/255 region (CV_8U). `depth` (CV_16U, same size) or empty.
PostureShapeResult shape_of_region(cv::Mat mask, const cv::Mat& depth, const PostureOptions& o) {
  PostureShapeResult r;
  std::vector<cv::Point> pts = points_of(mask);
  if (static_cast<int>(pts.size()) < o.min_pixels) return r;
  const PrincipalAxes whole = axes_of(pts);
  r.shape.elongation = whole.elongation();

  bool cut = false;
  if (o.palm_cut > 0) cut = cut_at_palm(mask, pts, o);
  r.shape.forearm_removed = cut;
  const double elong = cut ? axes_of(pts).elongation() : r.shape.elongation;
  if (!(cut && o.palm_cut_skips_em) && elong >= o.elongation_ratio) {
    const std::size_t step = std::max<std::size_t>(
        1, pts.size() / static_cast<std::size_t>(std::max(4, o.em_max_points)));
    std::vector<double> xy;
    for (std::size_t i = 0; i < pts.size(); i += step) {
      xy.push_back(pts[i].x);
      xy.push_back(pts[i].y);
    }
    Result<TwoGaussianFit> fit = fit_two_gaussians(xy, o.em_max_iterations, o.em_tolerance_px);
    if (fit.ok()) {
      const Gauss g0 = prepare(fit->g[0]), g1 = prepare(fit->g[1]);
      int hand = 0;
      if (const auto entry = arm_entry(pts, mask)) {
        const double d0 = std::hypot(g0.mx - entry->x, g0.my - entry->y),
                     d1 = std::hypot(g1.mx - entry->x, g1.my - entry->y);
        hand = d0 >= d1 ? 0 : 1;
      } else if (!depth.empty()) {
        double s[2] = {0, 0};
        int c[2] = {0, 0};
        for (const cv::Point& q : pts) {
          const int k = log_density(g0, q.x, q.y) >= log_density(g1, q.x, q.y) ? 0 : 1;
          const std::uint16_t d = depth.at<std::uint16_t>(q);
          if (d) {
            s[k] += d;
            ++c[k];
          }
        }
        if (c[0] && c[1]) hand = s[0] / c[0] <= s[1] / c[1] ? 0 : 1;
      }
      const Gauss& gh = hand == 0 ? g0 : g1;
      const Gauss& ga = hand == 0 ? g1 : g0;
      cv::Mat hm = cv::Mat::zeros(mask.size(), CV_8U);
      for (const cv::Point& q : pts)
        if (log_density(gh, q.x, q.y) >= log_density(ga, q.x, q.y)) hm.at<std::uint8_t>(q) = 255;
      if (keep_largest(hm) >= o.min_pixels) {
        mask = hm;
        pts = points_of(mask);
        r.shape.forearm_removed = true;
      }
    }
  }
  r.shape.pixels = static_cast<int>(pts.size());

  // Rectify: rotate the hand's first axis onto the nearer of horizontal / vertical.
  const PrincipalAxes ax = axes_of(pts);
  r.shape.angle_deg = ax.angle_deg;
  double rot = 0;  // cv::getRotationMatrix2D angle: positive turns counter-clockwise on screen
  if (o.rectify && ax.elongation() >= o.rectify_min_elongation) {
    if (std::abs(ax.angle_deg) <= 45) {
      r.shape.vertical = false;
      rot = ax.angle_deg;
    } else {
      r.shape.vertical = true;
      rot = ax.angle_deg > 0 ? ax.angle_deg - 90 : ax.angle_deg + 90;
    }
  } else {
    r.shape.vertical = std::abs(ax.angle_deg) > 45;
  }
  r.shape.rotation_deg = rot;
  if (!normalised_edges(mask, pts, rot, r.shape.edges)) return r;
  // Near ±45° the choice between vertical and horizontal is a coin toss (a tilted spread hand):
  // the other rectification is kept too and matched as well (PostureOptions::alternate_margin_deg).
  if (o.rectify && o.alternate_margin_deg > 0 && ax.elongation() >= o.rectify_min_elongation &&
      std::abs(std::abs(ax.angle_deg) - 45) <= o.alternate_margin_deg) {
    const double alt = r.shape.vertical
                           ? ax.angle_deg
                           : (ax.angle_deg > 0 ? ax.angle_deg - 90 : ax.angle_deg + 90);
    normalised_edges(mask, pts, alt, r.shape.alt_edges);
  }
  r.found = true;
  return r;
}

}  // namespace

// ---- Templates and JSON ----

nlohmann::json to_json(const PostureTemplate& t) {
  std::vector<std::uint8_t> packed((t.edges.size() + 7) / 8, 0);
  for (std::size_t i = 0; i < t.edges.size(); ++i)
    if (t.edges[i]) packed[i / 8] |= static_cast<std::uint8_t>(0x80 >> (i % 8));
  return {{"name", t.name},         {"variant", t.variant},     {"owner", t.owner},
          {"width", kPostureWidth}, {"height", kPostureHeight}, {"edges", base64_encode(packed)}};
}

Result<PostureTemplate> posture_template_from_json(const nlohmann::json& j) {
  if (!j.is_object()) return Status::InvalidArgument("posture template: not a JSON object");
  auto str = [&](const char* k, bool required, std::string& out) -> Status {
    auto it = j.find(k);
    if (it == j.end()) {
      return required ? Status::InvalidArgument(std::string("posture template: no '") + k + "'")
                      : Status::Ok();
    }
    if (!it->is_string())
      return Status::InvalidArgument(std::string("posture template: '") + k + "' is not a string");
    out = it->get<std::string>();
    return Status::Ok();
  };
  PostureTemplate t;
  t.owner = kGenericOwner;
  std::string edges;
  for (Status s : {str("name", true, t.name), str("variant", false, t.variant),
                   str("owner", false, t.owner), str("edges", true, edges)})
    if (!s.ok()) return s;
  if (t.name.empty()) return Status::InvalidArgument("posture template: empty 'name'");
  for (const char* k : {"width", "height"}) {
    auto it = j.find(k);
    const int want = k[0] == 'w' ? kPostureWidth : kPostureHeight;
    if (it != j.end() && (!it->is_number_integer() || it->get<int>() != want))
      return Status::InvalidArgument("posture template '" + t.name + "': " + k + " must be " +
                                     std::to_string(want));
  }
  auto packed = base64_decode(edges);
  if (!packed) return Status::InvalidArgument("posture template '" + t.name + "': bad base64");
  if (packed->size() != static_cast<std::size_t>((kShapePixels + 7) / 8))
    return Status::InvalidArgument("posture template '" + t.name + "': edges decode to " +
                                   std::to_string(packed->size()) + " bytes, not " +
                                   std::to_string((kShapePixels + 7) / 8));
  t.edges.assign(kShapePixels, 0);
  for (int i = 0; i < kShapePixels; ++i) t.edges[i] = ((*packed)[i / 8] >> (7 - i % 8)) & 1;
  return t;
}

Result<std::vector<PostureTemplate>> parse_posture_templates(std::string_view json_text,
                                                             const std::string& owner) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(json_text);
  } catch (const nlohmann::json::exception& e) {
    return Status::InvalidArgument(std::string("posture templates: bad JSON: ") + e.what());
  }
  const nlohmann::json* list = &j;
  if (j.is_object()) {
    auto it = j.find("templates");
    if (it == j.end() || !it->is_array())
      return Status::InvalidArgument("posture templates: no 'templates' array");
    list = &*it;
  } else if (!j.is_array()) {
    return Status::InvalidArgument("posture templates: neither a set object nor an array");
  }
  std::vector<PostureTemplate> out;
  for (std::size_t i = 0; i < list->size(); ++i) {
    Result<PostureTemplate> t = posture_template_from_json((*list)[i]);
    if (!t.ok())
      return Status::InvalidArgument("/templates/" + std::to_string(i) + ": " +
                                     t.status().message());
    if (!owner.empty()) t->owner = owner;
    out.push_back(std::move(*t));
  }
  return out;
}

std::string posture_templates_to_json(const std::vector<PostureTemplate>& templates,
                                      const nlohmann::json& provenance) {
  nlohmann::json list = nlohmann::json::array();
  for (const PostureTemplate& t : templates) list.push_back(to_json(t));
  // One template per line keeps diffs of the model file readable.
  std::string s =
      "{\"format\": \"hri.posture_templates.v1\",\n\"provenance\": " + provenance.dump() +
      ",\n\"templates\": [\n";
  for (std::size_t i = 0; i < templates.size(); ++i)
    s += list[i].dump() + (i + 1 < templates.size() ? ",\n" : "\n");
  s += "]}\n";
  return s;
}

namespace {
struct GenericSet {
  std::vector<PostureTemplate> templates;
  Status status = Status::Ok();
};
const GenericSet& generic_set() {
  static std::once_flag once;
  static GenericSet set;
  std::call_once(once, [] {
    for (const EmbeddedFile* f = kEmbeddedModels; f->name; ++f)
      if (std::string_view(f->name) == kGenericFile) {
        Result<std::vector<PostureTemplate>> r = parse_posture_templates(f->text, kGenericOwner);
        if (r.ok())
          set.templates = std::move(*r);
        else
          set.status = Status::Corruption(std::string("builtin ") + kGenericFile + ": " +
                                          r.status().message());
        return;
      }
    set.status = Status::NotFound(std::string("no builtin ") + kGenericFile +
                                  " in this build (perception/models/)");
  });
  return set;
}
}  // namespace

const std::vector<PostureTemplate>& generic_posture_templates() { return generic_set().templates; }
Status generic_posture_templates_status() { return generic_set().status; }

// ---- Building blocks ----

std::vector<std::uint8_t> fill_contour(const std::vector<std::uint8_t>& edges, int width,
                                       int height) {
  const std::size_t n = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  std::vector<std::uint8_t> out(n, 1);
  if (width <= 0 || height <= 0 || edges.size() != n) return {};
  // Flood the outside (4-connected, non-edge pixels) from every border pixel.
  std::vector<int> stack;
  auto push = [&](int x, int y) {
    const std::size_t i = static_cast<std::size_t>(y) * width + x;
    if (!edges[i] && out[i]) {
      out[i] = 0;
      stack.push_back(static_cast<int>(i));
    }
  };
  for (int x = 0; x < width; ++x) {
    push(x, 0);
    push(x, height - 1);
  }
  for (int y = 0; y < height; ++y) {
    push(0, y);
    push(width - 1, y);
  }
  while (!stack.empty()) {
    const int i = stack.back();
    stack.pop_back();
    const int x = i % width, y = i / width;
    if (x > 0) push(x - 1, y);
    if (x + 1 < width) push(x + 1, y);
    if (y > 0) push(x, y - 1);
    if (y + 1 < height) push(x, y + 1);
  }
  return out;
}

std::vector<std::uint16_t> distance_transform_34(const std::vector<std::uint8_t>& edges, int w,
                                                 int h) {
  const std::uint32_t inf = kDtInfinity;
  std::vector<std::uint32_t> d(static_cast<std::size_t>(w) * h);
  for (std::size_t i = 0; i < d.size(); ++i) d[i] = edges[i] ? 0 : inf;
  auto at = [&](int x, int y) -> std::uint32_t& { return d[static_cast<std::size_t>(y) * w + x]; };
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      std::uint32_t v = at(x, y);
      if (v == 0) continue;
      if (x > 0) v = std::min(v, at(x - 1, y) + 3);
      if (y > 0) {
        v = std::min(v, at(x, y - 1) + 3);
        if (x > 0) v = std::min(v, at(x - 1, y - 1) + 4);
        if (x + 1 < w) v = std::min(v, at(x + 1, y - 1) + 4);
      }
      at(x, y) = v;
    }
  for (int y = h - 1; y >= 0; --y)
    for (int x = w - 1; x >= 0; --x) {
      std::uint32_t v = at(x, y);
      if (v == 0) continue;
      if (x + 1 < w) v = std::min(v, at(x + 1, y) + 3);
      if (y + 1 < h) {
        v = std::min(v, at(x, y + 1) + 3);
        if (x + 1 < w) v = std::min(v, at(x + 1, y + 1) + 4);
        if (x > 0) v = std::min(v, at(x - 1, y + 1) + 4);
      }
      at(x, y) = v;
    }
  std::vector<std::uint16_t> out(d.size());
  for (std::size_t i = 0; i < d.size(); ++i)
    out[i] = static_cast<std::uint16_t>(std::min(d[i], inf));
  return out;
}

double chamfer_rms(const std::vector<std::uint8_t>& edges_a,
                   const std::vector<std::uint16_t>& dt_b) {
  double sum = 0;
  std::size_t n = 0;
  const std::size_t m = std::min(edges_a.size(), dt_b.size());
  for (std::size_t i = 0; i < m; ++i)
    if (edges_a[i]) {
      const double d = dt_b[i] / 3.0;
      sum += d * d;
      ++n;
    }
  return n ? std::sqrt(sum / static_cast<double>(n)) : kDtInfinity / 3.0;
}

double bilateral_chamfer(const std::vector<std::uint8_t>& a, const std::vector<std::uint8_t>& b,
                         int width, int height) {
  return chamfer_rms(a, distance_transform_34(b, width, height)) +
         chamfer_rms(b, distance_transform_34(a, width, height));
}

Result<TwoGaussianFit> fit_two_gaussians(const std::vector<double>& xy, int max_iterations,
                                         double tolerance) {
  const std::size_t n = xy.size() / 2;
  if (n < 4) return Status::InvalidArgument("EM needs at least 4 points, got " + std::to_string(n));
  // 4.19-4.20: one Gaussian over everything.
  double mx = 0, my = 0;
  for (std::size_t i = 0; i < n; ++i) {
    mx += xy[2 * i];
    my += xy[2 * i + 1];
  }
  mx /= n;
  my /= n;
  double xx = 0, xyc = 0, yy = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double dx = xy[2 * i] - mx, dy = xy[2 * i + 1] - my;
    xx += dx * dx;
    xyc += dx * dy;
    yy += dy * dy;
  }
  xx /= n;
  xyc /= n;
  yy /= n;
  double l1, l2, v1[2];
  eig2(xx, xyc, yy, l1, l2, v1);
  if (l2 < 1e-9 * std::max(1.0, l1))
    return Status::InvalidArgument("EM: the points are collinear (second eigenvalue 0)");
  // 4.21, the eigenvector scaled to one standard deviation along it.
  const double off = std::sqrt(l1);
  TwoGaussianFit f;
  for (int k = 0; k < 2; ++k) {
    const double sgn = k == 0 ? 1.0 : -1.0;
    f.g[k].weight = 0.5;
    f.g[k].mean[0] = mx + sgn * off * v1[0];
    f.g[k].mean[1] = my + sgn * off * v1[1];
    f.g[k].cov[0] = xx;
    f.g[k].cov[1] = xyc;
    f.g[k].cov[2] = yy;
  }
  for (int it = 0; it < max_iterations; ++it) {
    const Gauss a = prepare(f.g[0]), b = prepare(f.g[1]);
    // E step (4.15): the posterior of component 0 as a logistic of the log-density difference
    // (one exp per point; no underflow far from both means).
    // M step (4.16-4.18) from the responsibility-weighted moments, gathered in the same pass
    // about the current means (shifted moments keep the covariance sums well conditioned).
    double m[2][6] = {};  // per component: Σr, Σr dx, Σr dy, Σr dx², Σr dx dy, Σr dy²
    for (std::size_t i = 0; i < n; ++i) {
      const double x = xy[2 * i], y = xy[2 * i + 1];
      const double la = log_density(a, x, y), lb = log_density(b, x, y);
      const double r0 = 1.0 / (1.0 + std::exp(std::clamp(lb - la, -700.0, 700.0)));
      for (int k = 0; k < 2; ++k) {
        const double r = k == 0 ? r0 : 1 - r0;
        const double dx = x - f.g[k].mean[0], dy = y - f.g[k].mean[1];
        m[k][0] += r;
        m[k][1] += r * dx;
        m[k][2] += r * dy;
        m[k][3] += r * dx * dx;
        m[k][4] += r * dx * dy;
        m[k][5] += r * dy * dy;
      }
    }
    double shift = 0;
    for (int k = 0; k < 2; ++k) {
      const double sw = m[k][0];
      if (sw < 1e-9) continue;                            // an empty component keeps its parameters
      const double ex = m[k][1] / sw, ey = m[k][2] / sw;  // the mean's move
      shift = std::max(shift, std::hypot(ex, ey));
      f.g[k].mean[0] += ex;
      f.g[k].mean[1] += ey;
      f.g[k].cov[0] = std::max(0.0, m[k][3] / sw - ex * ex);
      f.g[k].cov[1] = m[k][4] / sw - ex * ey;
      f.g[k].cov[2] = std::max(0.0, m[k][5] / sw - ey * ey);
      f.g[k].weight = sw / static_cast<double>(n);
    }
    f.iterations = it + 1;
    if (shift < tolerance) {
      f.converged = true;
      break;
    }
  }
  return f;
}

Result<PrincipalAxes> principal_axes(const std::vector<std::uint8_t>& mask, int width, int height) {
  if (width <= 0 || height <= 0 || mask.size() != static_cast<std::size_t>(width) * height)
    return Status::InvalidArgument("principal_axes: mask is not width*height values");
  std::vector<cv::Point> pts;
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x)
      if (mask[static_cast<std::size_t>(y) * width + x]) pts.emplace_back(x, y);
  if (pts.empty()) return Status::InvalidArgument("principal_axes: empty mask");
  return axes_of(pts);
}

// ---- Shapes ----

Result<PostureShapeResult> extract_posture_shape(const Frame& frame, const HandObservation& hand,
                                                 const PostureOptions& o) {
  const int W = frame.width(), H = frame.height();
  if (W <= 0 || H <= 0 || frame.depth_mm.size() != static_cast<std::size_t>(W) * H)
    return Status::InvalidArgument("posture: frame depth has " +
                                   std::to_string(frame.depth_mm.size()) + " values, not " +
                                   std::to_string(W) + "x" + std::to_string(H));
  if (!(std::isfinite(hand.u_px) && std::isfinite(hand.v_px)) || hand.u_px < 0 || hand.v_px < 0 ||
      hand.u_px >= W || hand.v_px >= H)
    return Status::InvalidArgument("posture: hand pixel (" + std::to_string(hand.u_px) + ", " +
                                   std::to_string(hand.v_px) + ") is outside the " +
                                   std::to_string(W) + "x" + std::to_string(H) + " frame");
  if (!std::isfinite(hand.depth_m) || hand.depth_m <= 0)
    return Status::InvalidArgument("posture: hand depth " + std::to_string(hand.depth_m) +
                                   " m is not positive");
  const int u = static_cast<int>(hand.u_px), v = static_cast<int>(hand.v_px);
  const double fx = frame.camera.fx > 0 ? frame.camera.fx : 525.0;
  const int half = std::max(8, static_cast<int>(std::lround(o.window_m * fx / hand.depth_m / 2)));
  const cv::Rect win =
      cv::Rect(u - half, v - half, 2 * half + 1, 2 * half + 1) & cv::Rect(0, 0, W, H);
  const cv::Mat depth_full(H, W, CV_16U, const_cast<std::uint16_t*>(frame.depth_mm.data()));
  const cv::Mat depth = depth_full(win);
  const double lo = std::max(1.0, (hand.depth_m - o.depth_front_m) * 1000.0),
               hi = (hand.depth_m + o.depth_behind_m) * 1000.0;
  cv::Mat band;
  cv::inRange(depth, cv::Scalar(lo), cv::Scalar(hi), band);
  if (o.morph_px > 0) {
    const cv::Mat k =
        cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * o.morph_px + 1, 2 * o.morph_px + 1));
    cv::erode(band, band, k);
    cv::dilate(band, band, k);
  }
  // The seed: the in-band pixel nearest the hand pixel.
  const int sx = u - win.x, sy = v - win.y;
  const int rad = std::max(3, static_cast<int>(std::lround(o.seed_radius_m * fx / hand.depth_m)));
  int best = -1;
  cv::Point seed;
  for (int y = std::max(0, sy - rad); y <= std::min(band.rows - 1, sy + rad); ++y)
    for (int x = std::max(0, sx - rad); x <= std::min(band.cols - 1, sx + rad); ++x)
      if (band.at<std::uint8_t>(y, x)) {
        const int d2 = (x - sx) * (x - sx) + (y - sy) * (y - sy);
        if (best < 0 || d2 < best) {
          best = d2;
          seed = {x, y};
        }
      }
  PostureShapeResult none;
  if (best < 0 || best > rad * rad) return none;
  cv::Mat labels;
  cv::connectedComponents(band, labels, 8, CV_32S);
  const int lab = labels.at<int>(seed);
  cv::Mat region = labels == lab;
  return shape_of_region(region, depth, o);
}

Result<PostureShapeResult> posture_shape_from_mask(const std::vector<std::uint8_t>& mask, int width,
                                                   int height, const PostureOptions& o) {
  if (width <= 0 || height <= 0 || mask.size() != static_cast<std::size_t>(width) * height)
    return Status::InvalidArgument("posture: mask has " + std::to_string(mask.size()) +
                                   " values, not " + std::to_string(width) + "x" +
                                   std::to_string(height));
  cv::Mat m(height, width, CV_8U, const_cast<std::uint8_t*>(mask.data()));
  cv::Mat bin = m != 0;
  return shape_of_region(bin, cv::Mat(), o);
}

// ---- Recogniser ----

PostureRecognizer::PostureRecognizer(PostureOptions options) : options_(options) {}

Status PostureRecognizer::set_templates(std::vector<PostureTemplate> templates) {
  for (std::size_t i = 0; i < templates.size(); ++i) {
    Status s = check_template(templates[i], "template " + std::to_string(i));
    if (!s.ok()) return s;
  }
  std::vector<Prepared> prepared;
  prepared.reserve(templates.size());
  for (PostureTemplate& t : templates) {
    Prepared p;
    p.f = features(t.edges);
    p.t = std::move(t);
    prepared.push_back(std::move(p));
  }
  templates_ = std::move(prepared);
  set_person(person_);
  return Status::Ok();
}

void PostureRecognizer::set_person(const std::string& owner) {
  person_ = owner == kGenericOwner ? "" : owner;
  active_.clear();
  std::vector<std::string> own;
  for (const Prepared& p : templates_)
    if (!person_.empty() && p.t.owner == person_) own.push_back(p.t.name);
  for (std::size_t i = 0; i < templates_.size(); ++i) {
    const PostureTemplate& t = templates_[i].t;
    if (!person_.empty() && t.owner == person_)
      active_.push_back(i);
    else if (t.owner == kGenericOwner && std::find(own.begin(), own.end(), t.name) == own.end())
      active_.push_back(i);
  }
  reset();
}

void PostureRecognizer::reset() {
  last_name_.clear();
  count_ = 0;
}

PostureResult PostureRecognizer::no_hand() {
  reset();
  return PostureResult{};
}

Result<PostureResult> PostureRecognizer::recognize(const Frame& frame,
                                                   const HandObservation& hand) {
  if (active_.empty())
    return Status::InvalidArgument("posture: no templates apply (set_templates first)");
  Result<PostureShapeResult> s = extract_posture_shape(frame, hand, options_);
  if (!s.ok()) return s.status();
  if (!s->found) return no_hand();
  return recognize_shape(s->shape);
}

Result<PostureResult> PostureRecognizer::recognize_shape(const PostureShape& shape) {
  if (active_.empty())
    return Status::InvalidArgument("posture: no templates apply (set_templates first)");
  if (shape.edges.size() != static_cast<std::size_t>(kShapePixels))
    return Status::InvalidArgument("posture: shape is not 96x128");
  std::vector<Features> q;
  q.push_back(features(shape.edges));
  if (q.front().x.empty()) return no_hand();
  if (shape.alt_edges.size() == static_cast<std::size_t>(kShapePixels)) {
    q.push_back(features(shape.alt_edges));
    if (q.back().x.empty()) q.pop_back();
  }
  PostureResult r;
  r.hand_found = true;
  r.forearm_removed = shape.forearm_removed;
  r.angle_deg = shape.angle_deg;
  r.scores.reserve(active_.size());
  std::vector<std::pair<double, std::size_t>> order;  // unaligned score, index into r.scores
  for (std::size_t i : active_) {
    const Prepared& p = templates_[i];
    double s = std::numeric_limits<double>::infinity();
    for (const Features& f : q) s = std::min(s, score(f, p.f, false));
    order.push_back({s, r.scores.size()});
    r.scores.push_back({p.t.name, p.t.variant, p.t.owner, s, 0});
  }
  if (options_.align_candidates > 0) {
    const std::size_t k =
        std::min(order.size(), static_cast<std::size_t>(options_.align_candidates));
    std::partial_sort(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(k), order.end());
    for (std::size_t j = 0; j < k; ++j) {
      const Prepared& p = templates_[active_[order[j].second]];
      double& s = r.scores[order[j].second].score;
      for (const Features& f : q) s = std::min(s, score(f, p.f, true));
    }
  }
  if (!person_.empty())
    for (PostureScore& s : r.scores)
      if (s.owner == person_) s.score *= options_.own_preference;
  std::sort(r.scores.begin(), r.scores.end(),
            [](const PostureScore& a, const PostureScore& b) { return a.score < b.score; });
  const double best = r.scores.front().score;
  for (PostureScore& s : r.scores) s.prs = s.score > 0 ? best / s.score : 1.0;
  r.name = r.scores.front().name;
  r.variant = r.scores.front().variant;
  r.owner = r.scores.front().owner;
  count_ = r.name == last_name_ ? count_ + 1 : 1;
  last_name_ = r.name;
  r.stable_frames = count_;
  r.stable = count_ >= std::max(1, options_.stable_frames);
  return r;
}

PostureRecognizer::Features PostureRecognizer::features(
    const std::vector<std::uint8_t>& edges) const {
  Features f;
  f.dt = distance_transform_34(edges, kPostureWidth, kPostureHeight);
  if (options_.silhouette_weight > 0) {
    const std::vector<std::uint8_t> fill = fill_contour(edges, kPostureWidth, kPostureHeight);
    f.fill_dt = distance_transform_34(fill, kPostureWidth, kPostureHeight);
    const int st = std::max(1, options_.silhouette_stride);
    for (int y = st / 2; y < kPostureHeight; y += st)
      for (int x = st / 2; x < kPostureWidth; x += st)
        if (fill[static_cast<std::size_t>(y) * kPostureWidth + x]) {
          f.fx.push_back(static_cast<float>(x));
          f.fy.push_back(static_cast<float>(y));
        }
  }
  const int channels = options_.orientation_channels;
  cv::Mat jxx, jxy, jyy;
  if (channels > 1) {
    // Orientation by the structure tensor of the edge image (mod 180°, so a one-pixel contour's
    // two gradient signs agree).
    cv::Mat e(kPostureHeight, kPostureWidth, CV_8U, const_cast<std::uint8_t*>(edges.data()));
    cv::Mat ef, gx, gy;
    e.convertTo(ef, CV_32F);
    cv::Sobel(ef, gx, CV_32F, 1, 0, 3);
    cv::Sobel(ef, gy, CV_32F, 0, 1, 3);
    jxx = gx.mul(gx);
    jxy = gx.mul(gy);
    jyy = gy.mul(gy);
    for (cv::Mat* m : {&jxx, &jxy, &jyy}) cv::GaussianBlur(*m, *m, cv::Size(5, 5), 1.2);
  }
  std::vector<std::vector<std::uint8_t>> ch(static_cast<std::size_t>(std::max(0, channels)));
  for (auto& c : ch) c.assign(kShapePixels, 0);
  for (int y = 0; y < kPostureHeight; ++y)
    for (int x = 0; x < kPostureWidth; ++x) {
      if (!edges[static_cast<std::size_t>(y) * kPostureWidth + x]) continue;
      f.x.push_back(static_cast<float>(x));
      f.y.push_back(static_cast<float>(y));
      int c = 0;
      if (channels > 1) {
        const double a =
            0.5 * std::atan2(2 * jxy.at<float>(y, x), jxx.at<float>(y, x) - jyy.at<float>(y, x));
        c = std::min(channels - 1, static_cast<int>((a + M_PI / 2) / M_PI * channels));
        ch[static_cast<std::size_t>(c)][static_cast<std::size_t>(y) * kPostureWidth + x] = 1;
      }
      f.channel.push_back(static_cast<std::uint8_t>(c));
    }
  if (channels > 1) {
    // Per channel c: min(DT_c, DT_c±1 + penalty), folded once here so matching looks up one value.
    std::vector<std::vector<std::uint16_t>> raw;
    for (const auto& c : ch) raw.push_back(distance_transform_34(c, kPostureWidth, kPostureHeight));
    const std::uint32_t pen =
        static_cast<std::uint32_t>(std::lround(3.0 * options_.orientation_penalty_px));
    for (int c = 0; c < channels; ++c) {
      const auto& a = raw[static_cast<std::size_t>(c)];
      const auto& l = raw[static_cast<std::size_t>((c + channels - 1) % channels)];
      const auto& r = raw[static_cast<std::size_t>((c + 1) % channels)];
      std::vector<std::uint16_t> out(a.size());
      for (std::size_t i = 0; i < a.size(); ++i)
        out[i] = static_cast<std::uint16_t>(std::min<std::uint32_t>(
            {a[i], l[i] + pen, r[i] + pen, static_cast<std::uint32_t>(kDtInfinity)}));
      f.channel_dt.push_back(std::move(out));
    }
  }
  return f;
}

// 4.23 for a's edge points mapped by the affine m (x' = m0 x + m1 y + m2, y' = m3 x + m4 y + m5)
// into b, every stride-th point; points leaving the shape are clamped to its border.
double PostureRecognizer::directed(const Features& a, const Features& b, const double m[6],
                                   int stride) const {
  const std::size_t n = a.x.size();
  if (!n) return kDtInfinity / 3.0;
  const int channels = static_cast<int>(b.channel_dt.size());
  const float m0 = static_cast<float>(m[0]), m1 = static_cast<float>(m[1]),
              m2 = static_cast<float>(m[2]) + 0.5f, m3 = static_cast<float>(m[3]),
              m4 = static_cast<float>(m[4]), m5 = static_cast<float>(m[5]) + 0.5f;
  constexpr float kMaxX = kPostureWidth - 1, kMaxY = kPostureHeight - 1;
  std::uint64_t sum = 0;  // of squared 3-4 values
  std::size_t count = 0;
  for (std::size_t i = 0; i < n; i += static_cast<std::size_t>(stride)) {
    // +0.5 and truncation: rounding of the non-negative clamped coordinate.
    const int xi = static_cast<int>(std::clamp(m0 * a.x[i] + m1 * a.y[i] + m2, 0.0f, kMaxX));
    const int yi = static_cast<int>(std::clamp(m3 * a.x[i] + m4 * a.y[i] + m5, 0.0f, kMaxY));
    const std::size_t at = static_cast<std::size_t>(yi) * kPostureWidth + xi;
    const std::uint32_t d = channels > 1 ? b.channel_dt[a.channel[i]][at] : b.dt[at];
    sum += static_cast<std::uint64_t>(d) * d;
    ++count;
  }
  return std::sqrt(static_cast<double>(sum) / static_cast<double>(count)) / 3.0;
}

double PostureRecognizer::score(const Features& q, const Features& t, bool search) const {
  // The similarity about the shape's centre (cx, cy): x' = s R(th) (x - c) + c + (tx, ty); the
  // template's points go by its inverse.
  const double cx = kPostureWidth / 2.0, cy = kPostureHeight / 2.0;
  auto transforms = [&](const double v[4], double fwd[6], double inv[6]) {
    const double s = v[0], c = std::cos(v[1]) * s, sn = std::sin(v[1]) * s;
    const double f[6] = {c, -sn, cx - c * cx + sn * cy + v[2], sn, c, cy - sn * cx - c * cy + v[3]};
    const double ic = std::cos(v[1]) / s, is = std::sin(v[1]) / s;
    // inverse: x = R(-th)/s (x' - c - t) + c
    const double ux = cx + v[2], uy = cy + v[3];
    const double i[6] = {ic, is, cx - ic * ux - is * uy, -is, ic, cy + is * ux - ic * uy};
    std::copy(f, f + 6, fwd);
    std::copy(i, i + 6, inv);
  };
  auto eval = [&](const double v[4], int stride) {
    double fwd[6], inv[6];
    transforms(v, fwd, inv);
    return directed(q, t, fwd, stride) + directed(t, q, inv, stride);
  };
  // The final score at a transform: the full chamfer plus the silhouette term.
  const double w = options_.silhouette_weight;
  auto final_score = [&](const double v[4]) {
    double fwd[6], inv[6];
    transforms(v, fwd, inv);
    double sc = directed(q, t, fwd, 1) + directed(t, q, inv, 1);
    if (w > 0) sc += w * (directed_fill(q, t, fwd) + directed_fill(t, q, inv));
    return sc;
  };
  double v[4] = {1, 0, 0, 0};
  if (!search) return final_score(v);
  // The search scores every align_stride-th edge point; the transform it ends at is scored on
  // all of them, and the smaller of that and the unaligned score is the template's.
  const int stride = std::max(1, options_.align_stride);
  double best = eval(v, stride);
  const double lim[4] = {options_.align_scale, options_.align_rotation_deg * M_PI / 180,
                         options_.align_shift_px, options_.align_shift_px};
  double step[4] = {lim[0] / 2, lim[1] / 2, lim[2] / 2, lim[3] / 2};
  const double centre[4] = {1, 0, 0, 0};
  for (int level = 0; level < 3; ++level) {
    for (int moves = 0; moves < 6; ++moves) {
      bool moved = false;
      for (int k = 0; k < 4; ++k)
        for (int sign : {-1, 1}) {
          if (step[k] <= 0) continue;
          double w[4] = {v[0], v[1], v[2], v[3]};
          w[k] += sign * step[k];
          if (std::abs(w[k] - centre[k]) > lim[k] + 1e-9) continue;
          const double sc = eval(w, stride);
          if (sc < best - 1e-9) {
            best = sc;
            std::copy(w, w + 4, v);
            moved = true;
          }
        }
      if (!moved) break;
    }
    for (double& st : step) st /= 2;
  }
  const double v0[4] = {1, 0, 0, 0};
  return std::min(final_score(v), final_score(v0));
}

// Mean over a's silhouette grid points mapped by m into b of the distance to b's silhouette.
double PostureRecognizer::directed_fill(const Features& a, const Features& b,
                                        const double m[6]) const {
  const std::size_t n = a.fx.size();
  if (!n || b.fill_dt.empty()) return 0;
  const float m0 = static_cast<float>(m[0]), m1 = static_cast<float>(m[1]),
              m2 = static_cast<float>(m[2]) + 0.5f, m3 = static_cast<float>(m[3]),
              m4 = static_cast<float>(m[4]), m5 = static_cast<float>(m[5]) + 0.5f;
  constexpr float kMaxX = kPostureWidth - 1, kMaxY = kPostureHeight - 1;
  std::uint64_t sum = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const int xi = static_cast<int>(std::clamp(m0 * a.fx[i] + m1 * a.fy[i] + m2, 0.0f, kMaxX));
    const int yi = static_cast<int>(std::clamp(m3 * a.fx[i] + m4 * a.fy[i] + m5, 0.0f, kMaxY));
    sum += b.fill_dt[static_cast<std::size_t>(yi) * kPostureWidth + xi];
  }
  return static_cast<double>(sum) / static_cast<double>(n) / 3.0;
}

Result<PostureTemplate> make_posture_template(const Frame& frame, const HandObservation& hand,
                                              const std::string& name, const std::string& variant,
                                              const std::string& owner,
                                              const PostureOptions& options) {
  if (name.empty()) return Status::InvalidArgument("posture template: empty name");
  Result<PostureShapeResult> s = extract_posture_shape(frame, hand, options);
  if (!s.ok()) return s.status();
  if (!s->found)
    return Status::NotFound("posture template '" + name + "': no hand region at (" +
                            std::to_string(hand.u_px) + ", " + std::to_string(hand.v_px) + ")");
  return PostureTemplate{name, variant, owner.empty() ? kGenericOwner : owner, s->shape.edges};
}

Result<PostureTemplate> medoid_posture_template(
    const std::vector<std::vector<std::uint8_t>>& shapes, const std::string& name,
    const std::string& variant, const std::string& owner) {
  if (shapes.empty()) return Status::InvalidArgument("medoid: no shapes for '" + name + "'");
  if (name.empty()) return Status::InvalidArgument("medoid: empty name");
  std::vector<std::vector<std::uint16_t>> dts, idx;
  for (std::size_t i = 0; i < shapes.size(); ++i) {
    if (shapes[i].size() != static_cast<std::size_t>(kShapePixels))
      return Status::InvalidArgument("medoid: shape " + std::to_string(i) + " is not 96x128");
    dts.push_back(distance_transform_34(shapes[i], kPostureWidth, kPostureHeight));
    idx.push_back(edge_indices(shapes[i]));
  }
  std::size_t best = 0;
  double best_sum = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < shapes.size(); ++i) {
    double sum = 0;
    for (std::size_t j = 0; j < shapes.size(); ++j)
      if (i != j) sum += rms_over(idx[i], dts[j]) + rms_over(idx[j], dts[i]);
    if (sum < best_sum) {
      best_sum = sum;
      best = i;
    }
  }
  return PostureTemplate{name, variant, owner.empty() ? kGenericOwner : owner, shapes[best]};
}

}  // namespace hri
