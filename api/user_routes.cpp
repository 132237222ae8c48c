// The people routes (api/people.h): enrolment with consent, profiles, faces, erasure.
#include <algorithm>
#include <cctype>
#include <chrono>
#include <map>
#include <memory>
#include <optional>
#include <set>

#include "api/erasure.h"
#include "api/people.h"
#include "api/routes.h"
#include "fusion/people.h"
#include "storage/crypto.h"
#include "storage/events/people_events.h"

namespace hri::api {
namespace {

using json = nlohmann::json;
constexpr std::string_view kUsersRoot = "/api/v1/users";
constexpr std::chrono::milliseconds kPeopleWait{5000};  // for the projection to catch up

struct PeoplePath {
  std::string user;     // "" for the collection
  std::string facet;    // "" | "faces"
  std::string face_id;  // DELETE .../faces/{face_id}
};

// /api/v1/users, /api/v1/users/{id}, /api/v1/users/{id}/faces[/{face_id}]; nullopt for the other
// /api/v1/users/{id}/... routes (teaching, word maps).
std::optional<PeoplePath> people_path(std::string_view path) {
  if (path == kUsersRoot) return PeoplePath{};
  if (!starts_with(path, "/api/v1/users/")) return std::nullopt;
  std::string_view rest = path.substr(kUsersRoot.size() + 1);
  std::vector<std::string> segs;
  while (true) {
    const size_t slash = rest.find('/');
    segs.emplace_back(rest.substr(0, slash));
    if (slash == rest.npos) break;
    rest = rest.substr(slash + 1);
  }
  if (segs.size() == 1) return PeoplePath{segs[0], "", ""};
  if (segs[1] != "faces" || segs.size() > 3) return std::nullopt;
  return PeoplePath{segs[0], "faces", segs.size() == 3 ? segs[2] : ""};
}

// Names and ids: printable, no '/', bounded, not blank.
Status check_text(std::string_view what, const json& v, size_t max, const std::string& field) {
  if (!v.is_string())
    return Status::InvalidArgument(std::string(what) + " must be a string", field);
  const std::string s = v.get<std::string>();
  if (std::all_of(s.begin(), s.end(), [](unsigned char c) { return std::isspace(c); }))
    return Status::InvalidArgument(std::string(what) + " is empty", field);
  if (s.size() > max)
    return Status::InvalidArgument(
        std::string(what) + " is longer than " + std::to_string(max) + " characters", field);
  for (unsigned char c : s)
    if (c < 0x20 || c == 0x7f || c == '/')
      return Status::InvalidArgument(std::string(what) + " may not hold control characters or '/'",
                                     field);
  return Status::Ok();
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// What the people projection says, read under the host's lock.
struct PeopleView {
  json user;  // null: not enrolled
  bool erased = false;
  std::string name_owner;  // with a name lookup: who has that name
  std::set<std::string> keeps;
  std::vector<std::string> face_ids;
};

}  // namespace

bool Router::is_people_path(std::string_view path) { return people_path(path).has_value(); }

Status Router::check_consent(const std::vector<Event>& batch) const {
  if (!host_) return Status::Ok();
  bool needed = false;
  for (const Event& e : batch)
    needed = needed || e.type == kProfileFace || e.type == kProfilePerson;
  if (!needed) return Status::Ok();
  auto check = [&]() -> Status {
    std::map<std::string, std::set<std::string>> keeps;  // user → what their consent keeps
    Status s = host_->inspect("people", [&](const Reducer& r) {
      for (const auto& [id, p] : static_cast<const People&>(r).users())
        keeps[id] = std::set<std::string>(p.consent.keeps.begin(), p.consent.keeps.end());
    });
    if (!s.ok()) return Status::Ok();  // no projection to ask: nothing to check against
    for (size_t i = 0; i < batch.size(); ++i) {
      const Event& e = batch[i];
      const std::string user = e.user_id.value_or("");
      const std::string where = batch.size() > 1 ? "/" + std::to_string(i) : "";
      if (e.type == kUserEnrolled && e.payload.contains("consent")) {
        const json& k = e.payload["consent"].value("keeps", json::array());
        keeps[user] = std::set<std::string>(k.begin(), k.end());
        continue;
      }
      if (e.type != kProfileFace && e.type != kProfilePerson) continue;
      auto it = keeps.find(user);
      if (it == keeps.end())
        return Status::PermissionDenied(
            "a " + e.type + " for " + (user.empty() ? "nobody" : user) +
                ", who is not enrolled: nothing personal is kept without consent "
                "(POST /api/v1/users records it)",
            where + "/user_id");
      if (e.type == kProfileFace && e.payload.contains("template") &&
          !it->second.count("face_templates"))
        return Status::PermissionDenied(user + "'s consent does not keep face templates",
                                        where + "/payload/template");
      if (e.type == kProfileFace && e.payload.contains("image") && !it->second.count("face_images"))
        return Status::PermissionDenied(user + "'s consent does not keep face images",
                                        where + "/payload/image");
    }
    return Status::Ok();
  };
  Status s = check();
  // Refused, but an enrolment just posted may not be folded yet: wait for the projection (this
  // I/O thread blocks only on a refusal, at most a second) and ask once more.
  if (!s.ok() && host_->applied_seq() < log_.last_seq() &&
      host_->wait_applied(log_.last_seq(), std::chrono::milliseconds(1000)))
    s = check();
  return s;
}

void Router::people(Request request, const Target& t, Respond respond) const {
  if (request.method == "GET") return people_now(std::move(request), t, std::move(respond));
  // Writes check the projection, append and wait until the projection has them, one at a time,
  // off the I/O thread: two enrolments of one name cannot both pass the check.
  run_blocking_([this, request = std::move(request), t, respond = std::move(respond)]() mutable {
    std::lock_guard<std::mutex> lock(people_mu_);
    if (host_) (void)host_->wait_applied(log_.last_seq(), kPeopleWait);
    try {
      people_now(std::move(request), t, respond);
    } catch (const std::exception& e) {
      respond(error_reply(Status::IoError(std::string("internal error: ") + e.what())));
    }
  });
}

void Router::people_now(Request request, const Target& t, Respond respond) const {
  const PeoplePath p = *people_path(t.path);
  if (!host_)
    return respond(error_reply(Status::Unavailable("the people projection is not running")));
  if (!p.user.empty()) {
    if (Status s = check_text("the user id", p.user, 64, "/path/user"); !s.ok())
      return respond(error_reply(s));
  }
  auto view = [this](const std::string& user, const std::string& name) -> Result<PeopleView> {
    PeopleView v;
    Status s = host_->inspect("people", [&](const Reducer& r) {
      const auto& people = static_cast<const People&>(r);
      v.erased = people.erased(user);
      if (const Person* person = people.find(user)) {
        v.user = people.user_json(user);
        for (const auto& k : person->consent.keeps) v.keeps.insert(k);
        for (const auto& [id, f] : person->faces) v.face_ids.push_back(id);
      }
      if (const Person* same = people.find_by_name(name)) v.name_owner = same->user_id;
    });
    if (!s.ok()) return s;
    return v;
  };
  // Appends, waits until the projection has the events, then answers `status` with reply + seqs.
  auto append = [this](std::vector<Event> events, json reply, int status, Respond respond) {
    for (const Event& e : events)
      if (Status s = log_.catalogue().validate(e); !s.ok()) return respond(error_reply(s));
    auto r = log_.append(std::move(events));
    if (!r.ok()) return respond(error_reply(r.status()));
    (void)host_->wait_applied(r->seqs.back(), kPeopleWait);
    reply["seqs"] = r->seqs;
    reply["seq"] = r->seqs.back();
    respond(json_reply(status, reply));
  };
  // Who writes: the token's principal (source_of), else the API.
  const std::string writer = source_of(request, "api:" + request.peer);
  auto event = [writer](const char* type, const std::string& user, json payload) {
    Event e;
    e.type = type;
    e.source = writer;
    e.session = "people";
    e.user_id = user;
    e.occurred_at = now_micros();
    e.payload = std::move(payload);
    return e;
  };

  // ---- /api/v1/users ----
  if (p.user.empty()) {
    if (request.method == "GET") {
      json users = json::array(), present = json::object(), erased = json::array();
      Status s = host_->inspect("people", [&](const Reducer& r) {
        const auto& people = static_cast<const People&>(r);
        for (const auto& [id, person] : people.users()) {
          json in_view = json::array();
          for (const auto& [pid, pr] : people.present())
            if (pr.user_id == id) in_view.push_back(pid);
          users.push_back({{"user_id", id},
                           {"name", person.name},
                           {"height_m", person.height_m},
                           {"faces", person.faces.size()},
                           {"enrolled_at", person.enrolled_at},
                           {"last_seen", person.last_seen},
                           {"present_as", in_view}});
        }
        for (const auto& [pid, pr] : people.present())
          present[pid] = {{"user_id", pr.user_id}, {"status", pr.status},     {"method", pr.method},
                          {"score", pr.score},     {"height_m", pr.height_m}, {"at", pr.at}};
        for (const auto& [id, at] : people.erased_users())
          erased.push_back({{"user_id", id}, {"erased_at", at}});
      });
      if (!s.ok()) return respond(error_reply(s));
      return respond(json_reply(200, {{"users", users}, {"present", present}, {"erased", erased}}));
    }
    if (request.method != "POST") return respond(method_not_allowed(request, t.path, "GET, POST"));
    auto body = parse_object_body(request);
    if (!body.ok()) return respond(error_reply(body.status()));
    const json& b = *body;
    if (!b.contains("name"))
      return respond(error_reply(Status::InvalidArgument("name is required", "/name")));
    if (Status s = check_text("name", b["name"], 100, "/name"); !s.ok())
      return respond(error_reply(s));
    if (!b.contains("consent") || !b["consent"].is_object())
      return respond(error_reply(Status::InvalidArgument(
          "consent is required: {\"given_by\": \"self\"|\"guardian\"|\"caregiver\", \"keeps\": "
          "[\"name\", \"face_templates\", \"face_images\", ...]}; nothing personal is kept without "
          "it",
          "/consent")));
    std::string user = "u-" + new_uuid_v7().substr(24);  // the random tail (the head is time)
    if (b.contains("user_id")) {
      if (Status s = check_text("user_id", b["user_id"], 64, "/user_id"); !s.ok())
        return respond(error_reply(s));
      user = b["user_id"].get<std::string>();
    }
    UserEnrolled en;
    en.user_id = user;
    en.name = b["name"].get<std::string>();
    en.height_m = b.value("height_m", 0.0);
    en.source = "api";
    json consent = b["consent"];
    if (!consent.contains("given_at")) consent["given_at"] = now_micros();
    if (!consent.contains("recorded_by")) consent["recorded_by"] = writer;
    if (!consent.contains("keeps")) consent["keeps"] = json::array({"name", "face_templates"});
    Event e = event(kUserEnrolled, user, json(en));
    e.payload["consent"] = consent;
    if (Status s = log_.catalogue().validate(e); !s.ok()) return respond(error_reply(s));
    auto v = view(user, en.name);
    if (!v.ok()) return respond(error_reply(v.status()));
    if (!v->user.is_null())
      return respond(error_reply(
          Status::InvalidArgument("user " + user + " exists already", "/user_id"), 409));
    if (v->erased)
      return respond(error_reply(
          Status::InvalidArgument("user id " + user + " was erased and is not reused", "/user_id"),
          409));
    if (!v->name_owner.empty())
      return respond(error_reply(
          Status::InvalidArgument("a person named '" + en.name + "' is enrolled already (" +
                                      v->name_owner + "); names must tell people apart",
                                  "/name"),
          409));
    return append({std::move(e)}, {{"user_id", user}}, 201, std::move(respond));
  }

  // ---- /api/v1/users/{id}[/faces[/{face_id}]] ----
  auto v = view(p.user, "");
  if (!v.ok()) return respond(error_reply(v.status()));
  if (v->user.is_null())
    return respond(error_reply(Status::NotFound(v->erased ? "user " + p.user + " was erased"
                                                          : "no user " + p.user + " is enrolled")));

  if (p.facet.empty()) {
    if (request.method == "GET") return respond(json_reply(200, v->user));
    if (request.method == "DELETE") {
      const std::string name = v->user.value("name", "");
      ErasureRequest er;
      er.user_id = p.user;
      if (!name.empty()) er.needles = {name, lower(name)};
      er.requested_by = writer;
      auto r = erase_person(log_, host_, er);
      if (!r.ok()) return respond(error_reply(r.status()));
      return respond(json_reply(200, *r));
    }
    if (request.method != "PUT" && request.method != "PATCH")
      return respond(method_not_allowed(request, t.path, "GET, PUT, PATCH, DELETE"));
    auto body = parse_object_body(request);
    if (!body.ok()) return respond(error_reply(body.status()));
    json payload = {{"op", request.method == "PUT" ? "replace" : "set"}};
    static const std::set<std::string> fields = {"name", "height_m", "fusion_weights", "language",
                                                 "notes"};
    for (const auto& [k, val] : body->items()) {
      if (!fields.count(k))
        return respond(error_reply(Status::InvalidArgument(
            "unknown field " + k +
                " (a profile has name, height_m, fusion_weights, language, "
                "notes; postures, gestures and word maps have routes of their own)",
            "/" + k)));
      payload[k] = val;
    }
    if (request.method == "PUT" && !body->contains("name"))
      return respond(error_reply(
          Status::InvalidArgument("PUT replaces the profile: name is required", "/name")));
    if (payload.contains("name")) {
      if (Status s = check_text("name", payload["name"], 100, "/name"); !s.ok())
        return respond(error_reply(s));
      auto same = view(p.user, payload["name"].get<std::string>());
      if (!same.ok()) return respond(error_reply(same.status()));
      if (!same->name_owner.empty() && same->name_owner != p.user)
        return respond(error_reply(
            Status::InvalidArgument("a person named '" + payload["name"].get<std::string>() +
                                        "' is enrolled already (" + same->name_owner + ")",
                                    "/name"),
            409));
    }
    return append({event(kProfilePerson, p.user, payload)}, {{"user_id", p.user}}, 200,
                  std::move(respond));
  }

  // ---- faces ----
  if (!p.face_id.empty()) {
    if (request.method != "DELETE") return respond(method_not_allowed(request, t.path, "DELETE"));
    if (std::find(v->face_ids.begin(), v->face_ids.end(), p.face_id) == v->face_ids.end())
      return respond(error_reply(Status::NotFound(p.user + " has no face " + p.face_id)));
    return append({event(kProfileFace, p.user, {{"op", "remove"}, {"face_id", p.face_id}})},
                  {{"removed", p.face_id}}, 200, std::move(respond));
  }
  if (request.method == "GET")
    return respond(json_reply(200, {{"user_id", p.user}, {"faces", v->user["faces"]}}));
  if (request.method == "DELETE")
    return append({event(kProfileFace, p.user, {{"op", "clear"}})}, {{"cleared", true}}, 200,
                  std::move(respond));
  if (request.method != "POST")
    return respond(method_not_allowed(request, t.path, "GET, POST, DELETE"));
  if (!v->keeps.count("face_templates"))
    return respond(error_reply(
        Status::PermissionDenied(p.user +
                                 "'s consent does not keep face templates (its \"keeps\" lacks "
                                 "\"face_templates\"), so no face of theirs is stored")));
  auto body = parse_object_body(request);
  if (!body.ok()) return respond(error_reply(body.status()));
  const bool live = body->contains("live");
  if (!live &&
      (!body->contains("images") || !(*body)["images"].is_array() || (*body)["images"].empty()))
    return respond(error_reply(Status::InvalidArgument(
        "give \"images\": [base64 image, ...] or \"live\": {\"count\", \"timeout_s\"}",
        "/images")));
  if (!live && (*body)["images"].size() > 20)
    return respond(
        error_reply(Status::InvalidArgument("at most 20 images in one request", "/images")));
  if (!options_.people)
    return respond(error_reply(Status::Unavailable(
        "face enrolment needs the face recogniser, and this server runs without it")));
  const bool keep_images = v->keeps.count("face_images") > 0;
  const std::string user = p.user;
  const json& b = *body;
  {
    std::vector<EnrolledFace> faces;
    if (live) {
      const json& l = b["live"];
      const int count = l.is_object() ? l.value("count", 5) : 5;
      const double timeout = l.is_object() ? l.value("timeout_s", 10.0) : 10.0;
      if (count < 1 || count > 20)
        return respond(error_reply(Status::InvalidArgument("count must be 1..20", "/live/count")));
      if (!(timeout > 0 && timeout <= 60))
        return respond(error_reply(
            Status::InvalidArgument("timeout_s must be in (0, 60]", "/live/timeout_s")));
      auto got = options_.people->faces_live(user, count, timeout);
      if (!got.ok()) return respond(error_reply(got.status()));
      faces = std::move(*got);
    } else {
      const json& images = b["images"];
      for (size_t i = 0; i < images.size(); ++i) {
        const std::string field = "/images/" + std::to_string(i);
        if (!images[i].is_string())
          return respond(error_reply(Status::InvalidArgument("must be a base64 string", field)));
        auto bytes = crypto::from_base64(images[i].get<std::string>());
        if (!bytes.ok())
          return respond(error_reply(Status::InvalidArgument("is not base64", field)));
        auto f = options_.people->face_from_image(*bytes);
        if (!f.ok())
          return respond(error_reply(f.status().with_context("image " + std::to_string(i), field)));
        faces.push_back(std::move(*f));
      }
    }
    std::vector<Event> events;
    json ids = json::array();
    const std::string batch = new_uuid_v7().substr(24);  // random: face ids never repeat
    for (size_t i = 0; i < faces.size(); ++i) {
      const std::string face_id = "f-" + batch + "-" + std::to_string(i);
      json payload = {{"op", "add"},
                      {"face_id", face_id},
                      {"template", faces[i].template_text},
                      {"template_version", faces[i].template_version},
                      {"source", live ? "live" : "upload"},
                      {"quality", faces[i].quality}};
      if (keep_images && !faces[i].image_png.empty())
        payload["image"] = crypto::to_base64(faces[i].image_png);
      events.push_back(event(kProfileFace, user, std::move(payload)));
      ids.push_back(face_id);
    }
    append(std::move(events), {{"user_id", user}, {"faces", ids}, {"images_kept", keep_images}},
           201, std::move(respond));
  }
}

}  // namespace hri::api
