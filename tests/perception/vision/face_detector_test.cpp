// Face detection on real NTU Kinect frames: found on the person, gated by depth, bad input.
#include "perception/vision/face_detector.h"

#include <catch2/catch.hpp>
#include <filesystem>
#include <opencv2/imgproc.hpp>

#include "perception/vision/ntu_dataset.h"
#include "perception/vision/vision_eval.h"
#include "tests/perception/vision/vision_test_util.h"

using namespace hri;

namespace {

const std::string kNtu = HRI_SOURCE_DIR "/../shared/data/ntu-kinect-hand-gestures";

std::optional<Frame> ntu_frame(const std::string& subject, int gesture, int variation) {
  NtuCase c;
  c.image_path = kNtu + "/Image/" + subject + "/G" + std::to_string(gesture) + "/" +
                 std::to_string(variation) + ".jpg";
  c.depth_path = kNtu + "/Depth/" + subject + "/G" + std::to_string(gesture) + "/" +
                 std::to_string(variation) + ".txt.gz";
  auto f = load_ntu_frame(c);
  REQUIRE(f.ok());
  return std::move(f.value());
}

bool have_ntu() {
  if (std::filesystem::exists(kNtu + "/Image")) return true;
  WARN("skipped: " << kNtu << " is absent (../shared/data not installed)");
  return false;
}

}  // namespace

TEST_CASE("Refined detector finds exactly the person's face on real NTU frames") {
  if (!have_ntu()) return;
  auto d = FaceDetector::create();
  REQUIRE(d.ok());
  const std::tuple<const char*, int, int> cases[] = {
      {"P1", 1, 1}, {"P1", 4, 2}, {"P2", 3, 5}, {"P3", 2, 1}, {"P4", 7, 1}};
  for (const auto& [s, g, v] : cases) {
    INFO(s << "/G" << g << "/" << v);
    auto f = ntu_frame(s, g, v);
    auto faces = (*d)->detect(*f);
    REQUIRE(faces.ok());
    REQUIRE(faces->size() == 1);
    const FaceCandidate& face = faces->front();
    const PersonRegion person = person_region(*f);
    CHECK(face_on_person(person, *f, face.box.x + face.box.w / 2, face.box.y + face.box.h / 2));
    CHECK(face.depth_m > 1.0);
    CHECK(face.depth_m < 1.6);
    CHECK(face.skin_fraction >= 0.2);
    CHECK(face.camera_position.z == Approx(face.depth_m));
  }
}

TEST_CASE("Depth gate rejects a real face moved out of [1, 4] m, which the raw cascade keeps") {
  if (!have_ntu()) return;
  auto refined = FaceDetector::create();
  REQUIRE(refined.ok());
  FaceDetectorOptions raw_options;
  raw_options.refine = false;
  auto raw = FaceDetector::create(raw_options);
  REQUIRE(raw.ok());
  auto f = ntu_frame("P1", 1, 1);
  REQUIRE((*refined)->detect(*f)->size() == 1);
  for (std::uint16_t mm : {std::uint16_t{6000}, std::uint16_t{500}, std::uint16_t{0}}) {
    INFO("depth everywhere " << mm << " mm");
    Frame moved = *f;
    for (auto& d : moved.depth_mm) d = mm;
    auto faces = (*refined)->detect(moved);
    REQUIRE(faces.ok());
    CHECK(faces->empty());
    auto all = (*refined)->detect_all(moved);
    REQUIRE(all.ok());
    for (const auto& c : all->candidates) CHECK(c.rejected_by == "depth");
    // The cascade itself still sees the face: the gate is what removed it.
    auto r = (*raw)->detect(moved);
    REQUIRE(r.ok());
    CHECK(r->size() >= 1);
  }
  // Keeping faces without depth is an option; the face then has depth 0.
  FaceDetectorOptions keep;
  keep.reject_missing_depth = false;
  auto lenient = FaceDetector::create(keep);
  REQUIRE(lenient.ok());
  Frame no_depth = *f;
  for (auto& d : no_depth.depth_mm) d = 0;
  auto faces = (*lenient)->detect(no_depth);
  REQUIRE(faces.ok());
  REQUIRE(faces->size() >= 1);
  CHECK(faces->front().depth_m == 0);
}

