#include "perception/sim/render.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <random>

#include "perception/sim/body.h"

namespace hri::sim {
namespace {

constexpr double kNear = 0.05;  // metres: nothing nearer is drawn
const Vec3 kUp{0, 0, 1};

enum MaterialId : std::uint8_t { kMatMatte = 0, kMatDark = 1, kMatGlossy = 2, kMatGlass = 3 };

struct Prim {
  enum Kind : std::uint8_t { kEllipsoid, kCapsule, kBox, kCylinder } kind = kEllipsoid;
  Vec3 c;                   // ellipsoid/box centre (camera frame)
  Vec3 ax[3];               // unit axes (camera frame)
  double r[3] = {0, 0, 0};  // semi-axes / half sizes
  Vec3 a, b;                // capsule/cylinder end points
  double rad = 0;
  Bgr colour;
  std::uint8_t material = kMatMatte;
  std::uint8_t person = 0;  // 1-based, 0 = scenery
  int face = -1;            // index into the face textures, for heads
};

struct FaceTexture {
  Bgr skin, hair, lips;
};

struct Hit {
  double t;
  Vec3 n;      // unit normal, camera frame
  Vec3 local;  // ellipsoid: point on the unit sphere in (ax0, ax1, ax2)
};

inline double gauss2(double a, double b) { return std::exp(-0.5 * (a * a + b * b)); }

double luminance(const Bgr& c) { return 0.114 * c.b + 0.587 * c.g + 0.299 * c.r; }

// Colour of the head at a point of its unit sphere: X to the person's left, Y up, F forward.
// Smooth features (Gaussian blobs) so that a face 25 px wide is still anti-aliased.
Bgr face_colour(const FaceTexture& tx, double X, double Y, double F) {
  const bool hair = (F > 0 && Y > 0.58 - 0.30 * X * X) || (F <= 0 && F > -0.15 && Y > 0.0) ||
                    (F <= -0.15 && Y > -0.45);
  if (hair) return tx.hair;
  if (F < 0.25) return tx.skin;
  double dark = 0;
  for (double sx : {-1.0, 1.0}) {
    const double ex = X - sx * 0.36;
    dark += 0.30 * gauss2(ex / 0.17, (Y - 0.12) / 0.11);                 // eye socket shadow
    dark += 0.55 * gauss2(ex / 0.10, (Y - 0.12) / 0.045);                // eye
    dark += 0.55 * gauss2(ex / 0.15, (Y - 0.33) / 0.035);                // brow
    dark += 0.18 * gauss2((X - sx * 0.10) / 0.04, (Y + 0.12) / 0.12);    // nose side
    dark += 0.35 * gauss2((X - sx * 0.07) / 0.035, (Y + 0.30) / 0.025);  // nostril
  }
  dark += 0.45 * gauss2(X / 0.17, (Y + 0.52) / 0.014);  // mouth line
  dark -= 0.08 * gauss2(X / 0.06, Y / 0.2);             // nose bridge highlight
  const double k = std::clamp(1.0 - dark, 0.12, 1.1);
  const double lip = 0.6 * gauss2(X / 0.20, (Y + 0.52) / 0.05);
  return {k * (tx.skin.b * (1 - lip) + tx.lips.b * lip),
          k * (tx.skin.g * (1 - lip) + tx.lips.g * lip),
          k * (tx.skin.r * (1 - lip) + tx.lips.r * lip)};
}

bool intersect(const Prim& p, Vec3 d, double dd, Hit& h) {
  switch (p.kind) {
    case Prim::kEllipsoid: {
      // Into the unit sphere's frame: q = (x·ax_k / r_k).
      Vec3 o{-dot(p.c, p.ax[0]) / p.r[0], -dot(p.c, p.ax[1]) / p.r[1], -dot(p.c, p.ax[2]) / p.r[2]};
      Vec3 dm{dot(d, p.ax[0]) / p.r[0], dot(d, p.ax[1]) / p.r[1], dot(d, p.ax[2]) / p.r[2]};
      const double A = dot(dm, dm), B = dot(o, dm), C = dot(o, o) - 1;
      const double disc = B * B - A * C;
      if (disc < 0) return false;
      const double t = (-B - std::sqrt(disc)) / A;
      if (t <= kNear) return false;
      h.t = t;
      h.local = o + t * dm;
      h.n = normalized((h.local.x / p.r[0]) * p.ax[0] + (h.local.y / p.r[1]) * p.ax[1] +
                       (h.local.z / p.r[2]) * p.ax[2]);
      return true;
    }
    case Prim::kCapsule: {
      const Vec3 ba = p.b - p.a, oa = -1.0 * p.a;
      const double baba = dot(ba, ba), bard = dot(ba, d), baoa = dot(ba, oa);
      const double rdoa = dot(d, oa), oaoa = dot(oa, oa);
      const double A = baba * dd - bard * bard;
      const double B = baba * rdoa - baoa * bard;
      const double C = baba * oaoa - baoa * baoa - p.rad * p.rad * baba;
      double disc = B * B - A * C;
      if (disc < 0) return false;
      double t = (-B - std::sqrt(disc)) / A;
      const double y = baoa + t * bard;
      if (y > 0 && y < baba) {
        if (t <= kNear) return false;
        h.t = t;
        const Vec3 q = t * d;
        h.n = normalized(q - p.a - (y / baba) * ba);
        return true;
      }
      const Vec3 end = y <= 0 ? p.a : p.b;
      const Vec3 oc = -1.0 * end;
      const double b2 = dot(d, oc), c2 = dot(oc, oc) - p.rad * p.rad;
      disc = b2 * b2 - dd * c2;
      if (disc < 0) return false;
      t = (-b2 - std::sqrt(disc)) / dd;
      if (t <= kNear) return false;
      h.t = t;
      h.n = normalized(t * d - end);
      return true;
    }
    case Prim::kCylinder: {
      const Vec3 ba = p.b - p.a, oc = -1.0 * p.a;
      const double baba = dot(ba, ba), bard = dot(ba, d), baoc = dot(ba, oc);
      const double k2 = baba * dd - bard * bard;
      const double k1 = baba * dot(oc, d) - baoc * bard;
      const double k0 = baba * dot(oc, oc) - baoc * baoc - p.rad * p.rad * baba;
      double disc = k1 * k1 - k2 * k0;
      if (disc < 0) return false;
      disc = std::sqrt(disc);
      double t = (-k1 - disc) / k2;
      const double y = baoc + t * bard;
      if (y > 0 && y < baba) {
        if (t <= kNear) return false;
        h.t = t;
        h.n = normalized(t * d - p.a - (y / baba) * ba);
        return true;
      }
      if (std::abs(bard) < 1e-12) return false;
      t = ((y < 0 ? 0 : baba) - baoc) / bard;
      if (std::abs(k1 + k2 * t) < disc && t > kNear) {
        h.t = t;
        h.n = (y < 0 ? -1.0 : 1.0) * normalized(ba);
        return true;
      }
      return false;
    }
    case Prim::kBox: {
      double tn = -1e30, tf = 1e30;
      int axis = 0;
      double sign = 1;
      for (int k = 0; k < 3; ++k) {
        const double o = -dot(p.c, p.ax[k]), dk = dot(d, p.ax[k]);
        if (std::abs(dk) < 1e-12) {
          if (o < -p.r[k] || o > p.r[k]) return false;
          continue;
        }
        double t1 = (-p.r[k] - o) / dk, t2 = (p.r[k] - o) / dk;
        double s = -1;
        if (t1 > t2) std::swap(t1, t2), s = 1;
        if (t1 > tn) tn = t1, axis = k, sign = s;
        tf = std::min(tf, t2);
        if (tn > tf) return false;
      }
      if (tn <= kNear) return false;
      h.t = tn;
      h.n = sign * p.ax[axis];
      return true;
    }
  }
  return false;
}

// Axis-aligned box (camera frame) around a primitive: centre and half extents.
void bounding_box(const Prim& p, Vec3& c, Vec3& h) {
  switch (p.kind) {
    case Prim::kEllipsoid:
    case Prim::kBox: {
      c = p.c;
      double e[3] = {0, 0, 0};
      for (int k = 0; k < 3; ++k) {
        const double ax[3] = {p.ax[k].x, p.ax[k].y, p.ax[k].z};
        for (int j = 0; j < 3; ++j) {
          const double v = p.r[k] * ax[j];
          e[j] += p.kind == Prim::kBox ? std::abs(v) : v * v;
        }
      }
      if (p.kind == Prim::kEllipsoid)
        for (double& v : e) v = std::sqrt(v);
      h = {e[0], e[1], e[2]};
      break;
    }
    default:
      c = 0.5 * (p.a + p.b);
      h = {0.5 * std::abs(p.b.x - p.a.x) + p.rad, 0.5 * std::abs(p.b.y - p.a.y) + p.rad,
           0.5 * std::abs(p.b.z - p.a.z) + p.rad};
  }
}

}  // namespace

double predicted_depth_sigma_m(const SensorConfig& s, double z) {
  const double bf = s.baseline_m * s.disparity_focal_px;
  return z * z / bf * std::sqrt(s.disparity_noise_px * s.disparity_noise_px + 1.0 / (64.0 * 12.0));
}

std::uint16_t disparity_depth_mm(const SensorConfig& s, double z, double noise_px) {
  if (!(z >= s.min_depth_m && z <= s.max_depth_m)) return 0;
  const double bf8 = 8.0 * s.baseline_m * s.disparity_focal_px;
  const double kd = std::round(s.disparity_offset - bf8 / z + 8.0 * noise_px);  // eq. 10.2
  const double den = s.disparity_offset - kd;
  if (den <= 0) return 0;
  const double zq = bf8 / den;  // eq. 10.3
  if (zq < s.min_depth_m || zq > s.max_depth_m) return 0;
  return static_cast<std::uint16_t>(std::lround(zq * 1000.0));
}

struct Renderer::Impl {
  const Scenario& s;
  CameraModel cam;
  int W, H;
  std::vector<double> xu, yv;  // ray slopes per column and row
  Vec3 light;                  // unit, towards the light, camera frame
  // Static scene.
  std::vector<std::uint8_t> bg_bgr, bg_mat;
  std::vector<float> bg_z;
  // Working buffers (the last render).
  std::vector<std::uint8_t> bgr, mat, pid;
  std::vector<float> z;
  cv::Mat zmin;
  std::vector<std::uint16_t> gain;        // brightness × 256 per pixel
  std::vector<std::int8_t> colour_noise;  // N(0, σ) levels
  std::vector<float> gauss;               // N(0, 1)
  std::vector<std::uint16_t> uniform;     // U[0, 65536)
  std::uint16_t dropout[256];             // probability × 65536 per material id
  int next_custom = 4;
  std::vector<FaceTexture> faces;
  std::vector<Prim> prims;  // scratch for people

