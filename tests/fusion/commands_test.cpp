// The command book fold (fusion/commands.h): lifecycle, out-of-order and unknown reports, stop,
// and the snapshot round trip.
#include "fusion/commands.h"

#include <catch2/catch.hpp>
#include <string>

#include "storage/events/dialogue_events.h"

using namespace hri;

namespace {

constexpr Micros kT0 = 1'700'000'000'000'000;

Event issued(std::int64_t seq, const std::string& id, const std::string& action = "pick_up",
             Mode mode = Mode::kLive) {
  Event e;
  e.seq = seq;
  e.type = kCommandIssued;
  e.mode = mode;
  e.session = "s1";
  e.occurred_at = kT0 + seq;
  CommandIssued p;
  p.command_id = id;
  p.action = action;
  p.text = action + " cup 1";
  p.steps = {{"localise", "cup1"}, {"grasp", "cup1"}};
  e.payload = p;
  return e;
}

Event stop(std::int64_t seq, const std::string& id, std::vector<std::string> stops) {
  Event e;
  e.seq = seq;
  e.type = kCommandStop;
  e.session = "s1";
  e.occurred_at = kT0 + seq;
  CommandStop p;
  p.command_id = id;
  p.stops = std::move(stops);
  p.mode = "speech";
  p.trigger = "stop";
  p.confidence = 0.2;
  e.payload = p;
  return e;
}

Event report(std::int64_t seq, const std::string& kind, const std::string& id, int step = 0,
             double fraction = 0, const std::string& message = {}) {
  Event e;
  e.seq = seq;
  e.type = "command." + kind;
  e.session = "s1";
  e.occurred_at = kT0 + seq;
  e.payload = CommandReport{id, message, step, fraction};
  return e;
}

}  // namespace

TEST_CASE("A command goes issued, accepted, in_progress, done with each report recorded") {
  CommandBook book;
  REQUIRE(book.apply(issued(5, "cmd-4")));
  REQUIRE(book.find("cmd-4")->status == CommandState::kIssued);
  REQUIRE(book.current() == book.find("cmd-4"));
  REQUIRE(book.check_report("accepted", "cmd-4").ok());
  REQUIRE(book.apply(report(6, "accepted", "cmd-4")));
  REQUIRE(book.find("cmd-4")->status == CommandState::kAccepted);
  REQUIRE(book.apply(report(7, "progress", "cmd-4", 1, 0.5, "localised")));
  REQUIRE(book.apply(report(8, "progress", "cmd-4", 2, 1.0)));
  REQUIRE(book.find("cmd-4")->status == CommandState::kInProgress);
  REQUIRE(book.apply(report(9, "done", "cmd-4")));
  const Command* c = book.find("cmd-4");
  CHECK(c->status == CommandState::kDone);
  CHECK(c->issued_seq == 5);
  CHECK(c->action == "pick_up");
  CHECK(c->mode == Mode::kLive);
  CHECK(c->session == "s1");
  REQUIRE(c->reports.size() == 4);
  CHECK(c->reports[1].kind == "progress");
  CHECK(c->reports[1].message == "localised");
  CHECK(c->reports[1].step == 1);
  CHECK(c->reports[1].fraction == Approx(0.5));
  CHECK(c->reports[1].seq == 7);
  CHECK(c->reports[1].at == kT0 + 7);
  CHECK(c->updated_seq == 9);
  CHECK(book.current() == nullptr);
  CHECK(book.last_seq() == 9);
}

TEST_CASE("Out-of-order reports are refused by check_report and ignored by apply") {
  CommandBook book;
  REQUIRE(book.apply(issued(1, "cmd-1")));
  Status s = book.check_report("done", "cmd-1");
  REQUIRE(s.code() == Status::Code::kInvalidArgument);
  CHECK(s.message().find("is issued") != std::string::npos);
  CHECK(s.message().find("allowed now: accepted, failed, cancelled") != std::string::npos);
  CHECK_FALSE(book.apply(report(2, "done", "cmd-1")));
  CHECK_FALSE(book.apply(report(2, "progress", "cmd-1")));
  CHECK(book.find("cmd-1")->reports.empty());
  CHECK(book.last_seq() == 1);

  REQUIRE(book.apply(report(3, "accepted", "cmd-1")));
  CHECK(book.check_report("accepted", "cmd-1").code() == Status::Code::kInvalidArgument);
  REQUIRE(book.apply(report(4, "done", "cmd-1")));
  for (const char* kind : kReportKinds) {
    Status after = book.check_report(kind, "cmd-1");
    REQUIRE(after.code() == Status::Code::kInvalidArgument);
    CHECK(after.message().find("no report is allowed after done") != std::string::npos);
    CHECK_FALSE(book.apply(report(5, kind, "cmd-1")));
  }
  CHECK(book.find("cmd-1")->reports.size() == 2);
}

