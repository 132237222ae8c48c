// The simulator's truth joints as body.skeleton events (perception/sim_skeletons.h) through the
// pipeline: the Kinect-20 joint set, attributed to the presence person, at the configured rate.
#include "perception/sim_skeletons.h"

#include <catch2/catch.hpp>
#include <mutex>
#include <thread>

#include "perception/pipeline.h"
#include "perception/sim/sim_source.h"
#include "storage/events/catalogue.h"

using namespace hri;
using json = nlohmann::json;

TEST_CASE("SimulatedSkeletonsComeAsKinect20BodiesOfThePresencePerson", "[perception][skeleton]") {
  const json scenario = {{"format", "hri-scenario/1"},
                         {"duration_s", 3},
                         {"start_time_us", 1700000000000000},
                         {"people",
                          {{{"id", "p"},
                            {"skin", "medium"},
                            {"start", {{"x", 2.3}, {"y", 0.0}, {"facing_deg", 180}}}}}},
                         {"script", json::array()}};
  auto sc = sim::parse_scenario(scenario.dump(), "test");
  REQUIRE(sc.ok());
  SourceOptions so;
  so.realtime = false;
  MemorySink sink;
  PerceptionOptions o;
  o.hands.enabled = false;
  o.attention.enabled = false;
  o.sim_skeleton_hz = 5;
  auto p =
      Perception::create(std::make_unique<sim::SimSource>(std::move(*sc), so, "sim:test"), sink, o);
  REQUIRE(p.ok());
  (*p)->start();
  for (int i = 0; i < 400 && !(*p)->finished(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  (*p)->stop();
  const auto events = sink.take();
  std::string person;
  for (const auto& e : events)
    if (e.type == "person.appeared") person = e.payload["person_id"];
  REQUIRE_FALSE(person.empty());
  std::vector<Event> bodies;
  for (const auto& e : events)
    if (e.type == "body.skeleton") bodies.push_back(e);
  // About 5 a second over the ~2.5 s the person is present.
  CHECK(bodies.size() >= 8);
  CHECK(bodies.size() <= 16);
  for (const auto& b : bodies) {
    CHECK(Catalogue::builtin().validate(b).ok());
    CHECK(b.payload["person_id"] == person);
    CHECK(b.payload["joint_set"] == "kinect20");
    CHECK(b.payload["joints"].size() == 20);
  }
  for (size_t i = 1; i < bodies.size(); ++i)
    CHECK(bodies[i].occurred_at - bodies[i - 1].occurred_at >= 200000);
  // Head above the shoulders above the hips, in room metres with z up.
  std::map<std::string, double> z;
  for (const auto& j : bodies.front().payload["joints"]) z[j["name"]] = j["position"]["z"];
  CHECK(z["Head"] > z["ShoulderCenter"]);
  CHECK(z["ShoulderCenter"] > z["HipCenter"]);
  CHECK(z["HipCenter"] > z["KneeLeft"]);
}
