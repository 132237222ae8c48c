// The dialogue reducer on scripted event streams (issue 7 "Tests"): ambiguity → question →
// pointing resolves it; action inference from the classes and from the robot's state; stop from a
// low-confidence word and from a posture while a command runs; waiting in event time for a late
// gesture; a person's own posture; and a snapshot taken mid-dialogue giving the same decisions.
#include "fusion/dialogue.h"

#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <functional>

#include "storage/events/catalogue.h"
#include "storage/events/dialogue_events.h"
#include "storage/events/foundation_events.h"
#include "storage/events/hands_events.h"
#include "storage/events/pointing_events.h"
#include "storage/events/sensing_events.h"
#include "storage/events/speech_events.h"

using namespace hri;

namespace {

constexpr Micros kBase = 1'700'000'000'000'000;
Micros at(double s) { return kBase + Micros(std::llround(s * 1e6)); }

const Point3 kEye{2.3, 0.0, 1.6};
const Point3 kHand{1.95, -0.15, 1.3};

Point3 unit_towards(Point3 from, Point3 to) {
  Point3 d{to.x - from.x, to.y - from.y, to.z - from.z};
  const double n = std::sqrt(d.x * d.x + d.y * d.y + d.z * d.z);
  return {d.x / n, d.y / n, d.z / n};
}

// Feeds events to one Dialogue as the log would: each gets the next seq, and what the reducer
// derives goes into the log (and back through the reducer) right after it.
class Harness {
 public:
  explicit Harness(DialogueOptions o = {}) : d_(nullptr, o) {}

  std::vector<Event> feed(Event e) {
    e.seq = ++seq_;
    e.id = "e" + std::to_string(e.seq);
    if (e.source.empty()) e.source = "test";
    e.session = "s";
    log_.push_back(e);
    std::vector<Event> out;
    d_.apply(e, &out);
    for (auto& o : out) {
      o.seq = ++seq_;
      o.id = "d" + std::to_string(o.seq);
      o.source = "reducer:dialogue";
      o.session = "s";
      Status valid = Catalogue::builtin().validate(o);
      INFO(o.type << " " << o.payload.dump());
      CHECK(valid.ok());
      log_.push_back(o);
      std::vector<Event> again;
      d_.apply(o, &again);
      CHECK(again.empty());
    }
    return out;
  }
  std::vector<Event> event(const std::string& type, const nlohmann::json& payload, double t,
                           const std::string& user = "") {
    Event e;
    e.type = type;
    e.payload = payload;
    e.occurred_at = at(t);
    if (!user.empty()) e.user_id = user;
    return feed(e);
  }
  // Words spoken from t, 0.3 s apart; "~word" is rejected by the recogniser.
  std::vector<Event> say(double t, std::vector<std::pair<std::string, double>> words) {
    SpeechUtterance u;
    double w_at = t;
    for (const auto& [text, conf] : words) {
      SpokenWordEvent w{text, conf, at(w_at), at(w_at + 0.28)};
      if (!text.empty() && text[0] == '~') {
        w.text = text.substr(1);
        u.rejected.push_back(w);
      } else {
        u.words.push_back(w);
      }
      w_at += 0.3;
    }
    u.start = at(t);
    u.end = at(w_at);
    u.source = "simulator";
    u.mode = "domain";
    u.person_id = "p1";
    return event(kSpeechUtterance, u, t);
  }
  // A pointing gesture held from t for `hold` s, towards `target` (the output comes later).
  std::vector<Event> point(double t, Point3 target, double quality = 0.9, double hold = 1.2,
                           const std::string& method = "eye_hand") {
    PointingVector v;
    v.person_id = "p1";
    v.method = method;
    v.hand = "right";
    v.origin = kHand;
    v.eye = kEye;
    v.direction = unit_towards(method == "eye_hand" ? kEye : kHand, target);
    v.duration_s = hold;
    v.quality = quality;
    v.output_at = at(t + hold);
    if (v.direction.z < 0) {
      const Point3& o = method == "eye_hand" ? kEye : kHand;
      const double k = -o.z / v.direction.z;
      v.floor = FloorSpot{o.x + k * v.direction.x, o.y + k * v.direction.y};
    }
    return event(kPointingVector, v, t);
  }
  std::vector<Event> tick(double t) { return event(kClockTick, ClockTick{at(t), {"dialogue"}}, t); }
  std::vector<Event> report(const std::string& kind, const std::string& id, double t) {
    return event("command." + kind, CommandReport{id, "", 0, 0}, t);
  }
  std::vector<Event> posture(double t, const std::string& name, const std::string& owner = "",
                             const std::string& person = "p1") {
    GesturePosture g;
    g.person_id = person;
    g.hand = "right";
    g.name = name;
    g.owner = owner;
    g.stable_frames = 4;
    g.scores = {{name, "", owner, 8.0, 1.0}, {"five", "", "", 12.0, 8.0 / 12.0}};
    return event(kGesturePosture, g, t);
  }
  void object(const std::string& id, const std::string& type, const std::string& colour, Point3 p) {
    ObjectRegistered o;
    o.object_id = id;
    o.type = type;
    o.colour = colour;
    o.position = p;
    o.size = {0.08, 0.08, 0.1};
    event(kObjectRegistered, o, 0);
  }
  void two_red_cups() {
    object("cup1", "cup", "red", kCup1);
    object("cup2", "cup", "red", kCup2);
  }
  Dialogue& dialogue() { return d_; }
  const std::vector<Event>& log() const { return log_; }

  static constexpr Point3 kCup1{1.0, 0.5, 0.72};
  static constexpr Point3 kCup2{1.0, -0.5, 0.72};
  static Point3 centre(Point3 p) { return {p.x, p.y, p.z + 0.05}; }

