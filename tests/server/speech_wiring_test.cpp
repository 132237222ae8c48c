// The server's speech wiring with a real log: robot.say appended while it runs reaches the
// speaker thread, in order, and a speaker that does not exist is reported (once, by name) in the
// status without stopping anything; the service checks uploaded audio before recognition.
#include "server/speech_wiring.h"

#include <catch2/catch.hpp>
#include <chrono>
#include <thread>

#include "perception/speech/wav.h"
#include "storage/event_log.h"
#include "storage/events/speech_events.h"
#include "tests/test_util.h"

using namespace hri;
using namespace std::chrono_literals;

namespace {

Event say_event(const std::string& text) {
  Event e;
  e.type = kRobotSay;
  e.source = "reducer:dialogue";
  e.session = "test";
  e.occurred_at = now_micros();
  e.payload = RobotSay{text, "status", "", 0};
  return e;
}

}  // namespace

TEST_CASE("Each robot.say goes to the speaker; a missing one is reported, not fatal",
          "[server][speech]") {
  test::TempDir dir;
  LogOptions lo;
  lo.path = dir.file("hri.db");
  auto log = EventLog::open(lo);
  REQUIRE(log.ok());
  // Said before the wiring starts: not spoken again.
  REQUIRE((*log)->append({say_event("an old sentence")}).ok());
  SpeechSettings s;
  s.speaker = "hri_no_such_speaker";
  auto w = SpeechWiring::create(**log, s);
  REQUIRE(w.ok());
  REQUIRE((*log)->append({say_event("waiting for a command"), say_event("task finished")}).ok());
  nlohmann::json speaker;
  for (int i = 0; i < 200; ++i) {
    speaker = (*w)->status_json()["speaker"];
    if (speaker["unspoken"] == 2) break;
    std::this_thread::sleep_for(25ms);
  }
  INFO(speaker.dump());
  CHECK(speaker["unspoken"] == 2);
  CHECK(speaker["spoken"] == 0);
  CHECK(speaker["state"] == "unavailable");
  CHECK(speaker["error"].get<std::string>().find("hri_no_such_speaker") != std::string::npos);
  // Both were rendered on the way (through the voice's cache), the old one was not.
  CHECK((*w)->status_json()["voice"]["syntheses"] == 2);
  (*w)->stop();
  (*log)->close();
}

TEST_CASE("The speech service checks uploads before recognition", "[server][speech]") {
  test::TempDir dir;
  LogOptions lo;
  lo.path = dir.file("hri.db");
  auto log = EventLog::open(lo);
  REQUIRE(log.ok());
  auto w = SpeechWiring::create(**log, SpeechSettings{});
  REQUIRE(w.ok());
  auto service = (*w)->service();
  auto r = service->recognise_wav("nonsense", {});
  CHECK(r.status().code() == Status::Code::kInvalidArgument);
  std::vector<std::int16_t> second(16000, 100);
  r = service->recognise_wav(speech::encode_wav(second, 16000), {});
  CHECK(r.status().code() == Status::Code::kUnavailable);
  auto t = service->train_word_map("ann", {{"turn left", "nonsense"}});
  CHECK(t.status().field() == "/recordings/0/wav_base64");
  auto wav = service->render(RobotSay{"hello", "greeting", "", 0});
  REQUIRE(wav.ok());
  CHECK(wav->substr(0, 4) == "RIFF");
  CHECK((*w)->status_json()["speaker"]["state"] == "off");
  CHECK((*w)->status_json()["mic"]["state"] == "off");
  (*log)->close();
}