TEST_CASE("Face detector refuses frames whose buffers do not match their size") {
  auto d = FaceDetector::create();
  REQUIRE(d.ok());
  Frame f = blank_frame(CameraModel{});
  f.bgr.resize(100);
  auto r = (*d)->detect(f);
  REQUIRE_FALSE(r.ok());
  CHECK(r.status().code() == Status::Code::kInvalidArgument);
  Frame g = blank_frame(CameraModel{});
  g.depth_mm.resize(7);
  CHECK((*d)->detect(g).status().code() == Status::Code::kInvalidArgument);
  // A black frame is valid and has no face.
  auto none = (*d)->detect(blank_frame(CameraModel{}));
  REQUIRE(none.ok());
  CHECK(none->empty());
}

TEST_CASE("Missing cascade file is NotFound naming the file") {
  FaceDetectorOptions o;
  o.cascades = {"haarcascades/no_such_cascade.xml"};
  auto d = FaceDetector::create(o);
  REQUIRE_FALSE(d.ok());
  CHECK(d.status().code() == Status::Code::kNotFound);
  CHECK(d.status().message().find("no_such_cascade.xml") != std::string::npos);
}

TEST_CASE("NTU depth reader names the file and line of a malformed depth map") {
  auto missing = read_ntu_depth("/nonexistent/depth.txt.gz");
  CHECK(missing.status().code() == Status::Code::kNotFound);
  const std::string p = std::filesystem::temp_directory_path() / "hri_bad_depth.txt";
  {
    std::FILE* f = std::fopen(p.c_str(), "w");
    std::fputs("1,2,3\n4,5\n", f);
    std::fclose(f);
  }
  auto bad = read_ntu_depth(p, 3, 2);
  REQUIRE_FALSE(bad.ok());
  CHECK(bad.status().message().find("line 2") != std::string::npos);
  {
    std::FILE* f = std::fopen(p.c_str(), "w");
    std::fputs("1,2,3\n4,5,600\n", f);
    std::fclose(f);
  }
  auto good = read_ntu_depth(p, 3, 2);
  REQUIRE(good.ok());
  CHECK(good->at(5) == 600);
  std::filesystem::remove(p);
}

