#include "fusion/emotion.h"

#include <catch2/catch.hpp>

#include "storage/events/emotion_events.h"

using namespace hri;

namespace {

Event estimate(double t_s, const std::string& label, const std::string& person = "p1") {
  EmotionEstimate est;
  est.person_id = person;
  est.label = label;
  est.scores = {{label, 1.0}};
  est.frames = 5;
  Event e;
  e.type = kEmotionEstimate;
  e.occurred_at = static_cast<Micros>(t_s * 1e6);
  e.payload = est;
  return e;
}

// Alerts after 10 s of negative estimates; 3 s of silence ends a run.
EmotionAlertConfig ten_seconds() {
  EmotionAlertConfig cfg;
  cfg.threshold_s = 10;
  cfg.max_gap_s = 3;
  return cfg;
}

}  // namespace

TEST_CASE("a persisting negative state raises one alert", "[emotion][fusion]") {
  EmotionHistory h(ten_seconds());
  std::vector<Event> out;
  h.apply(estimate(0, "neutral"), &out);
  for (int t = 1; t <= 10; ++t) h.apply(estimate(t, t % 2 ? "sad" : "angry"), &out);
  CHECK(out.empty());  // 9 s of negative so far (the run began at 1 s)
  h.apply(estimate(11, "sad"), &out);
  REQUIRE(out.size() == 1);
  CHECK(out[0].type == kAlertRaised);
  const auto a = out[0].payload.get<AlertRaised>();
  CHECK(a.person_id == "p1");
  CHECK(a.label == "sad");
  CHECK(a.since == 1000000);
  CHECK(a.duration_s == Approx(10));
  out.clear();
  for (int t = 12; t < 30; ++t) h.apply(estimate(t, "sad"), &out);
  CHECK(out.empty());  // one alert per run
  CHECK(h.person("person:p1")["history"].size() == 30);
}

TEST_CASE("a gap or a neutral estimate ends the negative run", "[emotion][fusion]") {
  EmotionHistory h(ten_seconds());
  std::vector<Event> out;
  for (int t = 0; t <= 8; ++t) h.apply(estimate(t, "sad"), &out);
  h.apply(estimate(9, "happy"), &out);
  for (int t = 10; t <= 18; ++t) h.apply(estimate(t, "sad"), &out);
  for (int t = 25; t <= 33; ++t) h.apply(estimate(t, "sad"), &out);  // 7 s silence before
  CHECK(out.empty());
  h.apply(estimate(10, "sad", "p2"), &out);  // another person's run is separate
  CHECK(out.empty());
}

TEST_CASE("the emotion projection snapshots and restores", "[emotion][fusion]") {
  EmotionAlertConfig cfg;
  cfg.threshold_s = 5;
  EmotionHistory a(cfg), b(cfg);
  std::vector<Event> out;
  for (int t = 0; t < 3; ++t) a.apply(estimate(t, "angry"), &out);
  REQUIRE(b.restore(a.snapshot()).ok());
  CHECK(b.snapshot() == a.snapshot());
  std::vector<Event> oa, ob;
  a.apply(estimate(6, "angry"), &oa);
  b.apply(estimate(6, "angry"), &ob);
  CHECK(oa.size() == 1);
  CHECK(ob.size() == 1);
  Event erased = estimate(7, "angry");
  erased.payload["label"] = {{"$erased", true}};
  a.apply(erased, &oa);
  CHECK(a.person("person:p1")["history"].size() == 4);
}

TEST_CASE("the history's keys and time range for the API", "[emotion][fusion]") {
  EmotionHistory h(ten_seconds());
  std::vector<Event> out;
  for (int t = 0; t < 6; ++t) {
    Event e = estimate(t, "happy", "p1");
    e.user_id = "ann";
    h.apply(e, &out);
    h.apply(estimate(t, "neutral", "p2"), &out);
  }
  CHECK(h.keys("", "") == std::vector<std::string>{"ann", "person:p2"});
  CHECK(h.keys("ann", "") == std::vector<std::string>{"ann"});
  CHECK(h.keys("", "p2") == std::vector<std::string>{"person:p2"});
  CHECK(h.keys("ann", "p2").empty());
  const auto range = h.person("ann", 2'000'000, 0, 4'000'000)["history"];
  REQUIRE(range.size() == 2);  // 2 s and 3 s: `until` is exclusive
  CHECK(range[0]["at"] == 2'000'000);
  CHECK(h.person("ann", 0, 3)["history"].size() == 3);  // the newest 3
}
