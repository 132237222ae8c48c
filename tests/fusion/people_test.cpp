#include "fusion/people.h"

#include <catch2/catch.hpp>

#include "storage/events/catalogue.h"
#include "storage/events/people_events.h"

using namespace hri;
using json = nlohmann::json;

namespace {

// Feeds events to a People reducer the way the host does: each derived event is applied back
// (as the log would deliver it) and collected.
struct Harness {
  People people;
  std::int64_t seq = 0;
  std::vector<Event> derived;

  std::vector<Event> event(const std::string& type, json payload, double t_s,
                           const std::string& user = "", const std::string& source = "api") {
    Event e;
    e.type = type;
    e.seq = ++seq;
    e.source = source;
    e.session = "s";
    e.occurred_at = static_cast<Micros>(t_s * 1e6);
    if (!user.empty()) e.user_id = user;
    e.payload = std::move(payload);
    const Status valid = Catalogue::builtin().validate(e);
    INFO(type << ": " << valid.to_string());
    REQUIRE(valid.ok());
    std::vector<Event> out;
    people.apply(e, &out);
    std::vector<Event> all;
    for (Event& d : out) {
      d.seq = ++seq;
      d.source = "reducer:people";
      d.session = "s";
      if (d.occurred_at == 0) d.occurred_at = e.occurred_at;
      const Status dv = Catalogue::builtin().validate(d);
      INFO(d.type << ": " << dv.to_string() << " " << d.payload.dump());
      REQUIRE(dv.ok());
      derived.push_back(d);
      all.push_back(d);
      std::vector<Event> more;
      people.apply(d, &more);
      REQUIRE(more.empty());
    }
    return all;
  }
  void enrol(const std::string& id, const std::string& name, double height = 0,
             std::vector<std::string> keeps = {"name", "face_templates"}) {
    UserEnrolled en;
    en.user_id = id;
    en.name = name;
    en.height_m = height;
    en.consent.given_at = 1;
    en.consent.keeps = keeps;
    event(kUserEnrolled, en, 0.1, id);
  }
  std::vector<Event> say(const std::vector<std::string>& words, double t_s) {
    json ws = json::array();
    double t = t_s;
    for (const auto& w : words) {
      ws.push_back({{"text", w},
                    {"confidence", 0.9},
                    {"start", static_cast<Micros>(t * 1e6)},
                    {"end", static_cast<Micros>((t + 0.3) * 1e6)}});
      t += 0.3;
    }
    return event("speech.utterance",
                 {{"words", ws},
                  {"start", static_cast<Micros>(t_s * 1e6)},
                  {"end", static_cast<Micros>(t * 1e6)},
                  {"source", "external"}},
                 t_s);
  }
};

std::vector<const Event*> of_type(const std::vector<Event>& events, const std::string& type) {
  std::vector<const Event*> out;
  for (const auto& e : events)
    if (e.type == type) out.push_back(&e);
  return out;
}

}  // namespace

