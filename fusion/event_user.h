// Whom an event about a person names (user.erased, user.enrolled): the per-person projections in
// fusion/ and server/'s vocabulary use it. Pure; any thread.
#pragma once

#include <string>

#include "storage/events/event.h"

namespace hri {

// The person the event names: its envelope's user_id, or (by the People issue's schema, maybe)
// its payload's user_id, as written. Empty when it names nobody.
inline std::string event_user_id(const Event& e) {
  std::string who = e.user_id.value_or("");
  if (who.empty() && e.payload.is_object()) who = e.payload.value("user_id", "");
  return who;
}

}  // namespace hri
