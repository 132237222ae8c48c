// The fakenect and kinect sources end to end: dumps written here, replayed by the real fakenect
// library in the real capture child (the built hri), checked frame by frame.
#include "perception/sources/freenect_source.h"

#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <thread>

#include "perception/imaging.h"
#include "perception/source_kinds.h"
#include "tests/test_util.h"

#if HRI_WITH_FREENECT
#include "tests/perception/sources/fakenect_dump.h"

namespace hri {
namespace {

using namespace std::chrono_literals;
using test::DumpFrame;
using test::TempDir;

SourceOptions opts() {
  SourceOptions o;
  o.helper_binary = HRI_BINARY;
  return o;
}

std::unique_ptr<FrameSource> open_ok(const std::string& dir, SourceOptions o = opts()) {
  auto s = open_fakenect_source(dir, o);
  INFO(s.status().to_string());
  REQUIRE(s.ok());
  return std::move(*s);
}

FreenectSource& as_freenect(FrameSource& s) { return dynamic_cast<FreenectSource&>(s); }

std::vector<DumpFrame> stripes(int n, double dt, int base = 500) {
  std::vector<DumpFrame> fs;
  for (int i = 0; i < n; ++i)
    fs.push_back(
        {100.0 + i * dt, test::stripe_disparity(base + 10 * i), test::pattern_rgb(10 * i)});
  return fs;
}

// The 10.3 model written out independently of imaging.cpp.
int expected_mm(int kd) { return static_cast<int>(std::lround(8.0 * 75.0 * 580.0 / (1090 - kd))); }

// Where IR pixel (u, v) at depth z mm lands in the colour image (2.3, then 2.1).
std::pair<int, int> colour_pixel(int u, int v, int z_mm) {
  const CameraModel ir = kinect_ir_camera(), colour;
  Vec3 p = ir.unproject(u, v, z_mm * 0.001);
  p.x -= 0.025;
  const auto uv = colour.project(p);
  return {static_cast<int>(std::lround(uv[0])), static_cast<int>(std::lround(uv[1]))};
}

// Drains a source to its first non-OK answer, collecting frames.
Status drain(FrameSource& s, std::vector<FramePtr>* frames, std::chrono::milliseconds t = 5s) {
  for (;;) {
    auto f = s.next(t);
    if (!f.ok()) return f.status();
    if (frames) frames->push_back(*f);
  }
}

bool process_exists(pid_t pid) { return kill(pid, 0) == 0 || errno != ESRCH; }

void write_script(const std::string& path, const std::string& body) {
  std::ofstream(path) << "#!/bin/sh\n" << body << "\n";
  chmod(path.c_str(), 0755);
}

TEST_CASE("fakenect replays a dump through the real library: colour, depth in mm, registered",
          "[fakenect]") {
  TempDir tmp;
  const auto dump = stripes(3, 0.05);
  test::write_dump(tmp.file("dump"), dump);
  auto src = open_ok(tmp.file("dump"));
  CHECK(src->name() == "fakenect:" + tmp.file("dump"));
  CHECK(src->mode() == Mode::kReplay);
  std::vector<FramePtr> frames;
  const Status end = drain(*src, &frames);
  CHECK(end.code() == Status::Code::kNotFound);
  CHECK_THAT(end.message(), Catch::Contains("end of the dump after 3 frames"));
  REQUIRE(frames.size() == 3);
  for (int i = 0; i < 3; ++i) {
    const Frame& f = *frames[i];
    CHECK(f.index == i);
    CHECK(f.width() == 640);
    CHECK(f.height() == 480);
    if (i > 0) CHECK(f.time_us > frames[i - 1]->time_us);
    // Colour: RGB → BGR, untouched otherwise.
    CHECK(f.bgr[0] == 10 * i);                             // B = tag
    CHECK(f.bgr[(100 * 640 + 300) * 3 + 1] == 100);        // G = v
    CHECK(f.bgr[(100 * 640 + 300) * 3 + 2] == 300 % 256);  // R = u
    // Depth: each stripe's disparity in mm, at the colour pixel its interior maps to.
    for (int band = 0; band < 4; ++band) {
      const int kd = 500 + 10 * i + 100 * band;
      const int z = expected_mm(kd);
      for (int v : {60, 240, 420}) {
        const int u = band * 160 + 80;
        const auto [uc, vc] = colour_pixel(u, v, z);
        INFO("band " << band << " v " << v << " -> colour " << uc << "," << vc);
        CHECK(std::abs(f.depth_at(uc, vc) - z) <= 1);
      }
    }
    // The rows without a reading stay without one.
    CHECK(f.depth_at(300, 10) == 0);
  }
  // Timing follows the dump: 50 ms between frames, within scheduling noise.
  const double gap_ms = (frames[2]->time_us - frames[0]->time_us) / 2000.0;
  CHECK(gap_ms > 35);
  CHECK(gap_ms < 120);
  // Later calls keep answering the end.
  CHECK(src->next(100ms).status().code() == Status::Code::kNotFound);
}

TEST_CASE("A dump folder without INDEX.txt fails at open, before any child", "[fakenect]") {
  TempDir tmp;
  std::filesystem::create_directories(tmp.file("empty"));
  SourceOptions o = opts();
  o.helper_binary = tmp.file("no-such-binary");  // starting a child would fail differently
  auto s = open_fakenect_source(tmp.file("empty"), o);
  REQUIRE_FALSE(s.ok());
  CHECK(s.status().code() == Status::Code::kNotFound);
  CHECK_THAT(s.status().message(), Catch::Contains("INDEX.txt"));
  auto missing = open_fakenect_source(tmp.file("nope"), o);
  CHECK(missing.status().code() == Status::Code::kNotFound);
  CHECK_THAT(missing.status().message(), Catch::Contains("does not exist"));
}

TEST_CASE("A dump whose index names a missing or short file fails at open, naming it",
          "[fakenect]") {
  TempDir tmp;
  const std::string dir = tmp.file("dump");
  test::write_dump(dir, stripes(2, 0.05));
  std::string second_depth;
  for (auto& e : std::filesystem::directory_iterator(dir)) {
    const std::string n = e.path().filename().string();
    if (n.rfind("d-100.05", 0) == 0) second_depth = n;
  }
  REQUIRE_FALSE(second_depth.empty());
  SECTION("missing") {
    std::filesystem::remove(std::filesystem::path(dir) / second_depth);
    auto s = open_fakenect_source(dir, opts());
    CHECK(s.status().code() == Status::Code::kCorruption);
    CHECK_THAT(s.status().message(), Catch::Contains(second_depth));
    CHECK_THAT(s.status().message(), Catch::Contains("line 4"));
  }
  SECTION("short") {
    std::filesystem::resize_file(std::filesystem::path(dir) / second_depth, 1000);
    auto s = open_fakenect_source(dir, opts());
    CHECK(s.status().code() == Status::Code::kCorruption);
    CHECK_THAT(s.status().message(), Catch::Contains(second_depth));
    CHECK_THAT(s.status().message(), Catch::Contains("fakenect reads 614400"));
  }
  SECTION("malformed line") {
    std::ofstream(std::filesystem::path(dir) / "INDEX.txt", std::ios::app) << "garbage.pgm\n";
    auto s = open_fakenect_source(dir, opts());
    CHECK(s.status().code() == Status::Code::kCorruption);
    CHECK_THAT(s.status().message(), Catch::Contains("garbage.pgm"));
  }
}

TEST_CASE("Big-endian PGM samples are detected and swapped", "[fakenect]") {
  TempDir tmp;
  test::DumpOptions o;
  o.big_endian = true;
  test::write_dump(tmp.file("dump"), stripes(2, 0.03), o);
  auto src = open_ok(tmp.file("dump"));
  std::vector<FramePtr> frames;
  CHECK(drain(*src, &frames).code() == Status::Code::kNotFound);
  REQUIRE(frames.size() == 2);
  const int z = expected_mm(500 + 100);
  const auto [uc, vc] = colour_pixel(240, 240, z);
  CHECK(std::abs(frames[0]->depth_at(uc, vc) - z) <= 1);
  CHECK(as_freenect(*src).byte_swapped_frames() == 2);
}

TEST_CASE("A frame that is not 11-bit disparity is kCorruption and the stream moves on",
          "[fakenect]") {
  TempDir tmp;
  auto frames = stripes(3, 0.03);
  frames[1].raw[1234] = 0x0fff;  // above 2047 in both byte orders
  test::write_dump(tmp.file("dump"), frames);
  auto src = open_ok(tmp.file("dump"));
  auto f0 = src->next(5s);
  REQUIRE(f0.ok());
  auto f1 = src->next(5s);
  REQUIRE_FALSE(f1.ok());
  CHECK(f1.status().code() == Status::Code::kCorruption);
  CHECK_THAT(f1.status().message(), Catch::Contains("frame 1"));
  CHECK_THAT(f1.status().message(), Catch::Contains("above 2047"));
  auto f2 = src->next(5s);
  REQUIRE(f2.ok());
  CHECK((*f2)->index == 2);
  CHECK(src->next(5s).status().code() == Status::Code::kNotFound);
}

TEST_CASE("A long gap in the dump is a stall: kTimeout, then the frame", "[fakenect]") {
  TempDir tmp;
  auto frames = stripes(2, 0.0);
  frames[1].time_s = frames[0].time_s + 1.5;
  test::write_dump(tmp.file("dump"), frames);
  auto src = open_ok(tmp.file("dump"));
  REQUIRE(src->next(5s).ok());
  auto t0 = std::chrono::steady_clock::now();
  auto stall = src->next(400ms);
  const auto waited = std::chrono::steady_clock::now() - t0;
  CHECK(stall.status().code() == Status::Code::kTimeout);
  CHECK(waited >= 380ms);
  CHECK(waited < 1000ms);
  auto f = src->next(5s);
  REQUIRE(f.ok());
  CHECK((*f)->index == 1);
}

TEST_CASE("A paused capture child (SIGSTOP) gives kTimeout; SIGCONT resumes it", "[fakenect]") {
  TempDir tmp;
  test::write_dump(tmp.file("dump"), stripes(3, 0.3));
  auto src = open_ok(tmp.file("dump"));
  REQUIRE(src->next(5s).ok());
  const pid_t pid = as_freenect(*src).child_pid();
  REQUIRE(pid > 0);
  REQUIRE(kill(pid, SIGSTOP) == 0);
  CHECK(src->next(800ms).status().code() == Status::Code::kTimeout);
  CHECK(src->next(300ms).status().code() == Status::Code::kTimeout);
  REQUIRE(kill(pid, SIGCONT) == 0);
  auto f = src->next(5s);
  REQUIRE(f.ok());
  CHECK((*f)->index == 1);
}

TEST_CASE("A capture child that dies mid-stream is kUnavailable, and reopen() starts again",
          "[fakenect]") {
  TempDir tmp;
  test::write_dump(tmp.file("dump"), stripes(4, 0.3));
  auto src = open_ok(tmp.file("dump"));
  REQUIRE(src->next(5s).ok());
  const pid_t pid = as_freenect(*src).child_pid();
  REQUIRE(kill(pid, SIGKILL) == 0);
  const Status s = drain(*src, nullptr);
  CHECK(s.code() == Status::Code::kUnavailable);
  CHECK_THAT(s.message(), Catch::Contains("killed by signal"));
  CHECK(src->next(100ms).status().code() == Status::Code::kUnavailable);
  REQUIRE(src->reopen().ok());
  CHECK(as_freenect(*src).child_pid() != pid);
  auto f = src->next(5s);
  REQUIRE(f.ok());
  CHECK((*f)->bgr[0] == 0);  // the dump's first frame again
}

TEST_CASE("A capture child that sends garbage is kCorruption, never a hang", "[fakenect]") {
  TempDir tmp;
  test::write_dump(tmp.file("dump"), stripes(1, 0.0));
  SECTION("garbage after a valid hello") {
    // hello: magic, type 1, 8 payload bytes (devices 1, replay 1); then a bad header.
    write_script(
        tmp.file("child.sh"),
        "printf 'HFC1\\001\\000\\000\\000\\010\\000\\000\\000\\001\\000\\000\\000\\001\\000"
        "\\000\\000'\nprintf 'this is not a frame header'\nsleep 30");
    SourceOptions o = opts();
    o.helper_binary = tmp.file("child.sh");
    auto src = open_fakenect_source(tmp.file("dump"), o);
    REQUIRE(src.ok());
    const pid_t pid = as_freenect(**src).child_pid();
    auto f = (*src)->next(5s);
    CHECK(f.status().code() == Status::Code::kCorruption);
    CHECK_THAT(f.status().message(), Catch::Contains("bad magic"));
    CHECK((*src)->next(100ms).status().code() == Status::Code::kUnavailable);
    CHECK_FALSE(process_exists(pid));  // killed and reaped, not left sleeping
  }
  SECTION("garbage instead of a hello") {
    write_script(tmp.file("child.sh"), "echo 'hello, I am not a capture child'; sleep 30");
    SourceOptions o = opts();
    o.helper_binary = tmp.file("child.sh");
    auto src = open_fakenect_source(tmp.file("dump"), o);
    CHECK(src.status().code() == Status::Code::kCorruption);
    CHECK_THAT(src.status().message(), Catch::Contains("does not speak the capture protocol"));
  }
  SECTION("a child that exits at once") {
    write_script(tmp.file("child.sh"), "echo 'cannot start: no luck' >&2; exit 7");
    SourceOptions o = opts();
    o.helper_binary = tmp.file("child.sh");
    auto src = open_fakenect_source(tmp.file("dump"), o);
    CHECK(src.status().code() == Status::Code::kUnavailable);
    CHECK_THAT(src.status().message(), Catch::Contains("exited with status 7"));
    CHECK_THAT(src.status().message(), Catch::Contains("no luck"));
  }
  SECTION("a helper that does not exist") {
    SourceOptions o = opts();
    o.helper_binary = tmp.file("missing");
    auto src = open_fakenect_source(tmp.file("dump"), o);
    CHECK(src.status().code() == Status::Code::kUnavailable);
  }
}

TEST_CASE("The loop option replays the dump again with increasing indexes", "[fakenect]") {
  TempDir tmp;
  test::write_dump(tmp.file("dump"), stripes(2, 0.03));
  SourceOptions o = opts();
  o.loop = true;
  auto src = open_ok(tmp.file("dump"), o);
  for (int i = 0; i < 5; ++i) {
    auto f = src->next(5s);
    INFO(f.status().to_string());
    REQUIRE(f.ok());
    CHECK((*f)->index == i);
    CHECK((*f)->bgr[0] == 10 * (i % 2));
  }
}

TEST_CASE("Destroying a source mid-stream kills and reaps its child", "[fakenect]") {
  TempDir tmp;
  test::write_dump(tmp.file("dump"), stripes(8, 0.02));
  pid_t pid;
  {
    auto src = open_ok(tmp.file("dump"));
    REQUIRE(src->next(5s).ok());
    pid = as_freenect(*src).child_pid();
    REQUIRE(pid > 0);
    std::this_thread::sleep_for(200ms);  // the reader fills its queue and waits
  }
  CHECK_FALSE(process_exists(pid));
}

TEST_CASE("kinect with no device attached answers kUnavailable quickly", "[kinect]") {
  const auto t0 = std::chrono::steady_clock::now();
  auto s = open_kinect_source(opts());
  const auto took = std::chrono::steady_clock::now() - t0;
  if (s.ok()) {
    WARN("a Kinect is attached to this machine: the no-device path cannot be tested here");
    return;
  }
  CHECK(s.status().code() == Status::Code::kUnavailable);
  CHECK_THAT(s.status().message(), Catch::Contains("no Kinect found"));
  CHECK(took < 3s);
}

}  // namespace
}  // namespace hri
#else
TEST_CASE("fakenect and kinect sources need libfreenect", "[fakenect]") {
  WARN("built without HRI_WITH_FREENECT: the fakenect and kinect tests are skipped");
}
#endif
