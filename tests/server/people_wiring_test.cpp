// Retention of raw face images (server/people_wiring.h): each day's images have a key of their own
// ("<user>/face_images/<day>"), destroyed once the day is older than the person's retention, while
// the person's templates (their own key) stay readable.
#include "server/people_wiring.h"

#include <catch2/catch.hpp>

#include "storage/event_log.h"
#include "storage/events/people_events.h"
#include "tests/test_util.h"

using namespace hri;
using json = nlohmann::json;

namespace {

constexpr Micros kDay = 86400LL * 1000000;
constexpr Micros kT0 = 1'700'006'400'000'000;  // 2023-11-15 00:00 UTC

Event face(const std::string& user, Micros at, const std::string& tmpl) {
  Event e;
  e.type = kProfileFace;
  e.source = "api";
  e.session = "people";
  e.user_id = user;
  e.occurred_at = at;
  e.payload = {{"op", "add"}, {"template", tmpl}, {"image", "aW1hZ2U="}, {"source", "upload"}};
  return e;
}

}  // namespace

TEST_CASE("FaceImagesExpireByDayAndTemplatesStay", "[server][people]") {
  test::TempDir dir;
  LogOptions lo;
  lo.path = dir.file("log.db");
  auto log = EventLog::open(lo, Catalogue::builtin());
  REQUIRE(log.ok());
  auto r = (*log)->append({face("u-a", kT0 + 3600'000'000, "T-A-1"),
                           face("u-a", kT0 + 2 * kDay, "T-A-2"), face("u-b", kT0, "T-B-1")});
  REQUIRE(r.ok());
  auto keys = (*log)->subjects("u-a/");
  REQUIRE(keys.ok());
  REQUIRE(keys->size() == 2);
  CHECK(keys->at(0).subject == "u-a/face_images/2023-11-15");
  CHECK(keys->at(1).subject == "u-a/face_images/2023-11-17");

  auto days = [](const std::string& user) { return user == "u-b" ? 30 : 3; };
  // Three full days after 2023-11-15 ends: still kept.
  auto n = apply_face_image_retention(**log, kT0 + 4 * kDay - 1, days);
  REQUIRE(n.ok());
  CHECK(*n == 0);
  // A moment later the first day's images go; u-a's later day and u-b's (30 days) stay.
  n = apply_face_image_retention(**log, kT0 + 4 * kDay, days);
  REQUIRE(n.ok());
  CHECK(*n == 1);
  CHECK_FALSE((*log)->has_key("u-a/face_images/2023-11-15"));
  CHECK((*log)->has_key("u-a/face_images/2023-11-17"));
  CHECK((*log)->has_key("u-b/face_images/2023-11-15"));

  auto first = (*log)->get(r->seqs[0]);
  REQUIRE(first.ok());
  CHECK(first->payload["image"] == json{{"$erased", true}});
  CHECK(first->payload["template"] == "T-A-1");  // the template stays
  auto later = (*log)->get(r->seqs[1]);
  REQUIRE(later.ok());
  CHECK(later->payload["image"] == "aW1hZ2U=");
}
