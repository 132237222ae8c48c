#include "server/reducers.h"

#include <fstream>
#include <sstream>
#include <stdexcept>

#include "fusion/command_table.h"
#include "fusion/commands.h"
#include "fusion/dialogue.h"
#include "fusion/emotion.h"
#include "fusion/event_counts.h"
#include "fusion/hand_profiles.h"
#include "fusion/people.h"
#include "fusion/selection.h"
#include "fusion/word_map.h"
#include "fusion/world.h"

namespace hri {

namespace {

std::shared_ptr<const CommandTable> load_command_table(const std::string& path) {
  if (path.empty()) return nullptr;  // the bundled table
  std::ifstream in(path);
  if (!in) throw std::runtime_error("command_table: cannot read " + path);
  std::stringstream ss;
  ss << in.rdbuf();
  auto t = CommandTable::parse(ss.str(), path);
  if (!t.ok()) throw std::runtime_error("command_table: " + t.status().to_string());
  return std::make_shared<const CommandTable>(std::move(t).value());
}

}  // namespace

std::vector<std::unique_ptr<Reducer>> make_reducers(const Config& cfg) {
  auto table = load_command_table(cfg.command_table);
  std::vector<std::unique_ptr<Reducer>> r;
  r.push_back(std::make_unique<EventCounts>());
  r.push_back(std::make_unique<HandProfiles>());
  r.push_back(std::make_unique<WordMaps>());
  r.push_back(std::make_unique<WorldModel>());
  r.push_back(std::make_unique<PointingProfilesModel>());
  r.push_back(std::make_unique<CommandsProjection>());  // fusion/commands.h
  DialogueOptions dialogue;
  dialogue.accept_timeout_s = cfg.command_accept_timeout_s;
  dialogue.done_timeout_s = cfg.command_done_timeout_s;
  r.push_back(std::make_unique<Dialogue>(table, dialogue));
  PeopleOptions people;
  people.face_image_days = static_cast<int>(cfg.face_image_days);
  r.push_back(std::make_unique<People>(people));  // fusion/people.h
  r.push_back(
      std::make_unique<EmotionHistory>(EmotionAlertConfig{.threshold_s = cfg.emotion_alert_s}));
  return r;
}

}  // namespace hri
