// The recogniser's vocabulary follows the log: object types and colours, places, people's names
// and the heard side of word maps join the bundled default, and leave with their events.
#include "server/speech_input.h"

#include <algorithm>
#include <catch2/catch.hpp>
#include <chrono>
#include <thread>

#include "perception/sim/speech.h"
#include "storage/event_log.h"
#include "storage/events/catalogue.h"
#include "tests/test_util.h"

using namespace hri;

namespace {

Event event(std::string type, nlohmann::json payload, std::optional<std::string> user = {}) {
  static std::int64_t seq = 0;
  Event e;
  e.seq = ++seq;
  e.type = std::move(type);
  e.payload = std::move(payload);
  e.user_id = std::move(user);
  return e;
}

bool has(const std::vector<std::string>& v, const std::string& w) {
  return std::find(v.begin(), v.end(), w) != v.end();
}

}  // namespace

TEST_CASE("VocabularyFold adds and removes what the world model and profiles name") {
  auto base = speech::Vocabulary::builtin();
  REQUIRE(base.ok());
  REQUIRE_FALSE(has(base->objects, "kettle"));
  VocabularyFold fold;
  const std::string id0 = fold.compose(*base).id();
  CHECK(id0 == base->id());

  CHECK(fold.apply(
      event("object.registered", {{"id", "k1"}, {"type", "Kettle"}, {"colour", "teal"}})));
  speech::Vocabulary v = fold.compose(*base);
  CHECK(has(v.objects, "kettle"));
  CHECK(has(v.colours, "teal"));
  CHECK(v.id() != id0);
  // The registered objects are the ones the robot can act on: the base's types, colours and
  // places give way to the world's (a "phone" nobody registered is not heard), and the surface
  // an object stands on is a place ("table" for table1; "floor" at floor height).
  CHECK(v.objects == std::vector<std::string>{"kettle"});
  CHECK(v.colours == std::vector<std::string>{"teal"});
  CHECK(v.places.empty());
  CHECK(fold.apply(event("object.registered", {{"id", "c1"},
                                               {"type", "cup"},
                                               {"colour", "red"},
                                               {"place", "table1"},
                                               {"position", {{"x", 1}, {"y", 0}, {"z", 0.72}}}})));
  CHECK(fold.apply(
      event("object.registered",
            {{"id", "b1"}, {"type", "ball"}, {"position", {{"x", 1}, {"y", 1}, {"z", 0.0}}}})));
  v = fold.compose(*base);
  CHECK(has(v.objects, "cup"));
  CHECK(has(v.places, "table"));
  CHECK(has(v.places, "floor"));
  CHECK_FALSE(has(v.places, "kitchen"));
  CHECK(fold.apply(event("object.removed", {{"id", "c1"}})));
  CHECK(fold.apply(event("object.removed", {{"id", "b1"}})));

  CHECK(fold.apply(event("place.defined", {{"name", "living room"}})));
  CHECK(fold.apply(event("user.enrolled", {{"name", "Anna"}}, "u-anna")));
  CHECK(fold.apply(
      event(kProfileWordMap, {{"op", "set"}, {"heard", "cop"}, {"intended", "cup"}}, "u-anna")));
  v = fold.compose(*base);
  CHECK(has(v.places, "living room"));
  CHECK_FALSE(has(v.places, "bathroom"));
  CHECK(has(v.people, "anna"));
  CHECK(has(v.extra, "cop"));

  // A word map entry without a person, or an unrelated event, changes nothing.
  CHECK_FALSE(fold.apply(event(kProfileWordMap, {{"op", "set"}, {"heard", "x"}})));
  CHECK_FALSE(fold.apply(event("face.tracked", nlohmann::json::object())));

  // Erasing Anna removes her name and her map's words; removing the kettle removes its words.
  CHECK(fold.apply(event("user.erased", nlohmann::json::object(), "u-anna")));
  CHECK(fold.apply(event("object.removed", {{"id", "k1"}})));
  v = fold.compose(*base);
  CHECK_FALSE(has(v.people, "anna"));
  CHECK_FALSE(has(v.extra, "cop"));
  CHECK_FALSE(has(v.objects, "kettle"));
  CHECK(has(v.places, "living room"));
  // No objects left: the base's types and colours are back; the defined place still rules.
  CHECK(v.objects == base->objects);
  CHECK(v.places == std::vector<std::string>{"living room"});
}