  Impl(const Scenario& sc, std::uint64_t seed)
      : s(sc), cam(sc.camera), W(cam.width), H(cam.height) {
    xu.resize(W);
    yv.resize(H);
    for (int u = 0; u < W; ++u) xu[u] = (u - cam.cx) / cam.fx;
    for (int v = 0; v < H; ++v) yv[v] = (v - cam.cy) / cam.fy;
    // Ceiling light above and slightly behind the camera.
    light = normalized(cam.to_camera(cam.centre() + Vec3{0, 0, 1.0} + (-0.6) * cam.axes()[2]));
    const std::size_t n = static_cast<std::size_t>(W) * H;
    bg_bgr.assign(n * 3, 0);
    bg_mat.assign(n, kMatMatte);
    bg_z.assign(n, 1e6f);
    bgr.resize(n * 3);
    mat.resize(n);
    pid.resize(n);
    z.resize(n);
    const SensorConfig& sn = s.sensor;
    gain.resize(n);
    const double cth = std::cos(sn.light_gradient_deg * 3.14159265358979 / 180);
    const double sth = std::sin(sn.light_gradient_deg * 3.14159265358979 / 180);
    const double rmax2 = cam.cx * cam.cx + cam.cy * cam.cy;
    const double extent = std::abs(cth) * W / 2 + std::abs(sth) * H / 2;
    for (int v = 0; v < H; ++v)
      for (int u = 0; u < W; ++u) {
        const double du = u - cam.cx, dv = v - cam.cy;
        const double g = (1 - sn.vignetting * (du * du + dv * dv) / rmax2) *
                         (1 + sn.light_gradient * 0.5 * (du * cth + dv * sth) / extent);
        gain[static_cast<std::size_t>(v) * W + u] =
            static_cast<std::uint16_t>(std::lround(std::clamp(g, 0.0, 4.0) * 256));
      }
    std::mt19937_64 rng(seed ^ 0x6e6f697365ull);
    std::normal_distribution<double> nd(0, 1);
    constexpr std::size_t kTable = 1 << 18;
    colour_noise.resize(kTable + 3 * W);
    for (auto& c : colour_noise)
      c = static_cast<std::int8_t>(
          std::clamp(std::lround(nd(rng) * sn.colour_noise_sigma), -127l, 127l));
    gauss.resize(kTable + W);
    for (auto& g : gauss) g = static_cast<float>(nd(rng));
    uniform.resize(kTable + W);
    for (auto& u : uniform) u = static_cast<std::uint16_t>(rng() >> 48);
    auto prob = [](double p) {
      return static_cast<std::uint16_t>(std::lround(std::clamp(p, 0.0, 1.0) * 65535));
    };
    std::fill(std::begin(dropout), std::end(dropout), 0);
    dropout[kMatDark] = prob(sn.dark_dropout);
    dropout[kMatGlossy] = prob(sn.glossy_dropout);
    dropout[kMatGlass] = prob(sn.glass_dropout);
    build_static();
  }

