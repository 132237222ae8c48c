// The command book: a pure fold of command.issued, command.stop and the navigation stack's
// lifecycle reports (command.accepted / progress / done / failed / cancelled) into what each
// command is doing (thesis 6.4; issue 7 "Commands for the navigation stack").
//
// Lifecycle of a command (action from the command table):
//   issued ──accepted──► accepted ──progress──► in_progress ──progress──► in_progress
//   accepted | in_progress ──done──► done        accepted | in_progress ──failed──► failed
//   issued ──failed──► failed (the navigation stack refuses it)
//   issued | accepted | in_progress ──cancelled──► cancelled (a stop abandoned it)
// Lifecycle of a stop (action "stop"): issued ──accepted──► accepted (acknowledged) ──done──►
// done, or ──failed──► failed. done, failed and cancelled are final: nothing comes after.
//
// The fold has no clock and no I/O: replaying the log gives the same book. Reports appended out
// of order (through POST /api/v1/events, which does not check them) are ignored by apply() and
// leave the book as it was; check_report() is what the API asks before appending one.
//
// Thread: a CommandBook is a plain value; one thread at a time. CommandsProjection is a Reducer:
// the reducer host calls it from its fusion thread (snapshot() also under the host's lock).
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "storage/events/event.h"
#include "storage/events/reducer.h"
#include "storage/events/status.h"

namespace hri {

enum class CommandKind { kCommand, kStop };
enum class CommandState { kIssued, kAccepted, kInProgress, kDone, kFailed, kCancelled };

std::string_view to_string(CommandKind k);
std::string_view to_string(CommandState s);  // "issued", "accepted", "in_progress", …
std::optional<CommandState> parse_command_state(std::string_view s);
bool is_final(CommandState s);  // done, failed, cancelled

// The report kinds, as the last part of their event type ("accepted" for command.accepted).
inline constexpr const char* kReportKinds[] = {"accepted", "progress", "done", "failed",
                                               "cancelled"};
bool is_report_kind(std::string_view kind);
// "command.accepted" → "accepted"; "" for a type that is no lifecycle report.
std::string_view report_kind_of(std::string_view type);

struct CommandReportEntry {
  std::int64_t seq = 0;  // of the report event
  std::string kind;      // accepted | progress | done | failed | cancelled
  std::string message;   // the navigation stack's text
  int step = 0;          // progress: step now running (1-based), 0 unknown
  double fraction = 0;   // progress: 0..1 of the whole command
  Micros at = 0;         // occurred_at of the report, µs
};

struct Command {
  std::string id;      // "cmd-<seq>" or "stop-<seq>"
  std::string action;  // command-table action; "stop" for a stop
  CommandKind kind = CommandKind::kCommand;
  CommandState status = CommandState::kIssued;
  std::int64_t issued_seq = 0;     // seq of the command.issued / command.stop event
  Micros issued_at = 0;            // its occurred_at, µs
  Mode mode = Mode::kLive;         // mode of the issuing event
  std::string session;             // session of the issuing event
  std::string text;                // what the robot understood ("bring cup 3 to you")
  std::vector<std::string> stops;  // a stop: the commands it preempts
  std::string stopped_by;          // a command: the stop that preempted it ("" none)
  nlohmann::json payload = nlohmann::json::object();  // the issuing event's payload
  std::vector<CommandReportEntry> reports;            // in log order
  std::int64_t updated_seq = 0;                       // last event that changed it
  Micros updated_at = 0;                              // its occurred_at, µs
};

nlohmann::json to_json(const Command& c);
Result<Command> command_from_json(const nlohmann::json& j);

class CommandBook {
 public:
  // Finished commands kept: a book that folds a robot's every command for months would grow
  // without end (and each reducer checkpoint serialises all of it), so once more than this many
  // commands are final (done, failed, cancelled), the oldest final ones leave the book. Commands
  // still running always stay. What left stays in the log (GET /api/v1/events?type=command.
  // issued). The bound depends only on the events folded, so replay keeps the same ones.
  static constexpr size_t kDefaultKeptFinal = 1000;
  explicit CommandBook(size_t kept_final = kDefaultKeptFinal) : kept_final_(kept_final) {}

  // Folds one event; true when it changed the book. Events of other types, duplicates (an id
  // issued again) and reports that check_report() refuses change nothing.
  bool apply(const Event& e);

  // Null for an unknown id.
  const Command* find(std::string_view id) const;

  // Whether a report of `kind` (accepted|progress|done|failed|cancelled) may come next for the
  // command: NotFound for an unknown id; InvalidArgument for an unknown kind, or for a report out
  // of lifecycle order, the message naming the command's current status and the reports allowed
  // now (none after done, failed or cancelled).
  Status check_report(std::string_view kind, std::string_view command_id) const;
  // The reports allowed next for `c` (empty when its status is final).
  static std::vector<std::string> allowed_reports(const Command& c);

  // The running command: the newest non-stop command whose status is not final (issued,
  // accepted or in_progress); null when none. One command runs at a time, except stop.
  const Command* current() const;

  // Commands in the order they were issued (those kept).
  const std::vector<std::string>& order() const { return order_; }
  size_t size() const { return order_.size(); }
  size_t final_count() const { return finals_; }
  std::int64_t last_seq() const { return last_seq_; }

  // Every command, newest first, until `fn` returns false.
  void visit_newest(const std::function<bool(const Command&)>& fn) const;
  nlohmann::json to_json() const;  // {"commands":[…in issue order…], "last_seq"}
  static Result<CommandBook> from_json(const nlohmann::json& j,
                                       size_t kept_final = kDefaultKeptFinal);

 private:
  void prune();  // the oldest final commands beyond kept_final_ leave

  size_t kept_final_ = kDefaultKeptFinal;
  std::map<std::string, Command, std::less<>> by_id_;
  std::vector<std::string> order_;  // ids by issued_seq
  size_t finals_ = 0;               // commands in by_id_ whose status is final
  std::int64_t last_seq_ = 0;       // last event that changed the book
};

// The projection "commands" (GET /api/v1/projections/commands, /api/v1/commands): the book.
class CommandsProjection final : public Reducer {
 public:
  static constexpr char kName[] = "commands";
  std::string_view name() const override { return kName; }
  void apply(const Event& e, std::vector<Event>* out) override;
  nlohmann::json snapshot() const override { return book_.to_json(); }
  Status restore(const nlohmann::json& snapshot) override;
  const CommandBook& book() const { return book_; }

 private:
  CommandBook book_;
};

}  // namespace hri