 private:
  Dialogue d_;
  std::int64_t seq_ = 0;
  std::vector<Event> log_;
};

const Event* find(const std::vector<Event>& v, const std::string& type) {
  for (const auto& e : v)
    if (e.type == type) return &e;
  return nullptr;
}

std::string text_of(const std::vector<Event>& v) {
  const Event* s = find(v, kRobotSay);
  return s ? s->payload.value("text", "") : "";
}

}  // namespace

TEST_CASE("BringMeThatCupWithPointingPicksTheRightOfTwoIdenticalCups", "[dialogue]") {
  Harness h;
  h.two_red_cups();
  // The words come first; the pointing (held from 10.2 s) is reported after the sentence.
  auto out = h.say(10.0, {{"bring", 0.9}, {"me", 0.7}, {"that", 0.8}, {"cup", 0.9}});
  CHECK(out.empty());  // waiting in event time for a late gesture
  REQUIRE(h.dialogue().wake_at());
  CHECK(*h.dialogue().wake_at() == at(11.2 + 1.5));  // the sentence's end + wait_s
  CHECK(h.point(10.2, Harness::centre(Harness::kCup2)).empty());
  CHECK(h.tick(12.0).empty());  // not yet
  out = h.tick(12.7);
  const Event* r = find(out, kFusionResult);
  REQUIRE(r);
  CHECK(r->payload["outcome"] == "confirm");
  CHECK(r->payload["classes"]["object"]["value"] == "cup2");
  CHECK(r->payload["classes"]["object"]["candidates"][0]["modes"].contains("pointing"));
  bool chosen = false;
  for (const auto& a : r->payload["alignment"]) chosen = chosen || a.value("chosen", false);
  CHECK(chosen);
  CHECK(text_of(out) == "Do you want me to bring the red cup number 2 to you?");
  const Event* p = find(out, kDialoguePrompt);
  REQUIRE(p);
  CHECK(p->payload["awaits"] == "yes_no");
  // The causes are the utterance, the pointing and the tick.
  CHECK(r->caused_by.size() == 3);

  out = h.say(15.0, {{"yes", 0.9}});
  const Event* c = find(out, kCommandIssued);
  REQUIRE(c);
  auto cmd = c->payload.get<CommandIssued>();
  CHECK(cmd.action == "bring");
  CHECK(cmd.confirmed);
  REQUIRE(cmd.targets.size() == 1);
  CHECK(cmd.targets[0].id == "cup2");
  REQUIRE(cmd.steps.size() == 3);
  CHECK(cmd.steps[0].op == "localise");
  CHECK(cmd.steps[0].target == "cup2");
  CHECK(cmd.steps[1].op == "grasp");
  CHECK(cmd.steps[2].op == "go_to_user");
  const Event* st = find(out, kRobotStatus);
  REQUIRE(st);
  CHECK(st->payload["state"] == "working");

  // The navigation stack's reports move the robot's state.
  h.report("accepted", cmd.command_id, 16);
  out = h.report("done", cmd.command_id, 30);
  st = find(out, kRobotStatus);
  REQUIRE(st);
  CHECK(st->payload["state"] == "finished");
  CHECK(st->payload["holding"] == "cup2");
  CHECK(text_of(out) == "Task finished.");

  // Holding cup2 and hearing "the cup" with the verb missed: put it down (6.2.5).
  out = h.say(40.0, {{"cup", 0.8}});
  CHECK(out.empty());  // an object word waits for a gesture
  out = h.tick(42.0);
  r = find(out, kFusionResult);
  REQUIRE(r);
  CHECK(r->payload["action"]["value"] == "put_down");
  CHECK(r->payload["action"]["how"] == "robot_state");
  CHECK(text_of(out) == "Do you want me to put down the red cup number 2?");
}

TEST_CASE("PickUpTheCupWithTwoCupsAsksWhichAndAPointingSettlesIt", "[dialogue]") {
  Harness h;
  h.two_red_cups();
  h.say(10.0, {{"pick", 0.8}, {"up", 0.8}, {"the", 0.5}, {"cup", 0.9}});
  auto out = h.tick(13.0);
  const Event* r = find(out, kFusionResult);
  REQUIRE(r);
  CHECK(r->payload["outcome"] == "ask_which");
  CHECK(r->payload["summary"] == "asked which cup: cup1 and cup2 tie at 0.25");
  CHECK(r->payload["ambiguous"] == nlohmann::json::array({"object"}));
  CHECK(text_of(out) == "Which cup do you want me to pick up?");
  const Event* p = find(out, kDialoguePrompt);
  REQUIRE(p);
  CHECK(p->payload["candidates"] == nlohmann::json::array({"cup1", "cup2"}));

  // Snapshot mid-dialogue: a restored reducer decides the answer the same way.
  Dialogue copy;
  REQUIRE(copy.restore(h.dialogue().snapshot()).ok());
  CHECK(copy.snapshot() == h.dialogue().snapshot());

  out = h.point(14.5, Harness::centre(Harness::kCup1));
  r = find(out, kFusionResult);
  REQUIRE(r);
  CHECK(r->payload["classes"]["object"]["value"] == "cup1");
  CHECK(text_of(out) == "Do you want me to pick up the red cup number 1?");

  Event again = h.log()[h.log().size() - out.size() - 1];  // the pointing, as fed
  std::vector<Event> out2;
  copy.apply(again, &out2);
  REQUIRE(out2.size() == out.size());
  for (size_t i = 0; i < out.size(); ++i) {
    CHECK(out2[i].type == out[i].type);
    CHECK(out2[i].payload == out[i].payload);
    CHECK(out2[i].caused_by == out[i].caused_by);
  }

  out = h.say(17.0, {{"yes", 0.95}});
  const Event* c = find(out, kCommandIssued);
  REQUIRE(c);
  CHECK(c->payload["action"] == "pick_up");
  CHECK(c->payload["targets"][0]["id"] == "cup1");
}