TEST_CASE("PeopleFoldsEnrolmentProfileFacesAndErasure", "[fusion][people]") {
  Harness h;
  h.enrol("u-anna", "Anna", 1.62);
  h.enrol("u-bob", "Bob");
  REQUIRE(h.people.find("u-anna"));
  CHECK(h.people.find("u-anna")->name == "Anna");
  CHECK(h.people.find_by_name("anna")->user_id == "u-anna");

  h.event(kProfilePerson, {{"op", "set"}, {"height_m", 1.64}, {"notes", "likes tea"}}, 1, "u-anna");
  h.event(kProfileFace,
          {{"op", "add"}, {"face_id", "f1"}, {"template", "AAAA"}, {"source", "upload"}}, 2,
          "u-anna");
  h.event(kProfileFace,
          {{"op", "add"}, {"face_id", "f2"}, {"template", "BBBB"}, {"source", "live"}}, 3,
          "u-anna");
  h.event(kProfileFace, {{"op", "remove"}, {"face_id", "f1"}}, 4, "u-anna");
  const Person* anna = h.people.find("u-anna");
  CHECK(anna->height_m == Approx(1.64));
  CHECK(anna->notes == "likes tea");
  REQUIRE(anna->faces.size() == 1);
  CHECK(anna->faces.at("f2").template_text == "BBBB");

  // PUT semantics: replace resets what it does not name.
  h.event(kProfilePerson, {{"op", "replace"}, {"name", "Anna K"}}, 5, "u-anna");
  CHECK(h.people.find("u-anna")->height_m == 0);
  CHECK(h.people.find("u-anna")->notes.empty());
  CHECK(h.people.find("u-anna")->name == "Anna K");

  // A profile for someone never enrolled keeps nothing.
  h.event(kProfilePerson, {{"op", "set"}, {"name", "Eve"}}, 6, "u-eve");
  CHECK_FALSE(h.people.find("u-eve"));

  // Facets other issues learn show up in the aggregate profile.
  h.event("profile.word_map", {{"op", "set"}, {"heard", "cap"}, {"intended", "cup"}}, 7, "u-anna");
  h.event("command.issued",
          {{"command_id", "cmd-1"},
           {"action", "pick_up"},
           {"targets", {{{"kind", "object"}, {"id", "cup1"}}}},
           {"steps", json::array()},
           {"text", "pick up cup 1"},
           {"turn", "t1"}},
          8, "u-anna", "reducer:dialogue");
  const json profile = h.people.user_json("u-anna");
  CHECK(profile["word_map"].size() == 1);
  CHECK(profile["asked"]["objects"]["cup1"] == 1);
  CHECK(profile["asked"]["actions"]["pick_up"] == 1);

  // Snapshot round trip.
  People copy;
  REQUIRE(copy.restore(h.people.snapshot()).ok());
  CHECK(copy.snapshot() == h.people.snapshot());

  // Erasure drops the person and every facet; the id is remembered and never reused.
  h.event(kUserErased, {{"user_id", "u-anna"}}, 9, "u-anna");
  CHECK_FALSE(h.people.find("u-anna"));
  CHECK(h.people.erased("u-anna"));
  CHECK(h.people.user_json("u-anna").is_null());
  const std::string snap = h.people.snapshot().dump();
  CHECK(snap.find("Anna") == std::string::npos);
  CHECK(snap.find("BBBB") == std::string::npos);
  CHECK(snap.find("cap") == std::string::npos);
  h.enrol("u-anna", "Anna");
  CHECK_FALSE(h.people.find("u-anna"));
  CHECK(h.people.find("u-bob"));
}

TEST_CASE("PeopleReadsErasedPersonalFieldsAsEmpty", "[fusion][people]") {
  Harness h;
  // What a replay after erasure reads: the sealed name is {"$erased": true}.
  Event e;
  e.type = kUserEnrolled;
  e.seq = 1;
  e.user_id = "u-x";
  e.occurred_at = 1;
  e.payload = {{"user_id", "u-x"},
               {"name", {{"$erased", true}}},
               {"consent", {{"given_by", "self"}, {"given_at", 1}, {"keeps", {"name"}}}}};
  std::vector<Event> out;
  h.people.apply(e, &out);
  REQUIRE(h.people.find("u-x"));
  CHECK(h.people.find("u-x")->name.empty());
}

