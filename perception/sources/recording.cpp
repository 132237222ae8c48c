#include "perception/sources/recording.h"

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <sstream>
#include <thread>

#include "perception/source_kinds.h"
#include "perception/vision/image_io.h"

namespace hri {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr char kIndexHeader[] = "index,time_us,color,depth,x,y,height_m,yaw,tilt";
constexpr char kIndexHeaderShort[] = "index,time_us,color,depth";

nlohmann::json camera_to_json(const CameraModel& c) {
  return {{"width", c.width}, {"height", c.height}, {"fx", c.fx},
          {"fy", c.fy},       {"cx", c.cx},         {"cy", c.cy},
          {"x", c.x},         {"y", c.y},           {"height_m", c.height_m},
          {"yaw", c.yaw},     {"tilt", c.tilt}};
}

bool same_intrinsics(const CameraModel& a, const CameraModel& b) {
  return a.width == b.width && a.height == b.height && a.fx == b.fx && a.fy == b.fy &&
         a.cx == b.cx && a.cy == b.cy;
}

std::string fmt_double(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

// Splits a CSV line without quoting (our file names never hold commas).
std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  std::istringstream in(line);
  while (std::getline(in, cur, ',')) out.push_back(cur);
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

bool parse_int(const std::string& s, std::int64_t* v) {
  try {
    std::size_t pos = 0;
    *v = std::stoll(s, &pos);
    return pos == s.size();
  } catch (const std::exception&) {
    return false;
  }
}

bool parse_double(const std::string& s, double* v) {
  try {
    std::size_t pos = 0;
    *v = std::stod(s, &pos);
    return pos == s.size();
  } catch (const std::exception&) {
    return false;
  }
}

}  // namespace

// --- Writer
// ----------------------------------------------------------------------------------------

RecordingWriter::RecordingWriter(std::string dir, std::string source, std::FILE* index)
    : dir_(std::move(dir)), source_(std::move(source)), index_(index) {}

RecordingWriter::~RecordingWriter() { close(); }

Result<std::unique_ptr<RecordingWriter>> RecordingWriter::open(const std::string& dir,
                                                               const std::string& source) {
  std::error_code ec;
  if (fs::exists(fs::path(dir) / "index.csv", ec))
    return Status::InvalidArgument("'" + dir + "' already holds a recording (index.csv)");
  for (const char* sub : {"color", "depth"}) {
    fs::create_directories(fs::path(dir) / sub, ec);
    if (ec)
      return Status::IoError("cannot create " + (fs::path(dir) / sub).string() + ": " +
                             ec.message());
  }
  const std::string index_path = (fs::path(dir) / "index.csv").string();
  std::FILE* f = std::fopen(index_path.c_str(), "wx");
  if (!f) return Status::IoError("cannot create " + index_path + ": " + std::strerror(errno));
  if (std::fprintf(f, "%s\n", kIndexHeader) < 0 || std::fflush(f) != 0) {
    std::fclose(f);
    return Status::IoError("cannot write " + index_path);
  }
  return std::unique_ptr<RecordingWriter>(new RecordingWriter(dir, source, f));
}

Status RecordingWriter::add(const Frame& frame) {
  if (!index_) return Status::InvalidArgument("recording " + dir_ + " is closed");
  const CameraModel& c = frame.camera;
  const std::size_t n = static_cast<std::size_t>(c.width) * c.height;
  if (c.width <= 0 || c.height <= 0 || frame.bgr.size() != n * 3 || frame.depth_mm.size() != n)
    return Status::InvalidArgument(
        "frame " + std::to_string(frame.index) + " has " + std::to_string(frame.bgr.size()) +
        " colour bytes and " + std::to_string(frame.depth_mm.size()) + " depth samples for a " +
        std::to_string(c.width) + "x" + std::to_string(c.height) + " camera");
  if (!have_camera_) {
    nlohmann::json j = {{"format", "hri-recording"},
                        {"version", kRecordingVersion},
                        {"camera", camera_to_json(c)},
                        {"source", source_}};
    const std::string path = (fs::path(dir_) / "camera.json").string();
    std::ofstream out(path, std::ios::trunc);
    out << j.dump(2) << "\n";
    if (!out) return Status::IoError("cannot write " + path);
    camera_ = c;
    have_camera_ = true;
  } else if (!same_intrinsics(c, camera_)) {
    return Status::InvalidArgument("frame " + std::to_string(frame.index) +
                                   ": camera intrinsics differ from the recording's first frame");
  }
  char name[32];
  std::snprintf(name, sizeof name, "%06lld.png", static_cast<long long>(frames_));
  const std::string color_rel = std::string("color/") + name,
                    depth_rel = std::string("depth/") + name;
  // The Mats wrap the frame's buffers, which are only read.
  const cv::Mat bgr(c.height, c.width, CV_8UC3, const_cast<std::uint8_t*>(frame.bgr.data()));
  const cv::Mat depth(c.height, c.width, CV_16UC1,
                      const_cast<std::uint16_t*>(frame.depth_mm.data()));
  for (const auto& [rel, mat] : {std::pair{color_rel, &bgr}, std::pair{depth_rel, &depth}}) {
    const std::string path = (fs::path(dir_) / rel).string();
    if (!vision::write_png(path, *mat, 1)) return Status::IoError("cannot write " + path);
  }
  if (!frame.truth_json.empty()) {
    // The simulator's ground truth, beside the frame, for evaluations of recorded scenes.
    const fs::path truth_dir = fs::path(dir_) / "truth";
    std::error_code ec;
    fs::create_directories(truth_dir, ec);
    const std::string path = (truth_dir / (std::string(name, 6) + ".json")).string();
    std::ofstream out(path, std::ios::trunc);
    out << frame.truth_json << "\n";
    if (!out) return Status::IoError("cannot write " + path);
  }
  const int w =
      std::fprintf(index_, "%lld,%lld,%s,%s,%s,%s,%s,%s,%s\n", static_cast<long long>(frames_),
                   static_cast<long long>(frame.time_us), color_rel.c_str(), depth_rel.c_str(),
                   fmt_double(c.x).c_str(), fmt_double(c.y).c_str(), fmt_double(c.height_m).c_str(),
                   fmt_double(c.yaw).c_str(), fmt_double(c.tilt).c_str());
  if (w < 0 || std::fflush(index_) != 0)
    return Status::IoError("cannot append to " + (fs::path(dir_) / "index.csv").string());
  ++frames_;
  return Status::Ok();
}

Status RecordingWriter::close() {
  if (!index_) return Status::Ok();
  const bool ok = std::fflush(index_) == 0 && fsync(fileno(index_)) == 0;
  const bool closed = std::fclose(index_) == 0;
  index_ = nullptr;
  if (!ok || !closed) return Status::IoError("cannot close " + dir_ + "/index.csv");
  return Status::Ok();
}

// --- Reader
// ----------------------------------------------------------------------------------------

RecordedSource::RecordedSource(std::string dir, bool realtime, bool loop)
    : dir_(std::move(dir)), realtime_(realtime), loop_(loop) {}

Result<std::unique_ptr<RecordedSource>> RecordedSource::open(const std::string& dir,
                                                             const SourceOptions& options) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    return Status::NotFound("recording folder '" + dir + "' does not exist");
  const std::string cam_path = (fs::path(dir) / "camera.json").string();
  std::ifstream cam_in(cam_path);
  if (!cam_in) return Status::NotFound("recording " + dir + " has no camera.json");
  CameraModel cam;
  try {
    const nlohmann::json j = nlohmann::json::parse(cam_in);
    if (j.value("format", "") != "hri-recording")
      return Status::Corruption(cam_path +
                                " is not an hri recording (format is not 'hri-recording')");
    const int version = j.at("version").get<int>();
    if (version > kRecordingVersion)
      return Status::NotSupported(cam_path + " is format version " + std::to_string(version) +
                                  "; this hri reads up to " + std::to_string(kRecordingVersion));
    const auto& c = j.at("camera");
    cam.width = c.at("width").get<int>();
    cam.height = c.at("height").get<int>();
    cam.fx = c.at("fx").get<double>();
    cam.fy = c.at("fy").get<double>();
    cam.cx = c.at("cx").get<double>();
    cam.cy = c.at("cy").get<double>();
    cam.x = c.value("x", 0.0);
    cam.y = c.value("y", 0.0);
    cam.height_m = c.value("height_m", cam.height_m);
    cam.yaw = c.value("yaw", 0.0);
    cam.tilt = c.value("tilt", 0.0);
  } catch (const nlohmann::json::exception& e) {
    return Status::Corruption(cam_path + ": " + e.what());
  }
  if (cam.width <= 0 || cam.height <= 0 || cam.width > 8192 || cam.height > 8192 || cam.fx <= 0 ||
      cam.fy <= 0)
    return Status::Corruption(cam_path + ": camera size or focal length out of range");

