// hri eval multimodal (server/multimodal_eval.h): the committed trial set parses and every
// assembled scenario is accepted by the simulator's parser; --fast trials through the real
// reducers succeed where they must (a pointing at one of two identical cups) and need a question
// where they must (the same cups by speech alone); runs are deterministic per seed; the full
// mode (rendered frames into the perception stages, espeak-ng speech into pocketsphinx) issues
// the pointed cup; the CLI's last line has the documented form and its subset flags are checked.
#include "server/multimodal_eval.h"

#include <catch2/catch.hpp>
#include <cstdio>
#include <fstream>
#include <map>
#include <regex>
#include <string>

#include "perception/sim/scenario.h"
#include "perception/sim/speech.h"
#include "perception/speech/recognizer.h"
#include "tests/test_util.h"

using namespace hri;
using nlohmann::json;

namespace {

const std::string kData = HRI_SOURCE_DIR "/tests/data/multimodal";

// Two identical red cups on one table, a blue bowl on the other; one person.
json two_cups_scene() {
  return json::parse(R"({
    "camera": {"height_m": 1.1, "tilt_deg": 8},
    "room": {"furniture": [
      {"id": "table1", "kind": "table", "position": [1.3, 0.8], "size": [0.8, 0.6, 0.72]},
      {"id": "table2", "kind": "table", "position": [1.3, -0.8], "size": [0.8, 0.6, 0.72]}]},
    "objects": [
      {"id": "cup1", "type": "cup", "colour": "red", "position": [1.2, 0.6, 0.72], "place": "table1"},
      {"id": "cup2", "type": "cup", "colour": "red", "position": [1.4, 1.0, 0.72], "place": "table1"},
      {"id": "bowl1", "type": "bowl", "colour": "blue", "position": [1.3, -0.8, 0.72], "place": "table2"}],
    "places": {"kitchen": {"x": 3.8, "y": -2.0}},
    "people": [{"id": "p1", "start": {"x": 2.6, "y": 0.0, "facing_deg": 180}}]
  })");
}

// The confirmation of bring cup2 answered yes, any other confirmation no, "which" answered by
// pointing at cup2 again (natural) or by words only (speech).
json bring_cup2_trial(const std::string& id, const std::string& condition, bool point) {
  json script = json::array();
  if (point) {
    script.push_back({{"id", "gesture"},
                      {"t", 1.0},
                      {"action", "point_at"},
                      {"target", "cup2"},
                      {"method", "eye_hand"},
                      {"duration_s", 1.5}});
    script.push_back({{"id", "cmd"},
                      {"with", "gesture"},
                      {"delay_s", 0.6},
                      {"action", "say"},
                      {"text", "give me that cup"}});
  } else {
    script.push_back(
        {{"id", "cmd"}, {"t", 1.0}, {"action", "say"}, {"text", "give me the red cup"}});
  }
  script.push_back(
      {{"with", "cmd"},
       {"on", {{"robot_say_matches", "^Do you want me to bring the red cup number 2"}}},
       {"do", {{{"action", "say"}, {"text", "yes"}}}},
       {"timeout_s", 40}});
  script.push_back(
      {{"with", "cmd"},
       {"on", {{"robot_say_matches", "^Do you want me to (?!bring the red cup number 2)"}}},
       {"do", {{{"action", "say"}, {"text", "no"}}}},
       {"timeout_s", 40}});
  json which =
      point ? json::array(
                  {{{"id", "g2"},
                    {"action", "point_at"},
                    {"target", "cup2"},
                    {"method", "eye_hand"},
                    {"duration_s", 1.5}},
                   {{"with", "g2"}, {"delay_s", 0.5}, {"action", "say"}, {"text", "that one"}}})
            : json::array({{{"action", "say"}, {"text", "the red one on the table"}}});
  script.push_back({{"with", "cmd"},
                    {"on", {{"robot_say_matches", "^Which"}}},
                    {"do", which},
                    {"timeout_s", 40}});
  return {{"id", id},
          {"scene", "two_cups"},
          {"condition", condition},
          {"kind", "object"},
          {"duration_s", 30},
          {"script", script},
          {"expect", {{"action", "bring"}, {"targets", {{{"kind", "object"}, {"id", "cup2"}}}}}}};
}

json trial_file(const std::string& condition, json trials) {
  return {{"format", kMultimodalTrialsFormat},
          {"condition", condition},
          {"description", "test"},
          {"scenes", {{"two_cups", two_cups_scene()}}},
          {"trials", std::move(trials)}};
}

