// One demo scenario played end to end (issue 12) on a SimSession (tests/integration/
// sim_session.h: the real `hri serve --source sim:SCENARIO` in real time, the reference
// navigation client in this process, the scenario's script answering the robot's questions),
// with the waits and checks the demo tests share; finish() requires that `hri replay` of the log
// reproduces every decision and `hri verify` passes.
#pragma once

#include <catch2/catch.hpp>
#include <chrono>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "tests/integration/sim_session.h"

namespace hri::test {

class DemoRun {
 public:
  // `scenario` is a bundled name (perception/sim/scenarios/NAME.json); `step` is the navigation
  // client's time per execution step; `config`: more serve options (emotion_model, ...).
  explicit DemoRun(const std::string& scenario,
                   std::chrono::milliseconds step = std::chrono::milliseconds(400),
                   const nlohmann::json& config = nlohmann::json::object())
      : session_(scenario, step, false, config) {}

  // Every event of `type` in the log so far.
  nlohmann::json events(const std::string& type) const { return session_.events(type); }

  // The first event of `type` for which `match` holds, waiting up to `timeout`; null if none.
  nlohmann::json wait_for(const std::string& type,
                          const std::function<bool(const nlohmann::json&)>& match,
                          std::chrono::seconds timeout) const {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      for (const auto& e : events(type))
        if (match(e)) return e;
      if (std::chrono::steady_clock::now() > deadline) return nullptr;
      std::this_thread::sleep_for(std::chrono::milliseconds(250));
    }
  }

  // The first event of `type`, waiting up to `timeout`; null if none.
  nlohmann::json first(const std::string& type, std::chrono::seconds timeout) const {
    return wait_for(
        type, [](const nlohmann::json&) { return true; }, timeout);
  }

  // The command.done of the command `issued` (a command.issued event), waiting up to `timeout`.
  nlohmann::json done_of(const nlohmann::json& issued, std::chrono::seconds timeout) const {
    const nlohmann::json id = issued["payload"]["command_id"];
    return wait_for(
        "command.done", [&](const nlohmann::json& e) { return e["payload"]["command_id"] == id; },
        timeout);
  }

  // What the robot said, in order (robot.say texts).
  std::vector<std::string> robot_said() const {
    std::vector<std::string> out;
    for (const auto& e : events("robot.say")) out.push_back(e["payload"].value("text", ""));
    return out;
  }

  std::vector<NavDelivery> deliveries() const { return session_.deliveries(); }

  // The server's port (for the API routes the helpers above do not cover).
  std::uint16_t port() const { return session_.port(); }

  // Stops the navigation client and the server, then checks that `hri replay` (with serve's
  // config: the reducers' options, e.g. emotion_alert_s, decide) reproduces every decision of the
  // log and `hri verify` accepts it. Returns the number of decisions replayed.
  int finish() {
    session_.stop_navigation();
    REQUIRE(session_.server().stop_with(SIGTERM) == 0);
    auto replay = run_hri({"replay", "--db", session_.db(), "--config", session_.config_path()});
    INFO(replay.out);
    CHECK(replay.exit_code == 0);
    const std::string last = replay.last_line();
    REQUIRE(last.rfind("replay: ", 0) == 0);
    CHECK(last.find(" decisions, 0 differ") != std::string::npos);
    auto verify = run_hri({"verify", "--db", session_.db()});
    INFO(verify.out);
    CHECK(verify.exit_code == 0);
    CHECK(verify.last_line().rfind("verified ", 0) == 0);
    return std::stoi(last.substr(8));
  }

 private:
  SimSession session_;
};

}  // namespace hri::test
