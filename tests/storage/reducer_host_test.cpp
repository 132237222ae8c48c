#include "storage/reducer_host.h"

#include <catch2/catch.hpp>
#include <thread>

#include "fusion/event_counts.h"
#include "storage/events/foundation_events.h"
#include "tests/test_util.h"

using namespace hri;
using hri::test::TempDir;

namespace {

// Sums test.sample n values; every 10th sample derives a test.decision with the running count.
// It waits for event time: after a sample with n % 7 == 0 it wants to be woken 50 ms later (event
// time) and records the tick it got, as a reducer with a timeout does.
class Summer final : public Reducer {
 public:
  std::string_view name() const override { return "summer"; }
  void apply(const Event& e, std::vector<Event>* out) override {
    if (e.type == kClockTick) {
      if (wake_ && e.occurred_at >= *wake_) {
        ticks_.push_back(e.occurred_at);
        wake_.reset();
      }
      return;
    }
    if (e.type != "test.sample") return;
    sum_ += e.payload["n"].get<std::int64_t>();
    ++count_;
    if (count_ % 10 == 0) {
      Event d;
      d.type = "test.decision";
      d.payload = {{"count", count_}, {"at", e.occurred_at}};
      out->push_back(d);
    }
    if (e.payload["n"].get<std::int64_t>() % 7 == 0) wake_ = e.occurred_at + 50'000;
  }
  nlohmann::json snapshot() const override {
    return {{"sum", sum_},
            {"count", count_},
            {"ticks", ticks_},
            {"wake", wake_ ? nlohmann::json(*wake_) : nlohmann::json()}};
  }
  Status restore(const nlohmann::json& s) override {
    sum_ = s["sum"];
    count_ = s["count"];
    ticks_ = s["ticks"].get<std::vector<Micros>>();
    if (s["wake"].is_null())
      wake_.reset();
    else
      wake_ = s["wake"].get<Micros>();
    return Status::Ok();
  }
  std::optional<Micros> wake_at() const override { return wake_; }

 private:
  std::int64_t sum_ = 0, count_ = 0;
  std::vector<Micros> ticks_;
  std::optional<Micros> wake_;
};

std::unique_ptr<EventLog> open_log(const std::string& path) {
  LogOptions o;
  o.path = path;
  o.checkpoint_every = 0;
  auto r = EventLog::open(o, test::catalogue());
  REQUIRE(r.ok());
  return std::move(r.value());
}

void append_samples(EventLog& log, int from, int n) {
  std::vector<Event> b;
  for (int i = from; i < from + n; ++i) b.push_back(test::sample(i, 1'000'000 + i * 1000));
  REQUIRE(log.append(b).ok());
}

}  // namespace

TEST_CASE("HostAppliesReducersAndAppendsDerivedEventsWithProvenance", "[reducer_host]") {
  TempDir dir;
  auto log = open_log(dir.file("log.db"));
  append_samples(*log, 1, 25);
  ReducerHostOptions ho;
  ho.emit_ticks = false;
  ReducerHost host(*log, ho);
  host.add(std::make_unique<Summer>());
  host.add(std::make_unique<EventCounts>());
  REQUIRE(host.start().ok());
  REQUIRE(host.wait_applied(25, std::chrono::seconds(10)));
  // The two derived decisions are appended after the inputs and applied too.
  REQUIRE(host.wait_applied(27, std::chrono::seconds(10)));
  host.stop();
  auto s = host.snapshot("summer");
  REQUIRE(s.ok());
  CHECK((*s)["state"]["sum"] == 25 * 26 / 2);
  Query q;
  q.types = {"test.decision"};
  auto d = log->read(q);
  REQUIRE(d.ok());
  REQUIRE(d->size() == 2);
  CHECK((*d)[0].caused_by == std::vector<std::int64_t>{10});
  CHECK((*d)[1].caused_by == std::vector<std::int64_t>{20});
  CHECK((*d)[0].source == "reducer:summer");
  CHECK((*d)[0].occurred_at == 1'000'000 + 10 * 1000);
  auto counts = host.snapshot("event_counts");
  REQUIRE(counts.ok());
  CHECK((*counts)["state"]["by_type"]["test.sample"] == 25);
  CHECK((*counts)["state"]["by_type"]["test.decision"] == 2);
  CHECK(host.snapshot("nope").status().code() == Status::Code::kNotFound);
}