TEST_CASE("PeopleAsksWhoAnAmbiguousPersonIsAndTheAnswerSettlesIt", "[fusion][people]") {
  Harness h;
  h.enrol("u-anna", "Anna", 1.62);
  h.enrol("u-beth", "Beth", 1.62);
  UserIdentified amb;
  amb.person_id = "p1";
  amb.status = "ambiguous";
  amb.method = "face";
  amb.height_m = 1.63;
  amb.candidates = {{"u-anna", 0.8, 1.62}, {"u-beth", 0.78, 1.62}};
  auto out = h.event(kUserIdentified, amb, 1, "", "kinect0");
  auto prompts = of_type(out, "dialogue.prompt");
  REQUIRE(prompts.size() == 1);
  CHECK(prompts[0]->payload["kind"] == "confirm_identity");
  CHECK(prompts[0]->payload["text"] == "Are you Anna?");
  // Sealed with the key of the person it names.
  CHECK(prompts[0]->user_id == std::optional<std::string>("u-anna"));
  auto says = of_type(out, "robot.say");
  REQUIRE(says.size() == 1);
  CHECK(says[0]->user_id == std::optional<std::string>("u-anna"));

  SECTION("yes settles it") {
    out = h.say({"yes"}, 2);
    auto ids = of_type(out, kUserIdentified);
    REQUIRE(ids.size() == 1);
    CHECK(ids[0]->payload["user_id"] == "u-anna");
    CHECK(ids[0]->payload["method"] == "confirmed");
    CHECK(ids[0]->payload["status"] == "identified");
    CHECK(h.people.present().at("p1").user_id == "u-anna");
    CHECK_FALSE(h.people.question());
  }
  SECTION("no asks the next candidate, then offers to learn") {
    out = h.say({"no"}, 2);
    prompts = of_type(out, "dialogue.prompt");
    REQUIRE(prompts.size() == 1);
    CHECK(prompts[0]->payload["text"] == "Are you Beth?");
    out = h.say({"no"}, 3);
    auto ids = of_type(out, kUserIdentified);
    REQUIRE(ids.size() == 1);
    CHECK(ids[0]->payload["status"] == "denied");
    CHECK(ids[0]->payload["user_id"] == "");
    prompts = of_type(out, "dialogue.prompt");
    REQUIRE(prompts.size() == 1);
    CHECK(prompts[0]->payload["kind"] == "ask_consent");
    // Learning by dialogue: consent, then the name.
    out = h.say({"yes"}, 4);
    prompts = of_type(out, "dialogue.prompt");
    REQUIRE(prompts.size() == 1);
    CHECK(prompts[0]->payload["kind"] == "ask_name");
    CHECK(prompts[0]->payload["awaits"] == "name");
    // A misheard name is denied and asked again; the name is confirmed before it is kept.
    out = h.say({"my", "name", "is", "karen"}, 5);
    CHECK(of_type(out, kUserEnrolled).empty());
    prompts = of_type(out, "dialogue.prompt");
    REQUIRE(prompts.size() == 1);
    CHECK(prompts[0]->payload["kind"] == "confirm_name");
    CHECK(prompts[0]->payload["text"] == "Is your name Karen?");
    CHECK(prompts[0]->payload["awaits"] == "yes_no");
    out = h.say({"no"}, 6);
    prompts = of_type(out, "dialogue.prompt");
    REQUIRE(prompts.size() == 1);
    CHECK(prompts[0]->payload["kind"] == "ask_name");
    CHECK(prompts[0]->payload["awaits"] == "name");
    out = h.say({"carol"}, 7);
    prompts = of_type(out, "dialogue.prompt");
    REQUIRE(prompts.size() == 1);
    CHECK(prompts[0]->payload["text"] == "Is your name Carol?");
    out = h.say({"yes"}, 8);
    auto enrolled = of_type(out, kUserEnrolled);
    REQUIRE(enrolled.size() == 1);
    const std::string uid = enrolled[0]->payload["user_id"];
    CHECK(enrolled[0]->payload["name"] == "Carol");
    // Her measured height is kept with her name (the identity stage's height cue).
    CHECK(enrolled[0]->payload["height_m"] == Approx(1.63));
    CHECK(enrolled[0]->payload["source"] == "dialogue");
    CHECK(enrolled[0]->payload["consent"]["given_by"] == "self");
    ids = of_type(out, kUserIdentified);
    REQUIRE(ids.size() == 1);
    CHECK(ids[0]->payload["method"] == "enrolled");
    CHECK(ids[0]->payload["person_id"] == "p1");
    REQUIRE(h.people.find(uid));
    CHECK(h.people.present().at("p1").user_id == uid);
  }
  SECTION("an unanswered question lapses in event time") {
    REQUIRE(h.people.wake_at());
    h.event("clock.tick", {{"at", 14000000}}, 14);
    CHECK_FALSE(h.people.question());
    out = h.say({"yes"}, 15);
    CHECK(of_type(out, kUserIdentified).empty());
  }
}

