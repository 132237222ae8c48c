#include "server/replay.h"

#include <catch2/catch.hpp>
#include <fstream>

#include "server/reducers.h"
#include "storage/chain.h"
#include "storage/event_log.h"
#include "storage/reducer_host.h"
#include "tests/test_util.h"

using namespace hri;
using hri::test::TempDir;

namespace {

// Every `every`-th test.sample derives a test.decision {count, at}; every test.personal derives a
// copy of itself (its personal name sealed again under the person's key) and a test.decision.
class Decider final : public Reducer {
 public:
  explicit Decider(std::int64_t every) : every_(every) {}
  std::string_view name() const override { return "decider"; }
  void apply(const Event& e, std::vector<Event>* out) override {
    if (e.type == "test.sample") {
      if (++count_ % every_ != 0) return;
      Event d;
      d.type = "test.decision";
      d.payload = {{"count", count_}, {"at", e.occurred_at}};
      out->push_back(d);
    } else if (e.type == "test.personal" && e.source != "reducer:decider") {
      Event copy;
      copy.type = "test.personal";
      copy.user_id = e.user_id;
      copy.payload = {{"name", e.payload["name"]}, {"note", "seen"}};
      out->push_back(copy);
      Event d;
      d.type = "test.decision";
      d.user_id = e.user_id;
      d.payload = {{"count", ++count_}};
      out->push_back(d);
    }
  }
  nlohmann::json snapshot() const override { return {{"count", count_}}; }
  Status restore(const nlohmann::json& s) override {
    count_ = s["count"];
    return Status::Ok();
  }

 private:
  std::int64_t every_;
  std::int64_t count_ = 0;
};

ReducerFactory with_decider(std::int64_t every) {
  return [every](const Config& cfg) {
    auto r = make_reducers(cfg);
    r.push_back(std::make_unique<Decider>(every));
    return r;
  };
}

Event personal(const std::string& user, const std::string& name, Micros at) {
  Event e;
  e.type = "test.personal";
  e.source = "test";
  e.session = "s1";
  e.user_id = user;
  e.occurred_at = at;
  e.payload = {{"name", name}};
  return e;
}

std::unique_ptr<EventLog> open_log(const std::string& path) {
  LogOptions lo;
  lo.path = path;
  auto log = EventLog::open(lo, test::catalogue());
  REQUIRE(log.ok());
  return std::move(log).value();
}

// Records a session the way serve does: a host running make_reducers plus a Decider appends its
// derived events after each input. Returns the log still open.
void record(EventLog& log, std::int64_t every, const std::vector<Event>& inputs) {
  ReducerHost host(log, {});
  for (auto& r : with_decider(every)(Config{})) host.add(std::move(r));
  for (const Event& e : inputs) {
    REQUIRE(log.append({e}).ok());
    while (host.applied_seq() < log.last_seq()) REQUIRE(host.run_until(0).ok());
  }
}

std::vector<Event> samples(int n) {
  std::vector<Event> v;
  for (int i = 1; i <= n; ++i) v.push_back(test::sample(i));
  return v;
}

ReplayOptions options(std::int64_t every) {
  ReplayOptions o;
  o.reducers = with_decider(every);
  o.catalogue = &test::catalogue();
  return o;
}

std::vector<std::int64_t> decision_seqs(EventLog& log) {
  Query q;
  q.types = {"test.decision"};
  auto r = log.read(q);
  REQUIRE(r.ok());
  std::vector<std::int64_t> seqs;
  for (const auto& e : *r) seqs.push_back(e.seq);
  return seqs;
}

}  // namespace

TEST_CASE("A recorded session replays with no difference", "[replay]") {
  TempDir dir;
  const std::string db = dir.file("log.db");
  {
    auto log = open_log(db);
    record(*log, 3, samples(30));
    CHECK(decision_seqs(*log).size() == 10);
  }
  std::vector<ReplayProgress> seen;
  auto r = replay_log(db, options(3), [&](const ReplayProgress& p) { seen.push_back(p); });
  REQUIRE(r.ok());
  CHECK(r->kind == "log");
  CHECK(r->decisions == 10);
  CHECK(r->same == 10);
  CHECK(r->mismatches() == 0);
  CHECK(r->erased == 0);
  CHECK(r->differences.empty());
  // 30 inputs, 10 decisions and the log.checkpoint written at close.
  CHECK(r->events == r->last_seq);
  CHECK(r->events == 41);
  REQUIRE_FALSE(seen.empty());
  CHECK(seen.back().applied == seen.back().total);
  CHECK(r->reducers.back() == "decider");
}

