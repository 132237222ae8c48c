#include "fusion/event_counts.h"

#include <catch2/catch.hpp>

#include "tests/test_util.h"

using namespace hri;

TEST_CASE("EventCountsSnapshotRoundTrips", "[fusion]") {
  EventCounts a;
  std::vector<Event> out;
  for (int i = 0; i < 5; ++i) {
    Event e = test::sample(i);
    e.seq = i + 1;
    if (i == 3) e.mode = Mode::kSimulated;
    a.apply(e, &out);
  }
  CHECK(out.empty());
  EventCounts b;
  REQUIRE(b.restore(a.snapshot()).ok());
  CHECK(b.snapshot() == a.snapshot());
  CHECK(a.snapshot()["by_mode"]["simulated"] == 1);
  CHECK(b.restore(nlohmann::json::object()).code() == Status::Code::kCorruption);
}
