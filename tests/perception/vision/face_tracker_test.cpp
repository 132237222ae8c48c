// Face tracking over sequences made from real NTU frames: continuity, loss rules, bad input.
#include "perception/vision/face_tracker.h"

#include <catch2/catch.hpp>
#include <chrono>
#include <filesystem>
#include <opencv2/imgproc.hpp>
#include <thread>

#include "perception/vision/ntu_dataset.h"
#include "tests/perception/vision/vision_test_util.h"

using namespace hri;

namespace {

using test::have_ntu;

Frame ntu_frame(const std::string& rel) { return test::ntu(rel); }

// The frame moved dx pixels right (colour and depth), at frame index i of a 30 fps sequence.
Frame shifted(const Frame& f, int dx, int i) {
  Frame g = f;
  g.index = i;
  g.time_us = 1'700'000'000'000'000 + static_cast<std::int64_t>(i) * 33'333;
  const cv::Mat m = (cv::Mat_<double>(2, 3) << 1, 0, dx, 0, 1, 0);
  cv::Mat src(f.height(), f.width(), CV_8UC3, const_cast<std::uint8_t*>(f.bgr.data()));
  cv::Mat dst(g.height(), g.width(), CV_8UC3, g.bgr.data());
  cv::warpAffine(src, dst, m, dst.size(), cv::INTER_NEAREST, cv::BORDER_REPLICATE);
  cv::Mat dsrc(f.height(), f.width(), CV_16U, const_cast<std::uint16_t*>(f.depth_mm.data()));
  cv::Mat ddst(g.height(), g.width(), CV_16U, g.depth_mm.data());
  cv::warpAffine(dsrc, ddst, m, ddst.size(), cv::INTER_NEAREST, cv::BORDER_REPLICATE);
  return g;
}

}  // namespace

TEST_CASE("Tracker keeps one track over a face moving a few pixels per frame") {
  if (!have_ntu()) return;
  const Frame base = ntu_frame("P1/G1/1");
  auto t = FaceTracker::create();
  REQUIRE(t.ok());
  int track = 0, detections = 0;
  double first_u = 0;
  for (int i = 0; i < 40; ++i) {
    auto obs = (*t)->process(shifted(base, 3 * i, i));
    REQUIRE(obs.ok());
    INFO("frame " << i);
    REQUIRE(obs->size() == 1);
    const FaceObservation& o = obs->front();
    if (i == 0) {
      CHECK(o.detected);
      track = o.track;
      first_u = o.box.x + o.box.w / 2;
    }
    CHECK(o.track == track);
    detections += o.detected;
    // The box follows the motion (3 px per frame) to within a third of a face.
    CHECK(std::abs(o.box.x + o.box.w / 2 - (first_u + 3 * i)) < o.box.w / 3);
    CHECK(o.depth_m > 1.0);
    CHECK(o.confidence > 0.2);
    CHECK(o.camera_position.z == Approx(o.depth_m));
  }
  // Between detections (every 0.5 s) the box comes from CAMSHIFT.
  CHECK(detections < 40);
}

TEST_CASE("Tracker drops the track when the face leaves the depth range") {
  if (!have_ntu()) return;
  const Frame base = ntu_frame("P1/G1/1");
  auto t = FaceTracker::create();
  REQUIRE(t.ok());
  int track = 0;
  for (int i = 0; i < 5; ++i) {
    auto obs = (*t)->process(shifted(base, 2 * i, i));
    REQUIRE(obs.ok());
    REQUIRE(obs->size() == 1);
    track = obs->front().track;
  }
  Frame far = shifted(base, 10, 5);
  for (auto& d : far.depth_mm) d = d ? 6000 : 0;
  auto obs = (*t)->process(far);
  REQUIRE(obs.ok());
  CHECK(obs->empty());  // lost, and the detector's gate refuses the face at 6 m
  // Back in range: a new detection, hence a new number.
  obs = (*t)->process(shifted(base, 12, 6));
  REQUIRE(obs.ok());
  REQUIRE(obs->size() == 1);
  CHECK(obs->front().track != track);
  CHECK(obs->front().detected);
}

TEST_CASE("Tracker drops a track whose centre stays put too long, then re-detects") {
  if (!have_ntu()) return;
  const Frame base = ntu_frame("P1/G1/1");
  FaceTrackerOptions o;
  o.stationary_seconds = 1.0;
  auto t = FaceTracker::create(o);
  REQUIRE(t.ok());
  int first = 0;
  int last_seen_first = -1, first_other = -1;
  for (int i = 0; i < 45; ++i) {  // 1.5 s of the very same image
    auto obs = (*t)->process(shifted(base, 0, i));
    REQUIRE(obs.ok());
    REQUIRE(obs->size() == 1);
    if (i == 0) first = obs->front().track;
    if (obs->front().track == first)
      last_seen_first = i;
    else if (first_other < 0)
      first_other = i;
  }
  // Lost at 1.0 s (frame 30), re-detected on the same frame with a new number.
  CHECK(last_seen_first >= 28);
  CHECK(last_seen_first <= 31);
  CHECK(first_other == last_seen_first + 1);
}