TEST_CASE("TurnLeftWithTheVerbMissedIsInferredAndConfirmed", "[dialogue]") {
  Harness h;
  auto out = h.say(5.0, {{"left", 0.7}});
  const Event* r = find(out, kFusionResult);
  REQUIRE(r);
  CHECK(r->payload["action"]["value"] == "turn");
  CHECK(r->payload["action"]["how"] == "inferred");
  CHECK(r->payload["outcome"] == "confirm");
  CHECK(text_of(out) == "Do you want me to turn left?");
  out = h.say(8.0, {{"yes", 0.9}});
  const Event* c = find(out, kCommandIssued);
  REQUIRE(c);
  CHECK(c->payload["action"] == "turn");
  CHECK(c->payload["targets"][0]["kind"] == "direction");
  CHECK(c->payload["targets"][0]["id"] == "left");
  // Turning is not risky: spoken whole, it runs without a question.
  h.report("done", c->payload["command_id"], 9);
  out = h.say(12.0, {{"turn", 0.9}, {"right", 0.8}});
  CHECK(find(out, kDialoguePrompt) == nullptr);
  c = find(out, kCommandIssued);
  REQUIRE(c);
  CHECK(c->payload["targets"][0]["id"] == "right");
  CHECK_FALSE(c->payload["confirmed"].get<bool>());
}

TEST_CASE("GoThereTakesThePointedFloorSpotAndGoToTheKitchenThePlace", "[dialogue]") {
  Harness h;
  h.event(kPlaceDefined, PlaceDefined{"kitchen", 4.0, -2.0, 90}, 0);
  h.say(10.0, {{"go", 0.9}, {"there", 0.8}});
  h.point(10.1, {1.0, 1.0, 0.0});
  auto out = h.tick(12.5);
  CHECK(text_of(out) == "Do you want me to go to that spot?");
  out = h.say(14.0, {{"yes", 0.9}});
  const Event* c = find(out, kCommandIssued);
  REQUIRE(c);
  auto cmd = c->payload.get<CommandIssued>();
  REQUIRE(cmd.targets.size() == 1);
  CHECK(cmd.targets[0].kind == "spot");
  CHECK(cmd.targets[0].x == Approx(1.0).margin(1e-6));
  CHECK(cmd.targets[0].y == Approx(1.0).margin(1e-6));
  h.report("done", cmd.command_id, 20);

  out = h.say(30.0, {{"go", 0.9}, {"to", 0.8}, {"the", 0.5}, {"kitchen", 0.85}});
  CHECK(text_of(out) == "Do you want me to go to the kitchen?");
  out = h.say(33.0, {{"yes", 0.9}});
  c = find(out, kCommandIssued);
  REQUIRE(c);
  cmd = c->payload.get<CommandIssued>();
  CHECK(cmd.targets[0].kind == "place");
  CHECK(cmd.targets[0].id == "kitchen");
  CHECK(cmd.targets[0].x == 4.0);
  CHECK(cmd.steps[0].op == "go_to");
  CHECK(cmd.steps[0].target == "kitchen");
  h.report("done", cmd.command_id, 35);

  // One gesture seen by both methods, their floor spots apart: the spot is their mean weighted
  // by 5.7's p(m) = q · p(m; low, distance), not the vector that came last.
  h.say(40.0, {{"go", 0.9}, {"there", 0.8}});
  h.point(40.1, {1.0, 1.0, 0.0}, 0.9, 1.2, "eye_hand");
  h.point(40.2, {1.4, 0.6, 0.0}, 0.6, 1.2, "forearm");
  h.tick(42.5);
  out = h.say(44.0, {{"yes", 0.9}});
  c = find(out, kCommandIssued);
  REQUIRE(c);
  cmd = c->payload.get<CommandIssued>();
  const PreferenceCounts& generic = generic_preferences();
  const double reach_eh = std::hypot(1.0 - kHand.x, 1.0 - kHand.y);
  const double reach_fa = std::hypot(1.4 - kHand.x, 0.6 - kHand.y);
  const double w_eh = 0.9 * method_preference(generic, PointingMethod::kEyeHand, HeightLevel::kLow,
                                              distance_level(reach_eh));
  const double w_fa = 0.6 * method_preference(generic, PointingMethod::kForearm, HeightLevel::kLow,
                                              distance_level(reach_fa));
  CHECK(cmd.targets[0].kind == "spot");
  CHECK(cmd.targets[0].x == Approx((w_eh * 1.0 + w_fa * 1.4) / (w_eh + w_fa)));
  CHECK(cmd.targets[0].y == Approx((w_eh * 1.0 + w_fa * 0.6) / (w_eh + w_fa)));
  CHECK(cmd.targets[0].x < 1.2);  // the better-weighted eye-hand line pulls it its way
}

