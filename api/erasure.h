// Erasing a person (DESIGN "Personal data"; storage/README.md "Personal data"):
//   1. append user.erased (every projection drops what it holds about them) and wait until the
//      reducers have applied it;
//   2. destroy their personal-data keys: their own (subject = user id) and their scoped ones
//      ("<id>/face_images/<day>"), so their names, templates, images, transcripts and the robot's
//      sentences that named them read {"$erased": true} while the chain still verifies;
//   3. delete quarantined bytes that mention their id or name;
//   4. destroy the key that seals reducer checkpoints and save every checkpoint afresh, so no
//      saved state still holds them (secure_delete zeroes the freed pages; the WAL is truncated).
// Used by DELETE /api/v1/users/{id} and `hri erase`.
//
// Thread: any; blocks until the reducers have applied the erasure (up to `wait`).
#pragma once

#include <chrono>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "storage/events/status.h"

namespace hri {

class EventLog;
class ReducerHost;

struct ErasureRequest {
  std::string user_id;
  std::vector<std::string> needles;  // what else names them in raw bytes (their name)
  std::string requested_by = "api";
  std::string reason = "request";
  std::chrono::milliseconds wait{10000};  // for the reducers to apply user.erased
};

// {"user_id", "seq" (of user.erased), "keys_destroyed", "quarantine_removed",
//  "checkpoints_resealed"}. `host` may be null (an offline log: no reducers to wait for).
// Unavailable when the reducers did not apply the erasure in time (the keys are then still
// destroyed: nothing personal stays readable, and the reducers drop the person when they catch
// up).
Result<nlohmann::json> erase_person(EventLog& log, ReducerHost* host, const ErasureRequest& r);

}  // namespace hri
