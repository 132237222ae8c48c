// The speech routes through the real `hri serve` over loopback HTTP: a robot.say in the log
// (derived, so written with the storage API before the server starts) spoken by the server's
// espeak-ng as a WAV; the errors for other seqs; and bad uploads to POST /api/v1/audio and the
// word-map training route answered with their 4xx while the server keeps running.
#include <catch2/catch.hpp>
#include <cmath>
#include <fstream>
#include <thread>

#include "perception/speech/wav.h"
#include "storage/crypto.h"
#include "storage/event_log.h"
#include "storage/events/speech_events.h"
#include "tests/integration/hri_process.h"
#include "tests/support/api_client.h"
#include "tests/test_util.h"

using namespace hri;
using namespace hri::test;
using json = nlohmann::json;

namespace {

// Appends robot.say events to the log at `path` (as fusion's reducers would) and returns their
// seqs.
std::vector<std::int64_t> seed_says(const std::string& path, const std::vector<RobotSay>& says) {
  LogOptions o;
  o.path = path;
  auto log = EventLog::open(o);
  REQUIRE(log.ok());
  std::vector<Event> batch;
  for (const RobotSay& s : says) {
    Event e;
    e.type = kRobotSay;
    e.source = "reducer:dialogue";
    e.session = "test";
    e.occurred_at = now_micros();
    e.payload = s;
    batch.push_back(std::move(e));
  }
  auto r = (*log)->append(std::move(batch));
  REQUIRE(r.ok());
  (*log)->close();
  return r->seqs;
}

HttpResponse get(std::uint16_t port, const std::string& target) {
  return http_request("127.0.0.1", port, "GET", target);
}

HttpResponse post(std::uint16_t port, const std::string& target, const std::string& body) {
  return http_request("127.0.0.1", port, "POST", target, body);
}

json error_of(const HttpResponse& r) { return json::parse(r.body)["error"]; }

std::string tone_wav(double seconds, int rate) {
  std::vector<std::int16_t> s(static_cast<std::size_t>(seconds * rate));
  for (std::size_t i = 0; i < s.size(); ++i)
    s[i] = static_cast<std::int16_t>(8000 * std::sin(2 * 3.14159265 * 440 * i / rate));
  return speech::encode_wav(s, rate);
}

// Waits until /api/v1/health says the recogniser has loaded (it loads on its own thread).
void wait_for_recogniser(std::uint16_t port) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  std::string state;
  while (std::chrono::steady_clock::now() < deadline) {
    state = json::parse(http_request("127.0.0.1", port, "GET", "/api/v1/health")
                            .body)["speech"]["recogniser"]["state"];
    if (state != "loading") break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  REQUIRE(state == "ready");
}

void check_alive(std::uint16_t port) {
  auto h = get(port, "/api/v1/health");
  REQUIRE(h.status == 200);
  CHECK(json::parse(h.body)["status"] == "ok");
}

}  // namespace