TEST_CASE("StopFromALowConfidenceWordPreemptsTheRunningCommand", "[dialogue][stop]") {
  Harness h;
  h.say(1.0, {{"turn", 0.9}, {"left", 0.9}});
  const Event* c = find(h.log(), kCommandIssued);
  REQUIRE(c);
  const std::string id = c->payload["command_id"];
  h.report("accepted", id, 2);
  // The recogniser rejected "stop" at 0.12: stop wins anyway, derived from that event at once.
  auto out = h.say(3.0, {{"please", 0.6}, {"~stop", 0.12}});
  REQUIRE_FALSE(out.empty());
  CHECK(out.front().type == kCommandStop);
  auto st = out.front().payload.get<CommandStop>();
  CHECK(st.stops == std::vector<std::string>{id});
  CHECK(st.mode == "speech");
  CHECK(st.confidence == Approx(0.12));
  CHECK(out.front().caused_by == std::vector<std::int64_t>{h.log()[h.log().size() - 4].seq});
  CHECK(find(out, kRobotStatus)->payload["state"] == "stopped");
  // Nothing runs now: a new command is not "busy".
  out = h.say(6.0, {{"turn", 0.9}, {"right", 0.9}});
  CHECK(find(out, kCommandIssued));
}

TEST_CASE("StopFromTheDashboardPreemptsTheRunningCommandAndNamesWhoPressedIt", "[dialogue][stop]") {
  Harness h;
  h.say(1.0, {{"turn", 0.9}, {"left", 0.9}});
  const Event* c = find(h.log(), kCommandIssued);
  REQUIRE(c);
  const std::string id = c->payload["command_id"];
  h.report("accepted", id, 2);
  auto out = h.event("operator.request", {{"action", "stop"}, {"by", "carer:jo"}}, 3.0);
  REQUIRE_FALSE(out.empty());
  CHECK(out.front().type == kCommandStop);
  auto st = out.front().payload.get<CommandStop>();
  CHECK(st.stops == std::vector<std::string>{id});
  CHECK(st.mode == "api");
  CHECK(st.trigger == "carer:jo");
  CHECK(st.confidence == 1.0);
}

TEST_CASE("StopFromAPostureWhileACommandRunsAndOnlyAPersonsOwnPostureForThem", "[dialogue][stop]") {
  Harness h;
  h.event("user.identified", {{"person_id", "p1"}, {"user_id", "bob"}}, 0.5);
  h.say(1.0, {{"turn", 0.9}, {"left", 0.9}});
  const std::string id = find(h.log(), kCommandIssued)->payload["command_id"];
  // Anna's own "stop" shape from Bob means nothing.
  CHECK(h.posture(2.0, "stop", "anna").empty());
  // Bob's own does.
  auto out = h.posture(3.0, "stop", "bob");
  REQUIRE_FALSE(out.empty());
  CHECK(out.front().type == kCommandStop);
  CHECK(out.front().payload["mode"] == "posture");
  CHECK(out.front().payload["stops"] == nlohmann::json::array({id}));
  // Held: the same posture a second later is the same gesture.
  CHECK(h.posture(4.0, "stop", "bob").empty());
  // The generic stop works for everyone.
  out = h.posture(9.0, "stop");
  REQUIRE_FALSE(out.empty());
  CHECK(out.front().type == kCommandStop);
}

TEST_CASE("AStopHandStillRaisedWhenTheNextWordsComeIsNoOrdinaryCommand", "[dialogue][stop]") {
  Harness h;
  h.say(1.0, {{"turn", 0.9}, {"left", 0.9}});
  REQUIRE(find(h.log(), kCommandIssued));
  auto out = h.posture(3.0, "stop");
  REQUIRE_FALSE(out.empty());
  CHECK(out.front().type == kCommandStop);
  // The hand stays up while the person speaks (misheard, as in end-to-end demo 5): the stop was
  // acted on when it came, and is no evidence for these words.
  const size_t before = h.log().size();
  h.say(3.4, {{"the", 0.6}, {"white", 0.6}, {"phone", 0.6}});
  h.tick(6.0);
  CHECK(std::none_of(h.log().begin() + static_cast<std::ptrdiff_t>(before), h.log().end(),
                     [](const Event& e) { return e.type == kCommandIssued; }));
}

TEST_CASE("APersonsOwnFusionWeightsReplaceTheTablesForThemAlone", "[dialogue]") {
  Harness h;
  h.event("profile.person", {{"op", "set"}, {"fusion_weights", {{"speech", 0.8}}}}, 0.2, "bob");
  h.event("user.identified", {{"person_id", "p1"}, {"user_id", "bob"}}, 0.5);
  h.say(1.0, {{"turn", 0.9}, {"left", 0.9}});
  const Event* r = find(h.log(), kFusionResult);
  REQUIRE(r);
  CHECK(r->payload["weights"]["speech"] == 0.8);
  CHECK(r->payload["weights"]["pointing"] == 0.35);  // the table's, not set by hand
  // A replace without weights gives Bob the table's again; others never had his.
  h.event("profile.person", {{"op", "replace"}, {"name", "Bob"}}, 4.0, "bob");
  h.say(5.0, {{"turn", 0.9}, {"right", 0.9}});
  std::vector<const Event*> results;
  for (const auto& e : h.log())
    if (e.type == kFusionResult) results.push_back(&e);
  REQUIRE(results.size() == 2);
  CHECK(results[1]->payload["weights"]["speech"] == 0.5);
}

