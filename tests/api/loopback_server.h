// The in-process server of the access and safety tests: an EventLog on a temporary file, a
// ReducerHost running the given reducers, and an ApiServer on an ephemeral loopback port.
#pragma once

#include <catch2/catch.hpp>
#include <memory>
#include <utility>
#include <vector>

#include "api/api_server.h"
#include "storage/reducer_host.h"
#include "tests/test_util.h"

namespace hri::test {

class LoopbackServer {
 public:
  LoopbackServer(ApiOptions ao, std::vector<std::unique_ptr<Reducer>> reducers) {
    LogOptions lo;
    lo.path = dir_.file("log.db");
    lo.checkpoint_every = 0;
    auto opened = EventLog::open(lo, test::catalogue());
    REQUIRE(opened.ok());
    log_ = std::move(opened.value());
    host_ = std::make_unique<ReducerHost>(*log_);
    for (auto& r : reducers) host_->add(std::move(r));
    REQUIRE(host_->start().ok());
    ao.bind = "127.0.0.1";
    ao.port = 0;
    api_ = std::make_unique<ApiServer>(ao, *log_, host_.get());
    REQUIRE(api_->start().ok());
  }
  ~LoopbackServer() {
    api_.reset();
    host_->stop();
    host_.reset();
    log_.reset();
  }
  LoopbackServer(const LoopbackServer&) = delete;
  LoopbackServer& operator=(const LoopbackServer&) = delete;

  std::uint16_t port() const { return api_->port(); }
  EventLog& log() { return *log_; }
  ReducerHost& host() { return *host_; }

 private:
  TempDir dir_;
  std::unique_ptr<EventLog> log_;
  std::unique_ptr<ReducerHost> host_;
  std::unique_ptr<ApiServer> api_;
};

}  // namespace hri::test
