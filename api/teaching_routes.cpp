// The teaching routes (api/teaching.h): a person's own hand postures and motion gestures.
#include <memory>

#include "api/routes.h"
#include "api/teaching.h"
#include "storage/events/hands_events.h"
#include "storage/events/speech_events.h"

namespace hri::api {
namespace {

constexpr std::string_view kUsers = "/api/v1/users/";

// User ids and names are path segments and log fields: printable, no slash, bounded.
Status check_token(std::string_view what, std::string_view v, size_t max, std::string_view field) {
  if (v.empty())
    return Status::InvalidArgument(std::string(what) + " is empty", std::string(field));
  if (v.size() > max)
    return Status::InvalidArgument(
        std::string(what) + " is longer than " + std::to_string(max) + " characters",
        std::string(field));
  for (unsigned char c : v)
    if (c < 0x20 || c == 0x7f || c == '/')
      return Status::InvalidArgument(std::string(what) + " may not hold control characters or '/'",
                                     std::string(field));
  return Status::Ok();
}

struct UserPath {
  std::string user;
  std::string facet;  // postures | gestures
  std::string name;   // DELETE's item; empty otherwise
};

Result<UserPath> parse_user_path(std::string_view path) {
  std::string_view rest = path.substr(kUsers.size());
  UserPath p;
  auto next = [&rest]() {
    const size_t slash = rest.find('/');
    std::string seg(rest.substr(0, slash));
    rest = slash == rest.npos ? std::string_view() : rest.substr(slash + 1);
    return seg;
  };
  p.user = next();
  p.facet = next();
  p.name = next();
  if (!rest.empty() || (p.facet != "postures" && p.facet != "gestures"))
    return Status::NotFound("no route for " + std::string(path) +
                            " (a person's teaching routes are /api/v1/users/{id}/postures and "
                            "/api/v1/users/{id}/gestures)");
  if (Status s = check_token("the user id", p.user, 64, "/path/user"); !s.ok()) return s;
  return p;
}

const std::string* query_value(const Target& t, std::string_view name) {
  for (const auto& [k, v] : t.query)
    if (k == name) return &v;
  return nullptr;
}

}  // namespace

void Router::users(Request request, const Target& t, Respond respond) const {
  auto parsed = parse_user_path(t.path);
  if (!parsed.ok()) return respond(error_reply(parsed.status()));
  const UserPath p = std::move(parsed).value();
  const bool postures = p.facet == "postures";
  const char* type = postures ? kProfilePostures : kProfileGestures;

  // The person's current sets, from the projection (it trails the log by the reducer's lag).
  auto current = [this](const std::string& user) -> Result<nlohmann::json> {
    if (!host_) return Status::Unavailable("the hand_profiles projection is not running");
    auto snap = host_->snapshot("hand_profiles");
    if (!snap.ok()) return snap.status();
    const auto& users = (*snap)["state"]["users"];
    if (users.contains(user)) return users[user];
    return nlohmann::json{{"postures", nlohmann::json::array()},
                          {"gestures", nlohmann::json::array()}};
  };
  auto append = [this](Event e, nlohmann::json reply, int status, Respond respond) {
    if (Status s = log_.catalogue().validate(e); !s.ok()) return respond(error_reply(s));
    Status s = log_.append_async(
        {std::move(e)}, [respond, reply = std::move(reply), status](Result<AppendResult> r) {
          if (!r.ok()) return respond(error_reply(r.status()));
          nlohmann::json body = reply;
          body["seq"] = r->seqs.at(0);
          respond(json_reply(status, body));
        });
    if (!s.ok()) respond(error_reply(s));
  };
  auto event = [user = p.user, type, source = source_of(request, "api")](nlohmann::json payload) {
    Event e;
    e.type = type;
    e.source = source;
    e.session = "teaching";
    e.user_id = user;
    e.occurred_at = now_micros();
    e.payload = std::move(payload);
    return e;
  };

  if (request.method == "GET") {
    if (!p.name.empty()) return respond(method_not_allowed(request, t.path, "DELETE"));
    auto cur = current(p.user);
    if (!cur.ok()) return respond(error_reply(cur.status()));
    return respond(json_reply(200, {{"user_id", p.user}, {p.facet, (*cur)[p.facet]}}));
  }
  if (request.method == "DELETE") {
    if (p.name.empty()) return respond(method_not_allowed(request, t.path, "GET, POST"));
    const std::string* variant = postures ? query_value(t, "variant") : nullptr;
    auto cur = current(p.user);
    if (!cur.ok()) return respond(error_reply(cur.status()));
    bool found = false;
    for (const auto& item : (*cur)[p.facet])
      found = found || (item["name"] == p.name && (!variant || item["variant"] == *variant));
    if (!found)
      return respond(error_reply(
          Status::NotFound(p.user + " has no " + (postures ? "posture" : "gesture") + " named '" +
                           p.name + "'" + (variant ? " with variant '" + *variant + "'" : ""))));
    nlohmann::json payload = {{"op", "remove"}, {"name", p.name}};
    if (variant) payload["variant"] = *variant;
    return append(event(payload), {{"removed", p.name}}, 200, std::move(respond));
  }
  if (request.method != "POST" || !p.name.empty())
    return respond(method_not_allowed(request, t.path, p.name.empty() ? "GET, POST" : "DELETE"));

  auto parsed_body = parse_object_body(request);
  if (!parsed_body.ok()) return respond(error_reply(parsed_body.status()));
  nlohmann::json body = std::move(*parsed_body);
  if (!body.contains("name") || !body["name"].is_string())
    return respond(error_reply(Status::InvalidArgument("name must be a string", "/name")));
  const std::string name = body["name"].get<std::string>();
  if (Status s = check_token("name", name, 64, "/name"); !s.ok()) return respond(error_reply(s));
  std::string variant;
  if (postures && body.contains("variant")) {
    if (!body["variant"].is_string())
      return respond(error_reply(Status::InvalidArgument("variant must be a string", "/variant")));
    variant = body["variant"].get<std::string>();
    if (variant.size() > 16)
      return respond(
          error_reply(Status::InvalidArgument("variant is longer than 16 characters", "/variant")));
  }
  if (!options_.teacher)
    return respond(error_reply(Status::Unavailable(
        "teaching needs the perception pipeline, and this server runs without one")));
  // Making a template or definition may read frames or wait for the camera: off the I/O thread.
  run_blocking_([this, p, body = std::move(body), name, variant, postures, event, append,
                 respond = std::move(respond)]() mutable {
    // A live demonstration: the robot asks the person for it as the capture starts (a failed
    // append of this sentence does not stop the teaching).
    auto ask = [&] {
      Event say;
      say.type = kRobotSay;
      say.source = "teaching";
      say.session = "teaching";
      say.user_id = p.user;
      say.occurred_at = now_micros();
      say.payload = RobotSay{postures ? "Please show me your " + name + " posture now, and hold it."
                                      : "Please show me your " + name + " gesture now.",
                             "status", "", 0};
      (void)log_.append({std::move(say)});
    };
    auto taught = postures ? options_.teacher->posture(p.user, body, ask)
                           : options_.teacher->gesture(p.user, body, ask);
    if (!taught.ok()) return respond(error_reply(taught.status()));
    nlohmann::json payload;
    if (postures) {
      ProfilePostures pp;
      pp.name = name;
      pp.variant = variant;
      pp.template_ = taught->body;
      pp.taught_from = taught->taught_from;
      payload = pp;
    } else {
      ProfileGestures pg;
      pg.name = name;
      pg.definition = taught->body;
      pg.taught_from = taught->taught_from;
      pg.demonstrations = taught->demonstrations;
      payload = pg;
    }
    nlohmann::json reply = {{"user_id", p.user},
                            {"name", name},
                            {"taught_from", taught->taught_from},
                            {"demonstrations", taught->demonstrations}};
    if (postures) reply["variant"] = variant;
    append(event(std::move(payload)), std::move(reply), 201, std::move(respond));
  });
}

}  // namespace hri::api