TEST_CASE("to_utterance puts word times on the world clock") {
  speech::Recognition r;
  r.mode = speech::RecognitionMode::kDomain;
  r.vocabulary_id = "abc";
  r.duration_s = 1.5;
  speech::RecognisedWord w;
  w.text = "stop";
  w.start_s = 0.25;
  w.end_s = 0.75;
  w.confidence = 0.9;
  r.words.push_back(w);
  w.text = "cup";
  w.confidence = 0.1;
  r.rejected.push_back(w);
  const Micros start = 1'700'000'000'000'000;
  SpeechUtterance u = to_utterance(r, start, "upload");
  REQUIRE(u.words.size() == 1);
  CHECK(u.words[0].start == start + 250'000);
  CHECK(u.words[0].end == start + 750'000);
  CHECK(u.words[0].confidence == 0.9);
  CHECK(u.rejected.size() == 1);
  CHECK(u.end == start + 1'500'000);
  CHECK(u.mode == "domain");
  CHECK(u.vocabulary == "abc");
  CHECK(u.source == "upload");
}

TEST_CASE("SpeechInput regenerates the grammar when an object type is registered in the log") {
  auto spoken = sim::synthesize_speech("pick up the kettle", "en-us", 175);
  if (!spoken.ok()) {
    WARN("SKIPPED: espeak-ng unavailable: " << spoken.status().to_string());
    return;
  }
  const Catalogue& cat = Catalogue::builtin();
  test::TempDir dir;
  LogOptions lo;
  lo.path = dir.file("hri.db");
  auto log = EventLog::open(lo, cat);
  REQUIRE(log.ok());
  SpeechInput input(**log, {});
  input.start();
  auto wait_ready = [&] {
    for (int i = 0; i < 600 && input.status_json()["state"] == "loading"; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    REQUIRE(input.status_json()["state"] == "ready");
  };
  wait_ready();
  const auto noisy = sim::mix_noise(spoken->samples, 20, "white", 7, nullptr);
  auto heard = [&] {
    auto u = input.recognise_now(noisy, speech::RecognitionMode::kDomain, 1000, "file");
    REQUIRE(u.ok());
    std::vector<std::string> words;
    for (const auto* part : {&u->words, &u->rejected})
      for (const SpokenWordEvent& w : *part) words.push_back(w.text);
    return words;
  };
  const std::string id_before = input.status_json()["vocabulary"]["id"];
  CHECK_FALSE(has(heard(), "kettle"));

  Event e;
  e.type = "object.registered";
  e.source = "test";
  e.session = "test";
  e.occurred_at = now_micros();
  e.payload = {{"object_id", "obj-7"},
               {"type", "kettle"},
               {"colour", "white"},
               {"position", {{"x", 1.0}, {"y", 0.0}, {"z", 0.9}}}};
  REQUIRE((*log)->append({e}).ok());
  std::string id_after = id_before;
  for (int i = 0; i < 100 && id_after == id_before; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    id_after = input.status_json()["vocabulary"]["id"];
  }
  CHECK(id_after != id_before);
  CHECK(has(heard(), "kettle"));

  // Clips queued to it become speech.utterance events in the log, with the clip's origin.
  AudioClip clip;
  clip.start_us = 5'000'000;
  clip.samples = noisy;
  ClipOrigin origin;
  origin.source = "file";
  origin.mode = Mode::kSimulated;
  origin.session = "s1";
  REQUIRE(input.submit(clip, origin).ok());
  // The simulator's fast_speech clips carry the scripted text and no audio: its words, timed
  // from the clip's start.
  AudioClip scripted;
  scripted.start_us = 9'000'000;
  scripted.text = "turn left";
  REQUIRE(input.submit(scripted, origin).ok());
  input.stop();
  (*log)->close();
  LogOptions ro = lo;
  ro.read_only = true;
  auto reread = EventLog::open(ro, cat);
  REQUIRE(reread.ok());
  Query q;
  q.types = {kSpeechUtterance};
  auto events = (*reread)->read(q);
  REQUIRE(events.ok());
  REQUIRE(events->size() == 2);
  const Event& u = events->front();
  CHECK(u.occurred_at == 5'000'000);
  CHECK(u.mode == Mode::kSimulated);
  CHECK(u.session == "s1");
  CHECK(u.payload["source"] == "file");
  CHECK(u.payload["vocabulary"] == id_after);
  const Event& s = events->back();
  CHECK(s.occurred_at == 9'000'000);
  REQUIRE(s.payload["words"].size() == 2);
  CHECK(s.payload["words"][0]["text"] == "turn");
  CHECK(s.payload["words"][1]["text"] == "left");
  CHECK(s.payload["words"][0]["start"].get<Micros>() >= 9'000'000);
  CHECK(s.payload["words"][1]["start"].get<Micros>() >
        s.payload["words"][0]["start"].get<Micros>());
}

TEST_CASE("SpeechInput hears the answer to 'What is your name?' in name mode, once") {
  auto spoken = sim::synthesize_speech("my name is robert", "en-us", 160);
  if (!spoken.ok()) {
    WARN("SKIPPED: espeak-ng unavailable: " << spoken.status().to_string());
    return;
  }
  test::TempDir dir;
  LogOptions lo;
  lo.path = dir.file("hri.db");
  auto log = EventLog::open(lo, Catalogue::builtin());
  REQUIRE(log.ok());
  SpeechInput input(**log, {});
  input.start();
  for (int i = 0; i < 600 && input.status_json()["state"] == "loading"; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  REQUIRE(input.status_json()["state"] == "ready");
  const Micros asked = now_micros();
  Event prompt;
  prompt.type = "dialogue.prompt";
  prompt.source = "reducer:people";
  prompt.session = "test";
  prompt.occurred_at = asked;
  prompt.payload = {
      {"turn", "id-1"}, {"kind", "ask_name"}, {"awaits", "name"}, {"text", "What is your name?"}};
  REQUIRE((*log)->append({prompt}).ok());
  // The follower sees the question before the answer comes.
  std::this_thread::sleep_for(std::chrono::milliseconds(400));
  auto modes = [&](size_t n) {
    std::vector<std::string> out;
    for (int i = 0; i < 600; ++i) {
      Query q;
      q.types = {"speech.utterance"};
      auto got = (*log)->read(q);
      REQUIRE(got.ok());
      out.clear();
      for (const auto& e : *got) out.push_back(e.payload.value("mode", ""));
      if (out.size() >= n) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return out;
  };
  AudioClip answer;
  answer.start_us = asked + 2'000'000;
  answer.samples = spoken->samples;
  REQUIRE(input.submit(answer, {}).ok());
  CHECK(modes(1) == std::vector<std::string>{"name"});
  {
    Query q;
    q.types = {"speech.utterance"};
    auto got = (*log)->read(q);
    REQUIRE(got.ok());
    REQUIRE(!got->empty());
    std::vector<std::string> heard;
    const nlohmann::json words = got->front().payload["words"];
    for (const auto& w : words) heard.push_back(w.value("text", ""));
    CHECK(std::find(heard.begin(), heard.end(), "robert") != heard.end());
  }
  // The next clip is a command again.
  answer.start_us = asked + 6'000'000;
  REQUIRE(input.submit(answer, {}).ok());
  CHECK(modes(2) == std::vector<std::string>{"name", "domain"});
  input.stop();
}