TEST_CASE("PeopleLearnsAFaceWhenAskedAndKnowsWhoItKnows", "[fusion][people]") {
  Harness h;
  h.enrol("u-anna", "Anna");
  // Nobody in view.
  auto out = h.say({"learn", "my", "face"}, 1);
  REQUIRE(of_type(out, "robot.say").size() == 1);
  CHECK(of_type(out, "robot.say")[0]->payload["text"] ==
        "I cannot see you. Please stand in front of me.");
  // Anna comes into view, identified: greeted by name, once per stay; nothing to learn.
  out = h.event(kUserIdentified,
                UserIdentified{"p1", "f1", "u-anna", "identified", "face", 0.9, 1.6, {}, 3}, 2,
                "u-anna", "kinect0");
  REQUIRE(of_type(out, "robot.say").size() == 1);
  CHECK(of_type(out, "robot.say")[0]->payload["text"] == "Hello, Anna.");
  CHECK(of_type(out, "robot.say")[0]->user_id == std::optional<std::string>("u-anna"));
  out = h.event(kUserIdentified,
                UserIdentified{"p1", "f9", "u-anna", "identified", "face", 0.9, 1.6, {}, 3}, 2.5,
                "u-anna", "kinect0");
  CHECK(out.empty());  // her face came back: no second greeting
  out = h.say({"learn", "my", "face"}, 3);
  REQUIRE(of_type(out, "robot.say").size() == 1);
  CHECK(of_type(out, "robot.say")[0]->payload["text"] == "I know you already, Anna.");
  // A stranger comes into view: offered to be learned; a name already taken is refused.
  h.event("person.left", {{"person_id", "p1"}, {"reason", "not_seen"}}, 4);
  out = h.event(kUserIdentified, UserIdentified{"p2", "f2", "", "unknown", "face", 0.1, 1.7, {}, 3},
                5, "", "kinect0");
  auto offer = of_type(out, "dialogue.prompt");
  REQUIRE(offer.size() == 1);
  CHECK(offer[0]->payload["kind"] == "ask_consent");
  h.say({"yes"}, 7);
  h.say({"anna"}, 8);
  out = h.say({"yes"}, 9);
  CHECK(of_type(out, kUserEnrolled).empty());
  REQUIRE(of_type(out, "robot.say").size() == 1);
  CHECK(of_type(out, "robot.say")[0]->payload["text"] ==
        "I already know someone called Anna. A caregiver can add you instead.");
  // Asked by the stranger themselves once the offer has lapsed: the same questions.
  out = h.say({"remember", "me"}, 30);
  REQUIRE(of_type(out, "dialogue.prompt").size() == 1);
  CHECK(of_type(out, "dialogue.prompt")[0]->payload["kind"] == "ask_consent");
}

