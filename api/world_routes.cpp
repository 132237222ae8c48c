// The world routes: the objects and places of the world model as REST resources over the
// object.* / place.* events (fusion/world.h; api/README.md "World model").
//
// Reads come from the "world" projection after waiting (briefly) for the host to apply the log's
// last seq, so a client reads its own earlier writes. Writes check the projection, append one
// event and wait until the projection has applied it, all under world_mu_ on the blocking-work
// thread: two racing POSTs of one id cannot both pass the check, and the next request's check
// sees the first one's event.
#include <chrono>
#include <mutex>

#include "api/routes.h"
#include "fusion/world.h"
#include "storage/events/pointing_events.h"

namespace hri::api {
namespace {

constexpr std::string_view kObjects = "/api/v1/objects";
constexpr std::string_view kPlaces = "/api/v1/places";
constexpr std::chrono::milliseconds kReadWait{250};    // for the host to reach the log's end
constexpr std::chrono::milliseconds kWriteWait{2000};  // for it to apply a write

struct WorldPath {
  bool objects = true;  // objects or places
  std::string key;      // the object id / place name; empty: the collection
};

Result<WorldPath> parse_world_path(std::string_view path) {
  WorldPath p;
  p.objects = starts_with(path, kObjects);
  std::string_view rest = path.substr((p.objects ? kObjects : kPlaces).size());
  if (rest.empty()) return p;
  rest.remove_prefix(1);  // the '/'
  const std::string_view what = p.objects ? "an object id" : "a place name";
  const std::string field = p.objects ? "/path/object_id" : "/path/name";
  if (rest.empty() || rest.find('/') != rest.npos)
    return Status::NotFound("no route for " + std::string(path));
  if (rest.size() > 64)
    return Status::InvalidArgument(std::string(what) + " has at most 64 characters", field);
  for (unsigned char c : rest)
    if (c < 0x20 || c == 0x7f)
      return Status::InvalidArgument(std::string(what) + " may not hold control characters", field);
  p.key = std::string(rest);
  return p;
}

// The projection's state once the host has applied what the log held at the call (or after
// `wait`, whichever comes first), and the seq it reflects.
struct WorldView {
  WorldState state;
  std::int64_t applied_seq = 0;
};

Result<WorldView> read_world(const EventLog& log, ReducerHost* host,
                             std::chrono::milliseconds wait) {
  if (!host) return Status::Unavailable("the world projection is not running");
  (void)host->wait_applied(log.last_seq(), wait);  // late: serve the state it has
  auto snap = host->snapshot("world");
  if (!snap.ok()) {
    if (snap.status().code() == Status::Code::kNotFound)
      return Status::Unavailable("the world projection is not running");
    return snap.status();
  }
  WorldView v;
  if (Status s = v.state.from_json((*snap)["state"]); !s.ok()) return s;
  v.applied_seq = (*snap)["applied_seq"].get<std::int64_t>();
  return v;
}

// 409 with its own code (Status has none for it).
Reply conflict(const std::string& message, const std::string& field) {
  return json_reply(409,
                    {{"error", {{"code", "conflict"}, {"message", message}, {"field", field}}}});
}

// A world event from the API, checked against the catalogue; a payload error names the body's
// field ("/position", not "/payload/position": the body is the payload).
Result<Event> make_event(const Catalogue& catalogue, const std::string& source, const char* type,
                         nlohmann::json payload) {
  Event e;
  e.type = type;
  e.source = source;
  e.session = "world";
  e.occurred_at = now_micros();
  e.payload = std::move(payload);
  if (Status s = catalogue.validate(e); !s.ok()) {
    std::string field = s.field();
    if (starts_with(field, "/payload")) field = field.substr(std::string_view("/payload").size());
    return Status::InvalidArgument(s.message(), field);
  }
  return e;
}

// For PUT: the body names the resource by the path; an id / name in the body must agree.
Status fill_key(nlohmann::json* body, const char* key, const std::string& path_key) {
  if (!body->contains(key)) {
    (*body)[key] = path_key;
    return Status::Ok();
  }
  if ((*body)[key] != path_key)
    return Status::InvalidArgument(
        std::string(key) + " in the body differs from the path ('" + path_key + "')",
        "/" + std::string(key));
  return Status::Ok();
}

// A POSTed id / name must be usable as the path segment of its resource.
Status check_addressable(std::string_view what, const std::string& key, const char* field) {
  for (unsigned char c : key)
    if (c < 0x20 || c == 0x7f || c == '/')
      return Status::InvalidArgument(std::string(what) + " may not hold control characters or '/'",
                                     field);
  return Status::Ok();
}

bool same_except_where(const WorldObject& a, const WorldObject& b) {
  return a.type == b.type && a.colour == b.colour && a.size.x == b.size.x && a.size.y == b.size.y &&
         a.size.z == b.size.z && a.movable == b.movable;
}

bool same_point(const Point3& a, const Point3& b) { return a.x == b.x && a.y == b.y && a.z == b.z; }

}  // namespace

bool Router::is_world_path(std::string_view path) {
  auto under = [path](std::string_view base) {
    return path == base ||
           (starts_with(path, base) && path.size() > base.size() && path[base.size()] == '/');
  };
  return under(kObjects) || under(kPlaces);
}

void Router::world(Request request, const Target& t, Respond respond) const {
  auto parsed = parse_world_path(t.path);
  if (!parsed.ok()) return respond(error_reply(parsed.status()));
  const WorldPath p = std::move(parsed).value();
  const bool item = !p.key.empty();
  const std::string& method = request.method;
  const char* allowed = item ? "GET, PUT, DELETE" : "GET, POST";
  if (method == "GET") {
    auto view = read_world(log_, host_, kReadWait);
    if (!view.ok()) return respond(error_reply(view.status()));
    const WorldState& w = view->state;
    if (!item) {
      nlohmann::json list = nlohmann::json::array();
      if (p.objects)
        for (const auto& [id, o] : w.objects()) list.push_back(o);
      else
        for (const auto& [name, pl] : w.places()) list.push_back(pl);
      return respond(json_reply(
          200, {{p.objects ? "objects" : "places", list}, {"applied_seq", view->applied_seq}}));
    }
    if (p.objects) {
      if (const WorldObject* o = w.object(p.key)) return respond(json_reply(200, *o));
      return respond(error_reply(Status::NotFound("no object '" + p.key + "'", "/path/object_id")));
    }
    if (const WorldPlace* pl = w.place(p.key)) return respond(json_reply(200, *pl));
    return respond(error_reply(Status::NotFound("no place '" + p.key + "'", "/path/name")));
  }
  const bool write = item ? (method == "PUT" || method == "DELETE") : method == "POST";
  if (!write) return respond(method_not_allowed(request, t.path, allowed));

  nlohmann::json body;
  if (method != "DELETE") {
    auto b = parse_object_body(request);
    if (!b.ok()) return respond(error_reply(b.status()));
    body = std::move(b).value();
    if (item) {
      Status s = fill_key(&body, p.objects ? "object_id" : "name", p.key);
      if (!s.ok()) return respond(error_reply(s));
    }
  }
  if (!host_)
    return respond(error_reply(Status::Unavailable("the world projection is not running")));

  // The check, the append and the wait for the projection block: off the I/O thread, one write
  // at a time.
  run_blocking_([this, p, method, body = std::move(body), respond,
                 source = source_of(request, "api")]() mutable {
    try {
      write_world(p.objects, p.key, method, std::move(body), source, respond);
    } catch (const std::exception& e) {
      respond(error_reply(Status::IoError(std::string("internal error: ") + e.what())));
    }
  });
}

void Router::write_world(bool objects, const std::string& key, const std::string& method,
                         nlohmann::json body, const std::string& source,
                         const Respond& respond) const {
  std::lock_guard<std::mutex> lock(world_mu_);
  auto view = read_world(log_, host_, kWriteWait);
  if (!view.ok()) return respond(error_reply(view.status()));
  const WorldState& w = view->state;
  const Catalogue& catalogue = log_.catalogue();

  // Appends `e`, waits until the projection has it, then answers `status` with `reply` + seq.
  auto commit = [&](Event e, nlohmann::json reply, int status) {
    auto r = log_.append({std::move(e)});
    if (!r.ok()) return respond(error_reply(r.status()));
    const std::int64_t seq = r->seqs.at(0);
    (void)host_->wait_applied(seq, kWriteWait);
    reply["seq"] = seq;
    respond(json_reply(status, reply));
  };

  if (objects) {
    if (method == "DELETE") {
      if (!w.object(key))
        return respond(error_reply(Status::NotFound("no object '" + key + "'", "/path/object_id")));
      auto e = make_event(catalogue, source, kObjectRemoved, ObjectRemoved{key});
      if (!e.ok()) return respond(error_reply(e.status()));
      return commit(std::move(*e), {{"removed", key}}, 200);
    }
    if (method == "PUT" && !w.object(key))
      return respond(error_reply(Status::NotFound(
          "no object '" + key + "' (POST /api/v1/objects registers one)", "/path/object_id")));
    auto e = make_event(catalogue, source, kObjectRegistered, body);
    if (!e.ok()) return respond(error_reply(e.status()));
    WorldObject o = e->payload.get<WorldObject>();
    if (Status s = check_addressable("an object id", o.id, "/object_id"); !s.ok())
      return respond(error_reply(s));
    const WorldObject* existing = w.object(o.id);
    if (method == "POST") {
      if (existing)
        return respond(conflict("an object with id '" + o.id + "' exists (PUT /api/v1/objects/" +
                                    o.id + " replaces it)",
                                "/object_id"));
      return commit(std::move(*e), {{"object", o}, {"event", kObjectRegistered}}, 201);
    }
    // PUT: a new position or place alone is a move; no change at all appends nothing.
    if (same_except_where(o, *existing)) {
      const bool place_changed = o.place != existing->place;
      if (!place_changed && same_point(o.position, existing->position))
        return respond(json_reply(200, {{"seq", nullptr}, {"event", nullptr}, {"object", o}}));
      ObjectMoved m{o.id, o.position, std::nullopt};
      if (place_changed) m.place = o.place;
      auto moved = make_event(catalogue, source, kObjectMoved, m);
      if (!moved.ok()) return respond(error_reply(moved.status()));
      return commit(std::move(*moved), {{"object", o}, {"event", kObjectMoved}}, 200);
    }
    return commit(std::move(*e), {{"object", o}, {"event", kObjectRegistered}}, 200);
  }

  if (method == "DELETE") {
    if (!w.place(key))
      return respond(error_reply(Status::NotFound("no place '" + key + "'", "/path/name")));
    auto e = make_event(catalogue, source, kPlaceRemoved, PlaceRemoved{key});
    if (!e.ok()) return respond(error_reply(e.status()));
    return commit(std::move(*e), {{"removed", key}}, 200);
  }
  if (method == "PUT" && !w.place(key))
    return respond(error_reply(Status::NotFound(
        "no place '" + key + "' (POST /api/v1/places defines one)", "/path/name")));
  auto e = make_event(catalogue, source, kPlaceDefined, body);
  if (!e.ok()) return respond(error_reply(e.status()));
  WorldPlace pl = e->payload.get<WorldPlace>();
  if (Status s = check_addressable("a place name", pl.name, "/name"); !s.ok())
    return respond(error_reply(s));
  const WorldPlace* existing = w.place(pl.name);
  if (method == "POST" && existing)
    return respond(conflict(
        "a place named '" + pl.name + "' exists (PUT /api/v1/places/" + pl.name + " replaces it)",
        "/name"));
  if (method == "PUT" && pl.x == existing->x && pl.y == existing->y &&
      pl.yaw_deg == existing->yaw_deg)
    return respond(json_reply(200, {{"seq", nullptr}, {"event", nullptr}, {"place", pl}}));
  commit(std::move(*e), {{"place", pl}, {"event", kPlaceDefined}}, method == "POST" ? 201 : 200);
}

}  // namespace hri::api