TEST_CASE("APostureMeaningTurnLeftWaitsForWordsAndAloneIsConfirmed", "[dialogue]") {
  Harness h;
  // Alone: after 4 s of event time with no words, the posture is the command, confirmed first
  // (recognisers err).
  CHECK(h.posture(2.0, "turn_left").empty());
  auto out = h.tick(6.0);
  const Event* r = find(out, kFusionResult);
  REQUIRE(r);
  CHECK(r->payload["action"]["how"] == "posture");
  CHECK(r->payload["trigger"] == kGesturePosture);
  CHECK(text_of(out) == "Do you want me to turn left?");
  out = h.say(8.0, {{"yes", 0.9}});
  const Event* c = find(out, kCommandIssued);
  REQUIRE(c);
  CHECK(c->payload["action"] == "turn");
  CHECK(c->payload["targets"][0]["id"] == "left");
  h.report("done", c->payload["command_id"], 9);

  // A hand raised as the person starts to speak is evidence for the words, not a command of its
  // own: "pick up that cup" with a (spurious) turn_left posture a second before it.
  h.two_red_cups();
  CHECK(h.posture(20.0, "turn_left").empty());
  h.say(21.0, {{"pick", 0.9}, {"up", 0.9}, {"that", 0.8}, {"cup", 0.9}});
  h.point(21.2, Harness::centre(Harness::kCup1));
  out = h.tick(24.0);
  CHECK(text_of(out) == "Do you want me to pick up the red cup number 1?");
  int issued = 0;  // only the confirmed turn of the first part: the second posture issued nothing
  for (const auto& e : h.log()) issued += e.type == kCommandIssued;
  CHECK(issued == 1);

  // A gesture alone while the robot waits for the yes does not replace the question ...
  CHECK(h.posture(24.5, "turn_right").empty());
  out = h.tick(28.8);
  const Event* ign = find(out, kFusionResult);
  REQUIRE(ign);
  CHECK(ign->payload["outcome"] == "ignored");
  CHECK(text_of(out).empty());
  // ... and the same hand read as turn_left again while the person answers yes: the yes
  // confirms the pick up; the posture does not turn the answer into a turn command.
  CHECK(h.posture(29.0, "turn_left").empty());
  out = h.say(29.5, {{"yes", 0.8}});
  if (!find(out, kCommandIssued)) out = h.tick(33.0);
  c = find(out, kCommandIssued);
  REQUIRE(c);
  CHECK(c->payload["action"] == "pick_up");
  CHECK(c->payload["targets"][0]["id"] == "cup1");
  // "No, turn left" spoken is a new command, whatever the hand does.
  h.report("done", c->payload["command_id"], 34);
  h.say(40.0, {{"pick", 0.9}, {"up", 0.9}, {"that", 0.8}, {"cup", 0.9}});
  h.point(40.2, Harness::centre(Harness::kCup2));
  out = h.tick(43.0);
  CHECK(text_of(out) == "Do you want me to pick up the red cup number 2?");
  CHECK(h.posture(44.0, "turn_left").empty());
  h.say(44.5, {{"no", 0.8}, {"turn", 0.9}, {"left", 0.9}});
  h.tick(50.0);
  issued = 0;
  std::string last;
  for (const auto& e : h.log())
    if (e.type == kCommandIssued) ++issued, last = e.payload["action"];
  CHECK(issued == 3);
  CHECK(last == "turn");
}

TEST_CASE("AFarPointingIsFilteredOutAndTheQuestionTimesOut", "[dialogue]") {
  Harness h;
  h.two_red_cups();
  h.point(3.0, Harness::centre(Harness::kCup2));  // 7 s before the word: filtered (Figure 6-5)
  h.say(10.0, {{"bring", 0.9}, {"that", 0.8}, {"cup", 0.9}});
  auto out = h.tick(13.0);
  const Event* r = find(out, kFusionResult);
  REQUIRE(r);
  CHECK(r->payload["outcome"] == "ask_which");
  CHECK(r->payload["alignment"].empty());
  // Nobody answers: the question is dropped after 20 s of event time.
  CHECK(h.dialogue().wake_at() == at(13.0 + 20));
  out = h.tick(33.0);
  const Event* s = find(out, kRobotStatus);
  REQUIRE(s);
  CHECK(s->payload["state"] == "waiting");
  CHECK_FALSE(h.dialogue().wake_at());
}

TEST_CASE("ANoAsksAgainAndABusyRobotSaysSo", "[dialogue]") {
  Harness h;
  h.say(1.0, {{"left", 0.8}});
  auto out = h.say(3.0, {{"no", 0.9}});
  CHECK(text_of(out) == "What do you want me to do?");
  CHECK(find(out, kFusionResult)->payload["outcome"] == "no");
  out = h.say(5.0, {{"turn", 0.9}, {"right", 0.9}});
  REQUIRE(find(out, kCommandIssued));
  out = h.say(7.0, {{"turn", 0.9}, {"left", 0.9}});
  CHECK(find(out, kCommandIssued) == nullptr);
  CHECK(find(out, kFusionResult)->payload["outcome"] == "busy");
  CHECK(text_of(out) == "I am still working on the task.");
}

TEST_CASE("WordsWithoutMeaningAreIgnoredButExplained", "[dialogue]") {
  Harness h;
  auto out = h.say(1.0, {{"hello", 0.9}, {"please", 0.8}});
  const Event* r = find(out, kFusionResult);
  REQUIRE(r);
  CHECK(r->payload["outcome"] == "ignored");
  CHECK(r->payload["ignored"] == nlohmann::json::array({"hello", "please"}));
  CHECK(find(out, kRobotSay) == nullptr);
}

TEST_CASE("APointingGivesTheObjectWhenTheObjectWordsWereMissed", "[dialogue]") {
  Harness h;
  h.two_red_cups();
  // "give me that cup" with "that cup" lost by the recogniser: the action needs an object, so
  // the pointing near its words still gives it.
  auto out = h.say(10.0, {{"give", 0.8}, {"me", 0.6}});
  CHECK(out.empty());  // waits: an action that needs an object may get it from a gesture
  h.point(9.8, Harness::centre(Harness::kCup2));
  out = h.tick(13.0);
  CHECK(text_of(out) == "Do you want me to bring the red cup number 2 to you?");
  // "go" with "there" lost: the pointing's floor spot.
  h.say(15.0, {{"no", 0.9}});
  h.say(20.0, {{"go", 0.9}});
  h.point(20.1, {1.0, 1.0, 0.0});
  out = h.tick(23.0);
  CHECK(text_of(out) == "Do you want me to go to that spot?");
}

