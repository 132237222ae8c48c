// The perception pipeline's handling of its source's health: sensor.status started, stalled,
// recovered, lost (and back after reopen), error for bad frames (the stream goes on), ended, and
// stopped; events carry the source's mode and frame times. The source here injects those faults
// on a script (STYLE "Fault injection"); the face tracker and presence are the real ones.
#include "perception/pipeline.h"

#include <catch2/catch.hpp>
#include <condition_variable>
#include <mutex>
#include <thread>

#include "storage/events/sensing_events.h"

using namespace hri;
using namespace std::chrono_literals;

namespace {

class CollectingSink : public EventSink {
 public:
  Status emit(std::vector<Event> batch) override {
    std::lock_guard lock(mu_);
    for (auto& e : batch) events_.push_back(std::move(e));
    cv_.notify_all();
    return Status::Ok();
  }
  std::vector<Event> events() {
    std::lock_guard lock(mu_);
    return events_;
  }
  std::vector<std::string> states() {
    std::vector<std::string> out;
    for (const auto& e : events())
      if (e.type == kSensorStatus) out.push_back(e.payload["state"]);
    return out;
  }
  bool wait_for_state(const std::string& state, std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < deadline) {
      for (const auto& s : states())
        if (s == state) return true;
      std::unique_lock lock(mu_);
      cv_.wait_for(lock, 20ms);
    }
    return false;
  }

 private:
  std::mutex mu_;
  std::condition_variable cv_;
  std::vector<Event> events_;
};

// Steps: 'f' a frame, 't' a timeout (after sleeping the timeout), 'l' device lost (until
// reopen), 'c' a corrupt frame, 'e' the end.
class ScriptedSource : public FrameSource {
 public:
  explicit ScriptedSource(std::string script) : script_(std::move(script)) {}
  std::string name() const override { return "scripted"; }
  Mode mode() const override { return Mode::kSimulated; }
  bool paced() const override { return false; }
  Status reopen() override {
    ++reopens;
    lost_ = false;
    return Status::Ok();
  }
  Result<FramePtr> next(std::chrono::milliseconds timeout) override {
    if (lost_) return Status::Unavailable("device unplugged");
    if (pos_ >= script_.size()) return Status::NotFound("end of script");
    const char step = script_[pos_++];
    switch (step) {
      case 't':
        std::this_thread::sleep_for(timeout);
        return Status::Timeout("no frame");
      case 'l':
        lost_ = true;
        return Status::Unavailable("device unplugged");
      case 'c':
        return Status::Corruption("frame 3: bad depth size");
      case 'e':
        return Status::NotFound("end of script");
      default: {
        auto f = std::make_shared<Frame>(blank_frame(CameraModel{}));
        f->index = frames_;
        f->time_us = 1'700'000'000'000'000 + frames_ * 33'333;
        ++frames_;
        return FramePtr(f);
      }
    }
  }
  std::atomic<int> reopens{0};

 private:
  std::string script_;
  std::size_t pos_ = 0;
  std::int64_t frames_ = 0;
  bool lost_ = false;
};

}  // namespace

TEST_CASE("SourceHealthBecomesSensorStatusEventsAndTheStreamGoesOn", "[perception][pipeline]") {
  CollectingSink sink;
  PerceptionOptions o;
  o.stall_after_s = 0.25;
  o.reopen_every_s = 0.05;
  o.session = "s1";
  // frames, a 0.5 s stall, frames, a corrupt frame, frames, unplugged and back, frames, end.
  auto source = std::make_unique<ScriptedSource>(
      "fff"
      "ttttt"
      "ff"
      "c"
      "ff"
      "l"
      "fff"
      "e");
  auto* src = source.get();
  auto p = Perception::create(std::move(source), sink, o);
  REQUIRE(p.ok());
  (*p)->start();
  REQUIRE(sink.wait_for_state("ended", 10s));
  CHECK((*p)->finished());
  (*p)->stop();
  CHECK(sink.states() == std::vector<std::string>{"started", "stalled", "recovered", "error",
                                                  "lost", "recovered", "ended"});
  CHECK(src->reopens >= 1);
  const auto stats = (*p)->stats();
  CHECK(stats.frames == 10);
  CHECK(stats.bad_frames == 1);
  for (const auto& e : sink.events()) {
    CHECK(e.mode == Mode::kSimulated);
    CHECK(e.session == "s1");
    CHECK(e.source == "perception");
  }
  const auto ended = sink.events().back().payload.get<SensorStatus>();
  CHECK(ended.frames == 10);
  CHECK(ended.bad_frames == 1);
  CHECK(ended.width == 640);
}

TEST_CASE("StoppingALiveSourceSaysStopped", "[perception][pipeline]") {
  CollectingSink sink;
  auto p = Perception::create(std::make_unique<ScriptedSource>(std::string(100000, 't')), sink);
  REQUIRE(p.ok());
  (*p)->start();
  std::this_thread::sleep_for(100ms);
  (*p)->stop();
  (*p)->stop();  // idempotent
  CHECK(sink.states() == std::vector<std::string>{"started", "stopped"});
  CHECK_FALSE((*p)->finished());
}

TEST_CASE("PerceptionWithoutASourceIsAnError", "[perception][pipeline]") {
  CollectingSink sink;
  auto p = Perception::create(nullptr, sink);
  CHECK(p.status().code() == Status::Code::kInvalidArgument);
}
