// Speech recognition through the real `hri serve` over loopback HTTP, with the real pocketsphinx
// and its en-us model: an uploaded recording of "stop" becomes a speech.utterance with the word,
// its world-time span and the uploader's user id; a word-map training session learns that this
// person's "cup" comes out as "box" and logs the profile.word_map entry; the simulator's scripted
// speech reaches the log as utterances.
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <thread>

#include "perception/sim/speech.h"
#include "perception/speech/wav.h"
#include "storage/crypto.h"
#include "tests/integration/hri_process.h"
#include "tests/support/api_client.h"
#include "tests/test_util.h"

using namespace hri;
using namespace hri::test;
using json = nlohmann::json;

namespace {

const std::string kCommands = HRI_SOURCE_DIR "/../shared/data/speech-commands-v0.01-mini";

json get_json(std::uint16_t port, const std::string& target) {
  auto r = http_request("127.0.0.1", port, "GET", target);
  REQUIRE(r.status == 200);
  return json::parse(r.body);
}

void wait_for_recogniser(std::uint16_t port) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  std::string state;
  while (std::chrono::steady_clock::now() < deadline) {
    state = get_json(port, "/api/v1/health")["speech"]["recogniser"]["state"];
    if (state != "loading") break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  REQUIRE(state == "ready");
}

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

std::string spoken_wav(const std::string& text, int rate_wpm) {
  auto s = sim::synthesize_speech(text, "en-us", rate_wpm);
  REQUIRE(s.ok());
  return speech::encode_wav(s->samples, sim::kSpeechRate);
}

}  // namespace

TEST_CASE("AnUploadedRecordingIsRecognisedAndLogged", "[integration][speech]") {
  // The first clip of "stop" in the shared folder, by file name order.
  std::vector<std::string> clips;
  if (std::filesystem::is_directory(kCommands + "/stop"))
    for (const auto& f : std::filesystem::directory_iterator(kCommands + "/stop"))
      clips.push_back(f.path().string());
  if (clips.empty()) {
    WARN("SKIPPED: no Speech Commands clips at " << kCommands << " (see its README)");
    return;
  }
  std::sort(clips.begin(), clips.end());
  TempDir dir;
  HriServer server({"--db", dir.file("hri.db")});
  const auto port = server.port();
  wait_for_recogniser(port);

  const Micros before = now_micros();
  auto r =
      http_request("127.0.0.1", port, "POST", "/api/v1/audio?user=ann", read_file(clips.front()));
  INFO(r.body);
  REQUIRE(r.status == 200);
  const json body = json::parse(r.body);
  const json& u = body["utterance"];
  REQUIRE(u["words"].size() >= 1);
  bool heard_stop = false;
  for (const json& w : u["words"]) {
    heard_stop |= w["text"] == "stop";
    CHECK(w["start"].get<Micros>() >= u["start"].get<Micros>());
    CHECK(w["end"].get<Micros>() <= u["end"].get<Micros>());
    CHECK(w["confidence"].get<double>() > 0);
  }
  CHECK(heard_stop);
  // An upload is an utterance that has just ended: it started about its length before now.
  CHECK(u["start"].get<Micros>() < before);
  CHECK(u["end"].get<Micros>() - u["start"].get<Micros>() <= 1'000'000);

  // It is in the log as the person's speech.utterance, occurred_at = its start.
  const json e = get_json(port, "/api/v1/events/" + std::to_string(body["seq"].get<int>()));
  CHECK(e["type"] == "speech.utterance");
  CHECK(e["user_id"] == "ann");
  CHECK(e["occurred_at"] == u["start"]);
  CHECK(e["payload"]["words"] == u["words"]);
  CHECK(e["payload"]["source"] == "upload");

  // A known recording in the general mode: its words come in time order.
  auto gf = speech::read_audio_file("/usr/share/pocketsphinx/test/data/goforward.raw");
  if (!gf.ok()) {
    WARN("SKIPPED: pocketsphinx-testdata is not installed (scripts/install-deps.sh installs it)");
    return;
  }
  r = http_request("127.0.0.1", port, "POST", "/api/v1/audio?mode=general&append=false",
                   speech::encode_wav(gf->samples, 16000));
  REQUIRE(r.status == 200);
  const json g = json::parse(r.body)["utterance"];
  std::vector<std::pair<Micros, std::string>> all;
  for (const char* part : {"words", "rejected"})
    for (const json& w : g[part]) all.emplace_back(w["start"], w["text"]);
  std::sort(all.begin(), all.end());
  std::string text;
  for (const auto& [t, w] : all) text += (text.empty() ? "" : " ") + w;
  INFO(text);
  CHECK(text.find("forward") != std::string::npos);
  CHECK(g["mode"] == "general");
}

