// The API's request handling without the transport. api_server.cpp speaks HTTP and WebSocket
// with Beast and hands every request here as plain strings; a Reply comes back through a
// callback, so routes that wait on the storage writer (POST /events) never block an I/O thread.
// Internal to api/: nothing outside this folder includes it.
//
// Thread-safety: a Router is immutable after construction (but for world_mu_, which serialises
// the world routes' writes); handle() and stream_options() may run
// on any number of I/O threads at once. The EventLog and ReducerHost must outlive it.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "api/api_server.h"
#include "api/auth.h"
#include "storage/event_log.h"
#include "storage/events/status.h"
#include "storage/reducer_host.h"

namespace hri::api {

struct Request {
  std::string method;         // "GET", "POST", … as sent
  std::string target;         // origin-form request target: path and optional "?query"
  std::string body;           // the whole body (its size is already within ApiOptions::body_limit)
  std::string peer;           // "address:port" of the client; names the quarantine source
  std::string authorization;  // the Authorization header ("" when absent)
  // Set by Router::check_access when a token authenticated (never when access control is off).
  std::optional<Principal> principal;
};

// What a route writes in the `source` of the events it appends: the principal
// (Principal::source()) when there is one, else `fallback`.
std::string source_of(const Request& request, std::string_view fallback);

struct Reply {
  int status = 200;
  std::string content_type = "application/json";
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;  // extra fields (Allow, Retry-After)
};

// Delivers the one Reply of a request. May be called on the calling I/O thread, the storage
// writer thread or the blocking-work thread; the transport posts it back to the session's strand.
using Respond = std::function<void(Reply)>;
// Runs `work` on a thread that may block (quarantine writes); never on an I/O thread.
using RunBlocking = std::function<void(std::function<void()> work)>;

// A request target split and percent-decoded ("+" is a space in the query only).
struct Target {
  std::string path;
  std::vector<std::pair<std::string, std::string>> query;  // in order; names may repeat
};
// InvalidArgument for a malformed target (not starting with "/", bad %-escape).
Result<Target> parse_target(std::string_view target);

// What a WebSocket stream sends: a log subscription, and the modes of the events it passes
// (empty: every mode). WS /api/v1/stream passes every mode; WS /api/v1/commands/stream only the
// command types and the asked modes (live by default: DESIGN "Every session has a mode").
struct StreamSpec {
  EventLog::SubscribeOptions subscribe;
  std::vector<Mode> modes;
  // Passes command.cancelled only when a reducer wrote it (the server cancelled the command;
  // the navigation stack's own reports come with ?reports=1 only).
  bool server_cancels_only = false;
  // The command stream's safety (api/README.md "Heartbeat and stop acknowledgement"): the
  // idle bound of the WebSocket (the server pings at half of it; 0: Beast's default), what to do
  // when the client missed it (null: nothing), and how often a command.stop sent and not yet
  // acknowledged (stop_pending) is sent again (0: never).
  std::chrono::milliseconds heartbeat{0};
  std::function<void(const std::string& why)> on_lost;
  std::chrono::milliseconds stop_resend{0};
  std::function<bool(const std::string& stop_id)> stop_pending;
  // Applied to each event's JSON before it is sent (hides personal fields from auditors); unset:
  // none.
  std::function<void(nlohmann::json&)> redact;
  bool passes(const Event& e) const;
};

// Serialises the navigation stack's lifecycle reports (command_routes.cpp): check against the
// "commands" projection, then append, one report at a time on its own thread.
class CommandDesk;
std::shared_ptr<CommandDesk> make_command_desk(EventLog& log, ReducerHost* host);
inline constexpr std::string_view kCommandStreamPath = "/api/v1/commands/stream";

// The HTTP status for a failed Status (InvalidArgument 400, NotFound 404, PermissionDenied 403,
// TooLarge 413, Busy and Unavailable 503, IoError and Corruption 500, NotSupported 400).
int http_status(const Status& s);
// {"error":{"code":<code_name>,"message":…,"field":…}} ("field" only when the Status names one);
// Busy adds Retry-After: 1. `status` overrides http_status(s) when non-zero (405).
Reply error_reply(const Status& s, int status = 0);
Reply json_reply(int status, const nlohmann::json& body);
// 405 naming the allowed methods, with an Allow header.
Reply method_not_allowed(const Request& r, std::string_view path, std::string_view allowed);
bool starts_with(std::string_view s, std::string_view prefix);
// The request body parsed as a JSON object; InvalidArgument naming the byte for malformed JSON,
// or saying the body must be an object.
Result<nlohmann::json> parse_object_body(const Request& request);
// InvalidArgument naming "/query/<name>": "query parameter '<name>' <what>".
Status bad_param(std::string_view name, std::string_view what);
// A query parameter's integer, at least `min` (bad_param otherwise).
Result<std::int64_t> parse_int(std::string_view name, std::string_view v, std::int64_t min);
// JSON text that never throws: invalid UTF-8 in strings is replaced by U+FFFD.
std::string dump_json(const nlohmann::json& j);

class Router {
 public:
  Router(const ApiOptions& options, EventLog& log, ReducerHost* host, RunBlocking run_blocking);

  // The one access check (api/auth.h, README "Access"), before any dispatch: for the request's
  // method and path, the token of its Authorization header (or, on the WebSocket streams, of
  // ?token=) must name a role the permission table allows. nullopt: allowed, and
  // request.principal set when a token was checked; otherwise the refusal to send (401 no or
  // bad token, 403 a role without the right, 429 too many failed attempts). Failures are
  // counted per client address and logged on stderr. Always allowed when access control is off
  // (ApiOptions::tokens unset).
  std::optional<Reply> check_access(Request& request, const Target& target) const;
  // Hides personal fields ({"$hidden": true}) of every event found in `j` when `request` comes
  // from an auditor and the configuration does not let auditors see them.
  bool hides_personal(const Request& request) const;
  void hide_personal(nlohmann::json& j) const;

