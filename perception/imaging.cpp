#include "perception/imaging.h"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace hri {

std::uint16_t KinectDisparityModel::depth_mm(int kd) const {
  if (kd < 0 || kd >= kKinectNoReading) return 0;
  const double d = (d_offset - kd) / 8.0;  // 10.2, pixels
  if (d <= 0) return 0;
  const double z_mm = 1000.0 * baseline_m * focal_px / d;  // 10.1
  if (z_mm > 65535.0) return 0;
  return static_cast<std::uint16_t>(std::lround(z_mm));
}

std::array<std::uint16_t, 2048> kinect_depth_table(const KinectDisparityModel& model) {
  std::array<std::uint16_t, 2048> t{};
  for (int kd = 0; kd < 2048; ++kd) t[kd] = model.depth_mm(kd);
  return t;
}

void kinect_raw_to_mm(const std::uint16_t* raw, std::size_t n,
                      const std::array<std::uint16_t, 2048>& table, std::uint16_t* mm) {
  for (std::size_t i = 0; i < n; ++i) mm[i] = raw[i] < 2048 ? table[raw[i]] : 0;
}

CameraModel kinect_ir_camera() {
  CameraModel c;
  c.fx = c.fy = 580.0;
  c.cx = 319.5;
  c.cy = 239.5;
  return c;
}

RigidTransform kinect_ir_to_colour() {
  RigidTransform t;
  t.t = {-0.025, 0, 0};
  return t;
}

DepthRegistration::DepthRegistration(const CameraModel& depth_camera,
                                     const CameraModel& colour_camera,
                                     const RigidTransform& depth_to_colour)
    : depth_(depth_camera), colour_(colour_camera), extrinsics_(depth_to_colour) {
  const std::size_t n = static_cast<std::size_t>(depth_.width) * depth_.height;
  ray_x_.resize(n);
  ray_y_.resize(n);
  ray_z_.resize(n);
  const auto& r = extrinsics_.r;
  for (int v = 0; v < depth_.height; ++v) {
    for (int u = 0; u < depth_.width; ++u) {
      const double x = (u - depth_.cx) / depth_.fx, y = (v - depth_.cy) / depth_.fy;
      const std::size_t i = static_cast<std::size_t>(v) * depth_.width + u;
      ray_x_[i] = static_cast<float>(r[0] * x + r[1] * y + r[2]);
      ray_y_[i] = static_cast<float>(r[3] * x + r[4] * y + r[5]);
      ray_z_[i] = static_cast<float>(r[6] * x + r[7] * y + r[8]);
    }
  }
  scratch_.resize(static_cast<std::size_t>(colour_.width) * colour_.height);
}

template <typename ToMm>
void DepthRegistration::splat(const std::uint16_t* in, ToMm to_mm, std::uint16_t* out) {
  std::fill(out, out + scratch_.size(), 0);
  // Everything in millimetres: P_c = z·ray + 1000·t.
  const float tx = static_cast<float>(1000.0 * extrinsics_.t[0]);
  const float ty = static_cast<float>(1000.0 * extrinsics_.t[1]);
  const float tz = static_cast<float>(1000.0 * extrinsics_.t[2]);
  const float fx = static_cast<float>(colour_.fx), fy = static_cast<float>(colour_.fy);
  // +0.5 so that truncation of a non-negative value rounds to nearest.
  const float cx = static_cast<float>(colour_.cx) + 0.5f,
              cy = static_cast<float>(colour_.cy) + 0.5f;
  const int cw = colour_.width, ch = colour_.height;
  const std::size_t n = ray_x_.size();
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint16_t z = to_mm(in[i]);
    if (z == 0) continue;
    const float zf = z;
    const float pz = zf * ray_z_[i] + tz;
    if (pz <= 0) continue;
    const float inv = 1.0f / pz;
    const float uf = fx * (zf * ray_x_[i] + tx) * inv + cx;
    const float vf = fy * (zf * ray_y_[i] + ty) * inv + cy;
    if (!(uf >= 0 && vf >= 0)) continue;  // also rejects NaN
    const int u = static_cast<int>(uf), v = static_cast<int>(vf);
    if (u >= cw || v >= ch) continue;
    const float zc = pz + 0.5f;
    if (zc > 65535.0f) continue;
    const auto zmm = static_cast<std::uint16_t>(zc);
    std::uint16_t& o = out[static_cast<std::size_t>(v) * cw + u];
    if (o == 0 || zmm < o) o = zmm;
  }
}