TEST_CASE("ARobotSayIsServedAsAWavSpokenByEspeak", "[integration][speech]") {
  TempDir dir;
  const std::string db = dir.file("hri.db");
  RobotSay done{"the task is finished", "status", "", 0};
  RobotSay ask{"which cup do you want me to pick up", "question", "en+f3", 130};
  const auto seqs = seed_says(db, {done, ask});
  HriServer server({"--db", db});
  const auto port = server.port();

  auto r = get(port, "/api/v1/utterances/" + std::to_string(seqs[0]) + ".wav");
  INFO(r.body.substr(0, 300));
  REQUIRE(r.status == 200);
  CHECK(r.header("Content-Type") == "audio/wav");
  speech::WavLimits any;
  any.required_rate = 0;
  auto pcm = speech::decode_wav(r.body, any);
  REQUIRE(pcm.ok());
  CHECK(pcm->sample_rate == 22050);
  CHECK(pcm->duration_s() > 0.5);
  double energy = 0;
  for (auto v : pcm->samples) energy += static_cast<double>(v) * v;
  CHECK(std::sqrt(energy / pcm->samples.size()) > 300);

  // The question, in its own voice and rate, is longer; fetching it twice synthesises once.
  auto q1 = get(port, "/api/v1/utterances/" + std::to_string(seqs[1]) + ".wav");
  auto q2 = get(port, "/api/v1/utterances/" + std::to_string(seqs[1]) + ".wav");
  REQUIRE(q1.status == 200);
  REQUIRE(q2.status == 200);
  CHECK(q1.body == q2.body);
  auto qpcm = speech::decode_wav(q1.body, any);
  REQUIRE(qpcm.ok());
  CHECK(qpcm->duration_s() > pcm->duration_s());
  const json voice = json::parse(get(port, "/api/v1/health").body)["speech"]["voice"];
  CHECK(voice["syntheses"] == 2);
  CHECK(voice["cache_hits"] == 1);

  // Another type's seq: 400 naming it. No event: 404. Not a seq: 400. Other methods: 405.
  auto started = json::parse(get(port, "/api/v1/events?type=server.started").body)["events"];
  REQUIRE(started.size() == 1);
  r = get(port,
          "/api/v1/utterances/" + std::to_string(started[0]["seq"].get<std::int64_t>()) + ".wav");
  CHECK(r.status == 400);
  CHECK(error_of(r)["message"].get<std::string>().find("server.started") != std::string::npos);
  r = get(port, "/api/v1/utterances/999999.wav");
  CHECK(r.status == 404);
  CHECK(error_of(r)["message"].get<std::string>().find("999999") != std::string::npos);
  CHECK(get(port, "/api/v1/utterances/abc.wav").status == 400);
  CHECK(get(port, "/api/v1/utterances/1.mp3").status == 404);
  CHECK(post(port, "/api/v1/utterances/1.wav", "").status == 405);
  check_alive(port);
}

TEST_CASE("BadAudioUploadsGetTheir4xxAndTheServerKeepsRunning", "[integration][speech]") {
  TempDir dir;
  HriServer server({"--db", dir.file("hri.db")});
  const auto port = server.port();
  struct Case {
    const char* what;
    std::string body;
    int status;
    const char* says;  // part of the error message
  };
  std::string corrupt = tone_wav(0.5, 16000);
  // The fmt chunk now claims far more bytes than the file holds.
  corrupt[16] = '\x7f';
  corrupt[17] = '\x7f';
  corrupt[18] = '\x7f';
  const Case cases[] = {
      {"garbage", "this is not audio at all", 400, "not a WAV"},
      {"empty body", "", 400, "WAV"},
      {"empty WAV", speech::encode_wav({}, 16000), 400, "empty"},
      {"wrong rate", tone_wav(0.5, 8000), 400, "8000"},
      {"corrupt header", corrupt, 400, "past the end"},
      {"two minutes", tone_wav(120, 16000), 413, "60"},
      {"over the body limit", tone_wav(150, 16000), 413, "limit"},
  };
  for (const Case& c : cases) {
    INFO(c.what);
    auto r = post(port, "/api/v1/audio", c.body);
    INFO(r.body);
    CHECK(r.status == c.status);
    CHECK(error_of(r)["message"].get<std::string>().find(c.says) != std::string::npos);
    check_alive(port);
  }
  // Query mistakes name the parameter.
  auto r = post(port, "/api/v1/audio?mode=shouting", tone_wav(0.5, 16000));
  CHECK(r.status == 400);
  CHECK(error_of(r)["field"] == "/query/mode");
  r = post(port, "/api/v1/audio?append=maybe", tone_wav(0.5, 16000));
  CHECK(error_of(r)["field"] == "/query/append");
  CHECK(get(port, "/api/v1/audio").status == 405);
  // A good WAV reaches the recogniser; with append=false it only answers. A steady tone is not
  // speech: nothing in it is accepted as a word.
  wait_for_recogniser(port);
  r = post(port, "/api/v1/audio?user=ann&mode=general&append=false", tone_wav(0.5, 16000));
  REQUIRE(r.status == 200);
  CHECK(json::parse(r.body)["utterance"]["words"].empty());
  CHECK_FALSE(json::parse(r.body).contains("seq"));
  // Nothing was appended by any of it.
  auto events = json::parse(get(port, "/api/v1/events?type=speech.utterance").body);
  CHECK(events["events"].empty());
  check_alive(port);
}