TEST_CASE("Tracker refuses frames of the wrong size") {
  auto t = FaceTracker::create();
  REQUIRE(t.ok());
  Frame bad = blank_frame(CameraModel{});
  bad.bgr.resize(10);
  CHECK((*t)->process(bad).status().code() == Status::Code::kInvalidArgument);
  REQUIRE((*t)->process(blank_frame(CameraModel{})).ok());
  CameraModel small;
  small.width = 320;
  small.height = 240;
  auto r = (*t)->process(blank_frame(small));
  REQUIRE_FALSE(r.ok());
  CHECK(r.status().message().find("320x240") != std::string::npos);
}

TEST_CASE("Tracker creation reports a missing cascade file") {
  FaceTrackerOptions o;
  o.detector.cascades = {"/nonexistent/cascade.xml"};
  auto t = FaceTracker::create(o);
  REQUIRE_FALSE(t.ok());
  CHECK(t.status().code() == Status::Code::kNotFound);
  CHECK(t.status().message().find("/nonexistent/cascade.xml") != std::string::npos);
}

TEST_CASE("Tracker creation refuses depth rules that cannot hold, by name") {
  FaceTrackerOptions o;
  o.depth_growth = 0.9;
  auto t = FaceTracker::create(o);
  REQUIRE_FALSE(t.ok());
  CHECK(t.status().message().find("depth_growth") != std::string::npos);
  o = FaceTrackerOptions{};
  o.depth_band_m = -0.1;
  t = FaceTracker::create(o);
  REQUIRE_FALSE(t.ok());
  CHECK(t.status().message().find("depth_band_m") != std::string::npos);
  o = FaceTrackerOptions{};
  o.depth_growth = 0;  // off
  o.depth_band_m = 0;  // off
  CHECK(FaceTracker::create(o).ok());
}

TEST_CASE(
    "With no face tracked the detector runs on every frame, so a person who appears is "
    "reported on the first frame they are in view") {
  if (!have_ntu()) return;
  const Frame base = ntu_frame("P1/G1/1");
  auto t = FaceTracker::create();
  REQUIRE(t.ok());
  // 20 frames (0.67 s, longer than redetect_seconds) of an empty room: the detector every frame.
  for (int i = 0; i < 20; ++i) {
    Frame empty = blank_frame(CameraModel{});
    empty.index = i;
    empty.time_us = static_cast<std::int64_t>(i) * 33'333;
    auto obs = (*t)->process(empty);
    REQUIRE(obs.ok());
    CHECK(obs->empty());
    CHECK((*t)->last_frame_detected());
  }
  auto obs = (*t)->process(shifted(base, 0, 20));
  REQUIRE(obs.ok());
  REQUIRE(obs->size() == 1);
  CHECK(obs->front().detected);
}

TEST_CASE("After a face is lost, detection is retried on every frame until the face is back") {
  if (!have_ntu()) return;
  const Frame base = ntu_frame("P1/G1/1");
  const Frame away = test::back_of_head(base);  // the same person, seen from behind
  auto t = FaceTracker::create();
  REQUIRE(t.ok());
  int i = 0, track = 0;
  for (; i < 10; ++i) {  // tracked
    auto obs = (*t)->process(shifted(base, i, i));
    REQUIRE(obs.ok());
    REQUIRE(obs->size() == 1);
    track = obs->front().track;
  }
  // The person steps out of view (the track is lost at once: no skin, no depth) and comes back
  // seen from behind for 15 frames (0.5 s): the detector runs on every one of them and finds
  // nothing.
  for (int k = 0; k < 18; ++k, ++i) {
    INFO("frame " << k << " after the face was lost");
    Frame f = k < 3 ? blank_frame(CameraModel{}) : shifted(away, 10, i);
    f.index = i;
    f.time_us = 1'700'000'000'000'000 + static_cast<std::int64_t>(i) * 33'333;
    auto obs = (*t)->process(f);
    REQUIRE(obs.ok());
    CHECK(obs->empty());
    CHECK((*t)->last_frame_detected());
  }
  // Turned back: found on the first frame, as a new track.
  auto obs = (*t)->process(shifted(base, 10, i));
  REQUIRE(obs.ok());
  REQUIRE(obs->size() == 1);
  CHECK(obs->front().detected);
  CHECK(obs->front().track != track);
}

TEST_CASE("Detection on its own thread: the face joins a frame or so late and is then tracked") {
  if (!have_ntu()) return;
  const Frame base = ntu_frame("P1/G1/1");
  FaceTrackerOptions o;
  o.async_detection = true;
  auto t = FaceTracker::create(o);
  REQUIRE(t.ok());
  int first = -1, track = 0;
  double first_u = 0;
  for (int i = 0; i < 60; ++i) {
    auto obs = (*t)->process(shifted(base, 2 * i, i));
    REQUIRE(obs.ok());
    INFO("frame " << i);
    if (first < 0) {
      // The first frame's detection runs on the other thread: nothing is seen on it.
      if (i == 0) CHECK(obs->empty());
      if (obs->empty()) {
        std::this_thread::sleep_for(std::chrono::milliseconds(20));  // a camera's frame period
        continue;
      }
      first = i;
      track = obs->front().track;
      first_u = obs->front().box.x + obs->front().box.w / 2 - 2 * i;
    }
    REQUIRE(obs->size() == 1);
    CHECK(obs->front().track == track);
    // Started on the frame it was found in, then followed onto this one.
    CHECK(std::abs(obs->front().box.x + obs->front().box.w / 2 - (first_u + 2 * i)) <
          obs->front().box.w / 3);
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  INFO("the face joined at frame " << first);
  CHECK(first > 0);
  CHECK(first < 20);
}