TEST_CASE("PeopleGivesUpOnANameDeniedThreeTimes", "[fusion][people]") {
  Harness h;
  auto out =
      h.event(kUserIdentified, UserIdentified{"p2", "f2", "", "unknown", "face", 0.1, 1.7, {}, 3},
              1, "", "kinect0");
  REQUIRE(of_type(out, "dialogue.prompt").size() == 1);
  h.say({"yes"}, 2);
  double t = 3;
  for (int attempt = 1; attempt <= 3; ++attempt) {
    out = h.say({"i", "am", "bill"}, t++);
    REQUIRE(of_type(out, "dialogue.prompt").size() == 1);
    CHECK(of_type(out, "dialogue.prompt")[0]->payload["kind"] == "confirm_name");
    out = h.say({"no"}, t++);
    if (attempt < 3) {
      REQUIRE(of_type(out, "dialogue.prompt").size() == 1);
      CHECK(of_type(out, "dialogue.prompt")[0]->payload["text"] == "Sorry. What is your name?");
    }
  }
  CHECK(of_type(out, "dialogue.prompt").empty());
  REQUIRE(of_type(out, "robot.say").size() == 1);
  CHECK(of_type(out, "robot.say")[0]->payload["text"] ==
        "Sorry, I did not understand your name. A caregiver can add you.");
  CHECK_FALSE(h.people.question());
  CHECK(of_type(h.say({"yes"}, t), kUserEnrolled).empty());
}

TEST_CASE("PeopleDoesNotGreetOrOfferWhenToldNotTo", "[fusion][people]") {
  PeopleOptions o;
  o.greet = false;
  o.offer_learning_on_sight = false;
  Harness h;
  h.people = People(o);
  h.enrol("u-anna", "Anna");
  auto out = h.event(kUserIdentified,
                     UserIdentified{"p1", "f1", "u-anna", "identified", "face", 0.9, 1.6, {}, 3}, 1,
                     "u-anna", "kinect0");
  CHECK(out.empty());
  out = h.event(kUserIdentified, UserIdentified{"p2", "f2", "", "unknown", "face", 0.1, 1.7, {}, 3},
                2, "", "kinect0");
  CHECK(out.empty());
}

TEST_CASE("PeopleLeavesTheFloorToTheDialoguesOwnQuestion", "[fusion][people]") {
  Harness h;
  auto out =
      h.event(kUserIdentified, UserIdentified{"p1", "f1", "", "unknown", "face", 0.1, 1.7, {}, 3},
              1, "", "kinect0");
  REQUIRE(of_type(out, "dialogue.prompt").size() == 1);  // the offer to learn them
  // The dialogue then asks its own question: the "yes" that follows is the command's, not a
  // consent to be learned.
  h.event("dialogue.prompt",
          {{"turn", "t1"},
           {"kind", "confirm"},
           {"awaits", "yes_no"},
           {"text", "Do you want me to pick up the cup?"}},
          2, "", "reducer:dialogue");
  CHECK_FALSE(h.people.question());
  out = h.say({"yes"}, 3);
  CHECK(out.empty());
  // While the dialogue waits, a stranger is not asked either; once a command settles it, they are.
  out = h.event(kUserIdentified, UserIdentified{"p2", "f2", "", "unknown", "face", 0.1, 1.7, {}, 3},
                4, "", "kinect0");
  CHECK(out.empty());
  h.event("command.issued",
          {{"command_id", "cmd-9"},
           {"action", "pick_up"},
           {"targets", json::array()},
           {"steps", json::array()},
           {"text", "pick up cup 1"},
           {"turn", "t1"}},
          5, "", "reducer:dialogue");
  out = h.event(kUserIdentified, UserIdentified{"p3", "f3", "", "unknown", "face", 0.1, 1.7, {}, 3},
                6, "", "kinect0");
  CHECK(of_type(out, "dialogue.prompt").size() == 1);
}

TEST_CASE("NameFromAnswerDropsTheLeadIn", "[fusion][people]") {
  CHECK(name_from_answer({"my", "name", "is", "anna", "smith"}) == "Anna Smith");
  CHECK(name_from_answer({"i'm", "bob"}) == "Bob");
  CHECK(name_from_answer({"call", "me", "cy"}) == "Cy");
  CHECK(name_from_answer({"dora"}) == "Dora");
  CHECK(name_from_answer({"my", "name", "is"}).empty());
}
