#include "perception/vision/ntu_dataset.h"

#include <zlib.h>

#include <algorithm>
#include <filesystem>
#include <opencv2/imgproc.hpp>
#include <tuple>

#include "perception/vision/image_io.h"

namespace hri {

namespace fs = std::filesystem;

namespace {

// "P12" -> 12; -1 when it is not a letter followed by digits.
int number_after_letter(const std::string& s) {
  if (s.size() < 2) return -1;
  int v = 0;
  for (std::size_t i = 1; i < s.size(); ++i) {
    if (s[i] < '0' || s[i] > '9') return -1;
    v = v * 10 + (s[i] - '0');
  }
  return v;
}

}  // namespace

Result<std::vector<NtuCase>> list_ntu_cases(const std::string& root) {
  const fs::path image_root = fs::path(root) / "Image", depth_root = fs::path(root) / "Depth";
  std::error_code ec;
  if (!fs::is_directory(image_root, ec))
    return Status::NotFound("'" + root + "' has no Image/ folder (NTU hand gesture layout)");
  std::vector<NtuCase> out;
  for (const auto& s : fs::directory_iterator(image_root, ec)) {
    if (!s.is_directory() || number_after_letter(s.path().filename().string()) < 0) continue;
    for (const auto& g : fs::directory_iterator(s.path(), ec)) {
      if (!g.is_directory() || number_after_letter(g.path().filename().string()) < 0) continue;
      for (const auto& f : fs::directory_iterator(g.path(), ec)) {
        if (f.path().extension() != ".jpg") continue;
        NtuCase c;
        c.subject = s.path().filename().string();
        c.gesture = g.path().filename().string();
        try {
          c.variation = std::stoi(f.path().stem().string());
        } catch (const std::exception&) {
          continue;  // not a numbered frame (e.g. a preview); the layout numbers every case
        }
        c.image_path = f.path().string();
        const fs::path d = depth_root / c.subject / c.gesture / (f.path().stem().string() + ".txt");
        if (fs::exists(d.string() + ".gz", ec))
          c.depth_path = d.string() + ".gz";
        else if (fs::exists(d, ec))
          c.depth_path = d.string();
        else
          return Status::InvalidArgument("colour image '" + c.image_path + "' has no depth file '" +
                                         d.string() + ".gz'");
        out.push_back(std::move(c));
      }
    }
  }
  if (ec) return Status::IoError("listing '" + root + "': " + ec.message());
  std::sort(out.begin(), out.end(), [](const NtuCase& a, const NtuCase& b) {
    return std::make_tuple(number_after_letter(a.subject), number_after_letter(a.gesture),
                           a.variation) < std::make_tuple(number_after_letter(b.subject),
                                                          number_after_letter(b.gesture),
                                                          b.variation);
  });
  return out;
}

Result<std::vector<std::uint16_t>> read_ntu_depth(const std::string& path, int width, int height) {
  gzFile f = gzopen(path.c_str(), "rb");  // reads plain files too
  if (!f) return Status::NotFound("cannot open depth file '" + path + "'");
  std::string text;
  char buf[1 << 16];
  int n = 0;
  while ((n = gzread(f, buf, sizeof buf)) > 0) text.append(buf, static_cast<std::size_t>(n));
  int err = 0;
  const char* msg = n < 0 ? gzerror(f, &err) : nullptr;
  const std::string why = msg ? msg : "";
  gzclose(f);
  if (n < 0) return Status::Corruption("depth file '" + path + "': " + why);
  std::vector<std::uint16_t> out(static_cast<std::size_t>(width) * height);
  std::size_t p = 0;
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      while (p < text.size() && text[p] == ' ') ++p;
      std::uint32_t v = 0;
      std::size_t digits = 0;
      while (p < text.size() && text[p] >= '0' && text[p] <= '9' && digits < 6) {
        v = v * 10 + static_cast<std::uint32_t>(text[p++] - '0');
        ++digits;
      }
      if (digits == 0 || v > 65535)
        return Status::InvalidArgument("depth file '" + path + "' line " + std::to_string(y + 1) +
                                       ": value " + std::to_string(x + 1) +
                                       " is not a depth in mm");
      out[static_cast<std::size_t>(y) * width + x] = static_cast<std::uint16_t>(v);
      while (p < text.size() && text[p] == ' ') ++p;
      const char want = x + 1 < width ? ',' : '\n';
      if (p < text.size() && text[p] == '\r' && want == '\n') ++p;
      if (p >= text.size() ? !(want == '\n' && y + 1 == height) : text[p] != want)
        return Status::InvalidArgument("depth file '" + path + "' line " + std::to_string(y + 1) +
                                       ": expected " + std::to_string(width) +
                                       " comma-separated values");
      if (p < text.size()) ++p;
    }
  }
  while (p < text.size() && (text[p] == '\n' || text[p] == '\r' || text[p] == ' ')) ++p;
  if (p != text.size())
    return Status::InvalidArgument("depth file '" + path + "': more than " +
                                   std::to_string(height) + " lines");
  return out;
}

Result<Frame> load_ntu_frame(const NtuCase& c, std::int64_t index, std::int64_t time_us,
                             const NtuRegistration& reg) {
  Frame f;
  f.index = index;
  f.time_us = time_us;
  const cv::Mat img = vision::read_image(c.image_path, vision::ImageMode::kColour);
  if (img.empty())
    return Status::InvalidArgument("cannot decode colour image '" + c.image_path + "'");
  if (img.cols != f.camera.width || img.rows != f.camera.height)
    return Status::InvalidArgument("colour image '" + c.image_path + "' is " +
                                   std::to_string(img.cols) + "x" + std::to_string(img.rows) +
                                   ", expected 640x480");
  f.bgr.assign(img.data, img.data + img.total() * 3);
  auto d = read_ntu_depth(c.depth_path, f.camera.width, f.camera.height);
  if (!d.ok()) return d.status();
  f.depth_mm = std::move(d.value());
  if (reg.enabled) {
    const int w = f.camera.width, h = f.camera.height;
    const cv::Mat raw(h, w, CV_16U, f.depth_mm.data());
    const double cx = w / 2.0, cy = h / 2.0;
    const cv::Mat m = (cv::Mat_<double>(2, 3) << reg.scale, 0, (1 - reg.scale) * cx + reg.dx, 0,
                       reg.scale, (1 - reg.scale) * cy + reg.dy);
    std::vector<std::uint16_t> out(f.depth_mm.size(), 0);
    cv::Mat dst(h, w, CV_16U, out.data());
    cv::warpAffine(raw, dst, m, dst.size(), cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
    f.depth_mm = std::move(out);
  }
  return f;
}

}  // namespace hri