  std::uint8_t material_id(Material m, const Bgr& c, std::optional<double> custom) {
    if (custom && next_custom < 256) {
      // Ids 4.. hold per-object dropout probabilities.
      dropout[next_custom] =
          static_cast<std::uint16_t>(std::lround(std::clamp(*custom, 0.0, 1.0) * 65535));
      return static_cast<std::uint8_t>(next_custom++);
    }
    switch (m) {
      case Material::kGlass:
        return kMatGlass;
      case Material::kGlossy:
        return kMatGlossy;
      case Material::kDark:
        return kMatDark;
      case Material::kMatte:
        break;
    }
    return luminance(c) < s.sensor.dark_luminance ? kMatDark : kMatMatte;
  }

  Vec3 to_cam(Vec3 p) const { return cam.to_camera(p); }
  Vec3 dir_cam(Vec3 d) const {
    const auto [r, dn, f] = cam.axes();
    return {dot(d, r), dot(d, dn), dot(d, f)};
  }

  double shade(Vec3 n, Vec3 d, double dd) const {
    const double lambert = std::max(0.0, dot(n, light));
    const double head = std::max(0.0, -dot(n, d) / std::sqrt(dd));
    return 0.30 + 0.45 * lambert + 0.35 * head;
  }

  // Ray-casts one primitive into colour/z/material/person buffers.
  void draw(const Prim& p, std::uint8_t* cbuf, float* zbuf, std::uint8_t* mbuf,
            std::uint8_t* pbuf) {
    Vec3 c, hb;
    bounding_box(p, c, hb);
    if (c.z + hb.z <= kNear) return;
    int u0 = 0, u1 = W - 1, v0 = 0, v1 = H - 1;
    if (c.z - hb.z > kNear) {
      double xmin = 1e9, xmax = -1e9, ymin = 1e9, ymax = -1e9;
      for (double zz : {c.z - hb.z, c.z + hb.z})
        for (double s1 : {-1.0, 1.0}) {
          xmin = std::min(xmin, (c.x + s1 * hb.x) / zz);
          xmax = std::max(xmax, (c.x + s1 * hb.x) / zz);
          ymin = std::min(ymin, (c.y + s1 * hb.y) / zz);
          ymax = std::max(ymax, (c.y + s1 * hb.y) / zz);
        }
      u0 = std::max(0, static_cast<int>(std::floor(xmin * cam.fx + cam.cx)));
      u1 = std::min(W - 1, static_cast<int>(std::ceil(xmax * cam.fx + cam.cx)));
      v0 = std::max(0, static_cast<int>(std::floor(ymin * cam.fy + cam.cy)));
      v1 = std::min(H - 1, static_cast<int>(std::ceil(ymax * cam.fy + cam.cy)));
    }
    const double znear = c.z - hb.z, zfar = c.z + hb.z;
    for (int v = v0; v <= v1; ++v) {
      const double y = yv[v];
      const std::size_t row = static_cast<std::size_t>(v) * W;
      for (int u = u0; u <= u1; ++u) {
        const std::size_t i = row + u;
        // Early out: the whole primitive lies behind what is already drawn here.
        if (zbuf[i] < znear) continue;
        const Vec3 d{xu[u], y, 1.0};
        const double dd = dot(d, d);
        Hit h;
        if (!intersect(p, d, dd, h) || h.t >= zbuf[i] || h.t > zfar + 1) continue;
        Bgr col = p.colour;
        if (p.face >= 0) col = face_colour(faces[p.face], h.local.x, h.local.y, h.local.z);
        const double k = shade(h.n, d, dd);
        std::uint8_t* o = cbuf + 3 * i;
        o[0] = static_cast<std::uint8_t>(std::min(255.0, col.b * k));
        o[1] = static_cast<std::uint8_t>(std::min(255.0, col.g * k));
        o[2] = static_cast<std::uint8_t>(std::min(255.0, col.r * k));
        zbuf[i] = static_cast<float>(h.t);
        mbuf[i] = p.material;
        if (pbuf) pbuf[i] = p.person;
      }
    }
  }

