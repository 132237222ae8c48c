// The command routes (request and reply forms in api/README.md "Commands"):
//
//   GET  /api/v1/commands?status=&mode=&limit=        newest first, from the "commands" projection
//   GET  /api/v1/commands/{id}                        one command with its reports
//   POST /api/v1/commands/{id}/accepted|progress|done|failed|cancelled   {message, step, fraction}
//   WS   /api/v1/commands/stream?after=&mode=&reports= (the spec here; the transport streams it)
//   GET  /api/v1/decisions/{seq}                      a decision, its causes, an explanation
//
// Reports are checked against the projection and appended one at a time by the CommandDesk's
// own thread: it waits until the reducer host has applied the log's last seq (so a report right
// after a command, or right after another report, sees it), checks, appends and waits for the
// commit before it takes the next. Nothing is appended when the check fails. The desk never
// runs on an I/O thread, and speech work on the blocking thread cannot delay it.
#include <algorithm>
#include <cctype>
#include <charconv>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <deque>
#include <memory>
#include <mutex>
#include <thread>

#include "api/routes.h"
#include "fusion/commands.h"
#include "storage/events/dialogue_events.h"

namespace hri::api {
namespace {

constexpr std::string_view kCommands = "/api/v1/commands";
constexpr std::string_view kCommandsSlash = "/api/v1/commands/";
constexpr std::string_view kDecisions = "/api/v1/decisions/";
constexpr std::string_view kStopPath = "/api/v1/commands/stop";
constexpr std::string_view kCancelPath = "/api/v1/commands/cancel";
constexpr size_t kDefaultLimit = 100;
constexpr auto kApplyWait = std::chrono::seconds(5);  // the host catching up before a check
constexpr size_t kMaxMessage = 1000;                  // characters of a report's message

Status bad_query(std::string_view name, std::string_view what) {
  return Status::InvalidArgument("query parameter '" + std::string(name) + "' " + std::string(what),
                                 "/query/" + std::string(name));
}

Result<std::int64_t> query_int(std::string_view name, std::string_view v, std::int64_t min) {
  std::int64_t out = 0;
  auto [end, ec] = std::from_chars(v.data(), v.data() + v.size(), out);
  if (v.empty() || ec != std::errc() || end != v.data() + v.size())
    return bad_query(name, "must be an integer, got '" + std::string(v) + "'");
  if (out < min) return bad_query(name, "must be >= " + std::to_string(min));
  return out;
}

// Comma-separated items, each passed to `add`; an empty item is an error.
template <typename Add>
Status split_list(std::string_view name, std::string_view v, Add add) {
  size_t start = 0;
  while (true) {
    const size_t comma = v.find(',', start);
    std::string_view item =
        v.substr(start, comma == std::string_view::npos ? v.npos : comma - start);
    if (item.empty()) return bad_query(name, "has an empty item");
    if (Status s = add(item); !s.ok()) return s;
    if (comma == std::string_view::npos) return Status::Ok();
    start = comma + 1;
  }
}

Status add_mode(std::string_view name, std::string_view item, std::vector<Mode>* modes) {
  auto m = parse_mode(item);
  if (!m)
    return bad_query(name, "must be live, simulated or replay, got '" + std::string(item) + "'");
  if (std::find(modes->begin(), modes->end(), *m) == modes->end()) modes->push_back(*m);
  return Status::Ok();
}

std::string fixed2(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f", v);
  return buf;
}

// A number of a JSON object as text with two decimals, or "-" when absent or not a number.
std::string num(const nlohmann::json& j, const char* key) {
  if (!j.is_object()) return "-";
  auto it = j.find(key);
  if (it == j.end() || !it->is_number()) return "-";
  return fixed2(it->get<double>());
}

// "hidden" or "erased" for a personal field an auditor may not see ({"$hidden": true}) or whose
// person was erased ({"$erased": true}); "" for any other value.
std::string withheld(const nlohmann::json& v) {
  if (!v.is_object()) return {};
  if (v.value("$hidden", false)) return "hidden";
  if (v.value("$erased", false)) return "erased";
  return {};
}

std::string str(const nlohmann::json& j, const char* key) {
  if (!j.is_object()) return {};
  auto it = j.find(key);
  if (it == j.end()) return {};
  if (it->is_string()) return it->get<std::string>();
  if (it->is_null()) return {};
  return dump_json(*it);
}

std::string list(const nlohmann::json& j) {
  std::string out;
  if (!j.is_array()) return out;
  for (const nlohmann::json& v : j) {
    if (!out.empty()) out += ", ";
    out += v.is_string() ? v.get<std::string>() : dump_json(v);
  }
  return out;
}

std::string pad(std::string s, size_t width) {
  if (s.size() < width) s.append(width - s.size(), ' ');
  return s;
}

// Per class: "object: decided cup1" and the table "candidate  speech  pointing  attention
// combined" (posture and motion columns too when some candidate has them).
void explain_class(const std::string& name, const nlohmann::json& c,
                   std::vector<std::string>* lines) {
  std::string head = name + ": ";
  const bool needed = c.value("needed", true);
  const std::string value = str(c, "value");
  if (c.contains("ambiguous") && c["ambiguous"].is_array() && !c["ambiguous"].empty())
    head += "ambiguous between " + list(c["ambiguous"]);
  else if (c.value("decided", false) || !value.empty())
    head += "decided " + value;
  else
    head += needed ? "needed, not decided" : "not needed";
  lines->push_back(head);
  const nlohmann::json candidates = c.value("candidates", nlohmann::json::array());
  if (!candidates.is_array() || candidates.empty()) return;
  std::vector<std::string> modes = {"speech", "pointing", "attention"};
  for (const char* extra : {"posture", "motion"}) {
    for (const nlohmann::json& cand : candidates) {
      if (num(cand.value("modes", nlohmann::json::object()), extra) != "-") {
        modes.emplace_back(extra);
        break;
      }
    }
  }
  size_t width = std::strlen("candidate");
  for (const nlohmann::json& cand : candidates) width = std::max(width, str(cand, "value").size());
  width += 2;
  std::string header = "  " + pad("candidate", width);
  for (const std::string& m : modes) header += pad(m, std::max<size_t>(m.size(), 6) + 2);
  header += "combined";
  lines->push_back(header);
  for (const nlohmann::json& cand : candidates) {
    const nlohmann::json cm = cand.value("modes", nlohmann::json::object());
    std::string row = "  " + pad(str(cand, "value"), width);
    for (const std::string& m : modes)
      row += pad(num(cm, m.c_str()), std::max<size_t>(m.size(), 6) + 2);
    row += num(cand, "prs");
    lines->push_back(row);
  }
  if (c.contains("weights") && c["weights"].is_object() && !c["weights"].empty()) {
    std::string w = "  weights:";
    for (auto& [k, v] : c["weights"].items())
      w += " " + k + " " + (v.is_number() ? fixed2(v.get<double>()) : dump_json(v));
    lines->push_back(w);
  }
}

void explain_fusion(const nlohmann::json& p, std::vector<std::string>* lines) {
  std::string turn = "turn " + str(p, "turn");
  if (!str(p, "trigger").empty()) turn += ", trigger " + str(p, "trigger");
  if (!str(p, "person_id").empty()) turn += ", person " + str(p, "person_id");
  lines->push_back(turn);
  for (const char* personal : {"words", "ignored"})
    if (p.contains(personal) && !withheld(p[personal]).empty())
      lines->push_back(std::string(personal == std::string_view("words") ? "heard" : "ignored") +
                       ": (" + withheld(p[personal]) + ")");
  if (p.contains("words") && p["words"].is_array() && !p["words"].empty()) {
    std::string heard = "heard:";
    for (const nlohmann::json& w : p["words"]) {
      heard += " \"" + str(w, "text") + "\"";
      const std::string raw = str(w, "heard");
      if (!raw.empty() && raw != str(w, "text")) heard += " (ASR \"" + raw + "\")";
      heard += " " + num(w, "confidence");
      const std::string map = str(w, "map");
      if (!map.empty()) heard += " → " + map;
      heard += ";";
    }
    heard.pop_back();
    lines->push_back(heard);
  }
  if (p.contains("ignored") && p["ignored"].is_array() && !p["ignored"].empty())
    lines->push_back("ignored: " + list(p["ignored"]));
  if (p.contains("action") && p["action"].is_object()) {
    const nlohmann::json& a = p["action"];
    std::string line = "action: " + (str(a, "value").empty() ? "none" : str(a, "value"));
    if (!str(a, "how").empty()) line += " (" + str(a, "how") + ")";
    if (num(a, "prs") != "-") line += " PRS " + num(a, "prs");
    if (a.contains("candidates") && a["candidates"].is_array() && !a["candidates"].empty()) {
      line += "; candidates:";
      for (const nlohmann::json& c : a["candidates"])
        line += " " + str(c, "value") + " " + num(c, "prs");
    }
    lines->push_back(line);
  }
  if (p.contains("classes") && p["classes"].is_object())
    for (auto& [name, c] : p["classes"].items()) explain_class(name, c, lines);
  if (p.contains("weights") && p["weights"].is_object() && !p["weights"].empty()) {
    std::string w = "weights:";
    for (auto& [k, v] : p["weights"].items())
      w += " " + k + " " + (v.is_number() ? fixed2(v.get<double>()) : dump_json(v));
    lines->push_back(w);
  }
  if (p.contains("alignment") && p["alignment"].is_array() && !p["alignment"].empty()) {
    lines->push_back("alignment:");
    for (const nlohmann::json& a : p["alignment"]) {
      std::string line = "  \"" + str(a, "word") + "\" ↔ " + str(a, "kind");
      if (!str(a, "seq").empty()) line += " #" + str(a, "seq");
      line += ": PRS " + num(a, "prs") + ", Δt " + str(a, "dt_ms") + " ms, quality " +
              num(a, "quality");
      line += a.value("chosen", false) ? ", chosen" : ", not chosen";
      lines->push_back(line);
    }
  }
  if (p.contains("missing") && p["missing"].is_array() && !p["missing"].empty())
    lines->push_back("missing: " + list(p["missing"]));
  if (p.contains("ambiguous") && p["ambiguous"].is_array() && !p["ambiguous"].empty())
    lines->push_back("ambiguous: " + list(p["ambiguous"]));
  std::string outcome = "outcome: " + str(p, "outcome");
  if (!str(p, "rule").empty()) outcome += " (rule " + str(p, "rule") + ")";
  lines->push_back(outcome);
}

nlohmann::json explain(const Event& e) {
  const nlohmann::json& p = e.payload;
  std::string summary;
  std::vector<std::string> lines;
  if (e.type == kFusionResult) {
    summary = str(p, "summary");
    explain_fusion(p, &lines);
  } else if (e.type == kDialoguePrompt) {
    const std::string kept = p.contains("text") ? withheld(p["text"]) : "";
    summary = "asked: " + (kept.empty() ? str(p, "text") : "(" + kept + ")");
    lines.push_back("turn " + str(p, "turn") + ": " + str(p, "kind") + ", awaits " +
                    str(p, "awaits"));
    if (!str(p, "action").empty()) lines.push_back("action: " + str(p, "action"));
    if (!str(p, "class").empty()) lines.push_back("class: " + str(p, "class"));
    if (p.contains("candidates") && !p["candidates"].empty())
      lines.push_back("candidates: " + list(p["candidates"]));
    if (!str(p, "reason").empty()) lines.push_back("because: " + str(p, "reason"));
  } else if (e.type == kCommandIssued) {
    summary = "issued " + str(p, "command_id") + ": " +
              (str(p, "text").empty() ? str(p, "action") : str(p, "text"));
    lines.push_back("action: " + str(p, "action") +
                    (p.value("confirmed", false) ? " (confirmed by the person)" : ""));
    for (const nlohmann::json& t : p.value("targets", nlohmann::json::array())) {
      std::string line = "target: " + str(t, "kind") + " " + str(t, "id");
      if (t.contains("x"))
        line += " at (" + num(t, "x") + ", " + num(t, "y") + ", " + num(t, "z") + ") m";
      lines.push_back(line);
    }
    int n = 0;
    for (const nlohmann::json& s : p.value("steps", nlohmann::json::array()))
      lines.push_back("step " + std::to_string(++n) + ": " + str(s, "op") +
                      (str(s, "target").empty() ? "" : " " + str(s, "target")));
    if (!str(p, "turn").empty()) lines.push_back("turn " + str(p, "turn"));
  } else {  // command.stop
    const std::string stops = list(p.value("stops", nlohmann::json::array()));
    summary = "stop " + str(p, "command_id") + " from " + str(p, "mode") + " '" +
              str(p, "trigger") + "' (confidence " + num(p, "confidence") + "), preempting " +
              (stops.empty() ? "nothing (no command was running)" : stops);
    lines.push_back("stop wins from any mode at any confidence (thesis 6.2.4)");
  }
  return {{"summary", summary}, {"lines", lines}};
}

bool is_decision_type(std::string_view type) {
  return type == kFusionResult || type == kDialoguePrompt || type == kCommandIssued ||
         type == kCommandStop;
}

// The status a valid report moves a command to (CommandBook::apply's transitions).
CommandState status_after(const std::string& kind, CommandState now) {
  if (kind == "accepted") return CommandState::kAccepted;
  if (kind == "progress") return CommandState::kInProgress;
  if (kind == "done") return CommandState::kDone;
  if (kind == "failed") return CommandState::kFailed;
  if (kind == "cancelled") return CommandState::kCancelled;
  return now;
}

// A list item: the command without its reports (GET /commands/{id} has them).
nlohmann::json list_item(const nlohmann::json& c) {
  nlohmann::json out = c;
  out["reports_count"] = c.contains("reports") ? c["reports"].size() : 0;
  out.erase("reports");
  return out;
}

}  // namespace

// ---------------------------------------------------------------------------------------------

class CommandDesk {
 public:
  struct Job {
    std::string id;
    std::string kind;
    CommandReport report;
    Respond respond;
    std::string source;  // the reporting principal (source_of)
  };

