#include "perception/emotion/bvh.h"

#include <Eigen/Geometry>
#include <cmath>
#include <fstream>
#include <sstream>

namespace hri::emotion {
namespace {

constexpr double kPi = 3.14159265358979323846;

bool known_channel(const std::string& c) {
  return c == "Xposition" || c == "Yposition" || c == "Zposition" || c == "Xrotation" ||
         c == "Yrotation" || c == "Zrotation";
}

// Splits into whitespace-separated tokens, remembering each token's line.
struct Tokens {
  std::vector<std::string> words;
  std::vector<int> lines;
  std::size_t pos = 0;
  bool done() const { return pos >= words.size(); }
  const std::string& peek() const { return words[pos]; }
  int line() const { return lines[std::min(pos, lines.size() - 1)]; }
  std::string next() { return done() ? std::string() : words[pos++]; }
};

Status at(const Tokens& t, const std::string& msg) {
  return Status::InvalidArgument("bvh line " + std::to_string(t.line()) + ": " + msg);
}

bool to_double(const std::string& s, double* v) {
  try {
    std::size_t used = 0;
    *v = std::stod(s, &used);
    return used == s.size();
  } catch (...) {
    return false;
  }
}

}  // namespace

Result<BvhClip> parse_bvh(const std::string& text) {
  std::istringstream in(text);
  Tokens t;
  std::string line_text;
  int line_no = 0;
  std::size_t motion_token = std::string::npos;
  while (std::getline(in, line_text)) {
    ++line_no;
    std::istringstream ls(line_text);
    std::string w;
    while (ls >> w) {
      if (w == "MOTION" && motion_token == std::string::npos) motion_token = t.words.size();
      t.words.push_back(w);
      t.lines.push_back(line_no);
    }
  }
  if (t.done() || t.next() != "HIERARCHY") return at(t, "expected HIERARCHY");
  if (motion_token == std::string::npos) return at(t, "no MOTION section");

  BvhClip clip;
  std::vector<int> stack;  // open joints
  int pending = -1;        // joint whose '{' is expected next
  while (t.pos < motion_token) {
    const std::string w = t.next();
    if (w == "ROOT" || w == "JOINT") {
      if (w == "ROOT" && !clip.joints.empty()) return at(t, "a second ROOT");
      if (w == "JOINT" && stack.empty()) return at(t, "JOINT outside ROOT");
      BvhJoint j;
      j.name = t.next();
      j.parent = stack.empty() ? -1 : stack.back();
      clip.joints.push_back(j);
      pending = static_cast<int>(clip.joints.size()) - 1;
    } else if (w == "End") {
      if (t.next() != "Site" || stack.empty()) return at(t, "malformed End Site");
      BvhJoint j;
      j.name = clip.joints[stack.back()].name + "_End";
      j.parent = stack.back();
      clip.joints.push_back(j);
      pending = static_cast<int>(clip.joints.size()) - 1;
    } else if (w == "{") {
      if (pending < 0) return at(t, "'{' without a joint");
      stack.push_back(pending);
      pending = -1;
    } else if (w == "}") {
      if (stack.empty()) return at(t, "unbalanced '}'");
      stack.pop_back();
    } else if (w == "OFFSET") {
      if (stack.empty()) return at(t, "OFFSET outside a joint");
      double v[3];
      for (double& x : v)
        if (!to_double(t.next(), &x)) return at(t, "OFFSET needs three numbers");
      clip.joints[stack.back()].offset = {v[0], v[1], v[2]};
    } else if (w == "CHANNELS") {
      if (stack.empty()) return at(t, "CHANNELS outside a joint");
      BvhJoint& j = clip.joints[stack.back()];
      if (j.name.ends_with("_End")) return at(t, "CHANNELS in an End Site");
      double n = 0;
      if (!to_double(t.next(), &n) || n < 0 || n > 6 || n != std::floor(n))
        return at(t, "CHANNELS needs a count from 0 to 6");
      j.first_channel = clip.channel_count;
      for (int i = 0; i < static_cast<int>(n); ++i) {
        if (t.pos >= motion_token || !known_channel(t.peek()))
          return at(t, "joint '" + j.name + "' declares " + std::to_string(int(n)) +
                           " channels but lists " + std::to_string(i) +
                           (t.pos < motion_token ? " (then '" + t.peek() + "')" : std::string()));
        j.channels.push_back(t.next());
      }
      clip.channel_count += static_cast<int>(n);
    } else {
      return at(t, "unexpected '" + w + "'");
    }
  }
  if (!stack.empty()) return at(t, "unbalanced '{' before MOTION");
  if (clip.joints.empty()) return at(t, "no ROOT");
  t.next();  // MOTION
  if (t.next() != "Frames:") return at(t, "expected 'Frames:'");
  double frames = 0;
  if (!to_double(t.next(), &frames) || frames < 0) return at(t, "bad frame count");
  if (t.next() != "Frame" || t.next() != "Time:") return at(t, "expected 'Frame Time:'");
  if (!to_double(t.next(), &clip.frame_time_s) || clip.frame_time_s <= 0)
    return at(t, "bad frame time");
  // Frame lines: each must hold exactly channel_count values.
  const int n = static_cast<int>(frames);
  clip.frames.reserve(n);
  while (!t.done()) {
    const int line = t.line();
    std::vector<double> row;
    row.reserve(clip.channel_count);
    while (!t.done() && t.line() == line) {
      double v = 0;
      if (!to_double(t.next(), &v)) return at(t, "a frame value is not a number");
      row.push_back(v);
    }
    if (static_cast<int>(row.size()) != clip.channel_count)
      return Status::InvalidArgument("bvh line " + std::to_string(line) + ": frame has " +
                                     std::to_string(row.size()) + " values, the hierarchy " +
                                     std::to_string(clip.channel_count) + " channels");
    clip.frames.push_back(std::move(row));
  }
  if (static_cast<int>(clip.frames.size()) != n)
    return Status::InvalidArgument("bvh: 'Frames: " + std::to_string(n) + "' but " +
                                   std::to_string(clip.frames.size()) + " frame lines");
  return clip;
}

Result<BvhClip> read_bvh(const std::string& path) {
  std::ifstream f(path);
  if (!f) return Status::NotFound("bvh: cannot open '" + path + "'");
  std::stringstream ss;
  ss << f.rdbuf();
  auto clip = parse_bvh(ss.str());
  if (!clip.ok()) return clip.status().with_context(path);
  return clip;
}

std::vector<Point3> forward_kinematics(const BvhClip& clip, int f) {
  const std::vector<double>& row = clip.frames.at(f);
  std::vector<Eigen::Isometry3d> world(clip.joints.size());
  std::vector<Point3> out(clip.joints.size());
  for (std::size_t i = 0; i < clip.joints.size(); ++i) {
    const BvhJoint& j = clip.joints[i];
    Eigen::Vector3d trans(j.offset.x, j.offset.y, j.offset.z);
    Eigen::Matrix3d rot = Eigen::Matrix3d::Identity();
    for (std::size_t c = 0; c < j.channels.size(); ++c) {
      const double v = row[j.first_channel + c];
      const std::string& ch = j.channels[c];
      const int axis = ch[0] - 'X';
      if (ch.ends_with("position")) {
        trans[axis] = v;
      } else {
        rot = rot * Eigen::AngleAxisd(v * kPi / 180.0, Eigen::Vector3d::Unit(axis)).matrix();
      }
    }
    Eigen::Isometry3d local = Eigen::Isometry3d::Identity();
    local.translate(trans);
    local.rotate(rot);
    world[i] = j.parent < 0 ? local : world[j.parent] * local;
    const Eigen::Vector3d p = world[i].translation();
    out[i] = {p.x(), p.y(), p.z()};
  }
  return out;
}

}  // namespace hri::emotion
