#include "perception/hands/skeleton_datasets.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>

namespace hri {

namespace {

namespace fs = std::filesystem;

std::string base_name(const std::string& path) { return fs::path(path).filename().string(); }

bool any_nonzero(const std::array<Vec3, kSkeletonJoints>& j) {
  for (const auto& p : j)
    if (p.x != 0 || p.y != 0 || p.z != 0) return true;
  return false;
}

}  // namespace

Result<SkeletonSequence> read_msr_skeleton(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Status::NotFound("cannot open MSR skeleton file '" + path + "'");
  SkeletonSequence s;
  s.file = base_name(path);
  static const std::regex kName(R"(a(\d\d)_s(\d\d)_e(\d\d)_skeleton3D\.txt)");
  std::smatch m;
  if (!std::regex_match(s.file, m, kName))
    return Status::InvalidArgument("'" + path + "' is not named aAA_sSS_eEE_skeleton3D.txt");
  s.action = std::stoi(m[1]);
  s.subject = std::stoi(m[2]);
  s.take = std::stoi(m[3]);
  std::string line;
  std::array<Vec3, kSkeletonJoints> frame{};
  int j = 0;
  std::int64_t line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::istringstream ls(line);
    double x, y, z, c;
    if (!(ls >> x >> y >> z >> c) || !std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z))
      return Status::Corruption(s.file + " line " + std::to_string(line_no) +
                                ": expected 'x y z c'");
    frame[j++] = {x, y, z};
    if (j == kSkeletonJoints) {
      j = 0;
      if (!any_nonzero(frame)) continue;  // an untracked frame
      const auto idx = static_cast<std::int64_t>(line_no / kSkeletonJoints - 1);
      s.frame.push_back(idx);
      s.time_us.push_back(idx * 1'000'000 / 15);
      s.joints.push_back(frame);
    }
  }
  if (j != 0)
    return Status::Corruption(s.file + ": " + std::to_string(line_no) +
                              " joint lines, not a multiple of 20");
  if (s.joints.empty()) return Status::Corruption(s.file + ": no frame with a skeleton");
  return s;
}

Result<std::vector<SkeletonSequence>> read_msr_folder(const std::string& dir,
                                                      std::vector<std::string>* skipped) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return Status::NotFound("no MSR folder '" + dir + "'");
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string n = e.path().filename().string();
    if (n.size() > 15 && n.ends_with("_skeleton3D.txt")) files.push_back(e.path().string());
  }
  std::sort(files.begin(), files.end());
  std::vector<SkeletonSequence> out;
  for (const auto& f : files) {
    auto s = read_msr_skeleton(f);
    if (!s.ok()) {
      if (skipped) skipped->push_back(s.status().message());
      continue;
    }
    out.push_back(std::move(s.value()));
  }
  if (out.empty())
    return Status::NotFound("no readable aAA_sSS_eEE_skeleton3D.txt in '" + dir + "'");
  return out;
}

Result<SkeletonSequence> read_utkinect_joints(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Status::NotFound("cannot open UTKinect joints file '" + path + "'");
  SkeletonSequence s;
  s.file = base_name(path);
  static const std::regex kName(R"(joints_s(\d\d)_e(\d\d)\.txt)");
  std::smatch m;
  if (!std::regex_match(s.file, m, kName))
    return Status::InvalidArgument("'" + path + "' is not named joints_sSS_eEE.txt");
  s.subject = std::stoi(m[1]);
  s.take = std::stoi(m[2]);
  std::string line;
  std::int64_t line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::istringstream ls(line);
    double fnum;
    std::array<Vec3, kSkeletonJoints> f{};
    bool ok = static_cast<bool>(ls >> fnum);
    for (int j = 0; j < kSkeletonJoints && ok; ++j)
      ok = static_cast<bool>(ls >> f[j].x >> f[j].y >> f[j].z);
    if (!ok)
      return Status::Corruption(s.file + " line " + std::to_string(line_no) +
                                ": expected a frame number and 60 coordinates");
    if (!any_nonzero(f)) continue;
    const auto n = static_cast<std::int64_t>(fnum);
    if (!s.frame.empty() && n == s.frame.back()) {  // the file repeats some frame numbers
      ++s.repeated_frames;
      continue;
    }
    if (!s.frame.empty() && n < s.frame.back())
      return Status::Corruption(s.file + " line " + std::to_string(line_no) +
                                ": frame numbers go backwards");
    s.frame.push_back(n);
    s.time_us.push_back(n * 1'000'000 / 30);
    s.joints.push_back(f);
  }
  if (s.joints.empty()) return Status::Corruption(s.file + ": no frame with a skeleton");
  return s;
}

Result<std::vector<UtTake>> read_utkinect_folder(const std::string& dir,
                                                 std::vector<std::string>* skipped) {
  const std::string label_path = (fs::path(dir) / "actionLabel.txt").string();
  std::ifstream in(label_path);
  if (!in) return Status::NotFound("cannot open '" + label_path + "'");
  std::map<std::string, std::vector<ActionLabel>> labels;  // "sSS_eEE" -> labels
  std::string line, take;
  std::int64_t line_no = 0;
  static const std::regex kHeader(R"(\s*(s\d\d_e\d\d)\s*)");
  static const std::regex kLabel(R"(\s*(\w+):\s*(\S+)\s+(\S+)\s*)");
  while (std::getline(in, line)) {
    ++line_no;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::smatch m;
    if (std::regex_match(line, m, kHeader)) {
      take = m[1];
      labels[take];
      continue;
    }
    if (!std::regex_match(line, m, kLabel) || take.empty())
      return Status::Corruption("actionLabel.txt line " + std::to_string(line_no) +
                                ": expected 'sSS_eEE' or 'action: start end'");
    ActionLabel l;
    l.action = m[1];
    if (m[2] == "NaN" || m[3] == "NaN") {
      l.present = false;
    } else {
      try {
        l.start_frame = std::stoll(m[2]);
        l.end_frame = std::stoll(m[3]);
      } catch (const std::exception&) {
        return Status::Corruption("actionLabel.txt line " + std::to_string(line_no) +
                                  ": frame numbers are not integers");
      }
    }
    labels[take].push_back(l);
  }
  std::vector<std::string> files;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string n = e.path().filename().string();
    if (n.starts_with("joints_s") && n.ends_with(".txt")) files.push_back(e.path().string());
  }
  std::sort(files.begin(), files.end());
  std::vector<UtTake> out;
  for (const auto& f : files) {
    const std::string n = base_name(f);
    const std::string key = n.substr(7, 7);  // joints_[sSS_eEE].txt
    auto it = labels.find(key);
    if (it == labels.end()) {
      if (skipped) skipped->push_back(n + ": no labels in actionLabel.txt");
      continue;
    }
    auto s = read_utkinect_joints(f);
    if (!s.ok()) {
      if (skipped) skipped->push_back(s.status().message());
      continue;
    }
    out.push_back({std::move(s.value()), it->second});
  }
  if (out.empty())
    return Status::NotFound(
        "no labelled, readable joints_sSS_eEE.txt in '" + dir + "'" +
        (skipped && !skipped->empty() ? " (first skipped: " + skipped->front() + ")" : ""));
  return out;
}

}  // namespace hri