  CommandDesk(EventLog& log, ReducerHost* host) : log_(log), host_(host) {}
  ~CommandDesk() {
    {
      std::lock_guard lock(mu_);
      stop_ = true;
    }
    cv_.notify_all();
    if (thread_.joinable()) thread_.join();
    for (Job& j : jobs_)
      j.respond(error_reply(Status::Unavailable("server shutting down: report not appended")));
  }

  void submit(Job job) {
    std::lock_guard lock(mu_);
    if (stop_) {
      job.respond(error_reply(Status::Unavailable("server shutting down: report not appended")));
      return;
    }
    // Started on first use: a Router that never sees a report owns no thread.
    if (!thread_.joinable()) thread_ = std::thread([this] { loop(); });
    jobs_.push_back(std::move(job));
    cv_.notify_one();
  }

 private:
  void loop() {
    for (;;) {
      Job job;
      {
        std::unique_lock lock(mu_);
        cv_.wait(lock, [&] { return stop_ || !jobs_.empty(); });
        if (stop_) return;
        job = std::move(jobs_.front());
        jobs_.pop_front();
      }
      try {
        job.respond(process(job));
      } catch (const std::exception& e) {
        job.respond(error_reply(Status::IoError(std::string("internal error: ") + e.what())));
      }
    }
  }