  Prim box(Vec3 centre, Vec3 size, double yaw_rad, const Bgr& col, std::uint8_t m) {
    Prim p;
    p.kind = Prim::kBox;
    p.c = to_cam(centre);
    const Vec3 ex{std::cos(yaw_rad), std::sin(yaw_rad), 0},
        ey{-std::sin(yaw_rad), std::cos(yaw_rad), 0};
    p.ax[0] = dir_cam(ex);
    p.ax[1] = dir_cam(ey);
    p.ax[2] = dir_cam(kUp);
    p.r[0] = size.x / 2;
    p.r[1] = size.y / 2;
    p.r[2] = size.z / 2;
    p.colour = col;
    p.material = m;
    return p;
  }
  Prim capsule(Vec3 a, Vec3 b, double rad, const Bgr& col, std::uint8_t m, std::uint8_t person,
               bool cylinder = false) {
    Prim p;
    p.kind = cylinder ? Prim::kCylinder : Prim::kCapsule;
    p.a = to_cam(a);
    p.b = to_cam(b);
    p.rad = rad;
    p.colour = col;
    p.material = m;
    p.person = person;
    return p;
  }
  Prim ellipsoid(Vec3 c, Vec3 a0, Vec3 a1, Vec3 a2, Vec3 radii, const Bgr& col, std::uint8_t m,
                 std::uint8_t person) {
    Prim p;
    p.kind = Prim::kEllipsoid;
    p.c = to_cam(c);
    p.ax[0] = dir_cam(a0);
    p.ax[1] = dir_cam(a1);
    p.ax[2] = dir_cam(a2);
    p.r[0] = radii.x;
    p.r[1] = radii.y;
    p.r[2] = radii.z;
    p.colour = col;
    p.material = m;
    p.person = person;
    return p;
  }