TEST_CASE("A report for an unknown command is NotFound and changes nothing") {
  CommandBook book;
  REQUIRE(book.apply(issued(1, "cmd-1")));
  CHECK(book.check_report("accepted", "cmd-9").code() == Status::Code::kNotFound);
  CHECK_FALSE(book.apply(report(2, "accepted", "cmd-9")));
  CHECK(book.check_report("finished", "cmd-1").code() == Status::Code::kInvalidArgument);
  CHECK(book.find("cmd-9") == nullptr);
  CHECK(book.last_seq() == 1);
}

TEST_CASE("A stop is acknowledged then done, and marks the command it preempts") {
  CommandBook book;
  REQUIRE(book.apply(issued(1, "cmd-1", "go_to")));
  REQUIRE(book.apply(report(2, "accepted", "cmd-1")));
  REQUIRE(book.apply(stop(3, "stop-3", {"cmd-1"})));
  const Command* s = book.find("stop-3");
  REQUIRE(s != nullptr);
  CHECK(s->kind == CommandKind::kStop);
  CHECK(s->action == "stop");
  CHECK(book.find("cmd-1")->stopped_by == "stop-3");
  // The stop is not "the running command"; the preempted one still is until it is cancelled.
  CHECK(book.current() == book.find("cmd-1"));
  CHECK(book.check_report("progress", "stop-3").code() == Status::Code::kInvalidArgument);
  CHECK(book.check_report("done", "stop-3").code() == Status::Code::kInvalidArgument);
  CHECK(book.check_report("cancelled", "stop-3").code() == Status::Code::kInvalidArgument);
  REQUIRE(book.apply(report(4, "accepted", "stop-3")));
  REQUIRE(book.apply(report(5, "cancelled", "cmd-1", 0, 0, "stopped")));
  REQUIRE(book.apply(report(6, "done", "stop-3")));
  CHECK(book.find("stop-3")->status == CommandState::kDone);
  CHECK(book.find("cmd-1")->status == CommandState::kCancelled);
  CHECK(book.current() == nullptr);
}

TEST_CASE("Cancelled is allowed from issued, accepted and in_progress only") {
  CommandBook book;
  REQUIRE(book.apply(issued(1, "a")));
  REQUIRE(book.apply(issued(2, "b")));
  REQUIRE(book.apply(issued(3, "c")));
  REQUIRE(book.apply(report(4, "accepted", "b")));
  REQUIRE(book.apply(report(5, "accepted", "c")));
  REQUIRE(book.apply(report(6, "progress", "c")));
  for (const char* id : {"a", "b", "c"}) {
    REQUIRE(book.check_report("cancelled", id).ok());
    REQUIRE(book.apply(report(7, "cancelled", id)));
  }
  CHECK(book.check_report("cancelled", "a").code() == Status::Code::kInvalidArgument);
}

TEST_CASE("An id issued twice and events of other types change nothing") {
  CommandBook book;
  REQUIRE(book.apply(issued(1, "cmd-1")));
  CHECK_FALSE(book.apply(issued(2, "cmd-1", "turn")));
  CHECK(book.find("cmd-1")->action == "pick_up");
  Event other;
  other.seq = 3;
  other.type = "speech.utterance";
  CHECK_FALSE(book.apply(other));
  CHECK(book.size() == 1);
}