void DepthRegistration::fill_holes(std::uint16_t* out) const {
  const int w = colour_.width, h = colour_.height;
  const std::uint16_t* s = scratch_.data();
  std::memcpy(out, s, scratch_.size() * sizeof(std::uint16_t));
  auto agree = [](std::uint16_t a, std::uint16_t b) {
    if (a == 0 || b == 0) return false;
    const int hi = std::max(a, b), lo = std::min(a, b);
    return hi - lo <= kHoleFillTolerance * hi;
  };
  for (int v = 1; v + 1 < h; ++v) {
    const std::size_t row = static_cast<std::size_t>(v) * w;
    for (int u = 1; u + 1 < w; ++u) {
      const std::size_t i = row + u;
      if (s[i] != 0) continue;
      if (agree(s[i - 1], s[i + 1])) {
        out[i] = static_cast<std::uint16_t>((s[i - 1] + s[i + 1] + 1) / 2);
      } else if (agree(s[i - w], s[i + w])) {
        out[i] = static_cast<std::uint16_t>((s[i - w] + s[i + w] + 1) / 2);
      }
    }
  }
}

void DepthRegistration::apply(const std::uint16_t* depth_mm, std::uint16_t* out_mm) {
  splat(
      depth_mm, [](std::uint16_t z) { return z; }, scratch_.data());
  fill_holes(out_mm);
}

void DepthRegistration::apply_raw(const std::uint16_t* raw,
                                  const std::array<std::uint16_t, 2048>& table,
                                  std::uint16_t* out_mm) {
  splat(
      raw, [&table](std::uint16_t kd) -> std::uint16_t { return kd < 2048 ? table[kd] : 0; },
      scratch_.data());
  fill_holes(out_mm);
}

std::size_t clear_out_of_range(std::uint16_t* depth_mm, std::size_t n, int min_mm, int max_mm) {
  std::size_t cleared = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const int z = depth_mm[i];
    if (z != 0 && (z < min_mm || z > max_mm)) {
      depth_mm[i] = 0;
      ++cleared;
    }
  }
  return cleared;
}

