// The simulated presence protocol (`hri eval presence`) run for real on the bundled scenarios:
// the face tracker and presence against the simulator's ground truth. Bounds: seeds 1-3 gave
// tracked 0.997-0.998 and every appearance and leaving on time; the test runs seed 4.
#include "perception/presence_eval.h"

#include <catch2/catch.hpp>
#include <map>

using namespace hri;

namespace {

std::map<std::string, std::string> metrics_of(const EvalOutcome& o) {
  std::map<std::string, std::string> m;
  for (const auto& [k, v] : o.metrics) m[k] = v;
  return m;
}

std::pair<int, int> ratio(const std::string& s) {
  const auto slash = s.find('/');
  return {std::stoi(s.substr(0, slash)), std::stoi(s.substr(slash + 1))};
}

}  // namespace

TEST_CASE("SimulatedPeopleAreTrackedAndTheirComingAndGoingIsOnTime", "[perception][presence]") {
  EvalArgs a;
  a.task = "presence";
  a.seed = 4;
  auto r = eval_presence(a);
  REQUIRE(r.ok());
  INFO(r->report);
  auto m = metrics_of(*r);
  CHECK(std::stod(m["tracked_20px"]) >= 0.97);
  const auto [appeared_ok, appeared] = ratio(m["appeared_ok"]);
  // One per arrival in the 15 bundled scenarios (4 are hands_*). demo_new_person adds two: with
  // no robot to answer, its scripted waits time out and only Anna and Bob come within its 120 s.
  CHECK(appeared == 17);
  CHECK(appeared_ok == appeared);
  // Leaving: one each in demo, presence, two_people (two) and demo_new_person (Anna; Bob, whose
  // stay there holds up a fist for 3 s, is still leaving when its 120 s end).
  const auto [left_ok, left] = ratio(m["left_ok"]);
  CHECK(left == 5);
  CHECK(left_ok == left);
  const auto [redetected, episodes] = ratio(m["redetected"]);
  CHECK(episodes >= 1);
  CHECK(redetected == episodes);
  CHECK(m["extra_people"] == "0");
  CHECK(m["missed_people"] == "0");
}

TEST_CASE("PresenceEvalRefusesAFolderWithoutScenarios", "[perception][presence]") {
  EvalArgs a;
  a.task = "presence";
  a.data = std::string(HRI_SOURCE_DIR) + "/migrations";
  auto r = eval_presence(a);
  CHECK(r.status().code() == Status::Code::kNotFound);
}
