// A simulated scene played through the real server (issue 12): `hri serve --source
// sim:SCENARIO` in real time with the reference navigation client (api/nav_client.h) in this
// process taking the simulated commands, each delivery kept with its receive time. Serve's own
// navigation client is switched off (`sim_navigation: false`) so that every delivery is seen here.
// No test framework: the end-to-end tests (tests/e2e/demo_run.h) and bench_loop share it.
#pragma once

#include <signal.h>

#include <chrono>
#include <fstream>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "api/nav_client.h"
#include "tests/integration/hri_process.h"
#include "tests/support/api_client.h"
#include "tests/test_util.h"

namespace hri::test {

class SimSession {
 public:
  // `scenario`: a bundled name or a path; `step`: the navigation client's time per execution
  // step; `loop`: the scene starts again at its end (config source_loop); `config`: more options
  // for serve's config file (config_path(), which replay reads too).
  SimSession(const std::string& scenario, std::chrono::milliseconds step, bool loop = false,
             const nlohmann::json& config = nlohmann::json::object())
      : db_(dir_.file("hri.db")), server_(serve_args(scenario, db_, loop, config)) {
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
    nav_thread_ = std::thread([this] { (void)nav_->run(); });
  }
  ~SimSession() {
    stop_navigation();
    if (server_.pid() > 0) server_.stop_with(SIGTERM);
  }
  SimSession(const SimSession&) = delete;
  SimSession& operator=(const SimSession&) = delete;

  HriServer& server() { return server_; }
  std::uint16_t port() const { return server_.port(); }
  const std::string& db() const { return db_; }
  // The config file serve was started with.
  std::string config_path() const { return db_ + ".config.json"; }

  // Every event of `type` in the log so far (payloads decrypted: access control is off). Throws
  // std::runtime_error when the server does not answer 200.
  nlohmann::json events(const std::string& type) const {
    nlohmann::json all = nlohmann::json::array();
    std::int64_t after = 0;
    for (;;) {
      const std::string target =
          "/api/v1/events?limit=1000&type=" + type + "&after=" + std::to_string(after);
      auto r = http_request("127.0.0.1", port(), "GET", target);
      if (r.status != 200)
        throw std::runtime_error("GET " + target + " -> " + std::to_string(r.status) + " " +
                                 r.body);
      const nlohmann::json page = nlohmann::json::parse(r.body)["events"];
      for (const auto& e : page) all.push_back(e);
      if (page.size() < 1000) break;
      after = page.back()["seq"].get<std::int64_t>();
    }
    return all;
  }

  std::vector<NavDelivery> deliveries() const {
    std::lock_guard lock(mu_);
    return deliveries_;
  }

  void stop_navigation() {
    if (!nav_thread_.joinable()) return;
    nav_->stop();
    nav_thread_.join();
  }

 private:
  static std::vector<std::string> serve_args(const std::string& scenario, const std::string& db,
                                             bool loop, const nlohmann::json& config) {
    const std::string cfg = db + ".config.json";
    nlohmann::json c = config;
    c["sim_navigation"] = false;
    if (loop) c["source_loop"] = true;
    std::ofstream(cfg) << c.dump();
    return {"--db", db, "--source", "sim:" + scenario, "--config", cfg};
  }

  TempDir dir_;
  std::string db_;
  HriServer server_;
  std::unique_ptr<NavClient> nav_;
  std::thread nav_thread_;
  mutable std::mutex mu_;
  std::vector<NavDelivery> deliveries_;
};

}  // namespace hri::test