namespace {

// The lower median of a[0..n) (n ≥ 1), by insertion sort: n ≤ 25 here.
std::uint16_t small_median(std::uint16_t* a, int n) {
  for (int i = 1; i < n; ++i) {
    const std::uint16_t x = a[i];
    int j = i - 1;
    while (j >= 0 && a[j] > x) {
      a[j + 1] = a[j];
      --j;
    }
    a[j + 1] = x;
  }
  return a[(n - 1) / 2];
}

// The median of the non-zero readings in the (clipped) window of pixel (u, v); 0 if in[i] is 0.
std::uint16_t median_at(const std::uint16_t* in, int width, int height, int r, int u, int v) {
  if (in[static_cast<std::size_t>(v) * width + u] == 0) return 0;
  std::uint16_t window[25];
  const int v0 = std::max(0, v - r), v1 = std::min(height - 1, v + r);
  const int u0 = std::max(0, u - r), u1 = std::min(width - 1, u + r);
  int n = 0;
  for (int y = v0; y <= v1; ++y) {
    const std::uint16_t* rowp = in + static_cast<std::size_t>(y) * width;
    for (int x = u0; x <= u1; ++x)
      if (rowp[x] != 0) window[n++] = rowp[x];
  }
  return small_median(window, n);
}

// Lane-wise x, y ← min(x, y), max(x, y). Separate arrays (restrict) so it vectorises.
void minmax_lanes(std::uint16_t* __restrict x, std::uint16_t* __restrict y, int n) {
  for (int i = 0; i < n; ++i) {
    const std::uint16_t a = x[i], b = y[i];
    x[i] = a < b ? a : b;
    y[i] = a < b ? b : a;
  }
}

// Loads one window position into `dst`, padding zeros as median_row explains.
void load_lanes(const std::uint16_t* __restrict src, std::uint16_t* __restrict dst,
                std::uint8_t* __restrict zeros, int n) {
  for (int i = 0; i < n; ++i) {
    const std::uint16_t x = src[i];
    const std::uint8_t z = x == 0;
    const std::uint16_t pad = (zeros[i] & 1) ? 0xffff : 0;
    dst[i] = z ? pad : x;
    zeros[i] = static_cast<std::uint8_t>(zeros[i] + z);
  }
}

// The interior pixels of one row at once: the windows' values sit in K = k·k arrays (structure
// of arrays, one lane a pixel) and forgetful selection finds the median with element-wise
// min/max only, which the compiler vectorises. Forgetful selection (Paeth): of K values the
// median is among any K/2 + 2 of them minus their extremes; drop the min and max of the working
// set, bring in the next value, repeat. Zeros are ignored by padding: of a window's zeros the
// 1st, 3rd, 5th … become 0 and the 2nd, 4th … 65535, which leaves the lower median of the
// non-zero values exactly in the middle (z zeros: ⌈z/2⌉ below them, ⌊z/2⌋ above).
template <int k>
void median_row(const std::uint16_t* in, std::uint16_t* out, int width, int v) {
  constexpr int K = k * k, r = k / 2;
  const int n = width - 2 * r;  // lanes: u = r .. width − r − 1
  static thread_local std::vector<std::uint16_t> buf;
  static thread_local std::vector<std::uint8_t> zeros;
  buf.resize(static_cast<std::size_t>(K) * n);
  zeros.assign(n, 0);
  std::uint16_t* a[K];
  for (int j = 0; j < K; ++j) {
    a[j] = buf.data() + static_cast<std::size_t>(j) * n;
    const int dy = j / k - r, dx = j % k - r;
    load_lanes(in + static_cast<std::size_t>(v + dy) * width + r + dx, a[j], zeros.data(), n);
  }
  // Working set a[lo..hi], K/2 + 2 values at first; each round moves its min to a[lo] and its max
  // to a[hi], drops both and brings in the next value (one fewer each round). Once all K are in,
  // a last round over the three left drops their extremes too.
  int lo = 0, hi = K / 2 + 1, next = hi + 1;
  for (;;) {
    for (int j = lo + 1; j <= hi; ++j) minmax_lanes(a[lo], a[j], n);
    for (int j = lo + 1; j < hi; ++j) minmax_lanes(a[j], a[hi], n);
    ++lo;
    if (next == K) {
      --hi;
      break;
    }
    std::swap(a[hi], a[next++]);  // the dropped max's slot takes the next value
  }
  // The last round left one value: the median.
  const std::uint16_t* med = a[lo];
  const std::uint16_t* centre = in + static_cast<std::size_t>(v) * width + r;
  std::uint16_t* o = out + static_cast<std::size_t>(v) * width + r;
  for (int i = 0; i < n; ++i) o[i] = centre[i] != 0 ? med[i] : 0;
}

}  // namespace

void median_filter_depth(const std::uint16_t* in, std::uint16_t* out, int width, int height,
                         int ksize) {
  const int r = ksize / 2;
  for (int v = 0; v < height; ++v) {
    const bool interior_row = v >= r && v < height - r && width > 2 * r;
    if (interior_row) {
      if (ksize == 3)
        median_row<3>(in, out, width, v);
      else
        median_row<5>(in, out, width, v);
    }
    for (int u = 0; u < width; ++u) {
      if (interior_row && u == r) u = width - r;  // the row pass did the middle
      if (u >= width) break;
      out[static_cast<std::size_t>(v) * width + u] = median_at(in, width, height, r, u, v);
    }
  }
}

