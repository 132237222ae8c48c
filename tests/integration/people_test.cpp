// People through the real `hri serve`: enrolment with consent, profile edits as events, the
// identity question, and erasure that leaves no personal byte in the SQLite file (main file and
// WAL: free pages, reducer checkpoints, the quarantine, transcripts, the robot's own sentences)
// while `hri verify` still passes.
#include <signal.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <cctype>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
#include <thread>

#include "storage/crypto.h"
#include "tests/integration/hri_process.h"
#include "tests/integration/http_call.h"
#include "tests/support/api_client.h"
#include "tests/test_util.h"

using namespace hri;
using namespace hri::test;
using json = nlohmann::json;

namespace {

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// Every byte of the database on disk: the main file, its WAL and shared memory.
std::string database_bytes(const std::string& db) {
  return read_file(db) + read_file(db + "-wal") + read_file(db + "-shm");
}

// Waits until `pred(GET target)` holds (the reducers trail the log a little).
json wait_for(const HriServer& s, const std::string& target,
              const std::function<bool(const json&)>& pred) {
  json j;
  for (int i = 0; i < 100; ++i) {
    auto r = http_request("127.0.0.1", s.port(), "GET", target, "");
    if (r.status == 200) {
      j = json::parse(r.body);
      if (pred(j)) return j;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  FAIL("timed out waiting on " << target << ": " << j.dump());
  return j;
}

constexpr Micros kT0 = 1'700'000'000'000'000;

const std::string kOrl = HRI_SOURCE_DIR "/../shared/data/orl-faces";

std::string base64(const std::string& bytes) { return crypto::to_base64(bytes); }

}  // namespace

TEST_CASE("ServeEnrolsPeopleWithConsentAndEditsProfilesAsEvents", "[integration][people]") {
  TempDir dir;
  HriServer s({"--db", dir.file("hri.db")});
  const json consent = {{"given_by", "self"}, {"keeps", {"name", "face_templates"}}};
  // Bad input gets a clear error naming the field.
  CHECK(call(s, "POST", "/api/v1/users", {{"name", "Anna"}}, 400)["error"]["field"] == "/consent");
  CHECK(call(s, "POST", "/api/v1/users", {{"consent", consent}}, 400)["error"]["field"] == "/name");
  CHECK(call(s, "POST", "/api/v1/users", {{"name", "a/b"}, {"consent", consent}},
             400)["error"]["field"] == "/name");
  CHECK(call(s, "POST", "/api/v1/users",
             {{"name", "Anna"}, {"consent", {{"given_by", "someone"}, {"keeps", json::array()}}}},
             400)["error"]["field"] == "/payload/consent/given_by");

  json anna = call(
      s, "POST", "/api/v1/users",
      {{"name", "Anna"}, {"user_id", "u-anna"}, {"height_m", 1.62}, {"consent", consent}}, 201);
  CHECK(anna["user_id"] == "u-anna");
  // A duplicate name or id is refused.
  call(s, "POST", "/api/v1/users", {{"name", "anna"}, {"consent", consent}}, 409);
  call(s, "POST", "/api/v1/users", {{"name", "Bob"}, {"user_id", "u-anna"}, {"consent", consent}},
       409);
  call(s, "GET", "/api/v1/users/u-nobody", nullptr, 404);

  json profile =
      wait_for(s, "/api/v1/users/u-anna", [](const json& j) { return j.contains("name"); });
  CHECK(profile["name"] == "Anna");
  CHECK(profile["height_m"] == 1.62);
  CHECK(profile["consent"]["given_by"] == "self");

  call(s, "PATCH", "/api/v1/users/u-anna", {{"notes", "prefers tea"}, {"height_m", 1.63}}, 200);
  profile = wait_for(s, "/api/v1/users/u-anna",
                     [](const json& j) { return j.value("notes", "") == "prefers tea"; });
  CHECK(profile["height_m"] == 1.63);
  CHECK(profile["name"] == "Anna");
  call(s, "PATCH", "/api/v1/users/u-anna", {{"shoe_size", 38}}, 400);
  call(s, "PUT", "/api/v1/users/u-anna", {{"height_m", 1.6}}, 400);  // PUT needs the name
  call(s, "PUT", "/api/v1/users/u-anna", {{"name", "Anna K"}}, 200);
  profile = wait_for(s, "/api/v1/users/u-anna",
                     [](const json& j) { return j.value("name", "") == "Anna K"; });
  CHECK(profile["notes"] == "");  // replaced

  // The edits are events in the log.
  json events = call(s, "GET", "/api/v1/events?type=profile.person", nullptr, 200);
  CHECK(events["events"].size() == 2);
  json list = call(s, "GET", "/api/v1/users", nullptr, 200);
  REQUIRE(list["users"].size() == 1);
  CHECK(list["users"][0]["name"] == "Anna K");

  // A face without consent to keep faces is refused.
  call(s, "POST", "/api/v1/users",
       {{"name", "Cy"},
        {"user_id", "u-cy"},
        {"consent", {{"given_by", "self"}, {"keeps", {"name"}}}}},
       201);
  wait_for(s, "/api/v1/users/u-cy", [](const json& j) { return j.contains("name"); });
  call(s, "POST", "/api/v1/users/u-cy/faces", {{"images", {"AAAA"}}}, 403);
  // Nor through the events route: not for her, not for someone never enrolled.
  auto face_event = [](const std::string& user) {
    return json{{"type", "profile.face"},
                {"occurred_at", now_micros()},
                {"user_id", user},
                {"payload", {{"op", "add"}, {"template", "T"}, {"source", "upload"}}}};
  };
  CHECK(call(s, "POST", "/api/v1/events", face_event("u-cy"), 403)["error"]["field"] ==
        "/payload/template");
  CHECK(call(s, "POST", "/api/v1/events", face_event("u-nobody"), 403)["error"]["field"] ==
        "/user_id");
  CHECK(call(s, "GET", "/api/v1/events?type=profile.face", nullptr, 200)["events"].empty());
  CHECK(s.stop_with(SIGTERM) == 0);
}

TEST_CASE("ServeErasesAPersonLeavingNoPersonalBytesAndTheLogVerifies", "[integration][people]") {
  TempDir dir;
  const std::string db = dir.file("hri.db");
  const std::string name = "Zorbalina";
  const std::string tmpl = "T3MPLATEbytesOFzorbalinaFACE0123456789";
  const std::string image = "SU1BR0Vfb2ZfWm9yYmFsaW5hX2ZhY2VfcGl4ZWxz";  // base64
  const std::string word = "quixotically";
  const std::string misheard = "zanzibarish";  // her word map: what the recogniser hears of her
  {
    HriServer s({"--db", db});
    call(
        s, "POST", "/api/v1/users",
        {{"name", name},
         {"user_id", "u-z"},
         {"consent", {{"given_by", "self"}, {"keeps", {"name", "face_templates", "face_images"}}}}},
        201);
    call(s, "POST", "/api/v1/users",
         {{"name", "Yolanda"},
          {"user_id", "u-y"},
          {"consent", {{"given_by", "self"}, {"keeps", {"name"}}}}},
         201);
    wait_for(s, "/api/v1/users/u-y", [](const json& j) { return j.contains("name"); });
    // Her face, her words, and an ambiguous sighting that makes the robot ask her name.
    json batch = json::array(
        {{{"type", "profile.face"},
          {"occurred_at", now_micros()},  // today: older images would expire at once
          {"user_id", "u-z"},
          {"payload",
           {{"op", "add"},
            {"face_id", "f1"},
            {"template", tmpl},
            {"image", image},
            {"source", "upload"}}}},
         {{"type", "speech.utterance"},
          {"occurred_at", kT0 + 1},
          {"user_id", "u-z"},
          {"payload",
           {{"words",
             {{{"text", word}, {"confidence", 0.9}, {"start", kT0 + 1}, {"end", kT0 + 2}}}},
            {"start", kT0 + 1},
            {"end", kT0 + 2},
            {"source", "external"}}}},
         {{"type", "profile.word_map"},
          {"occurred_at", kT0 + 2},
          {"user_id", "u-z"},
          {"payload", {{"op", "set"}, {"heard", misheard}, {"intended", "cup"}}}},
         {{"type", "user.identified"},
          {"occurred_at", kT0 + 3},
          {"payload",
           {{"person_id", "p1"},
            {"status", "ambiguous"},
            {"method", "face"},
            {"candidates",
             {{{"user_id", "u-z"}, {"score", 0.8}}, {{"user_id", "u-y"}, {"score", 0.79}}}}}}}});
    call(s, "POST", "/api/v1/events", batch, 201);
    // Bytes that name her and fail to parse land in the quarantine.
    auto bad = http_request("127.0.0.1", s.port(), "POST", "/api/v1/events",
                            "{\"type\": \"note\", \"text\": \"" + name + " was here\"");
    CHECK(bad.status == 400);
    json says = wait_for(s, "/api/v1/events?type=robot.say",
                         [](const json& j) { return !j["events"].empty(); });
    CHECK(says["events"][0]["payload"]["text"] == "Are you " + name + "?");
    CHECK(s.stop_with(SIGTERM) == 0);  // the reducers' checkpoints now hold her too
  }
  // Sealed at rest even before erasure: her template, image and words (and the robot's question
  // and the reducers' checkpoints, which name her) are ciphertext. Only the quarantine holds her
  // name as it was received.
  {
    const std::string bytes = lower(database_bytes(db));
    CHECK(bytes.find(lower(tmpl)) == std::string::npos);
    CHECK(bytes.find(lower(image)) == std::string::npos);
    CHECK(bytes.find(word) == std::string::npos);
    CHECK(bytes.find(misheard) == std::string::npos);
    CHECK(bytes.find("are you") == std::string::npos);
    CHECK(bytes.find(lower(name)) != std::string::npos);
  }
  {
    HriServer s({"--db", db});
    json gone = call(s, "DELETE", "/api/v1/users/u-z", nullptr, 200);
    CHECK(gone["keys_destroyed"].get<int>() >= 2);  // her key and her day of face images
    CHECK(gone["quarantine_removed"] == 1);
    call(s, "GET", "/api/v1/users/u-z", nullptr, 404);
    call(s, "DELETE", "/api/v1/users/u-z", nullptr, 404);
    // An auditor sees that someone was erased, not who.
    json list = call(s, "GET", "/api/v1/users", nullptr, 200);
    REQUIRE(list["erased"].size() == 1);
    CHECK(list["erased"][0]["user_id"] == "u-z");
    json enrolled = call(s, "GET", "/api/v1/events?type=user.enrolled", nullptr, 200)["events"];
    REQUIRE(enrolled.size() == 2);
    CHECK(enrolled[0]["payload"]["name"] == json{{"$erased", true}});
    CHECK(enrolled[1]["payload"]["name"] == "Yolanda");
    json said = call(s, "GET", "/api/v1/events?type=robot.say", nullptr, 200)["events"];
    CHECK(said[0]["payload"]["text"] == json{{"$erased", true}});
    auto wav = http_request("127.0.0.1", s.port(), "GET",
                            "/api/v1/utterances/" + said[0]["seq"].dump() + ".wav", "");
    CHECK(wav.status == 404);
    // The other person is untouched, and her id is not given out again.
    call(s, "GET", "/api/v1/users/u-y", nullptr, 200);
    call(s, "POST", "/api/v1/users",
         {{"name", "Zed"},
          {"user_id", "u-z"},
          {"consent", {{"given_by", "self"}, {"keeps", {"name"}}}}},
         409);
    CHECK(s.stop_with(SIGTERM) == 0);
  }
  const std::string bytes = lower(database_bytes(db));
  CHECK(bytes.find(lower(name)) == std::string::npos);
  CHECK(bytes.find(lower(tmpl)) == std::string::npos);
  CHECK(bytes.find(lower(image)) == std::string::npos);
  CHECK(bytes.find(word) == std::string::npos);
  CHECK(bytes.find(misheard) == std::string::npos);
  CHECK(bytes.find("yolanda") == std::string::npos);  // sealed, not erased
  auto verified = run_hri({"verify", "--db", db});
  INFO(verified.out);
  CHECK(verified.exit_code == 0);
  // Replay reports her inputs and what they caused as erased, not as differences.
  auto replayed = run_hri({"replay", "--db", db});
  INFO(replayed.out);
  CHECK(replayed.exit_code == 0);
  CHECK(replayed.last_line().find(", 0 differ") != std::string::npos);
  std::smatch m;
  REQUIRE(std::regex_search(replayed.out, m, std::regex(R"((\d+) erased \()")));
  CHECK(std::stoi(m[1]) > 0);
}

TEST_CASE("ServeEnrolsFacesFromImagesAndRefusesWhatIsNoFace", "[integration][people]") {
  if (!std::ifstream(kOrl + "/s3/1.pgm")) {
    WARN("skipped: " << kOrl << " is absent (../shared/data not installed)");
    return;
  }
  TempDir dir;
  HriServer s({"--db", dir.file("hri.db"), "--source", "none"});
  call(s, "POST", "/api/v1/users",
       {{"name", "Ada"},
        {"user_id", "u-ada"},
        {"consent", {{"given_by", "self"}, {"keeps", {"name", "face_templates"}}}}},
       201);
  json images = json::array();
  for (int i = 1; i <= 3; ++i)
    images.push_back(base64(read_file(kOrl + "/s3/" + std::to_string(i) + ".pgm")));
  json added = call(s, "POST", "/api/v1/users/u-ada/faces", {{"images", images}}, 201);
  CHECK(added["faces"].size() == 3);
  CHECK(added["images_kept"] == false);  // her consent keeps templates, not images
  json faces = call(s, "GET", "/api/v1/users/u-ada/faces", nullptr, 200)["faces"];
  REQUIRE(faces.size() == 3);
  CHECK(faces[0]["source"] == "upload");
  CHECK(faces[0].contains("template") == false);  // templates never leave the server
  json stored = call(s, "GET", "/api/v1/events?type=profile.face", nullptr, 200)["events"];
  REQUIRE(stored.size() == 3);
  CHECK(stored[0]["payload"].contains("image") == false);

  // Bad input: not base64, not an image, an image with no face, an unknown person.
  CHECK(call(s, "POST", "/api/v1/users/u-ada/faces", {{"images", {"@@@"}}},
             400)["error"]["field"] == "/images/0");
  CHECK(call(s, "POST", "/api/v1/users/u-ada/faces",
             {{"images", {images[0], base64("hello, not an image")}}},
             400)["error"]["field"] == "/images/1");
  std::string grey = "P5\n92 112\n255\n" + std::string(92 * 112, static_cast<char>(128));
  json none = call(s, "POST", "/api/v1/users/u-ada/faces", {{"images", {base64(grey)}}}, 404);
  CHECK(none["error"]["message"].get<std::string>().find("no face") != std::string::npos);
  call(s, "POST", "/api/v1/users/u-nobody/faces", {{"images", images}}, 404);
  // Nothing was appended for the refused requests.
  CHECK(call(s, "GET", "/api/v1/events?type=profile.face", nullptr, 200)["events"].size() == 3);
  // Live capture needs a camera.
  call(s, "POST", "/api/v1/users/u-ada/faces", {{"live", {{"count", 2}}}}, 503);
  // Removing a face.
  const std::string f0 = faces[0]["face_id"];
  call(s, "DELETE", "/api/v1/users/u-ada/faces/" + f0, nullptr, 200);
  call(s, "DELETE", "/api/v1/users/u-ada/faces/" + f0, nullptr, 404);
  CHECK(call(s, "GET", "/api/v1/users/u-ada/faces", nullptr, 200)["faces"].size() == 2);
  CHECK(s.stop_with(SIGTERM) == 0);
}
