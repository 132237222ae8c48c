#include "perception/emotion/dataset.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numeric>

#include "perception/emotion/bvh.h"

namespace fs = std::filesystem;

namespace hri::emotion {
namespace {

Result<std::vector<std::string>> read_lines(const fs::path& p) {
  std::ifstream f(p);
  if (!f) return Status::NotFound("emotion data: cannot open '" + p.string() + "'");
  std::vector<std::string> out;
  std::string line;
  while (std::getline(f, line)) {
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
    out.push_back(line);
  }
  return out;
}

std::string strip_prefix(const std::string& s) {
  const auto u = s.find('_');
  return u == std::string::npos ? s : s.substr(u + 1);
}

}  // namespace

const std::vector<std::string>& emotion_classes() {
  static const std::vector<std::string> c = {"angry", "happy", "neutral", "sad"};
  return c;
}

Result<ClipSet> load_clips(const std::string& dir) {
  const fs::path root(dir);
  auto contents = read_lines(root / "cfg" / "content_label.txt");
  if (!contents.ok()) return contents.status();
  auto styles = read_lines(root / "cfg" / "style_label.txt");
  if (!styles.ok()) return styles.status();
  auto mapping = builtin_joint_mapping("bandai");
  std::error_code ec;
  std::vector<fs::path> jsons;
  for (const auto& e : fs::directory_iterator(root / "data", ec))
    if (e.path().extension() == ".json") jsons.push_back(e.path());
  if (ec) return Status::NotFound("emotion data: no folder '" + (root / "data").string() + "'");
  std::sort(jsons.begin(), jsons.end());
  ClipSet set;
  for (const auto& jp : jsons) {
    nlohmann::json meta;
    try {
      std::ifstream f(jp);
      meta = nlohmann::json::parse(f);
    } catch (const std::exception& e) {
      return Status::InvalidArgument("emotion data: " + jp.string() + ": " + e.what());
    }
    const int c = meta.value("content", -1), s = meta.value("style", -1);
    if (c < 0 || c >= static_cast<int>(contents->size()) || s < 0 ||
        s >= static_cast<int>(styles->size()))
      return Status::InvalidArgument("emotion data: " + jp.string() +
                                     ": content or style outside cfg/");
    std::string style = strip_prefix((*styles)[s]);
    if (style == "normal") style = "neutral";
    const auto& cls = emotion_classes();
    const auto it = std::find(cls.begin(), cls.end(), style);
    if (it == cls.end()) {
      ++set.skipped;
      continue;
    }
    fs::path bp = jp;
    bp.replace_extension(".bvh");
    auto bvh = read_bvh(bp.string());
    if (!bvh.ok()) return bvh.status();
    Clip clip;
    clip.stem = jp.stem().string();
    clip.content = strip_prefix((*contents)[c]);
    clip.label = static_cast<int>(it - cls.begin());
    clip.dt_s = bvh->frame_time_s;
    for (int f = 0; f < static_cast<int>(bvh->frames.size()); ++f) {
      const std::vector<Point3> pos = forward_kinematics(*bvh, f);
      std::map<std::string, Point3> named;
      for (std::size_t j = 0; j < pos.size(); ++j) named[bvh->joints[j].name] = pos[j];
      auto body = map_body(named, *mapping, 0.01, 'y');  // centimetres, +Y up
      if (!body.ok()) return body.status().with_context(bp.string());
      clip.frames.push_back(*body);
    }
    set.clips.push_back(std::move(clip));
  }
  if (set.clips.empty())
    return Status::NotFound("emotion data: no angry/happy/sad/normal clips in '" + dir + "'");
  return set;
}

std::vector<TrainVariant> default_variants() {
  std::vector<int> table(kFeatureCount - kTrunkFeatureCount), all(kFeatureCount);
  std::iota(table.begin(), table.end(), 0);
  std::iota(all.begin(), all.end(), 0);
  return {{"table7-1", table, false},
          {"table7-1+trunk", all, false},
          {"table7-1/balanced", table, true},
          {"table7-1+trunk/balanced", all, true}};
}

std::vector<Sample> clip_samples(const Clip& clip, int clip_index,
                                 std::vector<std::string>* contents, const SamplingOptions& o) {
  auto it = std::find(contents->begin(), contents->end(), clip.content);
  if (it == contents->end()) it = contents->insert(contents->end(), clip.content);
  const int group = static_cast<int>(it - contents->begin());
  const int step = std::max(1, static_cast<int>(std::lround(o.step_s / clip.dt_s)));
  const int half = std::max(1, static_cast<int>(std::lround(o.window_s / clip.dt_s)));
  std::vector<int> cand;
  std::vector<double> energy;
  for (int f = 0; f < static_cast<int>(clip.frames.size()); f += step) {
    cand.push_back(f);
    energy.push_back(motion_energy(clip.frames, f, clip.dt_s, half));
  }
  std::vector<Sample> out;
  for (int k : select_expressive(energy, o.keep_fraction)) {
    Sample s;
    s.x = frame_features(clip.frames, cand[k], clip.dt_s, half);
    s.label = clip.label;
    s.group = group;
    s.clip = clip_index;
    out.push_back(std::move(s));
  }
  return out;
}

}  // namespace hri::emotion