TEST_CASE("AnExternalRecognisersUtteranceIsAnInputEvent", "[integration][speech]") {
  TempDir dir;
  HriServer server({"--db", dir.file("hri.db")});
  const auto port = server.port();
  const Micros t = 1'700'000'000'000'000;
  json e = {
      {"type", "speech.utterance"},
      {"source", "vosk-bridge"},
      {"session", "s1"},
      {"user_id", "ann"},
      {"occurred_at", t},
      {"payload",
       {{"words",
         {{{"text", "turn"}, {"confidence", 0.8}, {"start", t}, {"end", t + 300000}},
          {{"text", "left"}, {"confidence", 0.6}, {"start", t + 300000}, {"end", t + 700000}}}},
        {"start", t},
        {"end", t + 800000},
        {"source", "external"},
        {"recogniser", "vosk 0.3"}}}};
  auto r = http_request("127.0.0.1", port, "POST", "/api/v1/events", e.dump());
  INFO(r.body);
  REQUIRE(r.status / 100 == 2);
  // A confidence out of range is refused, naming the field.
  e["payload"]["words"][0]["confidence"] = 1.5;
  r = http_request("127.0.0.1", port, "POST", "/api/v1/events", e.dump());
  CHECK(r.status == 400);
  CHECK(r.body.find("/payload/words/0/confidence") != std::string::npos);
  // robot.say is derived: only the server's reducers may write it.
  r = http_request("127.0.0.1", port, "POST", "/api/v1/events",
                   json{{"type", "robot.say"},
                        {"source", "x"},
                        {"session", "s1"},
                        {"occurred_at", t},
                        {"payload", {{"text", "hello"}}}}
                       .dump());
  CHECK(r.status == 403);
}

TEST_CASE("WordMapTrainingLearnsAPersonsMishearingAndLogsIt", "[integration][speech]") {
  TempDir dir;
  HriServer server({"--db", dir.file("hri.db")});
  const auto port = server.port();
  wait_for_recogniser(port);
  const std::string vocabulary_before =
      get_json(port, "/api/v1/health")["speech"]["recogniser"]["vocabulary"]["id"];
  // Ann's "cup" comes out as "box" (here: she is recorded saying "box" while reading "cup"), three
  // times; "turn left" she says as written.
  json recordings = json::array();
  for (int rate : {150, 170, 190})
    recordings.push_back({{"prompt", "pick up the cup"},
                          {"wav_base64", crypto::to_base64(spoken_wav("pick up the box", rate))}});
  recordings.push_back(
      {{"prompt", "turn left"}, {"wav_base64", crypto::to_base64(spoken_wav("turn left", 160))}});
  auto r = http_request("127.0.0.1", port, "POST", "/api/v1/users/ann/word_map/training",
                        json{{"recordings", recordings}}.dump());
  INFO(r.body);
  REQUIRE(r.status == 201);
  const json body = json::parse(r.body);
  REQUIRE(body["report"]["recordings"].size() == 4);
  bool learned = false;
  for (const json& entry : body["entries"])
    learned |= entry["op"] == "set" && entry["heard"] == "box" && entry["intended"] == "cup";
  CHECK(learned);
  // Each entry is a profile.word_map event of Ann's, and the projection has her map.
  CHECK(body["seqs"].size() == body["entries"].size());
  json maps;
  for (int i = 0; i < 50; ++i) {
    maps = get_json(port, "/api/v1/projections/word_maps");
    if (maps["state"]["users"].contains("ann")) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  REQUIRE(maps["state"]["users"].contains("ann"));
  bool mapped = false;
  for (const json& entry : maps["state"]["users"]["ann"]["entries"])
    mapped |= entry["heard"] == "box" && entry["intended"] == "cup";
  CHECK(mapped);
  // The recogniser's vocabulary was regenerated when the map arrived (box is a heard word now).
  std::string vocabulary_after = vocabulary_before;
  for (int i = 0; i < 50 && vocabulary_after == vocabulary_before; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    vocabulary_after = get_json(port, "/api/v1/health")["speech"]["recogniser"]["vocabulary"]["id"];
  }
  CHECK(vocabulary_after != vocabulary_before);
}

TEST_CASE("TheSimulatorsScriptedSpeechBecomesUtterances", "[integration][speech]") {
  TempDir dir;
  std::ofstream(dir.file("cfg.json")) << json{{"source_realtime", false}}.dump();
  HriServer server(
      {"--db", dir.file("hri.db"), "--config", dir.file("cfg.json"), "--source", "sim:demo"});
  const auto port = server.port();
  // "bring me that cup" is said about 9 s into the scene; unpaced, that is a few seconds here.
  json events;
  for (int i = 0; i < 600; ++i) {
    events = get_json(port, "/api/v1/events?type=speech.utterance");
    if (!events["events"].empty()) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  REQUIRE_FALSE(events["events"].empty());
  const json& e = events["events"][0];
  CHECK(e["mode"] == "simulated");
  CHECK(e["payload"]["source"] == "simulator");
  std::string heard;
  for (const json& w : e["payload"]["words"]) heard += w["text"].get<std::string>() + " ";
  INFO(heard);
  CHECK(heard.find("cup") != std::string::npos);
}