  Reply process(const Job& job) {
    if (!host_)
      return error_reply(
          Status::Unavailable("no commands projection: this server runs without reducers"));
    const std::int64_t last = log_.last_seq();
    if (!host_->wait_applied(last, kApplyWait)) {
      return error_reply(Status::Unavailable("the commands projection has not caught up with seq " +
                                             std::to_string(last) + "; try again"));
    }
    // One command's answer under the host's lock, not a copy of the whole book.
    Status check;
    std::optional<Command> found;
    Status seen = host_->inspect(CommandsProjection::kName, [&](const Reducer& r) {
      const auto* p = dynamic_cast<const CommandsProjection*>(&r);
      if (!p) return;
      check = p->book().check_report(job.kind, job.id);
      if (const Command* cmd = p->book().find(job.id)) found = *cmd;
    });
    if (!seen.ok() || (check.ok() && !found))
      return error_reply(Status::Unavailable("no commands projection on this server"));
    if (check.code() == Status::Code::kInvalidArgument) return error_reply(check, 409);
    if (!check.ok()) return error_reply(check);
    const Command* c = &*found;
    Event e;
    e.type = "command." + job.kind;
    e.source = job.source;
    e.mode = c->mode;
    e.session = c->session;
    e.occurred_at = now_micros();
    e.caused_by = {c->issued_seq};
    CommandReport report = job.report;
    report.command_id = job.id;
    e.payload = report;
    auto appended = log_.append({e});
    if (!appended.ok()) return error_reply(appended.status());
    e.seq = appended->seqs.at(0);
    return json_reply(201, {{"seq", e.seq},
                            {"command_id", job.id},
                            {"status", to_string(status_after(job.kind, c->status))}});
  }