TEST_CASE("WordMapTrainingRequestsAreValidatedByField", "[integration][speech]") {
  TempDir dir;
  HriServer server({"--db", dir.file("hri.db")});
  const auto port = server.port();
  const std::string path = "/api/v1/users/ann/word_map/training";
  const std::string good = crypto::to_base64(tone_wav(0.5, 16000));
  auto field_of = [&](const std::string& body) {
    auto r = post(port, path, body);
    INFO(r.body);
    CHECK(r.status == 400);
    return error_of(r).value("field", std::string());
  };
  CHECK(field_of("{not json").empty());
  CHECK(field_of(json{{"replace", true}}.dump()) == "/recordings");
  CHECK(field_of(json{{"recordings", json::array()}}.dump()) == "/recordings");
  CHECK(field_of(json{{"recordings", {{{"prompt", "a"}, {"wav_base64", good}}}}, {"replace", "yes"}}
                     .dump()) == "/replace");
  json three = {{"recordings",
                 {{{"prompt", "pick up the cup"}, {"wav_base64", good}},
                  {{"prompt", "turn left"}, {"wav_base64", good}},
                  {{"prompt", "go to the kitchen"}}}}};
  CHECK(field_of(three.dump()) == "/recordings/2/wav_base64");
  three["recordings"][2]["wav_base64"] = "***";
  CHECK(field_of(three.dump()) == "/recordings/2/wav_base64");
  three["recordings"][2]["wav_base64"] = crypto::to_base64("RIFF but not a wave");
  CHECK(field_of(three.dump()) == "/recordings/2/wav_base64");
  three["recordings"][1]["prompt"] = "";
  CHECK(field_of(three.dump()) == "/recordings/1/prompt");
  CHECK(field_of(
            json{{"recordings", {{{"prompt", "a"}, {"wav_base64", good}}}}, {"extra", 1}}.dump()) ==
        "/extra");
  CHECK(get(port, path).status == 405);
  CHECK(post(port, "/api/v1/users/ann/word_map/other", "{}").status == 404);
  check_alive(port);
}

TEST_CASE("MissingSpeakerAndMicrophoneAreReportedNotFatal", "[integration][speech]") {
  TempDir dir;
  HriServer server({"--db", dir.file("hri.db"), "--speaker", "hri_no_such_speaker", "--mic",
                    "hri_no_such_microphone"});
  const json speech = json::parse(get(server.port(), "/api/v1/health").body)["speech"];
  INFO(speech.dump());
  CHECK(speech["voice"]["state"] == "ready");
  CHECK(speech["speaker"]["device"] == "hri_no_such_speaker");
  CHECK(speech["mic"]["state"] == "unavailable");
  CHECK(speech["mic"]["error"].get<std::string>().find("hri_no_such_microphone") !=
        std::string::npos);
  // A default voice espeak-ng does not have is a configuration error at start-up.
  std::ofstream(dir.file("bad.json")) << R"({"voice": "no-such-voice"})";
  auto bad = run_hri({"serve", "--port", "0", "--source", "none", "--db", dir.file("b.db"),
                      "--config", dir.file("bad.json")});
  CHECK(bad.exit_code != 0);
  CHECK(bad.out.find("no-such-voice") != std::string::npos);
}
