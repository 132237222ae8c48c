// The online emotion stage in the server (issue 10 "Online"): a thread subscribed to the log
// turns body.skeleton events (external trackers through POST /api/v1/events) into emotion.estimate
// events (source "emotion") with perception's EmotionStage and the model of `emotion_model`.
//
// Attribution: an estimate is the user's of the skeleton event's envelope user_id, else of the
// latest user.identified (status identified) for the skeleton's person_id; otherwise it has no
// user and the history keys it by person. Estimates keep the skeleton's mode and session and are
// caused_by the skeleton that completed them. Only skeletons appended after start() are read.
// A skeleton that does not map to a body (unknown joint set, missing joints) is counted and
// named in /health "emotion" (last_error), never fatal.
//
// Without a model (emotion_model ""), nothing is estimated and /health says "no model".
//
// Thread-safety: create/start/stop from one thread (main); status_json() from any thread.
#pragma once

#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "perception/emotion/emotion_stage.h"
#include "storage/event_log.h"
#include "storage/events/status.h"

namespace hri {

class EmotionWiring {
 public:
  // Loads the model (an error naming emotion_model when it does not load: start-up stops).
  static Result<std::unique_ptr<EmotionWiring>> create(EventLog& log, const std::string& model_path,
                                                       emotion::StageOptions options = {});
  ~EmotionWiring();  // stop()
  EmotionWiring(const EmotionWiring&) = delete;
  EmotionWiring& operator=(const EmotionWiring&) = delete;

  // Subscribes and starts the thread (nothing without a model). Unavailable if the log closed.
  Status start();
  // Ends the thread. Idempotent.
  void stop();

  // {"state": "no model", "message"} or {"state": "loaded", "model", "classes", "C", "sigma",
  //  "skeletons", "estimates", "rejected", "last_error", "people"}.
  nlohmann::json status_json() const;

 private:
  EmotionWiring(EventLog& log, std::string model_path) : log_(log), path_(std::move(model_path)) {}
  void loop();
  void handle(const Event& e);

  EventLog& log_;
  const std::string path_;
  std::unique_ptr<emotion::EmotionStage> stage_;  // null: no model
  std::map<std::string, std::string> user_of_person_;
  std::unique_ptr<Subscription> sub_;
  std::atomic<bool> stop_{false};
  mutable std::mutex mu_;
  std::int64_t skeletons_ = 0;  // GUARDED_BY(mu_)
  std::int64_t estimates_ = 0;  // GUARDED_BY(mu_)
  std::int64_t rejected_ = 0;   // GUARDED_BY(mu_)
  std::size_t people_ = 0;      // GUARDED_BY(mu_)
  std::string last_error_;      // GUARDED_BY(mu_)
  std::thread thread_;
};

}  // namespace hri
