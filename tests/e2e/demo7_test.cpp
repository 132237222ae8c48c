// Demo 7 of issue 12: a person shows sadness for a long stretch; the emotion history and the
// caregiver alert. The simulated person walks in, waves for 8 s with a real recorded *normal*
// motion, then moves for 34 s with a real recorded *sad* one (Bandai Namco clips played with
// `play_motion`, perception/sim/scenarios/demo_sad.json). The emotion model is trained here with
// `hri emotion train` on the shared clips with both of those clips left out (--exclude), so it
// judges motion it never saw. The real server plays the scene in real time with a demo-sized
// emotion_alert_s; a caregiver's stream (WS /api/v1/stream) gets the alert. Asserted: estimates
// for the person, not negative while waving, mostly sad over the sad stretch, GET
// /api/v1/emotions shows them, exactly one alert.raised for them about emotion_alert_s into the
// stretch, and replay and verify of the log (DemoRun::finish()). Skipped loudly without
// ../shared/data.
#include <algorithm>
#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>
#include <string>

#include "perception/sim/motion.h"
#include "perception/sim/scenario.h"
#include "perception/sim/script.h"
#include "tests/e2e/demo_run.h"
#include "tests/support/api_client.h"

using namespace hri;
using namespace hri::test;
using json = nlohmann::json;
using namespace std::chrono_literals;

namespace {

const std::string kData = HRI_SOURCE_DIR "/../shared/data";
const std::string kBandai = kData + "/bandai-namco-motion-emotion";
constexpr double kAlertS = 20;       // emotion_alert_s for the demo (the default is 120)
constexpr double kSmoothS = 4;       // the emotion stage's vote window (StageOptions::smooth_s)
constexpr double kFrameRate = 30.0;  // the simulator's

// A play_motion entry of the scene: its clip (the file stem, for --exclude) and its start and
// end, scenario seconds, from the bundled scenario's own script.
struct Stretch {
  std::string stem;
  double start_s = 0, end_s = 0;
};
Stretch stretch_of(const std::string& id) {
  auto sc = sim::load_scenario("demo_sad");
  REQUIRE(sc.ok());
  REQUIRE(sim::load_motions(*sc, kData).ok());
  int entry = -1;
  for (std::size_t i = 0; i < sc->script.size(); ++i)
    if (sc->script[i].kind == sim::ActionKind::kPlayMotion && sc->script[i].id == id)
      entry = static_cast<int>(i);
  REQUIRE(entry >= 0);
  sim::ScriptPlayer player(*sc, 1);
  for (int f = 0; f < 60 * 30 && !player.end_of(entry); ++f) player.step(f / kFrameRate);
  REQUIRE(player.start_of(entry));
  REQUIRE(player.end_of(entry));
  Stretch s;
  s.stem = std::filesystem::path(sc->script[entry].clip).stem().string();
  s.start_s = *player.start_of(entry);
  s.end_s = *player.end_of(entry);
  return s;
}

}  // namespace