  void build_static() {
    const auto [ar, ad, af] = cam.axes();
    const Vec3 C = cam.centre();
    const double x0 = s.room_min_x, x1 = s.room_max_x, y0 = s.room_min_y, y1 = s.room_max_y;
    const double zt = s.room_height_m;
    for (int v = 0; v < H; ++v)
      for (int u = 0; u < W; ++u) {
        const Vec3 dc{xu[u], yv[v], 1.0};
        const Vec3 D = dc.x * ar + dc.y * ad + dc.z * af;
        double t = 1e9;
        int plane = -1;
        auto consider = [&](double tt, int id) {
          if (tt > 0 && tt < t) t = tt, plane = id;
        };
        if (D.x > 1e-12) consider((x1 - C.x) / D.x, 0);
        if (D.x < -1e-12) consider((x0 - C.x) / D.x, 0);
        if (D.y > 1e-12) consider((y1 - C.y) / D.y, 1);
        if (D.y < -1e-12) consider((y0 - C.y) / D.y, 1);
        if (D.z < -1e-12) consider((0 - C.z) / D.z, 2);
        if (D.z > 1e-12) consider((zt - C.z) / D.z, 3);
        const Vec3 P = C + t * D;
        Bgr col;
        Vec3 nr;
        if (plane == 2) {
          // Floor boards along x, 0.18 m wide, a few brightness levels.
          const int board = static_cast<int>(std::floor(P.y / 0.18));
          const double k =
              1 + 0.05 * (((board % 3) + 3) % 3 - 1) + 0.03 * std::sin(P.x * 7.0 + board);
          col = {s.floor.b * k, s.floor.g * k, s.floor.r * k};
          nr = kUp;
        } else if (plane == 3) {
          col = s.ceiling;
          nr = -1.0 * kUp;
        } else {
          const double k = P.z < 0.10 ? 0.65 : 1.0;  // skirting board
          col = {s.wall.b * k, s.wall.g * k, s.wall.r * k};
          nr = plane == 0 ? Vec3{D.x > 0 ? -1.0 : 1.0, 0, 0} : Vec3{0, D.y > 0 ? -1.0 : 1.0, 0};
        }
        const double k = shade(dir_cam(nr), dc, dot(dc, dc));
        const std::size_t i = static_cast<std::size_t>(v) * W + u;
        bg_bgr[3 * i] = static_cast<std::uint8_t>(std::min(255.0, col.b * k));
        bg_bgr[3 * i + 1] = static_cast<std::uint8_t>(std::min(255.0, col.g * k));
        bg_bgr[3 * i + 2] = static_cast<std::uint8_t>(std::min(255.0, col.r * k));
        bg_z[i] = static_cast<float>(t);  // |dc.z| = 1, so t is the optical-axis depth
      }
    std::vector<Prim> scenery;
    for (const Furniture& f : s.furniture) {
      const double yaw = f.yaw_deg * 3.14159265358979 / 180;
      const Vec3 ex{std::cos(yaw), std::sin(yaw), 0}, ey{-std::sin(yaw), std::cos(yaw), 0};
      const std::uint8_t m = material_id(f.material, f.colour, std::nullopt);
      const Vec3 base = f.position;
      auto legs = [&](double h, double th) {
        for (double sx : {-1.0, 1.0})
          for (double sy : {-1.0, 1.0}) {
            const Vec3 c = base + (sx * (f.size.x / 2 - th)) * ex +
                           (sy * (f.size.y / 2 - th)) * ey + Vec3{0, 0, h / 2};
            scenery.push_back(box(c, {th, th, h}, yaw, f.colour, m));
          }
      };
      if (f.kind == "table") {
        const double top = 0.04;
        scenery.push_back(box(base + Vec3{0, 0, f.size.z - top / 2}, {f.size.x, f.size.y, top}, yaw,
                              f.colour, m));
        legs(f.size.z - top, 0.05);
      } else if (f.kind == "chair") {
        const double seat = 0.45;
        scenery.push_back(
            box(base + Vec3{0, 0, seat - 0.02}, {f.size.x, f.size.y, 0.04}, yaw, f.colour, m));
        legs(seat - 0.04, 0.04);
        scenery.push_back(
            box(base + (-(f.size.x / 2 - 0.02)) * ex + Vec3{0, 0, (seat + f.size.z) / 2},
                {0.04, f.size.y, f.size.z - seat}, yaw, f.colour, m));
      } else if (f.kind == "sofa") {
        scenery.push_back(
            box(base + Vec3{0, 0, 0.22}, {f.size.x, f.size.y, 0.44}, yaw, f.colour, m));
        scenery.push_back(box(base + (-(f.size.x / 2 - 0.1)) * ex + Vec3{0, 0, f.size.z / 2},
                              {0.2, f.size.y, f.size.z}, yaw, f.colour, m));
      } else {
        scenery.push_back(box(base + Vec3{0, 0, f.size.z / 2}, f.size, yaw, f.colour, m));
      }
    }
    for (const SceneObject& o : s.objects) {
      const std::uint8_t m = material_id(o.material, o.colour, o.depth_dropout);
      const Vec3 b = o.position;
      if (o.type == "cup" || o.type == "glass" || o.type == "can" || o.type == "mug") {
        scenery.push_back(capsule(b, b + Vec3{0, 0, o.size.z}, o.size.x / 2, o.colour, m, 0, true));
      } else if (o.type == "bottle") {
        scenery.push_back(
            capsule(b, b + Vec3{0, 0, 0.7 * o.size.z}, o.size.x / 2, o.colour, m, 0, true));
        scenery.push_back(capsule(b + Vec3{0, 0, 0.7 * o.size.z}, b + Vec3{0, 0, o.size.z},
                                  o.size.x / 5, o.colour, m, 0, true));
      } else if (o.type == "ball" || o.type == "apple" || o.type == "orange") {
        const Vec3 r{o.size.x / 2, o.size.y / 2, o.size.z / 2};
        scenery.push_back(
            ellipsoid(b + Vec3{0, 0, r.z}, {1, 0, 0}, {0, 1, 0}, kUp, r, o.colour, m, 0));
      } else {
        scenery.push_back(box(b + Vec3{0, 0, o.size.z / 2}, o.size, 0, o.colour, m));
      }
    }
    for (const Prim& p : scenery) draw(p, bg_bgr.data(), bg_z.data(), bg_mat.data(), nullptr);
  }