TEST_CASE("AServerStartReportsTheRobotWaitingAndForgetsTheQuestion", "[dialogue]") {
  Harness h;
  h.say(1.0, {{"left", 0.8}});  // asks to confirm
  REQUIRE(h.dialogue().wake_at());
  auto out = h.event(kServerStarted, {{"version", "t"}}, 5);
  const Event* s = find(out, kRobotStatus);
  REQUIRE(s);
  CHECK(s->payload["state"] == "waiting");
  CHECK_FALSE(h.dialogue().wake_at());
  out = h.say(6.0, {{"yes", 0.9}});  // nothing to confirm any more
  CHECK(find(out, kCommandIssued) == nullptr);
}

TEST_CASE("AnObjectWithNoActionIsABringRequestUnlessThePersonUsuallyAsksOtherwise", "[dialogue]") {
  Harness h;
  h.object("cup1", "cup", "red", Harness::kCup1);
  h.object("box1", "box", "blue", Harness::kCup2);
  // Several actions fit an object alone (pick up, bring): the table prefers bring.
  h.say(1.0, {{"the", 0.5}, {"red", 0.8}, {"cup", 0.9}});
  auto out = h.tick(4.0);
  CHECK(text_of(out) == "Do you want me to bring the red cup to you?");
  CHECK(find(out, kFusionResult)->payload["action"]["how"] == "preferred");
  h.say(5.0, {{"no", 0.9}});
  // Bob picks things up: twice he said so.
  h.event("user.identified", {{"person_id", "p1"}, {"user_id", "bob"}}, 6);
  for (double t : {10.0, 30.0}) {
    h.say(t, {{"pick", 0.9}, {"up", 0.9}, {"the", 0.5}, {"box", 0.9}});
    h.tick(t + 3);
    out = h.say(t + 5, {{"yes", 0.9}});
    const Event* c = find(out, kCommandIssued);
    REQUIRE(c);
    h.report("done", c->payload["command_id"], t + 8);
    // Done: holding the box; put it back down so that nothing is held.
    h.say(t + 10, {{"put", 0.9}, {"down", 0.9}, {"the", 0.5}, {"box", 0.9}});
    out = h.tick(t + 13);  // putting down what it holds is not risky: no question
    c = find(out, kCommandIssued);
    REQUIRE(c);
    CHECK(c->payload["action"] == "put_down");
    h.report("done", c->payload["command_id"], t + 17);
  }
  h.say(60.0, {{"the", 0.5}, {"cup", 0.9}});
  out = h.tick(63.0);
  CHECK(text_of(out) == "Do you want me to pick up the red cup?");
  CHECK(find(out, kFusionResult)->payload["action"]["how"] == "history");
}

TEST_CASE("QuestionsLeaveOutWhatIsNotKnownYet", "[dialogue]") {
  Harness h;
  h.event(kPlaceDefined, PlaceDefined{"kitchen", 4.0, -2.0, 90}, 0);
  // "put … down at …" with neither object nor place: ask for the object without a dangling "at".
  auto out = h.say(1.0, {{"put", 0.9}, {"kitchen", 0.8}});
  out = h.tick(4.0);
  CHECK(text_of(out) == "What do you want me to put down at the kitchen?");
}

TEST_CASE("APersonWhoPointsAfterSpeakingIsWaitedForLonger", "[dialogue]") {
  Harness h;
  h.two_red_cups();
  h.event("user.identified", {{"person_id", "p1"}, {"user_id", "ann"}}, 0.5);
  // Ann points about 2 s after the word (a sequential pattern): lag −2000 ms.
  Event profile;
  profile.type = kProfileAlignment;
  profile.user_id = "ann";
  profile.occurred_at = at(0.6);
  profile.payload = {{"pattern", "sequential"}, {"lag_ms", -2000}};
  CHECK(Catalogue::builtin().validate(profile).ok());
  h.feed(profile);
  h.say(10.0, {{"bring", 0.9}, {"that", 0.8}, {"cup", 0.9}});
  // Without the pattern the decision would come at 10.9 + 1.5 s; Ann's waits 2 s more.
  REQUIRE(h.dialogue().wake_at());
  CHECK(*h.dialogue().wake_at() == at(10.9 + 1.5 + 2.0));
  CHECK(h.tick(12.5).empty());
  h.point(12.4, Harness::centre(Harness::kCup1));  // 2 s after "that", centred on her lag
  auto out = h.tick(14.4);
  CHECK(text_of(out) == "Do you want me to bring the red cup number 1 to you?");
}

TEST_CASE("ALookAtOneOfTheCupsAnswersWhichCupButALookAtTheRobotDoesNot", "[dialogue]") {
  Harness h;
  h.two_red_cups();
  h.say(10.0, {{"pick", 0.8}, {"up", 0.8}, {"the", 0.5}, {"cup", 0.9}});
  auto out = h.tick(13.0);
  REQUIRE(text_of(out) == "Which cup do you want me to pick up?");
  auto look = [&](double t, Point3 target) {
    AttentionVector a;
    a.person_id = "p1";
    a.source = "head_pose";
    a.origin = kEye;
    a.direction = unit_towards(kEye, target);
    a.duration_s = 1.0;
    a.quality = 0.7;
    a.output_at = at(t + 1.0);
    return h.event(kAttentionVector, a, t);
  };
  CHECK(look(13.5, {0.0, 0.0, 1.0}).empty());  // back at the robot's camera: no answer
  out = look(14.0, Harness::centre(Harness::kCup2));
  CHECK(text_of(out) == "Do you want me to pick up the red cup number 2?");
  CHECK(find(out, kFusionResult)->payload["trigger"] == kAttentionVector);
}

