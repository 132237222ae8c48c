#include "server/sim_scene.h"

#include <set>

#include "perception/sim/scenario.h"
#include "storage/events/pointing_events.h"

namespace hri {

namespace {

// The ids (objects) or names (places) the log has registered and not removed, in log order.
Result<std::set<std::string>> registered(EventLog& log, const char* added, const char* removed,
                                         const char* key) {
  std::set<std::string> out;
  Query q;
  q.types = {added, removed};
  for (;;) {
    auto r = log.read(q);
    if (!r.ok()) return r.status();
    for (const Event& e : *r) {
      const std::string id = e.payload.value(key, "");
      if (e.type == added)
        out.insert(id);
      else
        out.erase(id);
    }
    if (r->size() < q.limit) break;
    q.after = r->back().seq;
  }
  return out;
}

}  // namespace

Result<SceneRegistration> register_sim_scene(EventLog& log, const sim::Scenario& scenario,
                                             const std::string& session, Mode mode) {
  auto objects = registered(log, kObjectRegistered, kObjectRemoved, "object_id");
  if (!objects.ok()) return objects.status();
  auto places = registered(log, kPlaceDefined, kPlaceRemoved, "name");
  if (!places.ok()) return places.status();

  SceneRegistration out;
  std::vector<Event> batch;
  const Micros now = now_micros();
  auto event = [&](const char* type, nlohmann::json payload) {
    Event e;
    e.mode = mode;
    e.type = type;
    e.source = "simulator";
    e.session = session;
    e.occurred_at = now;
    e.payload = std::move(payload);
    batch.push_back(std::move(e));
  };
  for (const sim::Place& p : scenario.places) {
    if (places->count(p.name)) {
      ++out.known;
      continue;
    }
    event(kPlaceDefined, PlaceDefined{p.name, p.x, p.y, p.yaw_deg});
    ++out.places;
  }
  for (const sim::SceneObject& o : scenario.objects) {
    if (objects->count(o.id)) {
      ++out.known;
      continue;
    }
    ObjectRegistered r;
    r.object_id = o.id;
    r.type = o.type;
    r.colour = o.colour_name;
    r.position = {o.position.x, o.position.y, o.position.z};
    r.size = {o.size.x, o.size.y, o.size.z};
    r.movable = o.movable;
    r.place = o.place;
    event(kObjectRegistered, r);
    ++out.objects;
  }
  if (batch.empty()) return out;
  auto r = log.append(std::move(batch));
  if (!r.ok()) return r.status().with_context("registering the simulated scene");
  return out;
}

}  // namespace hri