TEST_CASE("The snapshot round trip gives an equal book and the projection restores it") {
  CommandsProjection p;
  std::vector<Event> out;
  p.apply(issued(1, "cmd-1", "bring", Mode::kSimulated), &out);
  p.apply(report(2, "accepted", "cmd-1"), &out);
  p.apply(report(3, "progress", "cmd-1", 1, 0.25, "grasping"), &out);
  p.apply(stop(4, "stop-4", {"cmd-1"}), &out);
  p.apply(issued(5, "cmd-5"), &out);
  CHECK(out.empty());
  const nlohmann::json snap = p.snapshot();
  auto back = CommandBook::from_json(snap);
  REQUIRE(back.ok());
  CHECK(back->to_json() == snap);
  CHECK(back->find("cmd-1")->mode == Mode::kSimulated);
  CHECK(back->current()->id == "cmd-5");

  CommandsProjection q;
  REQUIRE(q.restore(snap).ok());
  CHECK(q.snapshot() == snap);
  // The restored fold goes on exactly as the original does.
  p.apply(report(6, "cancelled", "cmd-1", 0, 0, "stopped"), &out);
  q.apply(report(6, "cancelled", "cmd-1", 0, 0, "stopped"), &out);
  CHECK(q.snapshot() == p.snapshot());

  CHECK(q.restore({{"commands", 3}, {"last_seq", 1}}).code() == Status::Code::kCorruption);
  CHECK(q.restore(nlohmann::json::array()).code() == Status::Code::kCorruption);
}

TEST_CASE("The book keeps every running command and only the newest final ones") {
  CommandBook book(3);
  // cmd-1 never finishes; cmd-2 .. cmd-7 each issued and done.
  book.apply(issued(1, "cmd-1"));
  std::int64_t seq = 2;
  for (int i = 2; i <= 7; ++i) {
    const std::string id = "cmd-" + std::to_string(i);
    book.apply(issued(seq++, id));
    book.apply(report(seq++, "accepted", id));
    book.apply(report(seq++, "done", id));
  }
  CHECK(book.final_count() == 3);
  CHECK(book.size() == 4);
  CHECK(book.find("cmd-1") != nullptr);  // still running: never pruned
  for (const char* gone : {"cmd-2", "cmd-3", "cmd-4"}) CHECK(book.find(gone) == nullptr);
  CHECK(book.order() == std::vector<std::string>{"cmd-1", "cmd-5", "cmd-6", "cmd-7"});
  CHECK(book.current()->id == "cmd-1");
  // A report for a command that left the book is refused as for an unknown one.
  CHECK(book.check_report("done", "cmd-2").code() == Status::Code::kNotFound);
  // A snapshot saved with a larger bound is cut to this one's on restore.
  auto small = CommandBook::from_json(book.to_json(), 1);
  REQUIRE(small.ok());
  CHECK(small->order() == std::vector<std::string>{"cmd-1", "cmd-7"});
}

TEST_CASE("A book folding many commands stays bounded and its snapshot with it") {
  CommandsProjection p;
  std::vector<Event> out;
  std::int64_t seq = 1;
  const auto run = [&](int n) {
    for (int i = 0; i < n; ++i) {
      const std::string id = "cmd-" + std::to_string(seq);
      p.apply(issued(seq++, id), &out);
      p.apply(report(seq++, "accepted", id), &out);
      p.apply(report(seq++, "progress", id, 1, 0.5, "grasping"), &out);
      p.apply(report(seq++, "done", id), &out);
    }
  };
  run(CommandBook::kDefaultKeptFinal);
  const size_t full = p.snapshot().dump().size();
  CHECK(p.book().size() == CommandBook::kDefaultKeptFinal);
  run(2000);
  CHECK(p.book().size() == CommandBook::kDefaultKeptFinal);
  // The newest is the last one issued; the oldest kept is the 1000th from the end.
  CHECK(p.book().order().back() == "cmd-" + std::to_string(seq - 4));
  CHECK(p.book().order().front() ==
        "cmd-" +
            std::to_string(seq - 4 * static_cast<std::int64_t>(CommandBook::kDefaultKeptFinal)));
  // Same shape of commands, larger seqs: the snapshot grows by digits, not by commands.
  CHECK(p.snapshot().dump().size() < full * 11 / 10);
  CommandsProjection q;
  REQUIRE(q.restore(p.snapshot()).ok());
  CHECK(q.snapshot() == p.snapshot());
}