  void person_prims(const PersonSpec& ps, const BodyPose& b, std::uint8_t id, int face_index) {
    const BodyDims d = body_dims(ps);
    const std::uint8_t skin = material_id(Material::kMatte, ps.skin, std::nullopt);
    const std::uint8_t shirt = material_id(ps.shirt_material, ps.shirt, std::nullopt);
    const std::uint8_t trousers = material_id(ps.trousers_material, ps.trousers, std::nullopt);
    const std::uint8_t shoes = material_id(Material::kMatte, ps.shoes, std::nullopt);
    const Vec3 F = b.forward, L = b.left;
    Prim head = ellipsoid(b.head_centre, b.head_left, b.head_up, b.head_forward,
                          {d.head_lateral, d.head_vertical, d.head_depth}, ps.skin, skin, id);
    head.face = face_index;
    prims.push_back(head);
    prims.push_back(capsule(b.neck - 0.05 * d.scale * kUp, b.head_centre - 0.06 * d.scale * kUp,
                            d.neck_radius, ps.skin, skin, id));
    // The trunk along its own axis (upright unless a recorded motion bends it).
    const bool upright = b.torso_up.x == 0 && b.torso_up.y == 0;
    const Vec3 tu = upright ? kUp : b.torso_up;
    const Vec3 tl = upright ? L : normalized(L - dot(L, tu) * tu);
    prims.push_back(ellipsoid(b.torso_centre, tl, tu, upright ? F : cross(tl, tu),
                              {d.torso_lateral, d.torso_vertical, d.torso_depth}, ps.shirt, shirt,
                              id));
    prims.push_back(capsule(b.arm[0].shoulder - 0.03 * d.scale * kUp,
                            b.arm[1].shoulder - 0.03 * d.scale * kUp, 0.06 * d.scale * d.width,
                            ps.shirt, shirt, id));
    prims.push_back(ellipsoid(b.pelvis, L, kUp, F,
                              {d.pelvis_lateral, d.pelvis_vertical, d.pelvis_depth}, ps.trousers,
                              trousers, id));
    for (int side = 0; side < 2; ++side) {
      const ArmPose& a = b.arm[side];
      if (ps.long_sleeves) {
        prims.push_back(capsule(a.shoulder, a.elbow, d.upper_arm_radius, ps.shirt, shirt, id));
        prims.push_back(capsule(a.elbow, a.wrist, d.forearm_radius, ps.shirt, shirt, id));
      } else {
        prims.push_back(capsule(a.shoulder, lerp(a.shoulder, a.elbow, 0.45),
                                d.upper_arm_radius * 1.18, ps.shirt, shirt, id));
        prims.push_back(capsule(a.shoulder, a.elbow, d.upper_arm_radius, ps.skin, skin, id));
        prims.push_back(capsule(a.elbow, a.wrist, d.forearm_radius, ps.skin, skin, id));
      }
      hand_prims(a.hand, d, ps, skin, id);
      prims.push_back(
          capsule(b.hip[side], b.knee[side], d.thigh_radius, ps.trousers, trousers, id));
      prims.push_back(
          capsule(b.knee[side], b.foot[side], d.shin_radius, ps.trousers, trousers, id));
      prims.push_back(ellipsoid(b.foot[side] + 0.05 * d.scale * F - 0.03 * d.scale * kUp, L, kUp, F,
                                d.scale * Vec3{0.045, 0.04, 0.12}, ps.shoes, shoes, id));
    }
  }

