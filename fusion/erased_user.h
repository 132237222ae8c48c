// What every per-person projection in fusion/ does on user.erased: find whom it names.
// Pure; any thread.
#pragma once

#include <string>

#include "storage/events/event.h"

namespace hri {

// The person a user.erased event names: its envelope's user_id, or (by the People issue's
// schema, maybe) its payload's user_id. Empty when it names nobody.
inline std::string erased_user_id(const Event& e) {
  std::string who = e.user_id.value_or("");
  if (who.empty() && e.payload.is_object()) who = e.payload.value("user_id", "");
  return who;
}

}  // namespace hri