TrialSet parse(const json& doc) {
  auto s = parse_trial_set(doc.dump(), "test.json");
  REQUIRE(s.ok());
  return *s;
}

MultimodalOptions perfect() {
  MultimodalOptions o;
  o.errors = FastErrorModel::perfect();
  return o;
}

// Why the full mode cannot run here, or "" when it can.
std::string full_mode_missing() {
  if (!std::ifstream(speech::RecognizerOptions{}.hmm_dir + "/mdef").good())
    return "the pocketsphinx en-us model is not installed (" + speech::RecognizerOptions{}.hmm_dir +
           ")";
  if (auto s = sim::synthesize_speech("yes", "en", 160); !s.ok())
    return "espeak-ng cannot speak: " + s.status().to_string();
  return "";
}

}  // namespace

TEST_CASE("TheTrialFilesParseWithTheThesisSizesAndTheSimulatorAcceptsEveryScenario",
          "[multimodal]") {
  auto sets = load_trial_sets(kData);
  REQUIRE(sets.ok());
  std::map<std::string, std::pair<int, int>> counts;  // condition → (object, navigation)
  for (const auto& set : *sets) {
    for (size_t i = 0; i < set.trials.size(); ++i) {
      auto& c = counts[set.condition];
      (set.trials[i]["kind"] == "object" ? c.first : c.second)++;
      auto sc = sim::parse_scenario(assemble_scenario(set, i).dump(),
                                    set.trials[i]["id"].get<std::string>());
      INFO(set.trials[i]["id"] << ": " << sc.status().to_string());
      REQUIRE(sc.ok());
      CHECK(sc->people.size() == 1);
    }
  }
  CHECK(counts["speech"].first + counts["speech"].second == 100);
  CHECK(counts["natural"] == std::make_pair(140, 11));
  CHECK(counts["deliberate"].first + counts["deliberate"].second == 148);
  CHECK(counts["deliberate"].second == 11);
}

TEST_CASE("ATrialFileWithAnUnknownSceneIsRefusedNamingTheTrial", "[multimodal]") {
  json doc = trial_file("natural", json::array({bring_cup2_trial("t1", "natural", true)}));
  doc["trials"][0]["scene"] = "nowhere";
  auto s = parse_trial_set(doc.dump(), "bad.json");
  REQUIRE_FALSE(s.ok());
  CHECK(s.status().to_string().find("/trials/0/scene") != std::string::npos);
  CHECK(s.status().to_string().find("bad.json") != std::string::npos);
}

TEST_CASE("PointingAtOneOfTwoIdenticalCupsIsUnderstoodAtTheFirstCycle", "[multimodal]") {
  const TrialSet set =
      parse(trial_file("natural", json::array({bring_cup2_trial("t1", "natural", true)})));
  auto r = run_multimodal_trial(set, 0, Config{}, perfect());
  REQUIRE(r.ok());
  INFO(r->to_json().dump(1));
  CHECK(r->first_cycle);
  CHECK(r->issued == "bring cup2");
  REQUIRE(r->robot_said.size() == 1);
  CHECK(r->robot_said[0] == "Do you want me to bring the red cup number 2 to you?");
}

TEST_CASE("TheSameCupsBySpeechAloneNeedAClarifyingQuestion", "[multimodal]") {
  const TrialSet set =
      parse(trial_file("speech", json::array({bring_cup2_trial("t1", "speech", false)})));
  auto r = run_multimodal_trial(set, 0, Config{}, perfect());
  REQUIRE(r.ok());
  INFO(r->to_json().dump(1));
  CHECK_FALSE(r->first_cycle);
  REQUIRE_FALSE(r->robot_said.empty());
  CHECK(r->robot_said[0] == "Which cup do you want me to bring to you?");
  // Words cannot tell identical cups on one table apart: the right command never comes.
  CHECK_FALSE(r->succeeded);
}

// Speech only, cup2 named by its side: from where p1 stands (2.6, 0), cup2 (1.4, 1.0) is right
// of cup1 (1.2, 0.6).
json bring_cup2_by_side_trial(const std::string& side) {
  json t = bring_cup2_trial("t1", "speech", false);
  t["script"][0]["text"] = "give me the red cup on the " + side + " of the table";
  return t;
}

