// Wiring of the People issue into the server: the PeopleService of the people routes
// (api/people.h: faces from uploaded images, with a recogniser of its own so enrolment works
// without a camera; live captures through perception's identification stage), learning by
// dialogue (when the people reducer enrols someone who asked, user.identified method enrolled,
// their face is captured and stored as profile.face, source dialogue), and the retention of raw
// face images (each person's "<id>/face_images/<day>" keys older than their consent's
// face_image_days, or the configured default, are destroyed; the templates stay).
//
// Thread: the service methods from any thread; start/stop from main's thread. The follower
// thread reads the log and runs captures on threads of its own.
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "api/people.h"
#include "storage/events/event.h"
#include "storage/events/status.h"

namespace hri {

class EventLog;
class ReducerHost;
class IdentityStage;

struct PeopleWiringOptions {
  int face_image_days = 30;       // default retention of raw face images
  int learn_faces = 5;            // crops captured when the dialogue enrols someone
  double learn_timeout_s = 15.0;  // ... within this time
  double retention_every_s = 3600;
};

// The face image keys of `log` older than each person's retention at `now`, destroyed. `days_of`
// gives a person's retention in days (their consent's, else the default). Returns how many went.
Result<int> apply_face_image_retention(EventLog& log, Micros now,
                                       const std::function<int(const std::string&)>& days_of);

class PeopleWiring final : public PeopleService {
 public:
  // `live` may be null (no camera, or identification off): live captures then answer
  // Unavailable. Fails when the recogniser cannot be set up (a missing cascade file).
  static Result<std::shared_ptr<PeopleWiring>> create(EventLog& log, ReducerHost* host,
                                                      IdentityStage* live,
                                                      PeopleWiringOptions options);
  ~PeopleWiring() override;

  Result<EnrolledFace> face_from_image(const std::string& bytes) override;
  Result<std::vector<EnrolledFace>> faces_live(const std::string& user_id, int count,
                                               double timeout_s) override;

  void start();
  void stop();  // idempotent
  // {"recogniser": "ready", "live": bool, "learned": n, "learn_failures": n,
  //  "images_expired": n, "last_error"?}
  nlohmann::json status_json() const;

 private:
  PeopleWiring(EventLog& log, ReducerHost* host, IdentityStage* live, PeopleWiringOptions o);
  void follow(std::stop_token st);
  void learn(const std::string& user_id, const std::string& person_id, std::stop_token st);
  int days_of(const std::string& user_id) const;

  EventLog& log_;
  ReducerHost* host_;
  IdentityStage* live_;
  PeopleWiringOptions options_;
  std::atomic<std::int64_t> learned_{0}, learn_failures_{0}, expired_{0};
  mutable std::mutex mu_;
  std::string last_error_;              // GUARDED_BY(mu_)
  std::vector<std::jthread> learners_;  // GUARDED_BY(mu_)
  std::jthread follower_;
};

}  // namespace hri