  const std::string index_path = (fs::path(dir) / "index.csv").string();
  std::ifstream in(index_path);
  if (!in) return Status::NotFound("recording " + dir + " has no index.csv");
  std::string line;
  if (!std::getline(in, line)) return Status::Corruption(index_path + " is empty (no header)");
  if (!line.empty() && line.back() == '\r') line.pop_back();
  const bool with_pose = line == kIndexHeader;
  if (!with_pose && line != kIndexHeaderShort)
    return Status::Corruption(index_path + ": header is '" + line + "', expected '" + kIndexHeader +
                              "'");
  std::unique_ptr<RecordedSource> src(new RecordedSource(dir, options.realtime, options.loop));
  int line_no = 1;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    const auto f = split(line);
    Entry e;
    e.camera = cam;
    bool ok = f.size() == (with_pose ? 9u : 4u) && parse_int(f[0], &e.index) &&
              parse_int(f[1], &e.time_us) && !f[2].empty() && !f[3].empty();
    if (ok && with_pose)
      ok = parse_double(f[4], &e.camera.x) && parse_double(f[5], &e.camera.y) &&
           parse_double(f[6], &e.camera.height_m) && parse_double(f[7], &e.camera.yaw) &&
           parse_double(f[8], &e.camera.tilt);
    if (!ok)
      return Status::Corruption(index_path + " line " + std::to_string(line_no) + " '" + line +
                                "' is not " + (with_pose ? kIndexHeader : kIndexHeaderShort));
    if (!src->entries_.empty() && e.time_us < src->entries_.back().time_us)
      return Status::Corruption(index_path + " line " + std::to_string(line_no) +
                                ": time_us goes backwards");
    e.color = f[2];
    e.depth = f[3];
    src->entries_.push_back(std::move(e));
  }
  if (src->entries_.empty()) return Status::Corruption(index_path + " lists no frames");
  const auto& es = src->entries_;
  const std::int64_t span = es.back().time_us - es.front().time_us;
  src->pass_span_us_ =
      span + (es.size() > 1 ? span / static_cast<std::int64_t>(es.size() - 1) : 33333);
  return src;
}

