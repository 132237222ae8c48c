// The replay routes (api/replay.h; request and reply forms in api/README.md "Replays"):
//
//   POST /api/v1/replays                {"from":SEQ,"to":SEQ} or ?upload=1 with an export file
//   GET  /api/v1/replays                the jobs kept
//   GET  /api/v1/replays/{id}           one job with its result
//   WS   /api/v1/replays/{id}/stream    its progress (the upgrade is handled in api_server.cpp)
#include <cstring>

#include "api/replay.h"
#include "api/routes.h"

namespace hri::api {
namespace {

constexpr std::string_view kReplays = "/api/v1/replays";
constexpr std::string_view kStreamSuffix = "/stream";

Status no_service() {
  return Status::Unavailable("replay is not available: this server runs without a replay service");
}

Result<std::int64_t> seq_field(const nlohmann::json& body, const char* name) {
  const auto it = body.find(name);
  if (it == body.end() || it->is_null()) return std::int64_t{0};
  auto v = json_int(*it);
  if (!v || *v < 1)
    return Status::InvalidArgument(std::string(name) + " must be a seq >= 1",
                                   std::string("/") + name);
  return *v;
}

}  // namespace

bool Router::is_replay_path(std::string_view path) {
  return path == kReplays || starts_with(path, std::string(kReplays) + "/");
}

std::string Router::replay_stream_id(std::string_view path) {
  const std::string prefix = std::string(kReplays) + "/";
  if (!starts_with(path, prefix) || path.size() <= prefix.size() + kStreamSuffix.size()) return {};
  if (path.substr(path.size() - kStreamSuffix.size()) != kStreamSuffix) return {};
  std::string_view id =
      path.substr(prefix.size(), path.size() - prefix.size() - kStreamSuffix.size());
  if (id.empty() || id.find('/') != std::string_view::npos) return {};
  return std::string(id);
}

void Router::replays(Request request, const Target& t, Respond respond) const {
  const std::string& path = t.path;
  if (path == kReplays) {
    if (request.method == "GET") {
      if (!options_.replay) return respond(error_reply(no_service()));
      return respond(json_reply(200, options_.replay->jobs()));
    }
    if (request.method != "POST") return respond(method_not_allowed(request, path, "GET, POST"));
    ReplayJobRequest jr;
    bool upload = false;
    for (const auto& [name, value] : t.query) {
      if (name != "upload")
        return respond(error_reply(Status::InvalidArgument(
            "query parameter '" + name + "' is unknown (known: upload)", "/query/" + name)));
      if (value != "1" && value != "true" && value != "0" && value != "false")
        return respond(error_reply(Status::InvalidArgument(
            "query parameter 'upload' must be 1 or 0, got '" + value + "'", "/query/upload")));
      upload = value == "1" || value == "true";
    }
    if (upload) {
      if (request.body.empty())
        return respond(error_reply(Status::InvalidArgument(
            "?upload=1 needs the bytes of an `hri export` file as the request body")));
      jr.upload = std::move(request.body);
    } else if (!request.body.empty()) {
      auto body = parse_object_body(request);
      if (!body.ok()) return respond(error_reply(body.status()));
      for (auto it = body->begin(); it != body->end(); ++it)
        if (it.key() != "from" && it.key() != "to")
          return respond(error_reply(
              Status::InvalidArgument("unknown field '" + it.key() + "' (known: from, to)",
                                      "/" + json_pointer_token(it.key()))));
      auto from = seq_field(*body, "from");
      if (!from.ok()) return respond(error_reply(from.status()));
      auto to = seq_field(*body, "to");
      if (!to.ok()) return respond(error_reply(to.status()));
      if (*from > 0 && *to > 0 && *from > *to)
        return respond(error_reply(Status::InvalidArgument(
            "from (" + std::to_string(*from) + ") is after to (" + std::to_string(*to) + ")",
            "/from")));
      jr.from = *from;
      jr.to = *to;
    }
    if (!options_.replay) return respond(error_reply(no_service()));
    auto started = options_.replay->start(std::move(jr));
    if (!started.ok()) return respond(error_reply(started.status()));
    Reply r = json_reply(202, *started);
    r.headers.emplace_back("Location",
                           std::string(kReplays) + "/" + started->value("id", std::string()));
    return respond(std::move(r));
  }
  if (!replay_stream_id(path).empty()) {
    if (request.method != "GET") return respond(method_not_allowed(request, path, "GET"));
    return respond(error_reply(
        Status::InvalidArgument(path + " is a WebSocket endpoint: send an Upgrade request")));
  }
  const std::string id(std::string_view(path).substr(kReplays.size() + 1));
  if (id.empty() || id.find('/') != std::string::npos)
    return respond(error_reply(
        Status::NotFound("no route for " + path + " (a replay job is /api/v1/replays/{id})")));
  if (request.method != "GET") return respond(method_not_allowed(request, path, "GET"));
  if (!options_.replay) return respond(error_reply(no_service()));
  auto job = options_.replay->job(id);
  if (!job.ok()) return respond(error_reply(job.status()));
  return respond(json_reply(200, *job));
}

}  // namespace hri::api