TEST_CASE("Reducers that now decide differently give differences with both sides", "[replay]") {
  TempDir dir;
  const std::string db = dir.file("log.db");
  {
    auto log = open_log(db);
    record(*log, 3, samples(12));  // decisions after samples 3, 6, 9, 12: counts 3, 6, 9, 12
  }
  // Every 4th instead: decisions after samples 4, 8, 12. The ids are those of the cause, so the
  // one after sample 12 matches the recorded one (same count 12, same cause) and the others are
  // missing (3, 6, 9) or extra (4, 8).
  auto r = replay_log(db, options(4));
  REQUIRE(r.ok());
  CHECK(r->same == 1);
  CHECK(r->missing == 3);
  CHECK(r->extra == 2);
  CHECK(r->differ == 0);
  CHECK(r->decisions == 6);
  CHECK(r->mismatches() == 5);
  REQUIRE(r->differences.size() == 5);
  for (size_t i = 1; i < r->differences.size(); ++i)
    CHECK(r->differences[i - 1].seq <= r->differences[i].seq);
  const ReplayDifference& first = r->differences.front();
  CHECK(first.kind == ReplayDifference::Kind::kMissing);
  REQUIRE(first.recorded);
  CHECK(first.recorded->payload["count"] == 3);
  auto lines = describe_difference(first);
  REQUIRE(lines.size() == 1);
  CHECK(lines[0].find("recorded, not re-derived") != std::string::npos);
  nlohmann::json j = to_json(*r);
  CHECK(j["mismatches"] == 5);
  CHECK(j["differences"][0]["recorded"]["payload"]["count"] == 3);
}

TEST_CASE("A decision re-derived with another payload differs field by field", "[replay]") {
  // A Decider that writes its count doubled: same ids, other payloads.
  class Doubler final : public Reducer {
   public:
    std::string_view name() const override { return "decider"; }
    void apply(const Event& e, std::vector<Event>* out) override {
      if (e.type != "test.sample" || ++count_ % 3 != 0) return;
      Event d;
      d.type = "test.decision";
      d.payload = {{"count", 2 * count_}, {"at", e.occurred_at}};
      out->push_back(d);
    }
    nlohmann::json snapshot() const override { return {{"count", count_}}; }
    Status restore(const nlohmann::json&) override { return Status::Ok(); }

   private:
    std::int64_t count_ = 0;
  };
  TempDir dir;
  const std::string db = dir.file("log.db");
  {
    auto log = open_log(db);
    record(*log, 3, samples(6));
  }
  ReplayOptions o = options(3);
  o.reducers = [](const Config&) {
    std::vector<std::unique_ptr<Reducer>> r;
    r.push_back(std::make_unique<Doubler>());
    return r;
  };
  auto r = replay_log(db, o);
  REQUIRE(r.ok());
  CHECK(r->differ == 2);
  CHECK(r->mismatches() == 2);
  REQUIRE(r->differences.size() == 2);
  const ReplayDifference& d = r->differences[0];
  CHECK(d.kind == ReplayDifference::Kind::kDiffer);
  CHECK(d.fields == std::vector<std::string>{"payload"});
  REQUIRE(d.recorded);
  REQUIRE(d.replayed);
  CHECK(d.recorded->payload["count"] == 3);
  CHECK(d.replayed->payload["count"] == 6);
  auto lines = describe_difference(d);
  REQUIRE(lines.size() == 1);
  CHECK(lines[0] == "payload.count: 3 → 6");
}

TEST_CASE("An export file replays the same as its SQLite log", "[replay]") {
  TempDir dir;
  const std::string db = dir.file("log.db");
  {
    auto log = open_log(db);
    record(*log, 3, samples(30));
  }
  ExportOptions eo;
  eo.path = db;
  eo.out = dir.file("export.db");
  REQUIRE(export_log(eo).ok());
  auto from_log = replay_log(db, options(3));
  auto from_export = replay_log(eo.out, options(3));
  REQUIRE(from_log.ok());
  REQUIRE(from_export.ok());
  CHECK(from_export->kind == "export");
  CHECK(from_export->exported_range == "1.." + std::to_string(from_log->last_seq));
  CHECK(from_export->decisions == from_log->decisions);
  CHECK(from_export->same == from_log->same);
  CHECK(from_export->mismatches() == 0);
  // The changed configuration is caught in the export as in the log.
  auto changed = replay_log(eo.out, options(4));
  REQUIRE(changed.ok());
  CHECK(changed->mismatches() == replay_log(db, options(4))->mismatches());
  CHECK(changed->mismatches() > 0);
}