  void hand_prims(const HandPose& h, const BodyDims& d, const PersonSpec& ps, std::uint8_t m,
                  std::uint8_t id) {
    const double s = d.scale;
    const Vec3 a = h.axis, n = h.normal, side = normalized(cross(a, n));
    const double fr = 0.0085 * s;
    auto finger = [&](Vec3 from, Vec3 dir, double len) {
      prims.push_back(capsule(from, from + len * dir, fr, ps.skin, m, id));
    };
    // The generic static postures (thesis 4.4): which fingers are extended, how spread, the thumb.
    struct Fingers {
      bool ext[4];    // little, ring, middle, index (index nearest the thumb, +side)
      double spread;  // radians between neighbouring fingers
      int thumb;      // 0 folded, 1 alongside the fingers, 2 spread out, 3 up from a fist
      bool fist;      // curled palm (thicker)
    };
    std::optional<Fingers> fs;
    switch (h.posture) {
      case Posture::kOne:
        fs = Fingers{{false, false, false, true}, 0.0, 0, true};
        break;
      case Posture::kTwo:
        fs = Fingers{{false, false, true, true}, 0.0, 0, true};
        break;
      case Posture::kThree:
        fs = Fingers{{false, true, true, true}, 0.12, 0, true};
        break;
      case Posture::kFour:
        fs = Fingers{{true, true, true, true}, 0.10, 0, false};
        break;
      case Posture::kFive:
        fs = Fingers{{true, true, true, true}, 0.04, 2, false};
        break;
      case Posture::kOpenHand:
        fs = Fingers{{true, true, true, true}, 0.26, 2, false};
        break;
      case Posture::kStop:
      case Posture::kTurnLeft:
      case Posture::kTurnRight:
        fs = Fingers{{true, true, true, true}, 0.0, 1, false};
        break;
      case Posture::kVictory:
        fs = Fingers{{false, false, true, true}, 0.32, 0, true};
        break;
      case Posture::kThumbsUp:
        fs = Fingers{{false, false, false, false}, 0.0, 3, true};
        break;
      default:
        break;
    }
    if (fs) {
      if (fs->fist)
        prims.push_back(
            ellipsoid(h.centre, side, a, n, {0.042 * s, 0.045 * s, 0.030 * s}, ps.skin, m, id));
      else
        prims.push_back(
            ellipsoid(h.centre, side, a, n, {0.042 * s, 0.048 * s, 0.017 * s}, ps.skin, m, id));
      for (int k = 0; k < 4; ++k) {
        if (!fs->ext[k]) continue;
        const double off = (k - 1.5) * 0.018 * s;
        const double ang = (k - 1.5) * fs->spread;
        const double len = (k == 1 || k == 2 ? 0.075 : 0.065) * s;
        finger(h.centre + 0.04 * s * a + off * side, std::cos(ang) * a + std::sin(ang) * side, len);
      }
      if (fs->thumb == 1)
        finger(h.centre - 0.01 * s * a + 0.04 * s * side, normalized(a + 0.25 * side), 0.05 * s);
      if (fs->thumb == 2)
        finger(h.centre - 0.01 * s * a + 0.035 * s * side, normalized(a + 1.2 * side), 0.05 * s);
      if (fs->thumb == 3) finger(h.centre + 0.02 * s * a + 0.025 * s * side, a, 0.055 * s);
      return;
    }
    switch (h.posture) {
      case Posture::kFist:
      case Posture::kPointing:
      case Posture::kV: {
        prims.push_back(
            ellipsoid(h.centre, side, a, n, {0.042 * s, 0.045 * s, 0.030 * s}, ps.skin, m, id));
        const double len = norm(h.fingertip - h.centre) - 0.03 * s;
        if (h.posture == Posture::kPointing) {
          finger(h.centre + 0.03 * s * a, a, len);
        } else if (h.posture == Posture::kV) {
          const double c = std::cos(0.2), sn = std::sin(0.2);
          finger(h.centre + 0.03 * s * a + 0.012 * s * side, c * a + sn * side, len);
          finger(h.centre + 0.03 * s * a - 0.012 * s * side, c * a - sn * side, len);
        }
        break;
      }
      default: {  // open palm, relaxed
        prims.push_back(
            ellipsoid(h.centre, side, a, n, {0.042 * s, 0.048 * s, 0.017 * s}, ps.skin, m, id));
        const double spread = h.posture == Posture::kOpenPalm ? 0.08 : 0.0;
        for (int k = 0; k < 4; ++k) {
          const double off = (k - 1.5) * 0.018 * s;
          const double ang = (k - 1.5) * spread;
          const double len = (k == 1 || k == 2 ? 0.075 : 0.065) * s;
          finger(h.centre + 0.04 * s * a + off * side, std::cos(ang) * a + std::sin(ang) * side,
                 len);
        }
        const Vec3 thumb = normalized(a + 1.2 * side);
        finger(h.centre - 0.01 * s * a + 0.035 * s * side, thumb, 0.05 * s);
      }
    }
  }