std::size_t jump_edge_filter(const std::uint16_t* in, std::uint16_t* out, const CameraModel& camera,
                             double threshold_deg) {
  const int w = camera.width, h = camera.height;
  // θ_n > thr  ⇔  cos θ_n < cos thr  ⇔  |p|·sin φ_n < c·|p − p_n|, c = cos thr. With
  // |p|·sin φ_n = |p × p_n| / |p_n| and everything squared (both sides ≥ 0):
  //   |p × p_n|² < c² · |p − p_n|² · |p_n|².
  // Points are z·(x̂, ŷ, 1) with x̂ = (u − cx)/fx; the common unit (mm) cancels. Each row is
  // done one neighbour direction at a time over all pixels, branch-free, so it vectorises.
  const double c = std::cos(threshold_deg * M_PI / 180.0);
  const float c2 = static_cast<float>(c * c);
  std::vector<float> xs(w), ys(h), z(w), zn(w);
  std::vector<std::uint8_t> edge(w);
  for (int u = 0; u < w; ++u) xs[u] = static_cast<float>((u - camera.cx) / camera.fx);
  for (int v = 0; v < h; ++v) ys[v] = static_cast<float>((v - camera.cy) / camera.fy);
  std::size_t removed = 0;
  for (int v = 0; v < h; ++v) {
    const std::uint16_t* row = in + static_cast<std::size_t>(v) * w;
    for (int u = 0; u < w; ++u) z[u] = row[u];
    std::fill(edge.begin(), edge.end(), 0);
    const float py_hat = ys[v];
    for (int dv = -1; dv <= 1; ++dv) {
      const int y = v + dv;
      if (y < 0 || y >= h) continue;
      const std::uint16_t* nrow = in + static_cast<std::size_t>(y) * w;
      const float qy_hat = ys[y];
      for (int du = -1; du <= 1; ++du) {
        if (du == 0 && dv == 0) continue;
        // Lanes u in [u0, u1) have their neighbour u + du inside the row.
        const int u0 = du < 0 ? 1 : 0, u1 = du > 0 ? w - 1 : w;
        for (int u = u0; u < u1; ++u) zn[u] = nrow[u + du];
        for (int u = u0; u < u1; ++u) {
          const float zp = z[u], zq = zn[u];
          const float px = zp * xs[u], py = zp * py_hat, pz = zp;
          const float qx = zq * xs[u + du], qy = zq * qy_hat, qz = zq;
          const float cxp = py * qz - pz * qy, cyp = pz * qx - px * qz, czp = px * qy - py * qx;
          const float cross2 = cxp * cxp + cyp * cyp + czp * czp;
          const float dx = px - qx, dy = py - qy, dz = pz - qz;
          const float diff2 = dx * dx + dy * dy + dz * dz;
          const float q2 = qx * qx + qy * qy + qz * qz;
          // A missing neighbour has q2 = 0, so the test is false for it.
          edge[u] |= static_cast<std::uint8_t>(cross2 < c2 * diff2 * q2);
        }
      }
    }
    std::uint16_t* orow = out + static_cast<std::size_t>(v) * w;
    for (int u = 0; u < w; ++u) {
      const bool cut = edge[u] && row[u] != 0;
      orow[u] = cut ? 0 : row[u];
      removed += cut;
    }
  }
  return removed;
}

void clean_depth(std::vector<std::uint16_t>& depth_mm, const CameraModel& camera,
                 const DepthCleanupOptions& options) {
  clear_out_of_range(depth_mm.data(), depth_mm.size(), options.min_mm, options.max_mm);
  std::vector<std::uint16_t> tmp(depth_mm.size());
  if (options.median_ksize > 0) {
    median_filter_depth(depth_mm.data(), tmp.data(), camera.width, camera.height,
                        options.median_ksize);
    depth_mm.swap(tmp);
  }
  if (options.jump_edge_deg > 0) {
    jump_edge_filter(depth_mm.data(), tmp.data(), camera, options.jump_edge_deg);
    depth_mm.swap(tmp);
  }
}

std::optional<Vec3> frame_point(const Frame& frame, int u, int v) {
  if (u < 0 || v < 0 || u >= frame.width() || v >= frame.height()) return std::nullopt;
  const std::uint16_t z = frame.depth_at(u, v);
  if (z == 0) return std::nullopt;
  return depth_pixel_to_point(frame.camera, u, v, z);
}

void swap_red_blue(const std::uint8_t* in, std::uint8_t* out, std::size_t pixels) {
  for (std::size_t i = 0; i < pixels; ++i) {
    const std::uint8_t a = in[3 * i], b = in[3 * i + 1], c = in[3 * i + 2];
    out[3 * i] = c;
    out[3 * i + 1] = b;
    out[3 * i + 2] = a;
  }
}

}  // namespace hri