TEST_CASE("An erased person's decisions count as erased, not as differences", "[replay]") {
  TempDir dir;
  const std::string db = dir.file("log.db");
  const Micros t0 = 1'700'000'000'000'000;
  {
    auto log = open_log(db);
    record(*log, 3,
           {personal("ann", "Ann", t0), personal("bob", "Bob", t0 + 1), test::sample(1, t0 + 2),
            test::sample(2, t0 + 3), test::sample(3, t0 + 4), personal("ann", "Ann B.", t0 + 5)});
    REQUIRE(log->shred_key("ann").ok());
  }
  auto r = replay_log(db, options(3));
  REQUIRE(r.ok());
  // ann: 2 inputs × (a personal copy + a decision); bob: 2 the same; the sample decision: 1.
  CHECK(r->decisions == 7);
  CHECK(r->erased == 4);
  CHECK(r->same == 3);
  CHECK(r->mismatches() == 0);
}

TEST_CASE("The from and to seqs limit the decisions compared", "[replay]") {
  TempDir dir;
  const std::string db = dir.file("log.db");
  std::vector<std::int64_t> seqs;
  {
    auto log = open_log(db);
    record(*log, 3, samples(30));
    seqs = decision_seqs(*log);
  }
  REQUIRE(seqs.size() == 10);
  ReplayOptions o = options(3);
  o.from_seq = seqs[1];
  o.to_seq = seqs[3];
  auto r = replay_log(db, o);
  REQUIRE(r.ok());
  CHECK(r->decisions == 3);
  CHECK(r->same == 3);
  CHECK(r->from_seq == seqs[1]);
  CHECK(r->to_seq == seqs[3]);
  CHECK(r->events == seqs[3]);  // the reducers stop at to_seq

  // In a changed configuration only the range's differences count: decisions of samples 4 and 8
  // would be extra, those of 3, 6 and 9 missing; [seqs[1], seqs[3]] holds the recorded decisions
  // of samples 6, 9 and 12, and the causes of the extras of samples 8 and 12 (12 matches).
  o.reducers = with_decider(4);
  auto c = replay_log(db, o);
  REQUIRE(c.ok());
  CHECK(c->missing == 2);
  CHECK(c->extra == 1);
  CHECK(c->same == 1);

  o.to_seq = seqs.back() + 1000;
  auto outside = replay_log(db, o);
  REQUIRE_FALSE(outside.ok());
  CHECK(outside.status().code() == Status::Code::kInvalidArgument);
  CHECK(outside.status().message().find("outside the events of " + db) != std::string::npos);
}

TEST_CASE("Replay names a file that is missing or not a log, and never writes to it", "[replay]") {
  TempDir dir;
  auto missing = replay_log(dir.file("nope.db"), options(3));
  REQUIRE_FALSE(missing.ok());
  CHECK(missing.status().code() == Status::Code::kNotFound);
  CHECK(missing.status().message().find(dir.file("nope.db")) != std::string::npos);

  const std::string text = dir.file("notes.txt");
  std::ofstream(text) << "not a database at all, just some words in a file\n";
  auto bad = replay_log(text, options(3));
  REQUIRE_FALSE(bad.ok());
  CHECK(bad.status().message().find(text) != std::string::npos);

  const std::string db = dir.file("log.db");
  {
    auto log = open_log(db);
    record(*log, 3, samples(9));
  }
  std::ifstream before_in(db, std::ios::binary);
  std::string before((std::istreambuf_iterator<char>(before_in)), {});
  ReplayOptions o = options(4);
  o.verify = true;
  auto r = replay_log(db, o);
  REQUIRE(r.ok());
  REQUIRE(r->verify);
  CHECK(r->verify->ok);
  CHECK(r->verify->events == r->last_seq);
  std::ifstream after_in(db, std::ios::binary);
  std::string after((std::istreambuf_iterator<char>(after_in)), {});
  CHECK(before == after);
}
