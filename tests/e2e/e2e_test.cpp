// The demo scenarios of issue 12, each played end to end through the real server in real time
// (tests/e2e/demo_run.h): the commands the navigation stack received, the robot's questions, and
// that `hri replay` reproduces every decision and `hri verify` passes. The scenarios are bundled
// (perception/sim/scenarios/demo_*.json) and described in tests/e2e/README.md.
#include <catch2/catch.hpp>
#include <chrono>
#include <string>

#include "tests/e2e/demo_run.h"

using namespace hri;
using namespace hri::test;
using json = nlohmann::json;
using namespace std::chrono_literals;

namespace {

std::string said(const std::vector<std::string>& lines) {
  std::string out;
  for (const auto& l : lines) out += "  robot: " + l + "\n";
  return out;
}

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

// The navigation client's first delivery of `type`, or none.
const NavDelivery* first_delivery(const std::vector<NavDelivery>& ds, const std::string& type) {
  for (const auto& d : ds)
    if (d.type == type) return &d;
  return nullptr;
}

}  // namespace

TEST_CASE("Demo1BringMeThatCupPointedAtAmongTwoIdenticalCups", "[e2e]") {
  DemoRun run("demo_point_cup");
  const json issued = run.wait_for(
      "command.issued", [](const json&) { return true; }, 45s);
  INFO(said(run.robot_said()));
  REQUIRE_FALSE(issued.is_null());
  const json& p = issued["payload"];
  CHECK(p["action"] == "bring");
  REQUIRE(p["targets"].size() >= 1);
  CHECK(p["targets"][0]["id"] == "cup1");
  CHECK(p["confirmed"] == true);
  CHECK(p["steps"].size() >= 2);
  // The robot confirmed with the cup's id before acting.
  bool confirmed_id = false;
  for (const auto& s : run.robot_said())
    if (contains(s, "Do you want me to bring") && contains(s, "number 1")) confirmed_id = true;
  CHECK(confirmed_id);
  // The navigation stack received the command and its steps, and performed it.
  const json done = run.wait_for(
      "command.done", [&](const json& e) { return e["payload"]["command_id"] == p["command_id"]; },
      20s);
  CHECK_FALSE(done.is_null());
  const auto ds = run.deliveries();
  const NavDelivery* d = first_delivery(ds, "command.issued");
  REQUIRE(d != nullptr);
  CHECK(d->command_id == p["command_id"]);
  CHECK(d->envelope["payload"]["steps"] == p["steps"]);
  CHECK(run.finish() >= 3);
}
