// Request handling of the API (no Beast here: see routes.h).
#include "api/routes.h"

#include <algorithm>
#include <atomic>
#include <cctype>
#include <charconv>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <memory>
#include <optional>
#include <sstream>

#include "storage/events/catalogue.h"

namespace hri::api {
namespace {

constexpr std::string_view kStreamPath = "/api/v1/stream";
constexpr size_t kDefaultPageLimit = 100;

int hex_value(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

Result<std::string> percent_decode(std::string_view s, bool plus_is_space) {
  std::string out;
  out.reserve(s.size());
  for (size_t i = 0; i < s.size(); ++i) {
    char c = s[i];
    if (c == '%') {
      const int hi = i + 2 < s.size() ? hex_value(s[i + 1]) : -1;
      const int lo = i + 2 < s.size() ? hex_value(s[i + 2]) : -1;
      if (hi < 0 || lo < 0)
        return Status::InvalidArgument("malformed %-escape in the request target");
      out.push_back(static_cast<char>(hi << 4 | lo));
      i += 2;
    } else if (c == '+' && plus_is_space) {
      out.push_back(' ');
    } else {
      out.push_back(c);
    }
  }
  return out;
}

}  // namespace

Status bad_param(std::string_view name, std::string_view what) {
  return Status::InvalidArgument("query parameter '" + std::string(name) + "' " + std::string(what),
                                 "/query/" + std::string(name));
}

Result<std::int64_t> parse_int(std::string_view name, std::string_view v, std::int64_t min) {
  std::int64_t out = 0;
  auto [end, ec] = std::from_chars(v.data(), v.data() + v.size(), out);
  if (v.empty() || ec != std::errc() || end != v.data() + v.size())
    return bad_param(name, "must be an integer, got '" + std::string(v) + "'");
  if (out < min) return bad_param(name, "must be >= " + std::to_string(min));
  return out;
}

namespace {

// "a,b" and repeated parameters both add types; empty items are an error (a typo, not "all").
Status add_types(std::string_view name, std::string_view v, std::vector<std::string>* types) {
  size_t start = 0;
  while (true) {
    size_t comma = v.find(',', start);
    std::string_view item =
        v.substr(start, comma == std::string_view::npos ? v.npos : comma - start);
    if (item.empty()) return bad_param(name, "has an empty type name");
    types->emplace_back(item);
    if (comma == std::string_view::npos) return Status::Ok();
    start = comma + 1;
  }
}

std::string content_type_for(const std::filesystem::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (ext == ".html" || ext == ".htm") return "text/html; charset=utf-8";
  if (ext == ".js" || ext == ".mjs") return "text/javascript; charset=utf-8";
  if (ext == ".css") return "text/css; charset=utf-8";
  if (ext == ".json" || ext == ".map") return "application/json";
  if (ext == ".svg") return "image/svg+xml";
  if (ext == ".png") return "image/png";
  if (ext == ".ico") return "image/x-icon";
  if (ext == ".txt") return "text/plain; charset=utf-8";
  return "application/octet-stream";
}

// Calls the wrapped Respond at most once, whoever gets there first (defensive: the log promises
// that `done` is not called when append_async fails, but a second reply would corrupt a session).
Respond once(Respond respond) {
  auto fired = std::make_shared<std::atomic<bool>>(false);
  return [fired, respond = std::move(respond)](Reply r) {
    if (!fired->exchange(true)) respond(std::move(r));
  };
}

}  // namespace

Result<Target> parse_target(std::string_view target) {
  if (target.empty() || target.front() != '/')
    return Status::InvalidArgument("the request target must start with '/'");
  Target t;
  size_t q = target.find('?');
  auto path = percent_decode(target.substr(0, q), false);
  if (!path.ok()) return path.status();
  t.path = std::move(*path);
  if (q == std::string_view::npos) return t;
  std::string_view query = target.substr(q + 1);
  size_t hash = query.find('#');
  if (hash != std::string_view::npos) query = query.substr(0, hash);
  while (!query.empty()) {
    size_t amp = query.find('&');
    std::string_view item = query.substr(0, amp);
    query = amp == std::string_view::npos ? std::string_view() : query.substr(amp + 1);
    if (item.empty()) continue;
    size_t eq = item.find('=');
    auto name = percent_decode(item.substr(0, eq), true);
    if (!name.ok()) return name.status();
    auto value = percent_decode(
        eq == std::string_view::npos ? std::string_view() : item.substr(eq + 1), true);
    if (!value.ok()) return value.status();
    t.query.emplace_back(std::move(*name), std::move(*value));
  }
  return t;
}

int http_status(const Status& s) {
  switch (s.code()) {
    case Status::Code::kOk:
      return 200;
    case Status::Code::kNotFound:
      return 404;
    case Status::Code::kInvalidArgument:
      return 400;
    case Status::Code::kPermissionDenied:
      return 403;
    case Status::Code::kTooLarge:
      return 413;
    case Status::Code::kBusy:
      return 503;
    case Status::Code::kUnavailable:
      return 503;
    case Status::Code::kIoError:
      return 500;
    case Status::Code::kCorruption:
      return 500;
    case Status::Code::kNotSupported:
      return 400;
    case Status::Code::kTimeout:
      return 504;
  }
  return 500;
}

std::string dump_json(const nlohmann::json& j) {
  // The log's writer (the same bytes as dump(), faster); only text with invalid UTF-8, which the
  // log never stores, falls back to nlohmann's replacing mode.
  if (auto text = hri::dump_json(j)) return std::move(*text);
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

Reply json_reply(int status, const nlohmann::json& body) {
  Reply r;
  r.status = status;
  r.body = dump_json(body);
  return r;
}

Reply error_reply(const Status& s, int status) {
  // A 409 is a conflict with the current state, whatever Status said it with.
  nlohmann::json err = {{"code", status == 409 ? std::string_view("conflict") : s.code_name()},
                        {"message", s.message()}};
  if (!s.field().empty()) err["field"] = s.field();
  Reply r = json_reply(status ? status : http_status(s), {{"error", err}});
  if (s.code() == Status::Code::kBusy) r.headers.emplace_back("Retry-After", "1");
  return r;
}

bool starts_with(std::string_view s, std::string_view p) { return s.substr(0, p.size()) == p; }

Reply method_not_allowed(const Request& r, std::string_view path, std::string_view allowed) {
  Reply reply =
      error_reply(Status::NotSupported("method " + r.method + " is not allowed on " +
                                       std::string(path) + "; allowed: " + std::string(allowed)),
                  405);
  reply.headers.emplace_back("Allow", std::string(allowed));
  return reply;
}

Router::Router(const ApiOptions& options, EventLog& log, ReducerHost* host,
               RunBlocking run_blocking)
    : options_(options),
      log_(log),
      host_(host),
      run_blocking_(std::move(run_blocking)),
      desk_(make_command_desk(log, host)) {}

bool Router::is_stream_path(std::string_view path) {
  return path == kStreamPath || path == kCommandStreamPath;
}

bool StreamSpec::passes(const Event& e) const {
  if (server_cancels_only && e.type == "command.cancelled" && !starts_with(e.source, "reducer:"))
    return false;
  return modes.empty() || std::find(modes.begin(), modes.end(), e.mode) != modes.end();
}

Result<StreamSpec> Router::stream_spec(std::string_view target) const {
  auto t = parse_target(target);
  if (!t.ok()) return t.status();
  if (t->path == kCommandStreamPath) return command_stream_spec(*t);
  auto o = stream_options(target);
  if (!o.ok()) return o.status();
  StreamSpec spec;
  spec.subscribe = std::move(o).value();
  return spec;
}

void Router::handle(Request request, Respond respond) const {
  respond = once(std::move(respond));
  try {
    auto target = parse_target(request.target);
    if (!target.ok()) return respond(error_reply(target.status()));
    if (auto refusal = check_access(request, *target)) return respond(std::move(*refusal));
    if (hides_personal(request)) {
      respond = [this, respond = std::move(respond)](Reply r) {
        if (r.content_type == "application/json" && r.status < 300) {
          nlohmann::json j = nlohmann::json::parse(r.body, nullptr, false);
          if (!j.is_discarded()) {
            hide_personal(j);
            r.body = dump_json(j);
          }
        }
        respond(std::move(r));
      };
    }
    const std::string& path = target->path;
    const bool get = request.method == "GET";
    if (path == "/api/v1/health") {
      if (!get) return respond(method_not_allowed(request, path, "GET"));
      nlohmann::json health = {{"status", "ok"},
                               {"version", options_.version},
                               {"last_seq", log_.last_seq()},
                               {"auth", options_.tokens ? "on" : "off"}};
      if (options_.health_extra) health.update(options_.health_extra());
      return respond(json_reply(200, health));
    }
    if (path == "/api/v1/events") {
      if (request.method == "POST") return post_events(std::move(request), std::move(respond));
      if (!get) return respond(method_not_allowed(request, path, "GET, POST"));
      return respond(list_events(*target));
    }
    if (starts_with(path, "/api/v1/events/")) {
      if (!get) return respond(method_not_allowed(request, path, "GET"));
      return respond(get_event(std::string_view(path).substr(std::strlen("/api/v1/events/"))));
    }
    if (path == "/api/v1/schema") {
      if (!get) return respond(method_not_allowed(request, path, "GET"));
      return respond(json_reply(200, log_.catalogue().describe()));
    }
    if (path == "/api/v1/projections") {
      if (!get) return respond(method_not_allowed(request, path, "GET"));
      nlohmann::json names = nlohmann::json::array();
      if (host_)
        for (const std::string& n : host_->names()) names.push_back(n);
      return respond(json_reply(200, {{"projections", names}}));
    }
    if (starts_with(path, "/api/v1/projections/")) {
      if (!get) return respond(method_not_allowed(request, path, "GET"));
      const std::string_view name =
          std::string_view(path).substr(std::strlen("/api/v1/projections/"));
      // Snapshots are not events, so their personal parts cannot be hidden field by field: the
      // dialogue's (an utterance's words while it waits for late gestures, every word map),
      // the word maps and the emotions are kept from auditors who may not see personal data.
      if (hides_personal(request) &&
          (name == "dialogue" || name == "word_maps" || name == "emotion"))
        return respond(error_reply(Status::PermissionDenied(
            "projection '" + std::string(name) +
            "' holds personal data (words heard, word maps, emotions), which auditors read only "
            "with auditor_sees_personal")));
      return respond(projection(name));
    }
    if (path == "/api/v1/tokens" || starts_with(path, "/api/v1/tokens/"))
      return respond(tokens(request, *target));
    if (is_command_path(path)) return commands(std::move(request), *target, std::move(respond));
    if (is_world_path(path)) return world(std::move(request), *target, std::move(respond));
    if (is_speech_path(path)) return speech(std::move(request), *target, std::move(respond));
    if (is_replay_path(path)) return replays(std::move(request), *target, std::move(respond));
    if (is_people_path(path)) return people(std::move(request), *target, std::move(respond));
    if (path == "/api/v1/emotions") return respond(emotions(request, *target));
    if (starts_with(path, "/api/v1/users/"))
      return users(std::move(request), *target, std::move(respond));
    if (is_stream_path(path)) {
      if (!get) return respond(method_not_allowed(request, path, "GET"));
      return respond(error_reply(Status::InvalidArgument(
          std::string(kStreamPath) + " is a WebSocket endpoint: send an Upgrade request")));
    }
    if (path == "/api" || starts_with(path, "/api/"))
      return respond(error_reply(Status::NotFound("no route for " + path)));
    if (options_.web_root.empty())
      return respond(error_reply(Status::NotFound("no route for " + path)));
    if (!get) return respond(method_not_allowed(request, path, "GET"));
    return respond(static_file(*target));
  } catch (const std::exception& e) {
    respond(error_reply(Status::IoError(std::string("internal error: ") + e.what())));
  }
}

void Router::reject(const Request& request, const Status& status, Respond respond) const {
  // The body is copied for the blocking thread; rejected bodies are rare and within body_limit.
  run_blocking_([this, source = "api:" + request.peer, raw = request.body, status,
                 respond = std::move(respond)] {
    // A failed quarantine write cannot make the answer better; the client still learns why its
    // events were refused.
    (void)log_.quarantine(source, status.to_string(), raw);
    respond(error_reply(status));
  });
}

Result<nlohmann::json> parse_object_body(const Request& request) {
  nlohmann::json body;
  try {
    body = nlohmann::json::parse(request.body);
  } catch (const nlohmann::json::parse_error& e) {
    return Status::InvalidArgument("malformed JSON: at byte " + std::to_string(e.byte) +
                                   " of the request body");
  }
  if (!body.is_object()) return Status::InvalidArgument("the request body must be an object");
  return body;
}

void Router::post_events(Request request, Respond respond) const {
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(request.body);
  } catch (const nlohmann::json::parse_error& e) {
    std::string what = e.what();
    if (auto close = what.find("] "); what.rfind("[json.exception", 0) == 0 && close != what.npos)
      what = what.substr(close + 2);
    return reject(
        request,
        Status::InvalidArgument("malformed JSON: at byte " + std::to_string(e.byte) + ": " + what),
        std::move(respond));
  }
  const bool is_array = doc.is_array();
  const size_t n = is_array ? doc.size() : 1;
  if (is_array && n == 0)
    return respond(error_reply(Status::InvalidArgument("empty batch: nothing to append")));
  if (n > options_.max_batch) {
    // Not quarantined: nothing is wrong with the events, the client must send smaller batches.
    return respond(
        error_reply(Status::TooLarge("a batch holds at most " + std::to_string(options_.max_batch) +
                                     " events, got " + std::to_string(n))));
  }
  std::vector<Event> batch;
  batch.reserve(n);
  const Catalogue& catalogue = log_.catalogue();
  for (size_t i = 0; i < n; ++i) {
    const nlohmann::json& item = is_array ? doc[i] : doc;
    const std::string where = is_array ? "/" + std::to_string(i) : std::string();
    auto contextual = [&](const Status& s) {
      return is_array ? s.with_context("event " + std::to_string(i), where) : s;
    };
    auto parsed = event_from_json(item);
    if (!parsed.ok()) return reject(request, contextual(parsed.status()), std::move(respond));
    Event e = std::move(parsed).value();
    if (request.principal) {
      e.source = request.principal->source() + (e.source.empty() ? "" : "/" + e.source);
    } else if (e.source.empty()) {
      e.source = "api";
    }
    // A derived type is refused whatever its payload (403 before any schema complaint); an
    // unknown type falls through to validate() and its 400 naming /type.
    const EventType* type = catalogue.latest(e.type);
    if (type && type->derived) {
      return reject(
          request,
          contextual(Status::PermissionDenied(
              "type " + e.type + " is derived: only the server's reducers write it", "/type")),
          std::move(respond));
    }
    if (request.principal && !may_post_type(request.principal->role, e.type)) {
      return respond(error_reply(contextual(
          Status::PermissionDenied("role " + std::string(role_name(request.principal->role)) +
                                       " may not post " + e.type + " events (README \"Access\")",
                                   "/type"))));
    }
    if (Status s = catalogue.validate(e); !s.ok())
      return reject(request, contextual(s), std::move(respond));
    batch.push_back(std::move(e));
  }
  // Nothing personal about a person is kept without their consent (not even in the quarantine).
  if (Status s = check_consent(batch); !s.ok()) return respond(error_reply(s));
  Status s = log_.append_async(std::move(batch), [respond](Result<AppendResult> r) {
    if (!r.ok()) return respond(error_reply(r.status()));
    respond(json_reply(201, {{"seqs", r->seqs}}));
  });
  if (!s.ok()) respond(error_reply(s));
}

Reply Router::list_events(const Target& t) const {
  Query q;
  q.limit = kDefaultPageLimit;
  for (const auto& [name, value] : t.query) {
    if (name == "after") {
      auto v = parse_int(name, value, 0);
      if (!v.ok()) return error_reply(v.status());
      q.after = *v;
    } else if (name == "limit") {
      auto v = parse_int(name, value, 1);
      if (!v.ok()) return error_reply(v.status());
      // Larger asks are clamped, not refused: next_after lets the client page on.
      q.limit = static_cast<size_t>(std::min<std::int64_t>(
          *v, static_cast<std::int64_t>(std::max<size_t>(options_.page_limit, 1))));
    } else if (name == "type") {
      if (Status s = add_types(name, value, &q.types); !s.ok()) return error_reply(s);
    } else if (name == "user") {
      if (value.empty()) return error_reply(bad_param(name, "must not be empty"));
      q.user = value;
    } else if (name == "from" || name == "to") {
      auto v = parse_int(name, value, std::numeric_limits<std::int64_t>::min());
      if (!v.ok()) return error_reply(v.status());
      (name == "from" ? q.from : q.to) = *v;
    } else {
      return error_reply(bad_param(name, "is unknown (known: after, limit, type, user, from, to)"));
    }
  }
  auto events = log_.read(q);
  if (!events.ok()) return error_reply(events.status());
  const std::int64_t next_after = events->empty() ? q.after : events->back().seq;
  // Written event by event rather than as one document: a 10000-event page would otherwise
  // hold every event twice (read and as JSON), and the allocator keeps the peak.
  Reply r;
  r.body = "{\"events\":[";
  for (size_t i = 0; i < events->size(); ++i) {
    if (i) r.body += ',';
    r.body += dump_json(hri::to_json((*events)[i]));
    (*events)[i] = Event();  // free as we go
  }
  r.body += "],\"last_seq\":" + std::to_string(log_.last_seq()) +
            ",\"next_after\":" + std::to_string(next_after) + "}";
  return r;
}

Reply Router::get_event(std::string_view seq_text) const {
  std::int64_t seq = 0;
  auto [end, ec] = std::from_chars(seq_text.data(), seq_text.data() + seq_text.size(), seq);
  if (seq_text.empty() || ec != std::errc() || end != seq_text.data() + seq_text.size() ||
      seq < 1) {
    return error_reply(Status::InvalidArgument(
        "an event's seq must be a positive integer, got '" + std::string(seq_text) + "'",
        "/path/seq"));
  }
  auto e = log_.get(seq);
  if (!e.ok()) return error_reply(e.status());
  return json_reply(200, hri::to_json(*e));
}

Reply Router::projection(std::string_view name) const {
  if (!host_)
    return error_reply(Status::NotFound("no projection named '" + std::string(name) + "'"));
  auto snapshot = host_->snapshot(name);
  if (!snapshot.ok()) {
    if (snapshot.status().code() == Status::Code::kNotFound)
      return error_reply(Status::NotFound("no projection named '" + std::string(name) + "'"));
    return error_reply(snapshot.status());
  }
  return json_reply(200, *snapshot);
}

Reply Router::static_file(const Target& t) const {
  namespace fs = std::filesystem;
  // The decoded path: "%2e%2e" is caught here as well as "..".
  fs::path rel;
  size_t start = 1;
  const std::string& p = t.path;
  while (start <= p.size()) {
    size_t slash = p.find('/', start);
    std::string_view seg =
        std::string_view(p).substr(start, slash == std::string::npos ? p.npos : slash - start);
    if (seg == "..")
      return error_reply(Status::InvalidArgument("path traversal ('..') is not allowed: " + p));
    if (seg.find('\0') != seg.npos || seg.find('\\') != seg.npos)
      return error_reply(Status::InvalidArgument("malformed path: " + p));
    if (!seg.empty() && seg != ".") rel /= std::string(seg);
    if (slash == std::string::npos) break;
    start = slash + 1;
  }
  fs::path file = fs::path(options_.web_root) / rel;
  std::error_code ec;
  if (rel.empty() || fs::is_directory(file, ec)) file /= "index.html";
  if (!fs::is_regular_file(file, ec)) return error_reply(Status::NotFound("no file at " + p));
  std::ifstream in(file, std::ios::binary);
  if (!in) return error_reply(Status::NotFound("no file at " + p));
  Reply r;
  r.body.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  if (in.bad()) return error_reply(Status::IoError("cannot read " + p));
  r.content_type = content_type_for(file);
  r.headers.emplace_back("Cache-Control", "no-cache");
  return r;
}

Result<EventLog::SubscribeOptions> Router::stream_options(std::string_view target) const {
  auto t = parse_target(target);
  if (!t.ok()) return t.status();
  EventLog::SubscribeOptions o;
  o.fail_when_behind = true;
  for (const auto& [name, value] : t->query) {
    if (name == "after") {
      auto v = parse_int(name, value, 0);
      if (!v.ok()) return v.status();
      o.after = *v;
    } else if (name == "type") {
      if (Status s = add_types(name, value, &o.types); !s.ok()) return s;
    } else if (name == "user") {
      if (value.empty()) return bad_param(name, "must not be empty");
      o.user = value;
    } else if (name != "token") {  // ?token= is the WebSocket's credential (check_access)
      return bad_param(name, "is unknown (known: after, type, user, token)");
    }
  }
  return o;
}

std::string source_of(const Request& request, std::string_view fallback) {
  return request.principal ? request.principal->source() : std::string(fallback);
}

std::optional<Reply> Router::check_access(Request& request, const Target& target) const {
  if (!options_.tokens) return std::nullopt;
  const RouteRule rule = route_rule(request.method, target.path);
  if (rule.open) return std::nullopt;
  auto refuse = [&](int status, const std::string& why) {
    std::fprintf(stderr, "hri auth: refused %s %s from %s: %s\n", request.method.c_str(),
                 target.path.c_str(), request.peer.c_str(), why.c_str());
    Reply r = error_reply(Status::PermissionDenied(why), status);
    if (status == 401) r.headers.emplace_back("WWW-Authenticate", "Bearer realm=\"hri\"");
    if (status == 429) r.headers.emplace_back("Retry-After", "60");
    return r;
  };
  if (limiter_->blocked(request.peer))
    return refuse(429, "too many failed attempts from this address; try again later");
  std::string secret = bearer_secret(request.authorization);
  if (secret.empty() && (is_stream_path(target.path) || !replay_stream_id(target.path).empty())) {
    for (const auto& [name, value] : target.query)
      if (name == "token") secret = value;
  }
  if (secret.empty()) {  // not counted: a client that forgot its token is not guessing one
    return refuse(401, "this route needs a token: send \"Authorization: Bearer <token>\"");
  }
  auto principal = options_.tokens->authenticate(secret);
  if (!principal.ok()) {
    limiter_->failed(request.peer);
    return refuse(401, principal.status().message());
  }
  if (!allowed(rule, principal->role)) {
    return refuse(403, "role " + std::string(role_name(principal->role)) + " (token " +
                           principal->token_id + ") may not " + request.method + " " + target.path);
  }
  request.principal = std::move(*principal);
  return std::nullopt;
}

bool Router::hides_personal(const Request& request) const {
  return request.principal && request.principal->role == Role::kAuditor &&
         !options_.auditor_sees_personal;
}

void Router::hide_personal(nlohmann::json& j) const {
  if (j.is_array()) {
    for (auto& item : j) hide_personal(item);
    return;
  }
  if (!j.is_object()) return;
  auto type = j.find("type");
  auto payload = j.find("payload");
  if (type != j.end() && type->is_string() && payload != j.end() && payload->is_object()) {
    if (const EventType* et = log_.catalogue().latest(type->get<std::string>())) {
      for (const std::string& field : et->personal) {
        auto f = payload->find(field);
        if (f != payload->end() && !f->is_null()) *f = {{"$hidden", true}};
      }
    }
  }
  for (auto& [key, value] : j.items())
    if (key != "payload") hide_personal(value);
}

Reply Router::tokens(const Request& request, const Target& t) const {
  if (t.path == "/api/v1/tokens/self") {
    // Who the caller is and what its role may use (every valid token may ask; the dashboard
    // offers its views by it). Access control off: no principal, and every route is open.
    if (request.method != "GET") return method_not_allowed(request, t.path, "GET");
    const std::optional<Principal>& p = request.principal;
    nlohmann::json may = nlohmann::json::object();
    for (const auto& [route, ok] : route_permissions(p ? p->role : Role::kAdmin))
      may[std::string(route)] = ok;
    const nlohmann::json none = nullptr;
    return json_reply(200, {{"auth", options_.tokens ? "on" : "off"},
                            {"id", p ? nlohmann::json(p->token_id) : none},
                            {"name", p ? nlohmann::json(p->name) : none},
                            {"role", p ? nlohmann::json(std::string(role_name(p->role))) : none},
                            {"source", p ? nlohmann::json(p->source()) : none},
                            {"permissions", may}});
  }
  if (!options_.tokens)
    return error_reply(Status::Unavailable("access control is off on this server (auth: off)"));
  TokenStore& store = *options_.tokens;
  const std::string& path = t.path;
  if (path == "/api/v1/tokens") {
    if (request.method == "GET") {
      nlohmann::json list = nlohmann::json::array();
      for (const TokenInfo& i : store.list()) {
        list.push_back({{"id", i.id},
                        {"name", i.name},
                        {"role", std::string(role_name(i.role))},
                        {"created_ms", i.created_ms},
                        {"last_used_ms",
                         i.last_used_ms ? nlohmann::json(i.last_used_ms) : nlohmann::json(nullptr)},
                        {"revoked", i.revoked_ms != 0}});
      }
      return json_reply(200, {{"tokens", list}});
    }
    if (request.method != "POST") return method_not_allowed(request, path, "GET, POST");
    auto body = parse_object_body(request);
    if (!body.ok()) return error_reply(body.status());
    const auto name = body->find("name");
    const auto role = body->find("role");
    if (name == body->end() || !name->is_string())
      return error_reply(Status::InvalidArgument("name must be a string", "/name"));
    std::optional<Role> r;
    if (role != body->end() && role->is_string()) r = role_from_name(role->get<std::string>());
    if (!r) {
      return error_reply(Status::InvalidArgument(
          "role must be one of robot, navigation, caregiver, auditor, admin", "/role"));
    }
    auto made = store.create(name->get<std::string>(), *r);
    if (!made.ok()) return error_reply(made.status());
    std::fprintf(stderr, "hri auth: token %s (%s, %s) created by %s\n", made->info.id.c_str(),
                 made->info.name.c_str(), std::string(role_name(*r)).c_str(),
                 source_of(request, "api").c_str());
    return json_reply(201, {{"id", made->info.id},
                            {"name", made->info.name},
                            {"role", std::string(role_name(*r))},
                            {"token", made->secret}});
  }
  const std::string id = path.substr(std::strlen("/api/v1/tokens/"));
  if (id.empty() || id.find('/') != std::string::npos)
    return error_reply(Status::NotFound("no route for " + path));
  if (request.method != "DELETE") return method_not_allowed(request, path, "DELETE");
  if (Status s = store.revoke(id); !s.ok()) return error_reply(s);
  std::fprintf(stderr, "hri auth: token %s revoked by %s\n", id.c_str(),
               source_of(request, "api").c_str());
  return json_reply(200, {{"id", id}, {"revoked", true}});
}

}  // namespace hri::api