TEST_CASE("TheSameCupsNamedByTheirSideAreToldApartFromWhereThePersonStands", "[multimodal]") {
  // The fast mode's face tracking gives the dialogue the speaker's place; "right" is cup2.
  TrialSet set = parse(trial_file("speech", json::array({bring_cup2_by_side_trial("right")})));
  auto r = run_multimodal_trial(set, 0, Config{}, perfect());
  REQUIRE(r.ok());
  INFO(r->to_json().dump(1));
  CHECK(r->first_cycle);
  CHECK(r->issued == "bring cup2");
  // "left" is the other cup: its confirmation is refused.
  set = parse(trial_file("speech", json::array({bring_cup2_by_side_trial("left")})));
  r = run_multimodal_trial(set, 0, Config{}, perfect());
  REQUIRE(r.ok());
  INFO(r->to_json().dump(1));
  CHECK_FALSE(r->first_cycle);
  REQUIRE_FALSE(r->robot_said.empty());
  CHECK(r->robot_said[0] == "Do you want me to bring the red cup number 1 to you?");
}

TEST_CASE("FastRunsAreDeterministicPerSeedAndTheErrorsMatter", "[multimodal]") {
  auto sets = load_trial_sets(kData);
  REQUIRE(sets.ok());
  const TrialSet& natural = (*sets)[1];
  REQUIRE(natural.condition == "natural");
  MultimodalOptions noisy;
  noisy.seed = 3;
  int noisy_first = 0, perfect_first = 0, keywords = 0, right = 0;
  for (size_t i = 0; i < 20; ++i) {
    auto a = run_multimodal_trial(natural, i, Config{}, noisy);
    auto b = run_multimodal_trial(natural, i, Config{}, noisy);
    REQUIRE(a.ok());
    REQUIRE(b.ok());
    CHECK(a->to_json() == b->to_json());
    auto p = run_multimodal_trial(natural, i, Config{}, perfect());
    REQUIRE(p.ok());
    noisy_first += a->first_cycle;
    perfect_first += p->first_cycle;
    keywords += a->keywords;
    right += a->keywords_right;
    CHECK(p->keywords_right == p->keywords);
  }
  CHECK(perfect_first > noisy_first);
  CHECK(right < keywords);
}

TEST_CASE("TheFullModeIssuesThePointedCupThroughTheRealPipeline", "[multimodal][full]") {
  if (const std::string why = full_mode_missing(); !why.empty()) {
    WARN("skipped: " << why);
    return;
  }
  const TrialSet set =
      parse(trial_file("natural", json::array({bring_cup2_trial("t1", "natural", true)})));
  MultimodalOptions o;
  o.fast = false;
  o.snr_db = 30;  // clean enough that the words are not what is tested here
  auto r = run_multimodal_trial(set, 0, Config{}, o);
  REQUIRE(r.ok());
  INFO(r->to_json().dump(1));
  CHECK(r->frames > 60);  // frames were rendered and perceived before the command
  bool pointed = false, heard = false;
  for (const auto& h : r->heard) {
    pointed = pointed || h.rfind("pointing ", 0) == 0;
    heard = heard || (h.rfind("speech 'give me that cup' at 30.0 dB:", 0) == 0 &&
                      h.find(" give(") != std::string::npos);
  }
  CHECK(pointed);  // pointing.vector came from the frames
  CHECK(heard);    // and the words from pocketsphinx (its verb at least: it hears "cup" badly)
  CHECK(r->keywords > 0);
  CHECK(r->issued == "bring cup2");
  CHECK(r->succeeded);
  CHECK(r->first_cycle);
  // The confirmation was heard and answered through the simulator's wait.
  REQUIRE_FALSE(r->robot_said.empty());
  CHECK(r->robot_said[0] == "Do you want me to bring the red cup number 2 to you?");
  CHECK(r->answers == 1);
}

// A speech-only trial in the full mode at 30 dB, cut to 12 s: the first question comes within a
// few seconds, the rest is not needed.
static Result<TrialOutcome> run_full_briefly(json trial) {
  trial["duration_s"] = 12;
  const TrialSet set = parse(trial_file("speech", json::array({trial})));
  MultimodalOptions o;
  o.fast = false;
  o.snr_db = 30;
  return run_multimodal_trial(set, 0, Config{}, o);
}

