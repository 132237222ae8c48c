// Equations 6.3-6.7 with hand-computed cases, and the command table's checks.
#include "fusion/prs.h"

#include <catch2/catch.hpp>
#include <cmath>

#include "fusion/alignment.h"
#include "fusion/command_table.h"
#include "storage/events/pointing_events.h"

using namespace hri;

namespace {

Event object_event(std::int64_t seq, const std::string& id, const std::string& type,
                   const std::string& colour, Point3 at, const std::string& place = "") {
  Event e;
  e.seq = seq;
  e.type = kObjectRegistered;
  e.occurred_at = seq;
  ObjectRegistered o;
  o.object_id = id;
  o.type = type;
  o.colour = colour;
  o.position = at;
  o.place = place;
  e.payload = o;
  return e;
}

InterpretedWord word(const std::string& text, double confidence, Micros at = 0) {
  InterpretedWord w;
  w.text = text;
  w.confidence = confidence;
  w.start = at;
  w.end = at + 300000;
  return w;
}

}  // namespace

TEST_CASE("Equation63PrefersTheBetterGestureOverTheNearerOne", "[alignment]") {
  AlignmentParams p;  // T_w 2.5 s, w1 = w2 = 0.5, threshold 0.3
  const Micros word_at = 10'000'000;
  // Figure 6-6: P1 held well (Q 0.8) 1 s before the word; P2 poor (Q 0.4) 0.1 s before it.
  // P1 = 0.5·0.8 + 0.5·exp(−1/6.25) = 0.4 + 0.5·0.852144 = 0.826072
  // P2 = 0.5·0.4 + 0.5·exp(−0.01/6.25) = 0.2 + 0.5·0.998401 = 0.699201
  std::vector<GestureRef> g = {{1, word_at - 1'000'000, 0.8}, {2, word_at - 100'000, 0.4}};
  CHECK(coupling_prs(g[0], word_at, p) == Approx(0.826072).epsilon(1e-5));
  CHECK(coupling_prs(g[1], word_at, p) == Approx(0.699201).epsilon(1e-5));
  Coupling c = couple(g, word_at, p);
  CHECK(c.index == 0);
  CHECK(c.prs == Approx(0.826072).epsilon(1e-5));
}

TEST_CASE("Equation63FiltersGesturesOutsideTheWindowAndUnderTheThreshold", "[alignment]") {
  AlignmentParams p;
  const Micros word_at = 10'000'000;
  // Figure 6-5: 4 s away is outside T_w = 2.5 s: P = 0 whatever its quality.
  GestureRef far{1, word_at - 4'000'000, 1.0};
  CHECK(coupling_prs(far, word_at, p) == 0);
  CHECK(couple({far}, word_at, p).index == -1);
  // Inside the window but weak: Q 0, 2.4 s → 0.5·exp(−5.76/6.25) = 0.199 < 0.3.
  GestureRef weak{2, word_at - 2'400'000, 0.0};
  CHECK(coupling_prs(weak, word_at, p) == Approx(0.5 * std::exp(-5.76 / 6.25)));
  CHECK(couple({weak}, word_at, p).index == -1);
  // A person who points 1.5 s before speaking: the window centres on their lag.
  p.lag_s = 1.5;
  GestureRef early{3, word_at - 3'500'000, 0.5};  // dt − lag = 2.0 s: inside
  CHECK(coupling_prs(early, word_at, p) == Approx(0.25 + 0.5 * std::exp(-4.0 / 6.25)));
}

TEST_CASE("Equation64ScoresObjectsByColourTypeAndRegion", "[prs]") {
  WorldState world;
  world.apply(object_event(1, "cup1", "cup", "red", {1, 0, 0.72}, "table1"));
  world.apply(object_event(2, "cup2", "cup", "blue", {1, 1, 0.72}, "table1"));
  world.apply(object_event(3, "bottle1", "bottle", "red", {1, 2, 0.0}));
  const CommandTable& t = CommandTable::builtin();  // w_c 0.3, w_t 0.5, w_r 0.2
  // "the red cup": cup1 = 0.3·0.9 + 0.5·0.8 = 0.67; cup2 = 0.5·0.8 = 0.40; bottle1 = 0.3·0.9.
  Scores s = speech_object_prs({word("red", 0.9), word("cup", 0.8)}, world, t);
  CHECK(s.at("cup1") == Approx(0.67));
  CHECK(s.at("cup2") == Approx(0.40));
  CHECK(s.at("bottle1") == Approx(0.27));
  // "on the floor": region 0.2·0.7 for the bottle only; "table" names table1's objects.
  Scores f = speech_object_prs({word("floor", 0.7)}, world, t);
  CHECK(f.size() == 1);
  CHECK(f.at("bottle1") == Approx(0.14));
  Scores tb = speech_object_prs({word("table", 0.5), word("cups", 1.0)}, world, t);
  CHECK(tb.at("cup1") == Approx(0.5 + 0.1));
  CHECK(tb.count("bottle1") == 0);
}

TEST_CASE("SideWordsPickAmongIdenticalObjectsAsTheSpeakerSeesThem", "[prs]") {
  WorldState world;
  world.apply(object_event(1, "cup1", "cup", "red", {1, 0.3, 0.72}, "table1"));
  world.apply(object_event(2, "cup2", "cup", "red", {1, -0.3, 0.72}, "table1"));
  world.apply(object_event(3, "cup3", "cup", "blue", {1, 0.0, 0.72}, "table1"));
  const CommandTable& t = CommandTable::builtin();  // w_s 0.2
  const std::vector<InterpretedWord> left = {word("red", 0.9), word("cup", 0.8), word("left", 0.5)};
  // Base: the twins 0.3·0.9 + 0.5·0.8 = 0.67, the blue cup 0.40 (outside the best group).
  // A speaker at (3, 0) looks along −x: their left is −y, so cup2 gets + 0.2·0.5 = 0.10.
  const Point3 east{3, 0, 1.6};
  Scores s = speech_object_prs(left, world, t, &east);
  CHECK(s.at("cup2") == Approx(0.77));
  CHECK(s.at("cup1") == Approx(0.67));
  CHECK(s.at("cup3") == Approx(0.40));
  // From the other side of the table the same words mean the other cup.
  const Point3 west{-1, 0, 1.6};
  s = speech_object_prs(left, world, t, &west);
  CHECK(s.at("cup1") == Approx(0.77));
  CHECK(s.at("cup2") == Approx(0.67));
  // "right" the reverse; both words: each by its confidence.
  s = speech_object_prs({word("red", 0.9), word("cup", 0.8), word("right", 0.6)}, world, t, &east);
  CHECK(s.at("cup1") == Approx(0.67 + 0.12));
  CHECK(s.at("cup2") == Approx(0.67));
  // No speaker: nobody's left is known, the twins tie.
  s = speech_object_prs(left, world, t);
  CHECK(s.at("cup1") == s.at("cup2"));
  // Three equally described ("the cup on the left"): leftmost 1, middle 1/2, rightmost 0.
  s = speech_object_prs({word("cup", 0.8), word("left", 1.0)}, world, t, &east);
  CHECK(s.at("cup2") == Approx(0.40 + 0.2));
  CHECK(s.at("cup3") == Approx(0.40 + 0.1));
  CHECK(s.at("cup1") == Approx(0.40));
  // A side word alone names no object, and a group of one is not ranked.
  CHECK(speech_object_prs({word("left", 0.9)}, world, t, &east).empty());
  s = speech_object_prs({word("blue", 0.9), word("left", 0.9)}, world, t, &east);
  CHECK(s.size() == 1);
  CHECK(s.at("cup3") == Approx(0.27));
}

TEST_CASE("Equation67NormalisesEachModeAndWeighsThem", "[prs]") {
  // Speech raw {cup1 .67, cup2 .40, bottle1 .27} → normalised over 1.34: .5, .29851, .20149.
  // Pointing raw {cup1 .1, cup2 .3} → .25, .75.
  // cup1 = .5·.5 + .35·.25 = .3375; cup2 = .5·.29851 + .35·.75 = .41175; bottle1 = .10075.
  ClassDecision d = combine({{"speech", 0.5, {{"cup1", 0.67}, {"cup2", 0.40}, {"bottle1", 0.27}}},
                             {"pointing", 0.35, {{"cup1", 0.1}, {"cup2", 0.3}}},
                             {"attention", 0.15, {}}},
                            0.02);
  REQUIRE(d.candidates.size() == 3);
  CHECK(d.decided);
  CHECK(d.value == "cup2");
  CHECK(d.candidates[0].prs == Approx(0.5 * 0.40 / 1.34 + 0.35 * 0.75));
  CHECK(d.candidates[1].value == "cup1");
  CHECK(d.candidates[1].prs == Approx(0.3375));
  CHECK(d.candidates[2].prs == Approx(0.5 * 0.27 / 1.34));
  CHECK(d.candidates[0].modes.at("pointing") == Approx(0.75));
  CHECK(d.weights.count("attention") == 0);  // a mode that scored nothing is not listed
}

TEST_CASE("IdenticalObjectsTieAndTheTieMarginDecidesWhatIsATie", "[prs]") {
  // "the cup" with two cups: both .25 after normalising and weighting: ambiguous.
  ClassDecision d = combine({{"speech", 0.5, {{"cup1", 0.4}, {"cup2", 0.4}}}}, 0.02);
  CHECK_FALSE(d.decided);
  CHECK(d.ambiguous());
  CHECK(d.tied == std::vector<std::string>{"cup1", "cup2"});
  // .26 against .24 is within a margin of .05 but not of .01.
  ClassDecision close = combine({{"speech", 0.5, {{"cup1", 0.52}, {"cup2", 0.48}}}}, 0.05);
  CHECK(close.ambiguous());
  ClassDecision apart = combine({{"speech", 0.5, {{"cup1", 0.52}, {"cup2", 0.48}}}}, 0.01);
  CHECK(apart.decided);
  CHECK(apart.value == "cup1");
  // Restricting to the asked candidates drops the others before normalising.
  ClassDecision r = combine({{"speech", 0.5, {{"cup1", 0.4}, {"box1", 0.4}}}}, 0.02, {"cup1"});
  CHECK(r.decided);
  CHECK(r.value == "cup1");
  CHECK(r.candidates.size() == 1);
}

TEST_CASE("Equations65And66ScorePosturesAndMotions", "[prs]") {
  // 6.5: min score / score: stop 10 → 1, five 12.5 → 0.8, one 20 → 0.5 (best variant kept).
  Scores p = posture_prs({{"stop", "", "", 10, 0},
                          {"five", "", "", 12.5, 0},
                          {"one", "", "", 20, 0},
                          {"five", "b", "", 25, 0}});
  CHECK(p.at("stop") == Approx(1.0));
  CHECK(p.at("five") == Approx(0.8));
  CHECK(p.at("one") == Approx(0.5));
  // 6.6 is the recogniser's finished transitions over all states.
  Scores m = motion_prs({{"pick_up", "", 0.75, 0}, {"wave", "", 0.25, 0}});
  CHECK(m.at("pick_up") == Approx(0.75));
  const CommandTable& t = CommandTable::builtin();
  Scores a = gesture_actions({{"turn_left", 1.0}, {"stop", 0.5}, {"unknown", 1.0}}, t);
  CHECK(a.at("turn") == Approx(1.0));
  CHECK(a.at("stop") == Approx(0.5));
  CHECK(a.size() == 2);
  CHECK(gesture_directions({{"turn_left", 0.9}}, t).at("left") == Approx(0.9));
}

TEST_CASE("SpokenActionsMatchWholePhrases", "[prs]") {
  const CommandTable& t = CommandTable::builtin();
  Scores s = speech_action_prs({word("pick", 0.8), word("up", 0.6), word("cup", 0.9)}, t);
  // "pick up" scores its mean .7 × the two-word bonus 1.05 = .735; the one-word phrase "pick"
  // scores .8, so pick_up gets .8 (its best phrase).
  CHECK(s.at("pick_up") == Approx(0.8));
  Scores g = speech_action_prs({word("go", 0.9), word("to", 0.9), word("kitchen", 0.9)}, t);
  CHECK(g.at("go_to") == Approx(0.945));  // "go to" at .9 · 1.05
  CHECK(s.count("turn") == 0);
}

TEST_CASE("TheBuiltinCommandTableIsTable61", "[command_table]") {
  const CommandTable& t = CommandTable::builtin();
  auto needs = [&](const char* a) {
    std::vector<std::string> v;
    for (CommandClass c : t.action(a)->needs) v.emplace_back(to_string(c));
    return v;
  };
  CHECK(needs("pick_up") == std::vector<std::string>{"object"});
  CHECK(needs("turn") == std::vector<std::string>{"direction"});
  CHECK(needs("go_to") == std::vector<std::string>{"place"});
  CHECK(needs("put_down_at") == std::vector<std::string>{"object", "place"});
  CHECK(needs("put_down") == std::vector<std::string>{"object"});
  CHECK(needs("move") == std::vector<std::string>{"object", "place"});
  CHECK(needs("bring") == std::vector<std::string>{"object"});
  REQUIRE(t.stop_action());
  CHECK(t.stop_action()->name == "stop");
  CHECK(t.weights().speech == 0.5);
  CHECK(t.weights().pointing == 0.35);
  CHECK(t.weights().gaze == 0.15);
  CHECK(t.is_yes("yes"));
  CHECK(t.is_no("no"));
  CHECK(t.is_object_deictic("that"));
  CHECK(t.is_place_deictic("there"));
  CHECK_FALSE(t.must_confirm(*t.stop_action()));
  CHECK(t.must_confirm(*t.action("bring")));
  CHECK(t.words().count("pick") == 1);
}

TEST_CASE("ACommandTableNamingAnUnknownClassIsRefusedWithWhere", "[command_table]") {
  auto r = CommandTable::parse(
      R"({"format":"hri-command-table/1","actions":[{"name":"fly","words":["fly"],"needs":["sky"]}]})",
      "mine.json");
  REQUIRE_FALSE(r.ok());
  CHECK(r.status().field() == "/actions/0/needs/0");
  CHECK(r.status().message().find("unknown class") != std::string::npos);
  CHECK(r.status().message().find("mine.json") != std::string::npos);

  auto g = CommandTable::parse(
      R"({"format":"hri-command-table/1","actions":[{"name":"turn","words":["turn"],"needs":["direction"]}],
          "directions":["left"],"gestures":{"wave":{"action":"dance"}}})",
      "g.json");
  REQUIRE_FALSE(g.ok());
  CHECK(g.status().field() == "/gestures/wave/action");

  auto s = CommandTable::parse(
      R"({"format":"hri-command-table/1","actions":[{"name":"turn","words":["turn"],"needs":["direction"],
          "steps":[{"op":"grasp","target":"object"}]}]})",
      "s.json");
  REQUIRE_FALSE(s.ok());
  CHECK(s.status().field() == "/actions/0/steps/0/target");

  auto w = CommandTable::parse(
      R"({"format":"hri-command-table/1","weights":{"speech":2},"actions":[{"name":"a","words":["a"]}]})",
      "w.json");
  REQUIRE_FALSE(w.ok());
  CHECK(w.status().field() == "/weights/speech");
  CHECK_FALSE(CommandTable::parse("{", "x.json").ok());
  CHECK_FALSE(CommandTable::parse(R"({"format":"other","actions":[]})", "x.json").ok());
}