  void render(const std::vector<PersonState>& people, std::uint64_t frame_seed, Frame& f,
              std::vector<int>& counts) {
    const std::size_t n = static_cast<std::size_t>(W) * H;
    std::memcpy(bgr.data(), bg_bgr.data(), n * 3);
    std::memcpy(z.data(), bg_z.data(), n * sizeof(float));
    std::memcpy(mat.data(), bg_mat.data(), n);
    std::memset(pid.data(), 0, n);
    faces.clear();
    prims.clear();
    for (std::size_t p = 0; p < people.size(); ++p) {
      if (!people[p].present) continue;
      const PersonSpec& ps = s.people[p];
      faces.push_back({ps.skin, ps.hair, {ps.skin.b * 0.75, ps.skin.g * 0.68, ps.skin.r * 0.92}});
      person_prims(ps, people[p].pose, static_cast<std::uint8_t>(p + 1),
                   static_cast<int>(faces.size()) - 1);
    }
    for (const Prim& p : prims) draw(p, bgr.data(), z.data(), mat.data(), pid.data());

    // Sensor model.
    const SensorConfig& sn = s.sensor;
    f.camera = cam;
    f.bgr.resize(n * 3);
    f.depth_mm.resize(n);
    std::mt19937_64 rng(frame_seed);
    const std::size_t table = 1 << 18;
    const int band = sn.edge_band_px;
    cv::Mat zm(H, W, CV_32F, z.data());
    if (band > 0) {
      cv::erode(zm, zmin,
                cv::getStructuringElement(cv::MORPH_CROSS, cv::Size(2 * band + 1, 2 * band + 1)));
    }
    const float jump = static_cast<float>(sn.edge_jump_m);
    const double bf8 = 8.0 * sn.baseline_m * sn.disparity_focal_px;
    const double doff = sn.disparity_offset;
    const float noise8 = static_cast<float>(8.0 * sn.disparity_noise_px);
    const float zlo = static_cast<float>(sn.min_depth_m), zhi = static_cast<float>(sn.max_depth_m);
    counts.assign(people.size(), 0);
    for (int v = 0; v < H; ++v) {
      const std::size_t row = static_cast<std::size_t>(v) * W;
      const std::int8_t* cn = colour_noise.data() + rng() % table;
      const float* gn = gauss.data() + rng() % table;
      const std::uint16_t* un = uniform.data() + rng() % table;
      const std::uint8_t* in = bgr.data() + 3 * row;
      std::uint8_t* out = f.bgr.data() + 3 * row;
      const std::uint16_t* gr = gain.data() + row;
      for (int u = 0; u < W; ++u) {
        const int g = gr[u];
        for (int c = 0; c < 3; ++c) {
          const int val = ((in[3 * u + c] * g) >> 8) + cn[3 * u + c];
          out[3 * u + c] = static_cast<std::uint8_t>(val < 0 ? 0 : val > 255 ? 255 : val);
        }
      }
      const float* zr = z.data() + row;
      const float* zmr = band > 0 ? zmin.ptr<float>(v) : zr;
      const std::uint8_t* mr = mat.data() + row;
      const std::uint8_t* pr = pid.data() + row;
      std::uint16_t* dr = f.depth_mm.data() + row;
      for (int u = 0; u < W; ++u) {
        if (pr[u]) ++counts[pr[u] - 1];
        const float zz = zr[u];
        std::uint16_t out_mm = 0;
        if (zz >= zlo && zz <= zhi && zz - zmr[u] <= jump && un[u] >= dropout[mr[u]]) {
          const double kd = std::nearbyint(doff - bf8 / zz + noise8 * gn[u]);
          const double den = doff - kd;
          if (den > 0) {
            const double zq = bf8 / den;
            if (zq >= zlo && zq <= zhi) out_mm = static_cast<std::uint16_t>(zq * 1000.0 + 0.5);
          }
        }
        dr[u] = out_mm;
      }
    }
  }
};

Renderer::Renderer(const Scenario& scenario, std::uint64_t seed)
    : impl_(std::make_unique<Impl>(scenario, seed)) {}
Renderer::~Renderer() = default;

void Renderer::render(const std::vector<PersonState>& people, std::uint64_t frame_seed,
                      Frame& frame, std::vector<int>& person_pixels) {
  impl_->render(people, frame_seed, frame, person_pixels);
}

double Renderer::clean_depth_m(int u, int v) const {
  return impl_->z[static_cast<std::size_t>(v) * impl_->W + u];
}
int Renderer::person_at(int u, int v) const {
  return impl_->pid[static_cast<std::size_t>(v) * impl_->W + u];
}

}  // namespace hri::sim
