// The skeleton data set readers (perception/hands/skeleton_datasets.h) on the real files.
#include <catch2/catch.hpp>
#include <filesystem>
#include <map>

#include "perception/hands/motion_eval.h"
#include "perception/hands/skeleton_datasets.h"

namespace hri {
namespace {

const std::string kMsr = HRI_SOURCE_DIR "/../shared/data/msr-action3d-skeleton";
const std::string kUt = HRI_SOURCE_DIR "/../shared/data/utkinect-action3d-joints";

TEST_CASE("MSR Action3D skeletons are read as 20-joint frames at 15 fps") {
  if (!std::filesystem::exists(kMsr + "/a01_s01_e01_skeleton3D.txt")) {
    WARN("skipped: no MSR Action3D skeletons in " << kMsr);
    return;
  }
  auto s = read_msr_skeleton(kMsr + "/a01_s01_e01_skeleton3D.txt");
  REQUIRE(s.ok());
  CHECK(s->action == 1);
  CHECK(s->subject == 1);
  CHECK(s->take == 1);
  CHECK(s->joints.size() == 54);
  CHECK(s->joints[0][0].x == Approx(-0.371736));  // first line: left shoulder
  CHECK(s->time_us[1] - s->time_us[0] == 66666);
  // The right hand rises above the head in a high arm wave.
  double top = -10;
  for (const auto& f : s->joints) top = std::max(top, f[kMsrRightHand].y);
  CHECK(top > s->joints[0][19].y);
  std::vector<std::string> skipped;
  auto all = read_msr_folder(kMsr, &skipped);
  REQUIRE(all.ok());
  CHECK(all->size() + skipped.size() == 507);
  REQUIRE(skipped.size() == 1);
  CHECK_THAT(skipped[0], Catch::Contains("a13_s09_e02"));  // the all-zero file
  CHECK(read_msr_skeleton(kMsr + "/a99_s01_e01_skeleton3D.txt").status().code() ==
        Status::Code::kNotFound);
}

TEST_CASE("UTKinect takes are read with their action labels") {
  if (!std::filesystem::exists(kUt + "/actionLabel.txt")) {
    WARN("skipped: no UTKinect joints in " << kUt);
    return;
  }
  std::vector<std::string> skipped;
  auto takes = read_utkinect_folder(kUt, &skipped);
  REQUIRE(takes.ok());
  CHECK(takes->size() == 18);
  CHECK(skipped.empty());
  const auto& t = (*takes)[0];
  CHECK(t.sequence.file == "joints_s01_e01.txt");
  CHECK(t.sequence.frame.front() == 190);
  CHECK(t.sequence.repeated_frames >= 1);  // "190" twice at the start
  REQUIRE(t.labels.size() == 10);
  CHECK(t.labels[8].action == "waveHands");
  CHECK(t.labels[8].start_frame == 1834);
  CHECK(t.labels[8].end_frame == 2064);
  int missing = 0;
  for (const auto& tk : *takes)
    for (const auto& l : tk.labels) missing += !l.present;
  CHECK(missing == 1);  // one carry is NaN NaN
}

TEST_CASE("hri eval motion on MSR reports leave-one-fit-subject-out figures beside the test's") {
  if (!std::filesystem::exists(kMsr + "/a01_s01_e01_skeleton3D.txt")) {
    WARN("skipped: no MSR Action3D skeletons in " << kMsr);
    return;
  }
  EvalArgs args;
  args.task = "motion";
  args.data = kMsr;
  auto out = eval_motion(args);
  REQUIRE(out.ok());
  std::map<std::string, double> m;
  for (const auto& [k, v] : out->metrics)
    if (k != "data") m[k] = std::stod(v);
  WARN("MSR motion: " << out->report);
  CHECK_THAT(out->report, Catch::Contains("leave one fit subject out"));
  CHECK_THAT(out->report, Catch::Contains("learnt wave_hand: 6 variants"));  // 3 actions x 2
  // Measured (seed 1): fit LOSO 0.402 / 0.128, test 0.372 / 0.181 (0.300 / 0.058 before the body
  // units and periodic waves, wave_hand 12/30 then, 23/30 now).
  CHECK(m["fit_loso_accuracy"] >= 0.35);
  CHECK(m["accuracy"] >= 0.33);
  CHECK(m["false_positives"] <= 0.25);
}

}  // namespace
}  // namespace hri