TEST_CASE("ResumingFromACheckpointEqualsFullReplay", "[reducer_host]") {
  TempDir dir;
  std::string path = dir.file("log.db");
  nlohmann::json resumed;
  {
    auto log = open_log(path);
    append_samples(*log, 1, 40);
    {
      ReducerHostOptions ho;
      ho.emit_ticks = false;
      ho.checkpoint_every = 7;
      ReducerHost host(*log, ho);
      host.add(std::make_unique<Summer>());
      REQUIRE(host.run_until(23).ok());
      host.stop();  // not started: run_until saved checkpoints along the way
    }
    auto cp = log->load_reducer_checkpoint("summer");
    REQUIRE(cp.ok());
    REQUIRE(cp->has_value());
    CHECK((*cp)->last_seq > 0);
    CHECK((*cp)->last_seq <= 23);
    append_samples(*log, 41, 30);
  }
  auto log = open_log(path);
  {
    ReducerHostOptions ho;
    ho.emit_ticks = false;
    ReducerHost host(*log, ho);
    host.add(std::make_unique<Summer>());
    REQUIRE(host.start().ok());
    REQUIRE(host.wait_applied(log->last_seq(), std::chrono::seconds(10)));
    host.stop();
    resumed = (*host.snapshot("summer"))["state"];
  }
  // Re-deriving after the resume did not duplicate decisions (deterministic ids).
  Query q;
  q.types = {"test.decision"};
  CHECK(log->read(q)->size() == 7);

  ReducerHostOptions full;
  full.resume = false;
  full.append_derived = false;
  full.emit_ticks = false;
  ReducerHost replay(*log, full);
  replay.add(std::make_unique<Summer>());
  REQUIRE(replay.run_until(log->last_seq()).ok());
  CHECK((*replay.snapshot("summer"))["state"] == resumed);
  CHECK(resumed["sum"] == 70 * 71 / 2);
  // The replay derived the same decisions the live host appended.
  auto collected = replay.take_collected();
  auto stored = log->read(q);
  REQUIRE(collected.size() == stored->size());
  for (size_t i = 0; i < collected.size(); ++i) {
    CHECK(collected[i].id == (*stored)[i].id);
    CHECK(collected[i].payload == (*stored)[i].payload);
    CHECK(collected[i].caused_by == (*stored)[i].caused_by);
  }
}

TEST_CASE("WaitingReducerGetsAClockTickInEventTimeAndReplaySeesTheSame", "[reducer_host][clock]") {
  TempDir dir;
  auto log = open_log(dir.file("log.db"));
  ReducerHostOptions ho;
  ho.idle_poll = std::chrono::milliseconds(5);
  ReducerHost host(*log, ho);
  host.add(std::make_unique<Summer>());
  REQUIRE(host.start().ok());
  // A sample at "now" with n = 7: the reducer waits until now + 50 ms in event time.
  Micros t0 = now_micros();
  Event e = test::sample(7, t0);
  REQUIRE(log->append({e}).ok());
  Query q;
  q.types = {"clock.tick"};
  std::vector<Event> ticks;
  for (int i = 0; i < 400 && ticks.empty(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    ticks = *log->read(q);
  }
  REQUIRE(ticks.size() == 1);
  CHECK(ticks[0].occurred_at == t0 + 50'000);
  CHECK(ticks[0].payload["waiting"] == nlohmann::json::array({"summer"}));
  REQUIRE(host.wait_applied(ticks[0].seq, std::chrono::seconds(5)));
  host.stop();
  auto live = (*host.snapshot("summer"))["state"];
  CHECK(live["ticks"] == nlohmann::json::array({t0 + 50'000}));

  ReducerHostOptions ro;
  ro.resume = false;
  ro.append_derived = false;
  ro.emit_ticks = false;
  ReducerHost replay(*log, ro);
  replay.add(std::make_unique<Summer>());
  REQUIRE(replay.run_until().ok());
  CHECK((*replay.snapshot("summer"))["state"] == live);
}
