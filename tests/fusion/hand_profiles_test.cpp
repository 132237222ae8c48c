#include "fusion/hand_profiles.h"

#include <catch2/catch.hpp>

#include "storage/events/catalogue.h"
#include "storage/events/hands_events.h"

using namespace hri;

namespace {

Event profile_event(const char* type, const std::string& user, nlohmann::json payload,
                    std::int64_t seq) {
  Event e;
  e.type = type;
  e.seq = seq;
  e.source = "api";
  e.session = "s";
  e.occurred_at = 1000 * seq;
  if (!user.empty()) e.user_id = user;
  e.payload = std::move(payload);
  return e;
}

nlohmann::json posture(const std::string& op, const std::string& name, const std::string& variant,
                       int marker) {
  ProfilePostures p;
  p.op = op;
  p.name = name;
  p.variant = variant;
  if (op == "add") p.template_ = {{"format", "hri-posture-template/1"}, {"marker", marker}};
  p.taught_from = "frames";
  return p;
}

}  // namespace

TEST_CASE("HandProfilesFoldAddsReplacementsAndRemovals", "[fusion][hands]") {
  HandProfiles h;
  std::vector<Event> out;
  std::int64_t seq = 0;
  auto apply = [&](const char* type, const std::string& user, nlohmann::json p) {
    Event e = profile_event(type, user, std::move(p), ++seq);
    REQUIRE(Catalogue::builtin().validate(e).ok());
    h.apply(e, &out);
  };
  apply(kProfilePostures, "ann", posture("add", "stop", "a", 1));
  apply(kProfilePostures, "ann", posture("add", "stop", "b", 2));
  apply(kProfilePostures, "ann", posture("add", "stop", "a", 3));  // replaces a
  apply(kProfilePostures, "bob", posture("add", "two", "", 4));
  ProfileGestures g;
  g.name = "come_here";
  g.definition = {{"name", "come_here"}, {"states", nlohmann::json::array()}};
  g.taught_from = "trajectories";
  g.demonstrations = 2;
  apply(kProfileGestures, "ann", g);
  CHECK(out.empty());
  REQUIRE(h.users().size() == 2);
  const HandProfile& ann = h.users().at("ann");
  REQUIRE(ann.postures.size() == 2);
  CHECK(ann.postures.at({"stop", "a"}).body["marker"] == 3);
  CHECK(ann.postures.at({"stop", "a"}).seq == 3);
  CHECK(ann.gestures.at("come_here").taught_from == "trajectories");

  // Snapshot round trip.
  HandProfiles copy;
  REQUIRE(copy.restore(h.snapshot()).ok());
  CHECK(copy.snapshot() == h.snapshot());
  CHECK(copy.restore(nlohmann::json::object()).code() == Status::Code::kCorruption);

  // Remove without a variant removes every variant; with one, only that one.
  apply(kProfilePostures, "ann", posture("remove", "stop", "", 0));
  CHECK(h.users().at("ann").postures.empty());
  apply(kProfileGestures, "ann", nlohmann::json{{"op", "remove"}, {"name", "come_here"}});
  CHECK(h.user_json("ann")["gestures"].empty());
  const auto before = h.changes();
  apply(kProfileGestures, "ann", nlohmann::json{{"op", "remove"}, {"name", "never_taught"}});
  CHECK(h.changes() == before);

  // user.erased drops the person; other people stay.
  Event erased = profile_event("user.erased", "bob", nlohmann::json::object(), ++seq);
  h.apply(erased, &out);
  CHECK(h.users().count("bob") == 0);
  CHECK(h.user_json("bob")["postures"].empty());
}

TEST_CASE("HandProfilesIgnoreAddsWithoutABodyOrAPerson", "[fusion][hands]") {
  HandProfiles h;
  std::vector<Event> out;
  h.apply(profile_event(kProfilePostures, "", posture("add", "stop", "", 1), 1), &out);
  h.apply(
      profile_event(kProfilePostures, "ann", nlohmann::json{{"op", "add"}, {"name", "stop"}}, 2),
      &out);
  h.apply(
      profile_event(kProfileGestures, "ann", nlohmann::json{{"op", "add"}, {"name", "wave"}}, 3),
      &out);
  CHECK(h.users().empty());
  CHECK(h.ignored() == 3);
  CHECK(h.changes() == 0);
}

TEST_CASE("HandsEventSchemasAcceptTheTypedPayloadsAndRefuseBadOnes", "[fusion][hands]") {
  const Catalogue& c = Catalogue::builtin();
  for (const char* t :
       {kHandTracked, kGestureMotion, kGesturePosture, kProfilePostures, kProfileGestures}) {
    const EventType* et = c.latest(t);
    REQUIRE(et != nullptr);
    CHECK(et->owner == "Hands");
    CHECK_FALSE(et->derived);
  }
  auto check = [&](const char* type, nlohmann::json payload) {
    Event e = profile_event(type, "ann", std::move(payload), 1);
    return c.validate(e);
  };
  HandTracked ht;
  ht.person_id = "p1";
  ht.hand = "left";
  ht.tracked = true;
  ht.confidence = 0.8;
  CHECK(check(kHandTracked, ht).ok());
  ht.hand = "middle";
  CHECK(check(kHandTracked, ht).field() == "/payload/hand");
  GestureMotion gm;
  gm.person_id = "p1";
  gm.hand = "right";
  gm.name = "wave_hand";
  gm.prs = 1;
  gm.candidates = {{"wave_hand", "", 1.0, 0.3}, {"come_here", "ann", 0.5, 0.0}};
  CHECK(check(kGestureMotion, gm).ok());
  gm.prs = 1.5;
  CHECK(check(kGestureMotion, gm).field() == "/payload/prs");
  GesturePosture gp;
  gp.person_id = "p1";
  gp.hand = "right";
  gp.name = "stop";
  gp.stable_frames = 4;
  gp.scores = {{"stop", "a", "", 3.2, 1.0}, {"five", "", "", 4.0, 0.8}};
  CHECK(check(kGesturePosture, gp).ok());
  gp.stable_frames = 0;
  CHECK(check(kGesturePosture, gp).field() == "/payload/stable_frames");
  CHECK(check(kProfilePostures, posture("add", "stop", "a", 1)).ok());
  CHECK(check(kProfilePostures, nlohmann::json{{"op", "rename"}, {"name", "x"}}).field() ==
        "/payload/op");
}