TEST_CASE("Demo7SadnessOverALongStretchRaisesOneCaregiverAlert", "[e2e][emotion]") {
  if (!std::filesystem::exists(kBandai)) {
    WARN("skipped: " << kBandai << " is absent (../shared/data not installed)");
    return;
  }
  const Stretch greet = stretch_of("greet"), stretch = stretch_of("sad");
  TempDir dir;
  const std::string model = dir.file("emotion.json");
  auto trained = run_hri({"emotion", "train", "--data", kBandai, "--out", model, "--exclude",
                          greet.stem, "--exclude", stretch.stem},
                         240s);
  INFO(trained.out);
  REQUIRE(trained.exit_code == 0);

  DemoRun run("demo_sad", 400ms,
              {{"emotion_model", model}, {"emotion_alert_s", kAlertS}, {"data_root", kData}});
  // The caregiver's dashboard follows alerts on the stream.
  WsClient caregiver("127.0.0.1", run.port(), "/api/v1/stream?type=alert.raised");
  // The scene plays to its end (person.left when the person walks out, then the source ends).
  const json ended = run.wait_for(
      "sensor.status", [](const json& e) { return e["payload"]["state"] == "ended"; }, 90s);
  REQUIRE_FALSE(ended.is_null());

  // The scene's frame 0 in event time: face.tracked carries the frame index and its frame time.
  const json faces = run.events("face.tracked");
  REQUIRE_FALSE(faces.empty());
  const auto frame0 = [](const json& e) {
    return e["occurred_at"].get<std::int64_t>() -
           std::llround(e["payload"]["frame"].get<double>() * 1e6 / kFrameRate);
  };
  const std::int64_t t0 = frame0(faces[0]);
  for (const auto& f : faces) CHECK(std::llabs(frame0(f) - t0) <= 1);
  const auto at_s = [&](const json& e) {
    return (e["occurred_at"].get<std::int64_t>() - t0) / 1e6;
  };

  // Estimates: one person, mostly sad once the vote window lies inside the stretch.
  const json est = run.events("emotion.estimate");
  std::map<std::string, int> per_person;
  for (const auto& e : est) ++per_person[e["payload"]["person_id"].get<std::string>()];
  REQUIRE_FALSE(per_person.empty());
  const std::string person =
      std::max_element(per_person.begin(), per_person.end(), [](const auto& a, const auto& b) {
        return a.second < b.second;
      })->first;
  INFO("person " << person << ", clip " << stretch.stem << ", motion " << stretch.start_s << ".."
                 << stretch.end_s << " s");
  std::map<std::string, int> labels;
  int in_stretch = 0, sad = 0, in_greet = 0, greet_negative = 0;
  std::string sequence;
  for (const auto& e : est) {
    if (e["payload"]["person_id"] != person) continue;
    const double t = at_s(e);
    const std::string label = e["payload"]["label"];
    sequence += label.substr(0, 2) + " ";
    if (t >= greet.start_s + kSmoothS && t <= greet.end_s) {
      ++in_greet;
      greet_negative += label == "sad" || label == "angry";
    }
    if (t < stretch.start_s + kSmoothS || t > stretch.end_s) continue;
    ++in_stretch;
    ++labels[label];
    sad += label == "sad";
  }
  INFO("estimates: " << sequence);
  REQUIRE(in_stretch >= 20);  // about one a second over the 34 s stretch less the window
  const double sad_fraction = static_cast<double>(sad) / in_stretch;
  std::string counts;
  for (const auto& [l, n] : labels) counts += l + "=" + std::to_string(n) + " ";
  CHECK(sad_fraction >= 0.75);
  // The contrast: while the person waved normally the estimates were not negative (so the
  // sadness is the sad motion's, not any still simulated body's).
  REQUIRE(in_greet >= 2);
  CHECK(greet_negative * 2 < in_greet);

  // Exactly one alert, the person's, about emotion_alert_s into the stretch; the caregiver's
  // stream delivered it.
  const json alerts = run.events("alert.raised");
  REQUIRE(alerts.size() == 1);
  const json& alert = alerts[0];
  CHECK(alert["payload"]["person_id"] == person);
  CHECK(alert["payload"]["label"] == "sad");
  CHECK(alert["payload"]["threshold_s"] == kAlertS);
  CHECK(alert["payload"]["duration_s"].get<double>() >= kAlertS);
  // The negative run began with the sad motion (not with the walk-in's still body: the waving
  // ended that run), so the alert comes emotion_alert_s after the sad motion began plus the
  // stage's reaction (its first sad votes) and at most one estimate interval.
  const double since_s = (alert["payload"]["since"].get<std::int64_t>() - t0) / 1e6;
  CHECK(since_s >= greet.start_s + kSmoothS);
  const double latency_s = at_s(alert) - stretch.start_s;
  CHECK(latency_s >= kAlertS - kSmoothS);
  CHECK(latency_s <= kAlertS + kSmoothS + 4);
  const auto streamed = caregiver.read(5s);
  REQUIRE(streamed.has_value());
  const json live = json::parse(*streamed);
  CHECK(live["type"] == "alert.raised");
  CHECK(live["seq"] == alert["seq"]);
  WARN("demo 7: " << in_greet << " estimates while waving (" << greet_negative << " negative), "
                  << in_stretch << " in the sad stretch, " << counts << "(sad " << sad_fraction
                  << "); alert " << latency_s << " s after the motion began ("
                  << "emotion_alert_s " << kAlertS << ", run since " << since_s << " s)");

  // The caregiver's view: the person's history and their alert.
  auto r = http_request("127.0.0.1", run.port(), "GET", "/api/v1/emotions?person=" + person);
  REQUIRE(r.status == 200);
  const json view = json::parse(r.body);
  REQUIRE(view["people"].size() == 1);
  CHECK(view["people"][0]["person_id"] == person);
  CHECK(view["people"][0]["history"].size() == static_cast<std::size_t>(per_person[person]));
  CHECK(view["people"][0]["alerts"] == 1);
  REQUIRE(view["alerts"].size() == 1);
  CHECK(view["alerts"][0]["seq"] == alert["seq"]);
  int history_sad = 0;
  for (const auto& h : view["people"][0]["history"]) history_sad += h["label"] == "sad";
  CHECK(history_sad >= sad);

  CHECK(run.finish() >= 1);
}