TEST_CASE("CancelFromTheDashboardSpeechAndPostureCancelsTheRunningCommandNotStop",
          "[dialogue][cancel]") {
  struct Way {
    std::string name;
    std::function<std::vector<Event>(Harness&)> act;
  };
  const std::vector<Way> ways = {
      {"api",
       [](Harness& h) {
         return h.event("operator.request", {{"action", "cancel"}, {"by", "carer:jo"}}, 3.0);
       }},
      {"speech cancel",
       [](Harness& h) {
         return h.say(3.0, {{"cancel", 0.8}});
       }},
      {"speech never mind",
       [](Harness& h) {
         return h.say(3.0, {{"oh", 0.7}, {"never", 0.8}, {"mind", 0.8}});
       }},
      {"posture", [](Harness& h) { return h.posture(3.0, "fist"); }},
  };
  for (const Way& w : ways) {
    INFO(w.name);
    Harness h;
    h.say(1.0, {{"turn", 0.9}, {"left", 0.9}});
    const Event* c = find(h.log(), kCommandIssued);
    REQUIRE(c);
    const std::string id = c->payload["command_id"];
    h.report("accepted", id, 2);
    auto out = w.act(h);
    CHECK_FALSE(find(out, kCommandStop));
    const Event* cancelled = find(out, kCommandCancelled);
    REQUIRE(cancelled);
    CHECK(cancelled->payload["command_id"] == id);
    CHECK(find(out, kRobotStatus)->payload["state"] == "waiting");
    CHECK(text_of(out).find("Cancelled") != std::string::npos);
    // Nothing runs now: a new command is not "busy".
    out = h.say(6.0, {{"turn", 0.9}, {"right", 0.9}});
    CHECK(find(out, kCommandIssued));
  }
  // A rejected "cancel" (unlike a rejected "stop") does nothing.
  Harness h;
  h.say(1.0, {{"turn", 0.9}, {"left", 0.9}});
  CHECK_FALSE(find(h.say(3.0, {{"~cancel", 0.2}}), kCommandCancelled));
}

TEST_CASE("ACommandNotAcceptedOrNotDoneInTimeFailsAndTheRobotSaysSo", "[dialogue][timeout]") {
  DialogueOptions o;
  o.accept_timeout_s = 5;
  o.done_timeout_s = 30;
  {
    Harness h(o);
    h.say(1.0, {{"turn", 0.9}, {"left", 0.9}});
    const std::string id = find(h.log(), kCommandIssued)->payload["command_id"];
    CHECK_FALSE(find(h.tick(5.5), kCommandFailed));  // 4.5 s after the issue (at 1.0 + words)
    auto out = h.tick(7.0);
    const Event* failed = find(out, kCommandFailed);
    REQUIRE(failed);
    CHECK(failed->payload["command_id"] == id);
    CHECK(failed->payload["message"].get<std::string>().find("not accepted") != std::string::npos);
    CHECK(find(out, kRobotStatus)->payload["state"] == "failed");
    CHECK_FALSE(text_of(out).empty());
    CHECK_FALSE(find(h.tick(20.0), kCommandFailed));  // once
  }
  {
    Harness h(o);
    h.say(1.0, {{"turn", 0.9}, {"left", 0.9}});
    const std::string id = find(h.log(), kCommandIssued)->payload["command_id"];
    h.report("accepted", id, 2);
    CHECK_FALSE(find(h.tick(20.0), kCommandFailed));
    const auto out = h.tick(32.0);
    const Event* failed = find(out, kCommandFailed);
    REQUIRE(failed);
    CHECK(failed->payload["message"].get<std::string>().find("not done") != std::string::npos);
  }
  {
    Harness h(o);
    h.say(1.0, {{"turn", 0.9}, {"left", 0.9}});
    const std::string id = find(h.log(), kCommandIssued)->payload["command_id"];
    h.report("accepted", id, 2);
    h.report("done", id, 3);
    CHECK_FALSE(find(h.tick(40.0), kCommandFailed));
    CHECK(h.dialogue().wake_at() == std::nullopt);
  }
}

TEST_CASE("ThePostureRepeatMemoryForgetsPeopleOnceNoPostureCanRepeatTheirs", "[dialogue]") {
  Harness h;
  // 200 people, one a second, each showing a posture the table leaves unmapped: the memory of the
  // last posture per person (for "held: the same gesture again") keeps only those within the
  // gesture buffer plus the repeat window of event time, not every person ever seen.
  for (int i = 0; i < 200; ++i) h.posture(2.0 + i, "unmapped_shape", "", "p" + std::to_string(i));
  const size_t kept = h.dialogue().snapshot()["last_posture"].size();
  CHECK(kept >= 20);  // buffer_s 20 s: the recent ones stay
  CHECK(kept <= 25);  // + posture_repeat_s 3 s
}