namespace {

// The whole scene moved back by 1/s (s < 1): under a pinhole camera its image shrinks by s about
// the optical centre and every depth grows by 1/s. What falls outside the shrunken image is
// empty (black, no depth reading), as a wall beyond the Kinect's range would be.
Frame moved_back(const Frame& f, double s) {
  Frame g = f;
  const CameraModel& cam = f.camera;
  const cv::Mat m = (cv::Mat_<double>(2, 3) << s, 0, (1 - s) * cam.cx, 0, s, (1 - s) * cam.cy);
  cv::Mat src(f.height(), f.width(), CV_8UC3, const_cast<std::uint8_t*>(f.bgr.data()));
  cv::Mat dst(g.height(), g.width(), CV_8UC3, g.bgr.data());
  cv::warpAffine(src, dst, m, dst.size(), cv::INTER_AREA, cv::BORDER_CONSTANT, cv::Scalar());
  cv::Mat dsrc(f.height(), f.width(), CV_16U, const_cast<std::uint16_t*>(f.depth_mm.data()));
  cv::Mat ddst(g.height(), g.width(), CV_16U, g.depth_mm.data());
  cv::warpAffine(dsrc, ddst, m, ddst.size(), cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
  for (auto& d : g.depth_mm) {
    const double z = d / s;
    d = z > 0 && z < 8000 ? static_cast<std::uint16_t>(z) : 0;  // beyond the range: no reading
  }
  return g;
}

}  // namespace

TEST_CASE(
    "Real faces moved back to 2.6-3.6 m (faces 23-32 px wide) are still found, at their depth") {
  if (!have_ntu()) return;
  auto d = FaceDetector::create();
  REQUIRE(d.ok());
  for (const auto& [s, g, v, target_m] :
       {std::tuple{"P1", 1, 1, 3.0}, std::tuple{"P3", 2, 1, 2.6}, std::tuple{"P4", 7, 1, 3.0},
        std::tuple{"P1", 4, 2, 3.6}}) {
    INFO(s << "/G" << g << "/" << v << " moved to " << target_m << " m");
    const Frame near = *ntu_frame(s, g, v);
    auto at_near = (*d)->detect(near);
    REQUIRE(at_near.ok());
    REQUIRE(at_near->size() == 1);
    const double z0 = at_near->front().depth_m;
    const double scale = z0 / target_m;
    const Frame far = moved_back(near, scale);
    auto faces = (*d)->detect(far);
    REQUIRE(faces.ok());
    REQUIRE(faces->size() == 1);
    const FaceCandidate& face = faces->front();
    CHECK(face.depth_m == Approx(target_m).margin(0.25));
    CHECK(face.box.w < 45);  // a far face: found by the full-resolution pass or the depth head
    // Where the near face went under the same shrinking.
    const FaceBox& b = at_near->front().box;
    const double u = (b.x + b.w / 2 - near.camera.cx) * scale + near.camera.cx;
    const double vv = (b.y + b.h / 2 - near.camera.cy) * scale + near.camera.cy;
    CHECK(std::abs(face.box.x + face.box.w / 2 - u) < face.box.w / 2);
    CHECK(std::abs(face.box.y + face.box.h / 2 - vv) < face.box.h / 2);
    // Up to 3 m the cascades alone find it too, by the full-resolution pass around the depth
    // head (at 3.6 m, a 27 px box, they miss this one and the depth head alone finds it); the
    // half-size search alone (faces of 40 px and more) does not.
    if (target_m > 3.0) continue;
    FaceDetectorOptions cascades_only;
    cascades_only.depth_heads = false;
    auto by_cascade = FaceDetector::create(cascades_only);
    REQUIRE(by_cascade.ok());
    auto c = (*by_cascade)->detect(far);
    REQUIRE(c.ok());
    REQUIRE(c->size() == 1);
    CHECK(c->front().cascade != "depth-head");
    CHECK(c->front().box.w < 40);
    cascades_only.min_size_px = cascades_only.full_res_below_px;
    auto half_only = FaceDetector::create(cascades_only);
    REQUIRE(half_only.ok());
    CHECK((*half_only)->detect(far)->empty());
  }
}

TEST_CASE("A face covered by a raised hand is found as a depth head where the cascades miss it") {
  if (!test::have_ntu()) return;
  FaceDetectorOptions cascades_only;
  cascades_only.depth_heads = false;
  auto cascades = FaceDetector::create(cascades_only);
  auto refined = FaceDetector::create();
  REQUIRE(cascades.ok());
  REQUIRE(refined.ok());
  // Frames where a hand is held in front of the face (the hand nearer than the face).
  for (const char* rel : {"P3/G1/4", "P3/G4/2", "P4/G8/4"}) {
    INFO(rel);
    const Frame f = test::ntu(rel);
    CHECK((*cascades)->detect(f)->empty());
    auto faces = (*refined)->detect(f);
    REQUIRE(faces.ok());
    REQUIRE(faces->size() == 1);
    const FaceCandidate& face = faces->front();
    CHECK(face.cascade == "depth-head");
    CHECK(face_on_person(person_region(f), f, face.box.x + face.box.w / 2,
                         face.box.y + face.box.h / 2));
    CHECK(face.depth_m > 1.1);
    CHECK(face.depth_m < 1.5);
  }
}

TEST_CASE("A person seen from behind (hair where the face was) is not reported as a face") {
  if (!test::have_ntu()) return;
  auto d = FaceDetector::create();
  REQUIRE(d.ok());
  for (const char* rel : {"P1/G1/1", "P2/G3/5", "P3/G2/1", "P4/G7/1"}) {
    INFO(rel);
    const Frame f = test::ntu(rel);
    REQUIRE((*d)->detect(f)->size() == 1);
    const Frame back = test::back_of_head(f);
    auto all = (*d)->detect_all(back);
    REQUIRE(all.ok());
    CHECK(all->faces.empty());
    // The head is still there in depth; colour is what turns it down.
    bool head_rejected = false;
    for (const auto& c : all->candidates)
      head_rejected = head_rejected || (c.cascade == "depth-head" && c.rejected_by == "head-skin");
    CHECK(head_rejected);
  }
}

TEST_CASE("Depth heads: the person's head on real frames, none on a frame without depth") {
  if (!test::have_ntu()) return;
  for (const char* rel : {"P1/G1/1", "P2/G5/3", "P3/G1/4", "P4/G10/3"}) {
    INFO(rel);
    const Frame f = test::ntu(rel);
    const PersonRegion person = person_region(f);
    bool on_person = false;
    for (const DepthHead& h : find_depth_heads(f)) {
      if (!face_on_person(person, f, h.top_u, h.top_v + 0.13 * f.camera.fy / h.depth_m)) continue;
      on_person = true;
      CHECK(h.width_m > 0.1);
      CHECK(h.width_m < 0.3);
      CHECK(h.shoulder_m > 1.5 * h.width_m);
    }
    CHECK(on_person);
    Frame no_depth = f;
    no_depth.depth_mm.clear();
    CHECK(find_depth_heads(no_depth).empty());
  }
}
