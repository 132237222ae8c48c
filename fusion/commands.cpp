#include "fusion/commands.h"

#include <algorithm>

#include "storage/events/dialogue_events.h"

namespace hri {
namespace {

constexpr std::string_view kReportPrefix = "command.";

// The state a report moves a command to, or nullopt when it may not come now.
std::optional<CommandState> next_state(const Command& c, std::string_view kind) {
  using S = CommandState;
  const S s = c.status;
  if (c.kind == CommandKind::kStop) {
    if (kind == "accepted" && s == S::kIssued) return S::kAccepted;
    if ((kind == "done" || kind == "failed") && s == S::kAccepted)
      return kind == "done" ? S::kDone : S::kFailed;
    return std::nullopt;
  }
  if (kind == "accepted") return s == S::kIssued ? std::optional(S::kAccepted) : std::nullopt;
  if (kind == "progress")
    return s == S::kAccepted || s == S::kInProgress ? std::optional(S::kInProgress) : std::nullopt;
  if (kind == "done")
    return s == S::kAccepted || s == S::kInProgress ? std::optional(S::kDone) : std::nullopt;
  if (kind == "failed") return is_final(s) ? std::nullopt : std::optional(S::kFailed);
  if (kind == "cancelled") return is_final(s) ? std::nullopt : std::optional(S::kCancelled);
  return std::nullopt;
}

std::string join(const std::vector<std::string>& v) {
  std::string out;
  for (const std::string& s : v) {
    if (!out.empty()) out += ", ";
    out += s;
  }
  return out;
}

}  // namespace

std::string_view to_string(CommandKind k) { return k == CommandKind::kStop ? "stop" : "command"; }

std::string_view to_string(CommandState s) {
  switch (s) {
    case CommandState::kIssued:
      return "issued";
    case CommandState::kAccepted:
      return "accepted";
    case CommandState::kInProgress:
      return "in_progress";
    case CommandState::kDone:
      return "done";
    case CommandState::kFailed:
      return "failed";
    case CommandState::kCancelled:
      return "cancelled";
  }
  return "issued";
}

std::optional<CommandState> parse_command_state(std::string_view s) {
  for (CommandState c : {CommandState::kIssued, CommandState::kAccepted, CommandState::kInProgress,
                         CommandState::kDone, CommandState::kFailed, CommandState::kCancelled})
    if (to_string(c) == s) return c;
  return std::nullopt;
}

bool is_final(CommandState s) {
  return s == CommandState::kDone || s == CommandState::kFailed || s == CommandState::kCancelled;
}

bool is_report_kind(std::string_view kind) {
  return std::any_of(std::begin(kReportKinds), std::end(kReportKinds),
                     [&](const char* k) { return kind == k; });
}

std::string_view report_kind_of(std::string_view type) {
  if (type.substr(0, kReportPrefix.size()) != kReportPrefix) return {};
  std::string_view kind = type.substr(kReportPrefix.size());
  return is_report_kind(kind) ? kind : std::string_view();
}

nlohmann::json to_json(const Command& c) {
  nlohmann::json reports = nlohmann::json::array();
  for (const CommandReportEntry& r : c.reports) {
    reports.push_back({{"seq", r.seq},
                       {"kind", r.kind},
                       {"message", r.message},
                       {"step", r.step},
                       {"fraction", r.fraction},
                       {"at", r.at}});
  }
  return {{"id", c.id},
          {"action", c.action},
          {"kind", to_string(c.kind)},
          {"status", to_string(c.status)},
          {"issued_seq", c.issued_seq},
          {"issued_at", c.issued_at},
          {"mode", to_string(c.mode)},
          {"session", c.session},
          {"text", c.text},
          {"stops", c.stops},
          {"stopped_by", c.stopped_by},
          {"payload", c.payload},
          {"reports", reports},
          {"updated_seq", c.updated_seq},
          {"updated_at", c.updated_at}};
}

Result<Command> command_from_json(const nlohmann::json& j) {
  try {
    Command c;
    c.id = j.at("id").get<std::string>();
    c.action = j.at("action").get<std::string>();
    c.kind = j.at("kind").get<std::string>() == "stop" ? CommandKind::kStop : CommandKind::kCommand;
    auto status = parse_command_state(j.at("status").get<std::string>());
    if (!status) return Status::Corruption("unknown command status", "/status");
    c.status = *status;
    c.issued_seq = j.at("issued_seq").get<std::int64_t>();
    c.issued_at = j.at("issued_at").get<Micros>();
    auto mode = parse_mode(j.at("mode").get<std::string>());
    if (!mode) return Status::Corruption("unknown mode", "/mode");
    c.mode = *mode;
    c.session = j.at("session").get<std::string>();
    c.text = j.at("text").get<std::string>();
    c.stops = j.at("stops").get<std::vector<std::string>>();
    c.stopped_by = j.at("stopped_by").get<std::string>();
    c.payload = j.at("payload");
    for (const nlohmann::json& r : j.at("reports")) {
      c.reports.push_back({r.at("seq").get<std::int64_t>(), r.at("kind").get<std::string>(),
                           r.at("message").get<std::string>(), r.at("step").get<int>(),
                           r.at("fraction").get<double>(), r.at("at").get<Micros>()});
    }
    c.updated_seq = j.at("updated_seq").get<std::int64_t>();
    c.updated_at = j.at("updated_at").get<Micros>();
    return c;
  } catch (const nlohmann::json::exception& e) {
    return Status::Corruption(std::string("command: ") + e.what());
  }
}

bool CommandBook::apply(const Event& e) {
  if (e.type == kCommandIssued || e.type == kCommandStop) {
    Command c;
    c.issued_seq = c.updated_seq = e.seq;
    c.issued_at = c.updated_at = e.occurred_at;
    c.mode = e.mode;
    c.session = e.session;
    c.payload = e.payload;
    try {
      if (e.type == kCommandIssued) {
        CommandIssued p = e.payload.get<CommandIssued>();
        c.id = p.command_id;
        c.action = p.action;
        c.text = p.text;
      } else {
        CommandStop p = e.payload.get<CommandStop>();
        c.id = p.command_id;
        c.action = "stop";
        c.kind = CommandKind::kStop;
        c.stops = p.stops;
        c.text = "stop";
      }
    } catch (const nlohmann::json::exception&) {
      return false;  // the log validated it against the schema; nothing to fold otherwise
    }
    if (c.id.empty() || by_id_.count(c.id)) return false;
    for (const std::string& stopped : c.stops) {
      auto it = by_id_.find(stopped);
      if (it != by_id_.end() && it->second.stopped_by.empty()) it->second.stopped_by = c.id;
    }
    order_.push_back(c.id);
    by_id_.emplace(c.id, std::move(c));
    last_seq_ = e.seq;
    return true;
  }
  const std::string_view kind = report_kind_of(e.type);
  if (kind.empty()) return false;
  CommandReport p;
  try {
    p = e.payload.get<CommandReport>();
  } catch (const nlohmann::json::exception&) {
    return false;
  }
  auto it = by_id_.find(p.command_id);
  if (it == by_id_.end()) return false;
  Command& c = it->second;
  auto next = next_state(c, kind);
  if (!next) return false;
  if (!is_final(c.status) && is_final(*next)) ++finals_;
  c.status = *next;
  c.reports.push_back({e.seq, std::string(kind), p.message, p.step, p.fraction, e.occurred_at});
  c.updated_seq = e.seq;
  c.updated_at = e.occurred_at;
  last_seq_ = e.seq;
  prune();
  return true;
}

void CommandBook::prune() {
  if (finals_ <= kept_final_) return;
  size_t drop = finals_ - kept_final_;
  std::vector<std::string> kept;
  kept.reserve(order_.size() - drop);
  for (std::string& id : order_) {
    auto it = by_id_.find(id);
    if (drop > 0 && is_final(it->second.status)) {
      by_id_.erase(it);
      --drop;
      --finals_;
    } else {
      kept.push_back(std::move(id));
    }
  }
  order_ = std::move(kept);
}

const Command* CommandBook::find(std::string_view id) const {
  auto it = by_id_.find(id);
  return it == by_id_.end() ? nullptr : &it->second;
}

std::vector<std::string> CommandBook::allowed_reports(const Command& c) {
  std::vector<std::string> out;
  for (const char* k : kReportKinds)
    if (next_state(c, k)) out.emplace_back(k);
  return out;
}

Status CommandBook::check_report(std::string_view kind, std::string_view command_id) const {
  if (!is_report_kind(kind)) {
    return Status::InvalidArgument("unknown report '" + std::string(kind) +
                                   "' (known: accepted, progress, done, failed, cancelled)");
  }
  const Command* c = find(command_id);
  if (!c) return Status::NotFound("no command with id '" + std::string(command_id) + "'");
  if (next_state(*c, kind)) return Status::Ok();
  const std::vector<std::string> allowed = allowed_reports(*c);
  std::string msg = std::string(c->kind == CommandKind::kStop ? "stop " : "command ") + c->id +
                    " is " + std::string(to_string(c->status)) + ": '" + std::string(kind) +
                    "' is out of lifecycle order; ";
  msg += allowed.empty() ? "no report is allowed after " + std::string(to_string(c->status))
                         : "allowed now: " + join(allowed);
  return Status::InvalidArgument(msg);
}

const Command* CommandBook::current() const {
  for (auto it = order_.rbegin(); it != order_.rend(); ++it) {
    const Command& c = by_id_.at(*it);
    if (c.kind == CommandKind::kCommand && !is_final(c.status)) return &c;
  }
  return nullptr;
}

void CommandBook::visit_newest(const std::function<bool(const Command&)>& fn) const {
  for (auto it = order_.rbegin(); it != order_.rend(); ++it)
    if (!fn(by_id_.at(*it))) return;
}

nlohmann::json CommandBook::to_json() const {
  nlohmann::json commands = nlohmann::json::array();
  for (const std::string& id : order_) commands.push_back(hri::to_json(by_id_.at(id)));
  return {{"commands", std::move(commands)}, {"last_seq", last_seq_}};
}

Result<CommandBook> CommandBook::from_json(const nlohmann::json& j, size_t kept_final) {
  CommandBook book(kept_final);
  try {
    book.last_seq_ = j.at("last_seq").get<std::int64_t>();
    const nlohmann::json& commands = j.at("commands");
    if (!commands.is_array()) return Status::Corruption("commands must be an array", "/commands");
    for (size_t i = 0; i < commands.size(); ++i) {
      auto c = command_from_json(commands[i]);
      if (!c.ok()) return c.status().with_context("commands/" + std::to_string(i));
      if (book.by_id_.count(c->id))
        return Status::Corruption("command id " + c->id + " appears twice");
      if (is_final(c->status)) ++book.finals_;
      book.order_.push_back(c->id);
      book.by_id_.emplace(c->id, std::move(c).value());
    }
    book.prune();  // a snapshot saved with a larger bound
  } catch (const nlohmann::json::exception& e) {
    return Status::Corruption(std::string("command book: ") + e.what());
  }
  return book;
}

void CommandsProjection::apply(const Event& e, std::vector<Event>*) { book_.apply(e); }

Status CommandsProjection::restore(const nlohmann::json& snapshot) {
  auto book = CommandBook::from_json(snapshot);
  if (!book.ok()) return book.status();
  book_ = std::move(book).value();
  return Status::Ok();
}

}  // namespace hri