  // Answers one plain HTTP request (not a WebSocket upgrade). `respond` is called exactly once,
  // before handle() returns or later from another thread. Never throws.
  void handle(Request request, Respond respond) const;

  // True for the WebSocket streams' paths (/api/v1/stream, /api/v1/commands/stream).
  static bool is_stream_path(std::string_view path);
  // The subscription a WS upgrade on /api/v1/stream asks for (?after=&type=&user=), with
  // fail_when_behind set. InvalidArgument naming "/query/<name>" for a bad parameter.
  Result<EventLog::SubscribeOptions> stream_options(std::string_view target) const;
  // The job id of a WS /api/v1/replays/{id}/stream path, or "" for any other path.
  static std::string replay_stream_id(std::string_view path);
  // The replay service handed in through ApiOptions (may be null).
  const std::shared_ptr<ReplayService>& replay_service() const { return options_.replay; }
  // The stream a WS upgrade on either stream path asks for: stream_options() for /api/v1/stream;
  // for /api/v1/commands/stream (?after=&mode=&reports=, command_routes.cpp) the command types
  // and the asked modes.
  Result<StreamSpec> stream_spec(std::string_view target) const;

 private:
  void post_events(Request request, Respond respond) const;
  Reply list_events(const Target& t) const;
  Reply get_event(std::string_view seq_text) const;
  Reply projection(std::string_view name) const;
  Reply static_file(const Target& t) const;
  // The people routes (user_routes.cpp, api/people.h): /api/v1/users, /api/v1/users/{id},
  // /api/v1/users/{id}/faces[/{face_id}].
  static bool is_people_path(std::string_view path);
  void people(Request request, const Target& t, Respond respond) const;
  void people_now(Request request, const Target& t, Respond respond) const;  // under people_mu_
  // PermissionDenied (naming the event) for a profile.face or profile.person of someone not
  // enrolled, or whose consent does not keep what the event holds (face templates, images);
  // enrolments earlier in the same batch count. Ok without the people projection.
  Status check_consent(const std::vector<Event>& batch) const;
  // /api/v1/users/{id}/postures and /gestures (teaching_routes.cpp).
  void users(Request request, const Target& t, Respond respond) const;
  // The speech routes (speech_routes.cpp): /api/v1/audio, /api/v1/utterances/{seq}.wav and
  // /api/v1/users/{id}/word_map/...
  static bool is_speech_path(std::string_view path);
  void speech(Request request, const Target& t, Respond respond) const;
  void utterance_wav(const Request& request, const Target& t, Respond respond) const;
  void post_audio(Request request, const Target& t, Respond respond) const;
  void word_map_training(Request request, const Target& t, Respond respond) const;
  // The replay routes (replay_routes.cpp): /api/v1/replays and /api/v1/replays/{id}.
  static bool is_replay_path(std::string_view path);
  void replays(Request request, const Target& t, Respond respond) const;

  // The command routes (command_routes.cpp): /api/v1/commands..., /api/v1/decisions/{seq}.
  static bool is_command_path(std::string_view path);
  void commands(Request request, const Target& t, Respond respond) const;
  Reply list_commands(const Target& t) const;
  Reply get_command(std::string_view id) const;
  void post_report(Request request, std::string id, std::string kind, Respond respond) const;
  // `hide`: the caller is an auditor kept from personal fields (hides_personal): the event,
  // its causes and the explanation show them as hidden (the explanation is written from what
  // the caller may see, so the words heard never reach it through its lines).
  Reply decision(std::string_view seq_text, bool hide) const;
  // POST /api/v1/commands/stop and /cancel: an operator.request with that action.
  void post_operator(Request request, std::string action, Respond respond) const;
  Result<StreamSpec> command_stream_spec(const Target& t) const;
  // The world routes (world_routes.cpp): /api/v1/objects[/{id}] and /api/v1/places[/{name}].
  static bool is_world_path(std::string_view path);
  void world(Request request, const Target& t, Respond respond) const;
  // A POST/PUT/DELETE of the world routes on the blocking-work thread, under world_mu_.
  // `source`: the writer (source_of the request).
  void write_world(bool objects, const std::string& key, const std::string& method,
                   nlohmann::json body, const std::string& source, const Respond& respond) const;
  // GET /api/v1/emotions (emotion_routes.cpp): the "emotion" projection's history and alerts.
  Reply emotions(const Request& request, const Target& t) const;
  // GET, POST /api/v1/tokens and DELETE /api/v1/tokens/{id} (admin); GET /api/v1/tokens/self
  // (every token: its id, name, role and route_permissions()).
  Reply tokens(const Request& request, const Target& t) const;
  // Stores the rejected body in quarantine on the blocking thread, then replies with `status`.
  void reject(const Request& request, const Status& status, Respond respond) const;

  ApiOptions options_;
  EventLog& log_;
  ReducerHost* host_;  // may be null: no projections
  RunBlocking run_blocking_;
  std::shared_ptr<FailureLimiter> limiter_ = std::make_shared<FailureLimiter>();
  std::shared_ptr<CommandDesk> desk_;  // the reports' thread; shared by copies of the Router
  // Serialises the world routes' check-then-append (the only mutable state of a Router).
  mutable std::mutex world_mu_;
  // Serialises the people routes' check-then-append.
  mutable std::mutex people_mu_;
};

}  // namespace hri::api
