// The simulated room's objects and places, registered in the log when `hri serve` plays a
// scenario (issue 12, "The loop"): in the simulator they stand for what an operator registers in
// a real home through POST /api/v1/objects and /api/v1/places, so the dialogue can choose
// among the scene's cups and the dashboard's room map shows them. Each object and place is
// registered once per log (a replayed loop or a restarted demo finds them there already), in the
// source's mode, from "simulator".
#pragma once

#include <string>

#include "storage/event_log.h"
#include "storage/events/status.h"

namespace hri {
namespace sim {
struct Scenario;
}

struct SceneRegistration {
  int objects = 0, places = 0;  // registered now
  int known = 0;                // already in the log
};

// Appends object.registered / place.defined for what the log lacks. Fails with the log's status.
Result<SceneRegistration> register_sim_scene(EventLog& log, const sim::Scenario& scenario,
                                             const std::string& session, Mode mode);

}  // namespace hri
