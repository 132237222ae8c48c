// vision/image_io against OpenCV's imgcodecs (linked into the tests only, as the reference): the
// same pixels for every image of the shared datasets the evaluations read, PNG round trips of
// every type the program writes, and bad bytes refused without a crash.
#include "perception/vision/image_io.h"

#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

namespace {

namespace fs = std::filesystem;
using hri::vision::decode_image;
using hri::vision::ImageMode;

const std::string kData = HRI_SOURCE_DIR "/../shared/data";

std::string bytes_of(const std::vector<std::uint8_t>& v) { return std::string(v.begin(), v.end()); }

// Same type, size and pixels (within `levels`).
bool same(const cv::Mat& a, const cv::Mat& b, double levels = 0) {
  return a.type() == b.type() && a.size() == b.size() && cv::norm(a, b, cv::NORM_INF) <= levels;
}

// Every file under `dir` with one of `exts`, sorted.
std::vector<fs::path> files(const std::string& dir, std::initializer_list<const char*> exts) {
  std::vector<fs::path> out;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(dir, ec);
       it != fs::recursive_directory_iterator(); ++it)
    for (const char* e : exts)
      if (it->is_regular_file() && it->path().extension() == e) out.push_back(it->path());
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace

TEST_CASE("Every dataset image decodes to the pixels cv::imread gives", "[vision][image_io]") {
  struct Set {
    const char* dir;
    std::initializer_list<const char*> exts;
    ImageMode mode;
    int flags;
  };
  const Set sets[] = {
      {"orl-faces", {".pgm"}, ImageMode::kGrey, cv::IMREAD_GRAYSCALE},
      {"ntu-kinect-hand-gestures", {".jpg"}, ImageMode::kColour, cv::IMREAD_COLOR},
      {"sign-language-digits", {".JPG", ".jpg"}, ImageMode::kColour, cv::IMREAD_COLOR},
  };
  for (const Set& set : sets) {
    const auto paths = files(kData + "/" + set.dir, set.exts);
    if (paths.empty()) {
      WARN("SKIPPED: no images in " << kData << "/" << set.dir << " (shared data missing)");
      continue;
    }
    int differ = 0;
    for (const auto& p : paths) {
      const cv::Mat ours = hri::vision::read_image(p.string(), set.mode);
      const cv::Mat theirs = cv::imread(p.string(), set.flags);
      REQUIRE_FALSE(theirs.empty());
      if (!same(ours, theirs)) {
        if (++differ <= 3) UNSCOPED_INFO("differs: " << p.string());
      }
    }
    INFO(set.dir << ": " << paths.size() << " images");
    CHECK(differ == 0);
  }
}

TEST_CASE("PNGs of every written type round-trip and read as OpenCV reads them",
          "[vision][image_io]") {
  cv::RNG rng(7);
  for (int type : {CV_8UC1, CV_8UC3, CV_8UC4, CV_16UC1, CV_16UC3}) {
    cv::Mat m(37, 53, type);
    rng.fill(m, cv::RNG::UNIFORM, 0, type == CV_16UC1 || type == CV_16UC3 ? 65536 : 256);
    std::vector<std::uint8_t> png;
    REQUIRE(hri::vision::encode_png(m, png));
    // Ours back, and OpenCV's reading of our file, and ours of OpenCV's.
    CHECK(same(decode_image(bytes_of(png), ImageMode::kUnchanged), m));
    CHECK(same(cv::imdecode(png, cv::IMREAD_UNCHANGED), m));
    std::vector<std::uint8_t> theirs;
    REQUIRE(cv::imencode(".png", m, theirs));
    CHECK(same(decode_image(bytes_of(theirs), ImageMode::kUnchanged), m));
    CHECK(same(decode_image(bytes_of(theirs), ImageMode::kColour),
               cv::imdecode(theirs, cv::IMREAD_COLOR)));
    // Colour to grey: cv::cvtColor here, libpng's fixed-point weights in OpenCV's reader.
    if (m.depth() == CV_8U)
      CHECK(same(decode_image(bytes_of(theirs), ImageMode::kGrey),
                 cv::imdecode(theirs, cv::IMREAD_GRAYSCALE), m.channels() == 1 ? 0 : 1));
  }
  // A depth frame as the recorder writes it (16-bit millimetres, zero where unknown).
  cv::Mat depth(480, 640, CV_16UC1, cv::Scalar(0));
  depth(cv::Rect(100, 100, 200, 150)).setTo(1834);
  const std::string path = (fs::temp_directory_path() / "hri_image_io_test_depth.png").string();
  REQUIRE(hri::vision::write_png(path, depth, 1));
  CHECK(same(hri::vision::read_image(path, ImageMode::kUnchanged), depth));
  CHECK(same(cv::imread(path, cv::IMREAD_UNCHANGED), depth));
  fs::remove(path);
}

TEST_CASE("A JPEG, a PGM and a PPM made by OpenCV decode as OpenCV decodes them",
          "[vision][image_io]") {
  cv::Mat m(64, 80, CV_8UC3);
  cv::randu(m, 0, 256);
  cv::GaussianBlur(m, m, cv::Size(9, 9), 3);
  cv::Mat grey;
  cv::cvtColor(m, grey, cv::COLOR_BGR2GRAY);
  for (const char* ext : {".jpg", ".pgm", ".ppm"}) {
    std::vector<std::uint8_t> bytes;
    REQUIRE(cv::imencode(ext, std::string(ext) == ".pgm" ? grey : m, bytes));
    INFO(ext);
    CHECK(same(decode_image(bytes_of(bytes), ImageMode::kColour),
               cv::imdecode(bytes, cv::IMREAD_COLOR)));
    // A PPM to grey: cv::cvtColor here, OpenCV's reader its own rounding (one level apart).
    CHECK(same(decode_image(bytes_of(bytes), ImageMode::kGrey),
               cv::imdecode(bytes, cv::IMREAD_GRAYSCALE), std::string(ext) == ".ppm" ? 1 : 0));
  }
}

TEST_CASE("Bytes that are not a whole image give an empty Mat", "[vision][image_io]") {
  CHECK(decode_image("", ImageMode::kColour).empty());
  CHECK(decode_image("GIF89a", ImageMode::kColour).empty());
  CHECK(decode_image("P5\n", ImageMode::kColour).empty());
  CHECK(decode_image("P5\n4 4\n255\nxy", ImageMode::kColour).empty());  // too few samples
  CHECK(hri::vision::read_image("/nonexistent/x.png", ImageMode::kColour).empty());
  cv::Mat m(40, 40, CV_8UC3, cv::Scalar(10, 20, 30));
  for (const char* ext : {".png", ".jpg"}) {
    std::vector<std::uint8_t> bytes;
    REQUIRE(cv::imencode(ext, m, bytes));
    // Cut short at every length: empty or a Mat, never a crash (a JPEG cut after its header
    // decodes with the rest grey, as libjpeg does; a PNG needs its image data whole).
    for (std::size_t n = 0; n < bytes.size(); n += 7) {
      const cv::Mat got =
          decode_image(std::string(bytes.begin(), bytes.begin() + n), ImageMode::kColour);
      if (std::string(ext) == ".png") CHECK(got.empty());
      if (!got.empty()) CHECK(got.size() == m.size());
    }
    // Random damage past the signature.
    std::mt19937 gen(3);
    for (int k = 0; k < 50; ++k) {
      auto damaged = bytes;
      for (int j = 0; j < 8; ++j) damaged[8 + gen() % (damaged.size() - 8)] = gen() & 0xff;
      const cv::Mat got = decode_image(bytes_of(damaged), ImageMode::kColour);
      if (!got.empty()) CHECK(got.type() == CV_8UC3);
    }
  }
  // A JPEG whose header claims 65000 x 65000 pixels (12 GB of BGR) in 600 bytes.
  std::vector<std::uint8_t> jpeg;
  REQUIRE(cv::imencode(".jpg", m, jpeg));
  bool patched = false;
  for (std::size_t i = 2; i + 8 < jpeg.size() && !patched; ++i)
    if (jpeg[i] == 0xff && jpeg[i + 1] == 0xc0) {  // SOF0: length, precision, height, width
      jpeg[i + 5] = jpeg[i + 7] = 0xfd;
      jpeg[i + 6] = jpeg[i + 8] = 0xe8;
      patched = true;
    }
  REQUIRE(patched);
  CHECK(decode_image(bytes_of(jpeg), ImageMode::kColour).empty());
  std::vector<std::uint8_t> out;
  CHECK_FALSE(hri::vision::encode_png(cv::Mat(4, 4, CV_32FC1), out));
  CHECK_FALSE(hri::vision::encode_png(cv::Mat(), out));
}