TEST_CASE("APersonWhoLeftIsAskedNothingAndTheirQuestionIsDropped", "[dialogue]") {
  Harness h;
  auto left = [&](double t, const std::string& person) {
    PersonLeft l;
    l.person_id = person;
    l.reason = "not_seen";
    l.last_seen_at = at(t - 1.0);
    return h.event(kPersonLeft, l, t);
  };
  // A posture alone waits 4 s for words, then would be confirmed; its person leaves before that.
  CHECK(h.posture(2.0, "turn_right", "", "p2").empty());
  CHECK(left(3.0, "p2").empty());
  auto out = h.tick(7.0);
  CHECK_FALSE(find(out, kFusionResult));
  CHECK(text_of(out).empty());
  // Someone else leaving changes nothing: p1's posture is still confirmed.
  CHECK(h.posture(10.0, "turn_left").empty());
  CHECK(left(11.0, "p2").empty());
  out = h.tick(15.0);
  CHECK(text_of(out) == "Do you want me to turn left?");
  // The person asked leaves: the question is dropped at once, not after the answer timeout.
  REQUIRE(h.dialogue().wake_at());
  out = left(16.0, "p1");
  const Event* s = find(out, kRobotStatus);
  REQUIRE(s);
  CHECK(s->payload["state"] == "waiting");
  CHECK(text_of(out).empty());
  CHECK_FALSE(h.dialogue().wake_at());
  out = h.say(17.0, {{"yes", 0.95}});
  CHECK_FALSE(find(out, kCommandIssued));
  // Words waiting for a late pointing are decided when their speaker leaves (no gesture can come
  // now), and nothing is asked of them: "bring that cup" between two cups would ask which.
  h.two_red_cups();
  CHECK(h.say(20.0, {{"bring", 0.9}, {"that", 0.8}, {"cup", 0.9}}).empty());
  out = left(21.5, "p1");
  const Event* r = find(out, kFusionResult);
  REQUIRE(r);
  CHECK(r->payload["outcome"] == "ask_which");
  CHECK_FALSE(find(out, kDialoguePrompt));
  CHECK(text_of(out).empty());
  s = find(out, kRobotStatus);
  REQUIRE(s);
  CHECK(s->payload["text"] ==
        "the person left before I could ask about object; waiting for a command");
  CHECK_FALSE(h.dialogue().wake_at());
}

TEST_CASE("SpeechAloneTellsIdenticalCupsApartByTheSideTheSpeakerSeesThemOn", "[dialogue]") {
  // p1 stands at kEye looking along −x at the cups: their left is −y, cup2 (1, −0.5).
  auto seen = [](Harness& h, double t, Point3 where) {
    h.event(kFaceTracked,
            nlohmann::json{{"person_id", "p1"},
                           {"face_id", "f1"},
                           {"state", "tracking"},
                           {"position", where},
                           {"confidence", 0.9}},
            t);
  };
  Harness h;
  h.two_red_cups();
  seen(h, 9.0, kEye);
  const std::vector<std::pair<std::string, double>> bring_left = {
      {"bring", 0.8}, {"the", 0.5}, {"red", 0.8}, {"cup", 0.9},
      {"on", 0.6},    {"the", 0.5}, {"left", 0.7}};
  h.say(10.0, bring_left);
  auto out = h.tick(14.0);
  CHECK(text_of(out) == "Do you want me to bring the red cup number 2 to you?");
  // A restored reducer remembers where the speaker stood.
  Dialogue copy;
  REQUIRE(copy.restore(h.dialogue().snapshot()).ok());
  CHECK(copy.snapshot() == h.dialogue().snapshot());
  out = h.say(16.0, {{"no", 0.9}});
  // With the verb lost, "left" / "right" beside an object is its side, not a turn: the request
  // is still inferred as bring (asked to confirm), not "What do you want me to do?".
  h.say(20.0,
        {{"the", 0.5}, {"red", 0.8}, {"cup", 0.9}, {"on", 0.6}, {"the", 0.5}, {"right", 0.7}});
  out = h.tick(24.0);
  const Event* r = find(out, kFusionResult);
  REQUIRE(r);
  CHECK(r->payload["action"]["how"] == "preferred");
  CHECK(text_of(out) == "Do you want me to bring the red cup number 1 to you?");
  h.say(26.0, {{"no", 0.9}});

  // From the other side of the table, the same words mean the other cup.
  seen(h, 29.0, {0.0, 0.0, 1.6});
  h.say(30.0, bring_left);
  out = h.tick(34.0);
  CHECK(text_of(out) == "Do you want me to bring the red cup number 1 to you?");
  h.say(36.0, {{"no", 0.9}});

  // Nobody knows where the speaker is: no side, so the robot asks which, and an answer by side
  // settles it once the face is seen again.
  Harness blind;
  blind.two_red_cups();
  blind.say(10.0, bring_left);
  out = blind.tick(14.0);
  CHECK(text_of(out) == "Which cup do you want me to bring to you?");
  seen(blind, 15.0, kEye);
  blind.say(16.0,
            {{"the", 0.5}, {"red", 0.7}, {"one", 0.6}, {"on", 0.6}, {"the", 0.5}, {"right", 0.8}});
  out = blind.tick(20.0);
  CHECK(text_of(out) == "Do you want me to bring the red cup number 1 to you?");
}

TEST_CASE("AFistWhileACommandIsBeingSpokenDoesNotSwallowIt", "[dialogue]") {
  // A hand misread as a fist (the cancel posture) while "bring me that cup" waits for its
  // pointing: nothing runs and nothing is asked yet, so there is nothing to cancel, and the words
  // still become the command.
  Harness h;
  h.two_red_cups();
  h.say(10.0, {{"bring", 0.9}, {"me", 0.6}, {"that", 0.8}, {"cup", 0.9}});
  CHECK(h.posture(11.0, "fist").empty());
  h.point(11.3, Harness::centre(Harness::kCup2));
  auto out = h.tick(14.0);
  CHECK(text_of(out) == "Do you want me to bring the red cup number 2 to you?");
}