  EventLog& log_;
  ReducerHost* host_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<Job> jobs_;  // GUARDED_BY(mu_)
  bool stop_ = false;     // GUARDED_BY(mu_)
  std::thread thread_;    // started by the first submit (under mu_)
};

std::shared_ptr<CommandDesk> make_command_desk(EventLog& log, ReducerHost* host) {
  return std::make_shared<CommandDesk>(log, host);
}

// POST /api/v1/commands/stop and /cancel {"by"?, "reason"?}: operator.request stop or cancel
// (fusion/dialogue.h). Stop: the dialogue turns
// into command.stop at once. 202 {seq} once the request is durable.
void Router::post_operator(Request request, std::string action, Respond respond) const {
  nlohmann::json body = nlohmann::json::object();
  if (!request.body.empty()) {
    auto parsed = parse_object_body(request);
    if (!parsed.ok()) return respond(error_reply(parsed.status()));
    body = std::move(*parsed);
  }
  for (const char* f : {"by", "reason"})
    if (body.contains(f) && !body[f].is_string())
      return respond(error_reply(
          Status::InvalidArgument(std::string(f) + " must be a string", std::string("/") + f)));
  Event e;
  e.type = "operator.request";
  e.source = source_of(request, "api:" + request.peer);
  e.session = "operator";
  e.occurred_at = now_micros();
  e.payload = {{"action", action}, {"by", body.value("by", e.source)}};
  if (body.contains("reason")) e.payload["reason"] = body["reason"];
  if (Status s = log_.catalogue().validate(e); !s.ok()) return respond(error_reply(s));
  Status s = log_.append_async({std::move(e)}, [respond](Result<AppendResult> r) {
    if (!r.ok()) return respond(error_reply(r.status()));
    respond(json_reply(202, {{"seq", r->seqs.at(0)}}));
  });
  if (!s.ok()) respond(error_reply(s));
}

bool Router::is_command_path(std::string_view path) {
  return path == kCommands || starts_with(path, kCommandsSlash) || starts_with(path, kDecisions);
}

void Router::commands(Request request, const Target& t, Respond respond) const {
  const std::string& path = t.path;
  const bool get = request.method == "GET";
  if (starts_with(path, kDecisions)) {
    if (!get) return respond(method_not_allowed(request, path, "GET"));
    return respond(
        decision(std::string_view(path).substr(kDecisions.size()), hides_personal(request)));
  }
  if (path == kCommands) {
    if (!get) return respond(method_not_allowed(request, path, "GET"));
    return respond(list_commands(t));
  }
  if (path == kCommandStreamPath) {
    if (!get) return respond(method_not_allowed(request, path, "GET"));
    return respond(error_reply(Status::InvalidArgument(
        std::string(kCommandStreamPath) + " is a WebSocket endpoint: send an Upgrade request")));
  }
  if (path == kStopPath) {
    if (request.method != "POST") return respond(method_not_allowed(request, path, "POST"));
    return post_operator(std::move(request), "stop", std::move(respond));
  }
  if (path == kCancelPath) {
    if (request.method != "POST") return respond(method_not_allowed(request, path, "POST"));
    return post_operator(std::move(request), "cancel", std::move(respond));
  }
  std::string_view rest = std::string_view(path).substr(kCommandsSlash.size());
  const size_t slash = rest.find('/');
  const std::string id(rest.substr(0, slash));
  if (id.empty()) return respond(error_reply(Status::NotFound("no route for " + path)));
  if (slash == std::string_view::npos) {
    if (!get) return respond(method_not_allowed(request, path, "GET"));
    return respond(get_command(id));
  }
  const std::string kind(rest.substr(slash + 1));
  if (!is_report_kind(kind)) {
    return respond(error_reply(Status::NotFound(
        "no route for " + path + " (reports: accepted, progress, done, failed, cancelled)")));
  }
  if (request.method != "POST") return respond(method_not_allowed(request, path, "POST"));
  return post_report(std::move(request), id, kind, std::move(respond));
}

void Router::post_report(Request request, std::string id, std::string kind, Respond respond) const {
  CommandReport report;
  const bool blank = std::all_of(request.body.begin(), request.body.end(),
                                 [](unsigned char c) { return std::isspace(c); });
  if (!blank) {
    auto body = parse_object_body(request);
    if (!body.ok()) return respond(error_reply(body.status()));
    for (auto& [key, v] : body->items()) {
      const std::string field = "/" + json_pointer_token(key);
      if (key == "message") {
        if (!v.is_string())
          return respond(error_reply(Status::InvalidArgument("message must be a string", field)));
        report.message = v.get<std::string>();
        if (report.message.size() > kMaxMessage) {
          return respond(error_reply(Status::InvalidArgument(
              "message is longer than " + std::to_string(kMaxMessage) + " bytes", field)));
        }
      } else if (key == "step") {
        auto step = json_int(v);
        if (!step || *step < 0 || *step > 1'000'000)
          return respond(error_reply(
              Status::InvalidArgument("step must be a whole number from 0 (unknown)", field)));
        report.step = static_cast<int>(*step);
      } else if (key == "fraction") {
        if (!v.is_number() || v.get<double>() < 0 || v.get<double>() > 1)
          return respond(
              error_reply(Status::InvalidArgument("fraction must be a number in 0..1", field)));
        report.fraction = v.get<double>();
      } else {
        return respond(error_reply(Status::InvalidArgument(
            "unknown field '" + key + "' (known: message, step, fraction)", field)));
      }
    }
  }
  desk_->submit({std::move(id), std::move(kind), std::move(report), std::move(respond),
                 source_of(request, "api:navigation")});
}

Reply Router::list_commands(const Target& t) const {
  std::vector<std::string> statuses;
  std::vector<Mode> modes;
  size_t limit = kDefaultLimit;
  for (const auto& [name, value] : t.query) {
    if (name == "status") {
      Status s = split_list(name, value, [&](std::string_view item) {
        if (!parse_command_state(item)) {
          return bad_query(name,
                           "must be issued, accepted, in_progress, done, failed or "
                           "cancelled, got '" +
                               std::string(item) + "'");
        }
        statuses.emplace_back(item);
        return Status::Ok();
      });
      if (!s.ok()) return error_reply(s);
    } else if (name == "mode") {
      Status s = split_list(name, value,
                            [&](std::string_view item) { return add_mode(name, item, &modes); });
      if (!s.ok()) return error_reply(s);
    } else if (name == "limit") {
      auto v = query_int(name, value, 1);
      if (!v.ok()) return error_reply(v.status());
      limit = static_cast<size_t>(std::min<std::int64_t>(
          *v, static_cast<std::int64_t>(std::max<size_t>(options_.page_limit, 1))));
    } else {
      return error_reply(bad_query(name, "is unknown (known: status, mode, limit)"));
    }
  }
  if (!host_) return error_reply(Status::Unavailable("no commands projection on this server"));
  nlohmann::json out = nlohmann::json::array();
  size_t total = 0;
  std::int64_t last_seq = 0;
  Status seen = host_->inspect(CommandsProjection::kName, [&](const Reducer& r) {
    const auto* p = dynamic_cast<const CommandsProjection*>(&r);
    if (!p) return;
    total = p->book().size();
    last_seq = p->book().last_seq();
    p->book().visit_newest([&](const Command& c) {
      if (!statuses.empty() && std::find(statuses.begin(), statuses.end(),
                                         std::string(to_string(c.status))) == statuses.end())
        return true;
      if (!modes.empty() && std::find(modes.begin(), modes.end(), c.mode) == modes.end())
        return true;
      out.push_back(list_item(hri::to_json(c)));
      return out.size() < limit;
    });
  });
  if (!seen.ok()) return error_reply(Status::Unavailable("no commands projection on this server"));
  return json_reply(200, {{"commands", std::move(out)}, {"total", total}, {"last_seq", last_seq}});
}

Reply Router::get_command(std::string_view id) const {
  if (!host_) return error_reply(Status::Unavailable("no commands projection on this server"));
  nlohmann::json found;
  Status seen = host_->inspect(CommandsProjection::kName, [&](const Reducer& r) {
    const auto* p = dynamic_cast<const CommandsProjection*>(&r);
    if (!p) return;
    if (const Command* c = p->book().find(id)) found = hri::to_json(*c);
  });
  if (!seen.ok()) return error_reply(Status::Unavailable("no commands projection on this server"));
  if (!found.is_null()) return json_reply(200, found);
  return error_reply(Status::NotFound("no command with id '" + std::string(id) + "'"));
}

Reply Router::decision(std::string_view seq_text, bool hide) const {
  std::int64_t seq = 0;
  auto [end, ec] = std::from_chars(seq_text.data(), seq_text.data() + seq_text.size(), seq);
  if (seq_text.empty() || ec != std::errc() || end != seq_text.data() + seq_text.size() ||
      seq < 1) {
    return error_reply(Status::InvalidArgument(
        "a decision's seq must be a positive integer, got '" + std::string(seq_text) + "'",
        "/path/seq"));
  }
  auto e = log_.get(seq);
  if (!e.ok()) {
    if (e.status().code() == Status::Code::kNotFound)
      return error_reply(Status::NotFound("no event at seq " + std::to_string(seq)));
    return error_reply(e.status());
  }
  if (!is_decision_type(e->type)) {
    return error_reply(Status::NotFound(
        "seq " + std::to_string(seq) + " is a " + e->type +
        ", not a decision (fusion.result, dialogue.prompt, command.issued, command.stop)"));
  }
  nlohmann::json causes = nlohmann::json::array();
  for (std::int64_t c : e->caused_by) {
    auto cause = log_.get(c);
    if (cause.ok())
      causes.push_back(hri::to_json(*cause));
    else
      causes.push_back({{"seq", c}, {"error", cause.status().to_string()}});
  }
  nlohmann::json event = hri::to_json(*e);
  if (hide) {
    hide_personal(event);
    hide_personal(causes);
    e->payload = event.value("payload", nlohmann::json::object());
  }
  return json_reply(200, {{"seq", seq},
                          {"type", e->type},
                          {"event", std::move(event)},
                          {"causes", std::move(causes)},
                          {"explanation", explain(*e)}});
}

Result<StreamSpec> Router::command_stream_spec(const Target& t) const {
  StreamSpec spec;
  spec.subscribe.fail_when_behind = true;
  spec.subscribe.types = {kCommandIssued, kCommandStop};
  bool reports = false;
  for (const auto& [name, value] : t.query) {
    if (name == "after") {
      auto v = query_int(name, value, 0);
      if (!v.ok()) return v.status();
      spec.subscribe.after = *v;
    } else if (name == "mode") {
      Status s = split_list(
          name, value, [&](std::string_view item) { return add_mode(name, item, &spec.modes); });
      if (!s.ok()) return s;
    } else if (name == "reports") {
      if (value == "1" || value == "true")
        reports = true;
      else if (value == "0" || value == "false")
        reports = false;
      else
        return bad_query(name, "must be 1 or 0, got '" + value + "'");
    } else if (name != "token") {  // ?token= is the WebSocket's credential (check_access)
      return bad_query(name, "is unknown (known: after, mode, reports, token)");
    }
  }
  if (spec.modes.empty()) spec.modes.push_back(Mode::kLive);
  spec.heartbeat = options_.nav_heartbeat;
  spec.stop_resend = options_.stop_resend;
  spec.stop_pending = [this](const std::string& id) {
    bool pending = false;
    if (host_) {
      (void)host_->inspect(CommandsProjection::kName, [&](const Reducer& r) {
        const auto* p = dynamic_cast<const CommandsProjection*>(&r);
        const Command* c = p ? p->book().find(id) : nullptr;
        pending = c && c->status == CommandState::kIssued;
      });
    }
    return pending;
  };
  // Only a client executing live commands moves the real robot: losing it must stop it.
  if (std::find(spec.modes.begin(), spec.modes.end(), Mode::kLive) != spec.modes.end()) {
    spec.on_lost = [this](const std::string& why) {
      Event e;
      e.type = "operator.request";
      e.source = "api:watchdog";
      e.session = "operator";
      e.occurred_at = now_micros();
      e.payload = {{"action", "stop"}, {"by", "watchdog"}, {"reason", why.substr(0, 200)}};
      std::fprintf(stderr, "hri api: %s: stopping the robot\n", why.c_str());
      (void)log_.append_async({std::move(e)}, [](Result<AppendResult>) {});
    };
  }
  if (reports) {
    for (const char* k : kReportKinds) spec.subscribe.types.push_back(std::string("command.") + k);
  } else {
    // Cancellations the server decided reach the navigation stack: it must abandon the command.
    spec.subscribe.types.push_back("command.cancelled");
    spec.server_cancels_only = true;
  }
  return spec;
}

}  // namespace hri::api
