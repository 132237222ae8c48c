// Face detection on real NTU Kinect frames: found on the person, gated by depth, bad input.
#include "perception/vision/face_detector.h"

#include <catch2/catch.hpp>
#include <filesystem>

#include "perception/vision/ntu_dataset.h"
#include "perception/vision/vision_eval.h"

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
