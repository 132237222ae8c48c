// One demo scenario played end to end (issue 12): the real `hri serve --source sim:SCENARIO` in
// real time (30 fps, perception on its threads, fusion and dialogue as reducers), the reference
// navigation client (api/nav_client.h, in this process) connected over the command stream for
// simulated commands, the scenario's script answering the robot's questions; afterwards
// `hri replay` of the log must reproduce every decision and `hri verify` must pass.
#pragma once

#include <signal.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <fstream>
#include <functional>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "api/nav_client.h"
#include "tests/integration/hri_process.h"
#include "tests/integration/http_call.h"
#include "tests/test_util.h"

namespace hri::test {

class DemoRun {
 public:
  // `scenario` is a bundled name (perception/sim/scenarios/NAME.json); `args` go to hri serve.
  // `step` is the navigation client's time per execution step.
  explicit DemoRun(const std::string& scenario, std::vector<std::string> args = {},
                   std::chrono::milliseconds step = std::chrono::milliseconds(400))
      : db_(dir_.file("hri.db")), server_(serve_args(scenario, db_, std::move(args))) {
    NavClientOptions o;
    o.url = "http://127.0.0.1:" + std::to_string(server_.port());
    o.modes = {"simulated"};
    o.step = step;
    o.after = 0;
    nav_ = std::make_unique<NavClient>(o);
    nav_->on_delivery = [this](const NavDelivery& d) {
      std::lock_guard lock(mu_);
      deliveries_.push_back(d);
    };
    nav_->on_report = [this](const NavReport& r) {
      std::lock_guard lock(mu_);
      reports_.push_back(r);
    };
    nav_thread_ = std::thread([this] { (void)nav_->run(); });
  }
  ~DemoRun() {
    if (nav_) nav_->stop();
    if (nav_thread_.joinable()) nav_thread_.join();
  }

  const HriServer& server() const { return server_; }
  const std::string& db() const { return db_; }

  // Every event of `type` in the log so far (payloads decrypted: access control is off).
  nlohmann::json events(const std::string& type) const {
    nlohmann::json all = nlohmann::json::array();
    std::int64_t after = 0;
    for (;;) {
      auto page = call(server_, "GET",
                       "/api/v1/events?limit=1000&type=" + type + "&after=" + std::to_string(after),
                       nullptr, 200)["events"];
      for (auto& e : page) all.push_back(e);
      if (page.size() < 1000) break;
      after = page.back()["seq"].get<std::int64_t>();
    }
    return all;
  }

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

  std::vector<NavDelivery> deliveries() const {
    std::lock_guard lock(mu_);
    return deliveries_;
  }
  std::vector<NavReport> reports() const {
    std::lock_guard lock(mu_);
    return reports_;
  }

  // Stops the navigation client and the server, then checks that `hri replay` reproduces every
  // decision of the log and `hri verify` accepts it. Returns the number of decisions replayed.
  int finish() {
    nav_->stop();
    nav_thread_.join();
    REQUIRE(server_.stop_with(SIGTERM) == 0);
    auto replay = run_hri({"replay", "--db", db_});
    INFO(replay.out);
    CHECK(replay.exit_code == 0);
    const std::string last = replay.last_line();
    REQUIRE(last.rfind("replay: ", 0) == 0);
    CHECK(last.find(" decisions, 0 differ") != std::string::npos);
    auto verify = run_hri({"verify", "--db", db_});
    INFO(verify.out);
    CHECK(verify.exit_code == 0);
    CHECK(verify.last_line().rfind("verified ", 0) == 0);
    return std::stoi(last.substr(8));
  }

 private:
  static std::vector<std::string> serve_args(const std::string& scenario, const std::string& db,
                                             std::vector<std::string> extra) {
    // This test's own navigation client performs the commands (so that it sees each delivery),
    // not the one serve runs for a simulated scene.
    const std::string cfg = db + ".config.json";
    std::ofstream(cfg) << R"({"sim_navigation": false})";
    std::vector<std::string> a = {"--db", db, "--source", "sim:" + scenario, "--config", cfg};
    a.insert(a.end(), extra.begin(), extra.end());
    return a;
  }

  TempDir dir_;
  std::string db_;
  HriServer server_;
  std::unique_ptr<NavClient> nav_;
  std::thread nav_thread_;
  mutable std::mutex mu_;
  std::vector<NavDelivery> deliveries_;
  std::vector<NavReport> reports_;
};

}  // namespace hri::test