TEST_CASE("TheFullModeWithoutAGestureCannotTellTheCupsApart", "[multimodal][full]") {
  if (const std::string why = full_mode_missing(); !why.empty()) {
    WARN("skipped: " << why);
    return;
  }
  auto r = run_full_briefly(bring_cup2_trial("t2", "speech", false));
  REQUIRE(r.ok());
  INFO(r->to_json().dump(1));
  CHECK_FALSE(r->first_cycle);
  REQUIRE_FALSE(r->robot_said.empty());
  CHECK(r->robot_said[0] == "Which cup do you want me to bring to you?");
}

TEST_CASE("TheFullModeTellsTheCupsApartByTheSideThePersonNames", "[multimodal][full]") {
  if (const std::string why = full_mode_missing(); !why.empty()) {
    WARN("skipped: " << why);
    return;
  }
  // The real face tracker places the person; the recogniser names no speaker, so the dialogue
  // takes the one person in view.
  auto r = run_full_briefly(bring_cup2_by_side_trial("right"));
  REQUIRE(r.ok());
  INFO(r->to_json().dump(1));
  REQUIRE_FALSE(r->robot_said.empty());
  CHECK(r->robot_said[0] == "Do you want me to bring the red cup number 2 to you?");
}

TEST_CASE("PerfectRecognisersOnTheWholeSetBoundWhatTheDialogueCanDo", "[multimodal][.slow]") {
  auto sets = load_trial_sets(kData);
  REQUIRE(sets.ok());
  for (const auto& set : *sets) {
    int first = 0;
    for (size_t i = 0; i < set.trials.size(); ++i) {
      auto r = run_multimodal_trial(set, i, Config{}, perfect());
      REQUIRE(r.ok());
      first += r->first_cycle;
      if (!r->first_cycle)
        std::printf("  %s: issued '%s'; %s\n", r->id.c_str(), r->issued.c_str(),
                    r->to_json().dump().c_str());
    }
    std::printf("multimodal perfect recognisers: %s=%d/%zu\n", set.condition.c_str(), first,
                set.trials.size());
  }
}

TEST_CASE("TheCliEndsWithTheSummaryLineAndChecksItsSubsetFlags", "[multimodal][cli]") {
  if (!std::ifstream(HRI_BINARY).good()) {
    WARN("skipped: " HRI_BINARY " is not built (cmake --build build --target hri)");
    return;
  }
  test::TempDir dir;
  {
    std::ofstream(dir.path() + "/natural.json")
        << trial_file("natural", json::array({bring_cup2_trial("n1", "natural", true)})).dump();
    std::ofstream(dir.path() + "/speech.json")
        << trial_file("speech", json::array({bring_cup2_trial("s1", "speech", false),
                                             bring_cup2_trial("s2", "speech", false)}))
               .dump();
  }
  auto run = [&](const std::string& args, int* rc) {
    const std::string cmd =
        std::string(HRI_BINARY) + " eval multimodal " + args + " --data " + dir.path() + " 2>&1";
    FILE* p = popen(cmd.c_str(), "r");
    REQUIRE(p);
    std::string out;
    char buf[4096];
    while (size_t n = fread(buf, 1, sizeof buf, p)) out.append(buf, n);
    *rc = WEXITSTATUS(pclose(p));
    return out;
  };
  int rc = -1;
  const std::string out = run("--fast", &rc);
  INFO(out);
  CHECK(rc == 0);
  std::string last = out.substr(0, out.find_last_not_of('\n') + 1);
  last = last.substr(last.rfind('\n') + 1);
  CHECK(std::regex_match(last, std::regex(R"(multimodal: speech=\d+/2 natural=\d+/1)")));
  CHECK(last.rfind("multimodal: speech=0/2 ", 0) == 0);  // words cannot tell the cups apart

  // The full mode runs the odd-index trials only (the even ones fitted the SNR): --limit 0
  // keeps them all, so speech has s2 and natural none; --every and --snr are checked.
  const std::string bad_every = run("--every 0", &rc);
  CHECK(rc == 2);
  CHECK(bad_every.find("--every takes a whole number >= 1") != std::string::npos);
  const std::string bad_snr = run("--snr loud", &rc);
  CHECK(rc == 2);
  CHECK(bad_snr.find("--snr takes a number of dB") != std::string::npos);
  const std::string fast_subset = run("--fast --every 2", &rc);
  CHECK(rc == 0);
  CHECK(fast_subset.find("of those 1 in 2: 2 of 3 trials") != std::string::npos);
}
