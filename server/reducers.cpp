#include "server/reducers.h"

#include "fusion/commands.h"
#include "fusion/event_counts.h"
#include "fusion/hand_profiles.h"
#include "fusion/word_map.h"

namespace hri {

std::vector<std::unique_ptr<Reducer>> make_reducers(const Config& /*cfg*/) {
  std::vector<std::unique_ptr<Reducer>> r;
  r.push_back(std::make_unique<EventCounts>());
  r.push_back(std::make_unique<HandProfiles>());
  r.push_back(std::make_unique<WordMaps>());
  r.push_back(std::make_unique<CommandsProjection>());  // fusion/commands.h
  return r;
}

}  // namespace hri
