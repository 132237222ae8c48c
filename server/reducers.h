// The reducers `hri serve` runs, built in one place so that `hri replay` (and the replay API)
// re-derives decisions with exactly the same set and configuration as the live server.
//
// Thread: any; the returned reducers then belong to the host they are added to.
#pragma once

#include <memory>
#include <vector>

#include "server/config.h"
#include "storage/events/reducer.h"

namespace hri {

// Every reducer of the server, in the order the host applies them. Throws std::runtime_error
// naming the file and field when a configured table (the command table) cannot be used: that is
// start-up configuration that cannot work (STYLE "Bad input").
std::vector<std::unique_ptr<Reducer>> make_reducers(const Config& cfg);

}  // namespace hri
