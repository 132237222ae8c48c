// Recorded folders: RecordingWriter → RecordedSource round trips, `hri record`, and bad input.
#include "perception/sources/recording.h"

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <sstream>
#include <thread>

#include "perception/source_kinds.h"
#include "tests/test_util.h"

#if HRI_WITH_FREENECT
#include "tests/perception/sources/fakenect_dump.h"
#endif

namespace hri {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using test::TempDir;

// A frame with random colour and depth (zeros included) and a pose that needs all 17 digits.
Frame random_frame(std::int64_t index, std::int64_t time_us, std::uint32_t seed) {
  CameraModel cam;
  cam.x = 1.0 / 3.0 + index;
  cam.y = -2.0 / 7.0;
  cam.height_m = 1.1;
  cam.yaw = 0.1 * index;
  cam.tilt = 0.05;
  Frame f = blank_frame(cam);
  f.index = index;
  f.time_us = time_us;
  std::mt19937 rng(seed);
  for (auto& b : f.bgr) b = static_cast<std::uint8_t>(rng());
  for (auto& d : f.depth_mm) d = rng() % 4 == 0 ? 0 : static_cast<std::uint16_t>(rng());
  return f;
}

void require_same(const Frame& a, const Frame& b) {
  CHECK(a.index == b.index);
  CHECK(a.time_us == b.time_us);
  CHECK(a.camera.width == b.camera.width);
  CHECK(a.camera.height == b.camera.height);
  CHECK(a.camera.fx == b.camera.fx);
  CHECK(a.camera.fy == b.camera.fy);
  CHECK(a.camera.cx == b.camera.cx);
  CHECK(a.camera.cy == b.camera.cy);
  CHECK(a.camera.x == b.camera.x);
  CHECK(a.camera.y == b.camera.y);
  CHECK(a.camera.height_m == b.camera.height_m);
  CHECK(a.camera.yaw == b.camera.yaw);
  CHECK(a.camera.tilt == b.camera.tilt);
  CHECK(a.bgr == b.bgr);
  CHECK(a.depth_mm == b.depth_mm);
}

SourceOptions fast() {
  SourceOptions o;
  o.realtime = false;
  return o;
}

std::string write_frames(const TempDir& tmp, int n, std::int64_t dt_us = 33333) {
  const std::string dir = tmp.file("rec");
  auto w = RecordingWriter::open(dir, "test");
  REQUIRE(w.ok());
  for (int i = 0; i < n; ++i)
    REQUIRE((*w)->add(random_frame(i, 1'700'000'000'000'000 + i * dt_us, 7 + i)).ok());
  REQUIRE((*w)->close().ok());
  return dir;
}

std::unique_ptr<FrameSource> open_ok(const std::string& dir, SourceOptions o = fast()) {
  auto s = open_recorded_source(dir, o);
  INFO(s.status().to_string());
  REQUIRE(s.ok());
  return std::move(*s);
}

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

TEST_CASE("Frames written by RecordingWriter replay byte-identical", "[recorded]") {
  TempDir tmp;
  const std::string dir = write_frames(tmp, 4);
  CHECK(slurp(dir + "/index.csv").rfind("index,time_us,color,depth,x,y,height_m,yaw,tilt\n", 0) ==
        0);
  auto src = open_ok(dir);
  CHECK(src->mode() == Mode::kReplay);
  CHECK_FALSE(src->paced());
  for (int i = 0; i < 4; ++i) {
    auto f = src->next(1s);
    REQUIRE(f.ok());
    require_same(**f, random_frame(i, 1'700'000'000'000'000 + i * 33333, 7 + i));
  }
  auto end = src->next(1s);
  CHECK(end.status().code() == Status::Code::kNotFound);
}

TEST_CASE("A simulated frame's ground truth is recorded beside it and read back", "[recorded]") {
  TempDir tmp;
  const std::string dir = tmp.file("rec");
  auto w = RecordingWriter::open(dir, "sim:test");
  REQUIRE(w.ok());
  Frame with = random_frame(0, 1'700'000'000'000'000, 1);
  with.truth_json = R"({"format":"hri-sim-truth/1","frame":0,"people":[]})";
  REQUIRE((*w)->add(with).ok());
  REQUIRE((*w)->add(random_frame(1, 1'700'000'000'033'333, 2)).ok());
  REQUIRE((*w)->close().ok());
  CHECK(fs::exists(dir + "/truth/000000.json"));
  CHECK_FALSE(fs::exists(dir + "/truth/000001.json"));
  auto src = open_ok(dir);
  auto a = src->next(1s);
  REQUIRE(a.ok());
  CHECK((*a)->truth_json == with.truth_json);
  auto b = src->next(1s);
  REQUIRE(b.ok());
  CHECK((*b)->truth_json.empty());
}

TEST_CASE("The writer refuses to overwrite a recording and checks frame sizes", "[recorded]") {
  TempDir tmp;
  const std::string dir = write_frames(tmp, 1);
  auto again = RecordingWriter::open(dir);
  CHECK(again.status().code() == Status::Code::kInvalidArgument);
  auto w = RecordingWriter::open(tmp.file("other"));
  REQUIRE(w.ok());
  Frame f = random_frame(0, 1, 1);
  f.depth_mm.pop_back();
  CHECK((*w)->add(f).code() == Status::Code::kInvalidArgument);
  Frame g = random_frame(0, 1, 1);
  REQUIRE((*w)->add(g).ok());
  g.camera.fx = 600;
  CHECK((*w)->add(g).code() == Status::Code::kInvalidArgument);
}

TEST_CASE("Realtime replay is paced by the index; a wait past the timeout is kTimeout",
          "[recorded]") {
  TempDir tmp;
  const std::string dir = write_frames(tmp, 4, 100'000);
  SourceOptions o;
  o.realtime = true;
  auto src = open_ok(dir, o);
  CHECK(src->paced());
  const auto t0 = std::chrono::steady_clock::now();
  REQUIRE(src->next(1s).ok());
  auto early = src->next(20ms);
  CHECK(early.status().code() == Status::Code::kTimeout);
  for (int i = 1; i < 4; ++i) {
    auto f = src->next(1s);
    REQUIRE(f.ok());
    CHECK((*f)->index == i);
  }
  const auto took = std::chrono::steady_clock::now() - t0;
  CHECK(took >= 295ms);
  CHECK(took < 600ms);
}

TEST_CASE("Looping a recording keeps time and index increasing", "[recorded]") {
  TempDir tmp;
  const std::string dir = write_frames(tmp, 3, 100'000);
  SourceOptions o = fast();
  o.loop = true;
  auto src = open_ok(dir, o);
  std::int64_t last_t = 0;
  for (int i = 0; i < 7; ++i) {
    auto f = src->next(1s);
    REQUIRE(f.ok());
    CHECK((*f)->index == i);
    CHECK((*f)->time_us > last_t);
    if (i > 0) CHECK((*f)->time_us - last_t == 100'000);
    last_t = (*f)->time_us;
  }
}

TEST_CASE("Bad recordings: a clear Status naming the file", "[recorded]") {
  TempDir tmp;
  const std::string dir = write_frames(tmp, 3);
  SECTION("missing index") {
    fs::remove(dir + "/index.csv");
    auto s = open_recorded_source(dir, fast());
    CHECK(s.status().code() == Status::Code::kNotFound);
    CHECK_THAT(s.status().message(), Catch::Contains("index.csv"));
  }
  SECTION("missing camera.json") {
    fs::remove(dir + "/camera.json");
    auto s = open_recorded_source(dir, fast());
    CHECK(s.status().code() == Status::Code::kNotFound);
    CHECK_THAT(s.status().message(), Catch::Contains("camera.json"));
  }
  SECTION("no such folder") {
    CHECK(open_recorded_source(tmp.file("nope"), fast()).status().code() ==
          Status::Code::kNotFound);
  }
  SECTION("newer version") {
    std::string j = slurp(dir + "/camera.json");
    j.replace(j.find("\"version\": 1"), 12, "\"version\": 9");
    std::ofstream(dir + "/camera.json") << j;
    CHECK(open_recorded_source(dir, fast()).status().code() == Status::Code::kNotSupported);
  }
  SECTION("malformed index line") {
    std::ofstream(dir + "/index.csv", std::ios::app)
        << "3,notatime,color/x.png,depth/x.png,0,0,1,0,0\n";
    auto s = open_recorded_source(dir, fast());
    CHECK(s.status().code() == Status::Code::kCorruption);
    CHECK_THAT(s.status().message(), Catch::Contains("index.csv line 5"));
  }
  SECTION("wrong header") {
    std::string idx = slurp(dir + "/index.csv");
    idx.replace(0, 5, "frame");
    std::ofstream(dir + "/index.csv") << idx;
    auto s = open_recorded_source(dir, fast());
    CHECK(s.status().code() == Status::Code::kCorruption);
    CHECK_THAT(s.status().message(), Catch::Contains("header"));
  }

  // Frame files: that frame is kCorruption naming the file, and the stream goes on.
  auto expect_bad_middle = [&](const std::string& file, const std::string& what) {
    auto src = open_ok(dir);
    REQUIRE(src->next(1s).ok());
    auto bad = src->next(1s);
    REQUIRE_FALSE(bad.ok());
    CHECK(bad.status().code() == Status::Code::kCorruption);
    CHECK_THAT(bad.status().message(), Catch::Contains(file));
    CHECK_THAT(bad.status().message(), Catch::Contains(what));
    auto after = src->next(1s);
    REQUIRE(after.ok());
    CHECK((*after)->index == 2);
    CHECK(src->next(1s).status().code() == Status::Code::kNotFound);
  };
  SECTION("missing colour file") {
    fs::remove(dir + "/color/000001.png");
    expect_bad_middle("color/000001.png", "missing");
  }
  SECTION("corrupt depth file") {
    std::ofstream(dir + "/depth/000001.png", std::ios::binary) << "\x89PNG garbage";
    expect_bad_middle("depth/000001.png", "does not decode");
  }
  SECTION("8-bit depth") {
    cv::imwrite(dir + "/depth/000001.png", cv::Mat(480, 640, CV_8UC1, cv::Scalar(7)));
    expect_bad_middle("depth/000001.png", "8-bit samples and 1 channel");
  }
  SECTION("320x240 colour") {
    cv::imwrite(dir + "/color/000001.png", cv::Mat(240, 320, CV_8UC3, cv::Scalar(1, 2, 3)));
    expect_bad_middle("color/000001.png", "320x240");
  }
}

#if HRI_WITH_FREENECT

// Runs the built hri with `args`; returns its exit status, its stdout in *out.
int run_hri(const std::vector<std::string>& args, std::string* out, int sigint_after_ms = -1) {
  int pipefd[2];
  REQUIRE(pipe(pipefd) == 0);
  const pid_t pid = fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    dup2(pipefd[1], 1);
    close(pipefd[0]);
    std::vector<char*> argv;
    std::string bin = HRI_BINARY;
    argv.push_back(bin.data());
    std::vector<std::string> a = args;
    for (auto& s : a) argv.push_back(s.data());
    argv.push_back(nullptr);
    execv(bin.c_str(), argv.data());
    _exit(127);
  }
  close(pipefd[1]);
  if (sigint_after_ms >= 0) {
    std::this_thread::sleep_for(std::chrono::milliseconds(sigint_after_ms));
    kill(pid, SIGINT);
  }
  char buf[4096];
  ssize_t k;
  while ((k = read(pipefd[0], buf, sizeof buf)) > 0) out->append(buf, static_cast<size_t>(k));
  close(pipefd[0]);
  int st = 0;
  waitpid(pid, &st, 0);
  return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
}

std::vector<test::DumpFrame> stripes(int n, double dt) {
  std::vector<test::DumpFrame> fs;
  for (int i = 0; i < n; ++i)
    fs.push_back({100.0 + i * dt, test::stripe_disparity(500 + 10 * i), test::pattern_rgb(10 * i)});
  return fs;
}

TEST_CASE("A fakenect replay recorded with RecordingWriter replays byte-identical",
          "[recorded][fakenect]") {
  TempDir tmp;
  test::write_dump(tmp.file("dump"), stripes(3, 0.03));
  SourceOptions o;
  o.helper_binary = HRI_BINARY;
  auto live = open_fakenect_source(tmp.file("dump"), o);
  REQUIRE(live.ok());
  std::vector<FramePtr> frames;
  for (;;) {
    auto f = (*live)->next(5s);
    if (!f.ok()) {
      CHECK(f.status().code() == Status::Code::kNotFound);
      break;
    }
    frames.push_back(*f);
  }
  REQUIRE(frames.size() == 3);
  {
    auto w = RecordingWriter::open(tmp.file("rec"), "fakenect");
    REQUIRE(w.ok());
    for (auto& f : frames) REQUIRE((*w)->add(*f).ok());
    REQUIRE((*w)->close().ok());
  }
  auto src = open_ok(tmp.file("rec"));
  for (auto& want : frames) {
    auto f = src->next(1s);
    REQUIRE(f.ok());
    require_same(**f, *want);
  }
}

TEST_CASE("hri record copies a fakenect dump into a recording", "[recorded][fakenect]") {
  TempDir tmp;
  test::write_dump(tmp.file("dump"), stripes(3, 0.03));
  std::string out;
  const int rc = run_hri(
      {"record", "--source", "fakenect:" + tmp.file("dump"), "--out", tmp.file("rec")}, &out);
  CHECK(rc == 0);
  CHECK_THAT(out, Catch::Contains("recorded 3 frames"));
  auto src = open_ok(tmp.file("rec"));
  for (int i = 0; i < 3; ++i) {
    auto f = src->next(1s);
    REQUIRE(f.ok());
    CHECK((*f)->bgr[0] == 10 * i);
  }
  CHECK(src->next(1s).status().code() == Status::Code::kNotFound);
}

TEST_CASE("hri record stops cleanly on SIGINT with a valid recording", "[recorded][fakenect]") {
  TempDir tmp;
  test::write_dump(tmp.file("dump"), stripes(30, 0.1));
  std::string out;
  const int rc = run_hri(
      {"record", "--source", "fakenect:" + tmp.file("dump"), "--out", tmp.file("rec")}, &out, 1200);
  CHECK(rc == 0);
  CHECK_THAT(out, Catch::Contains("stopped by SIGINT"));
  auto src = open_recorded_source(tmp.file("rec"), fast());
  REQUIRE(src.ok());
  const std::size_t n = dynamic_cast<RecordedSource&>(**src).size();
  CHECK(n >= 3);
  CHECK(n < 30);
}

TEST_CASE("hri record --frames stops after N frames", "[recorded][fakenect]") {
  TempDir tmp;
  test::write_dump(tmp.file("dump"), stripes(6, 0.03));
  std::string out;
  const int rc = run_hri({"record", "--source", "fakenect:" + tmp.file("dump"), "--out",
                          tmp.file("rec"), "--frames", "2"},
                         &out);
  CHECK(rc == 0);
  CHECK_THAT(out, Catch::Contains("recorded 2 frames"));
  std::string bad;
  CHECK(run_hri({"record", "--source", "fakenect:" + tmp.file("dump")}, &bad) == 2);
}

#endif

}  // namespace
}  // namespace hri