Result<FramePtr> RecordedSource::load(const Entry& e, std::int64_t pass) const {
  auto frame = std::make_shared<Frame>();
  frame->index = e.index + pass * static_cast<std::int64_t>(entries_.size());
  frame->time_us = e.time_us + pass * pass_span_us_;
  frame->camera = e.camera;
  const int w = e.camera.width, h = e.camera.height;
  const std::size_t n = static_cast<std::size_t>(w) * h;
  for (const auto& [rel, is_depth] : {std::pair{&e.color, false}, std::pair{&e.depth, true}}) {
    const std::string path = (fs::path(dir_) / *rel).string();
    std::error_code ec;
    if (!fs::is_regular_file(path, ec))
      return Status::Corruption("recording " + dir_ + ": frame " + std::to_string(e.index) + ": " +
                                path + " is missing");
    cv::Mat m = vision::read_image(path, vision::ImageMode::kUnchanged);
    if (m.empty())
      return Status::Corruption("recording " + dir_ + ": frame " + std::to_string(e.index) + ": " +
                                path + " does not decode as an image");
    const int want = is_depth ? CV_16UC1 : CV_8UC3;
    if (m.type() != want || m.cols != w || m.rows != h)
      return Status::Corruption(
          "recording " + dir_ + ": frame " + std::to_string(e.index) + ": " + path + " is " +
          std::to_string(m.cols) + "x" + std::to_string(m.rows) + " with " +
          std::to_string(m.elemSize1() * 8) + "-bit samples and " + std::to_string(m.channels()) +
          " channel(s), expected " + std::to_string(w) + "x" + std::to_string(h) +
          (is_depth ? " 16-bit 1-channel depth" : " 8-bit 3-channel colour"));
    if (!m.isContinuous()) m = m.clone();
    if (is_depth) {
      frame->depth_mm.resize(n);
      std::memcpy(frame->depth_mm.data(), m.data, n * 2);
    } else {
      frame->bgr.assign(m.data, m.data + n * 3);
    }
  }
  // Ground truth, when the recording was made from a simulation: truth/NNNNNN.json beside the
  // colour file's name.
  const fs::path truth =
      fs::path(dir_) / "truth" / fs::path(e.color).filename().replace_extension(".json");
  std::error_code ec;
  if (fs::is_regular_file(truth, ec)) {
    std::ifstream in(truth);
    std::stringstream ss;
    ss << in.rdbuf();
    frame->truth_json = ss.str();
    while (!frame->truth_json.empty() && frame->truth_json.back() == '\n')
      frame->truth_json.pop_back();
  }
  return FramePtr(std::move(frame));
}

Result<FramePtr> RecordedSource::next(std::chrono::milliseconds timeout) {
  if (pos_ == entries_.size()) {
    if (!loop_)
      return Status::NotFound(name() + ": end of the recording after " +
                              std::to_string(entries_.size()) + " frames");
    pos_ = 0;
    ++pass_;
  }
  const Entry& e = entries_[pos_];
  if (realtime_) {
    const auto now = Clock::now();
    if (!started_) {
      started_ = true;
      start_ = now;
    }
    const auto due = start_ + std::chrono::microseconds(e.time_us - entries_.front().time_us +
                                                        pass_ * pass_span_us_);
    if (due > now) {
      if (due - now > timeout) {
        std::this_thread::sleep_for(timeout);
        return Status::Timeout(name() + ": next frame is due in more than " +
                               std::to_string(timeout.count()) + " ms");
      }
      std::this_thread::sleep_until(due);
    }
  }
  ++pos_;
  return load(e, pass_);
}

Result<std::unique_ptr<FrameSource>> open_recorded_source(const std::string& dir,
                                                          const SourceOptions& options) {
  auto s = RecordedSource::open(dir, options);
  if (!s.ok()) return s.status();
  return std::unique_ptr<FrameSource>(std::move(*s));
}

}  // namespace hri
