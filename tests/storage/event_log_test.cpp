#include "storage/event_log.h"

#include <sqlite3.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <cctype>
#include <fstream>
#include <future>
#include <set>
#include <sstream>
#include <thread>

#include "storage/chain.h"
#include "tests/test_util.h"

using namespace hri;
using hri::test::TempDir;

namespace {

std::unique_ptr<EventLog> open_log(const std::string& path, LogOptions o = {}) {
  o.path = path;
  auto r = EventLog::open(o, test::catalogue());
  REQUIRE(r.ok());
  return std::move(r.value());
}

std::vector<Event> samples(int from, int n) {
  std::vector<Event> out;
  for (int i = from; i < from + n; ++i) out.push_back(test::sample(i));
  return out;
}

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Runs SQL on the file directly, as someone with the file (not hri) would.
int raw_exec(const std::string& path, const std::string& sql, std::string* err = nullptr) {
  sqlite3* db = nullptr;
  sqlite3_open(path.c_str(), &db);
  char* msg = nullptr;
  int rc = sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &msg);
  if (err && msg) *err = msg;
  sqlite3_free(msg);
  sqlite3_close(db);
  return rc;
}

}  // namespace

TEST_CASE("AppendAssignsGapFreeSeqsAndReadsBack", "[event_log]") {
  TempDir dir;
  auto log = open_log(dir.file("log.db"));
  auto r1 = log->append(samples(0, 3));
  REQUIRE(r1.ok());
  CHECK(r1->seqs == std::vector<std::int64_t>{1, 2, 3});
  auto r2 = log->append(samples(3, 2));
  REQUIRE(r2.ok());
  CHECK(r2->seqs == std::vector<std::int64_t>{4, 5});
  CHECK(log->last_seq() == 5);

  auto all = log->read({});
  REQUIRE(all.ok());
  REQUIRE(all->size() == 5);
  for (size_t i = 0; i < all->size(); ++i) {
    const Event& e = (*all)[i];
    CHECK(e.seq == static_cast<std::int64_t>(i + 1));
    CHECK(e.payload["n"] == static_cast<int>(i));
    CHECK(e.type == "test.sample");
    CHECK(e.id.size() == 36);
    CHECK(e.hash.size() == 64);
    CHECK(e.recorded_at > 0);
  }
  // Generated ids are time-ordered.
  for (size_t i = 1; i < all->size(); ++i) CHECK((*all)[i - 1].id < (*all)[i].id);
}

TEST_CASE("AppendedEventsSurviveReopen", "[event_log]") {
  TempDir dir;
  std::string head;
  {
    auto log = open_log(dir.file("log.db"));
    REQUIRE(log->append(samples(0, 10)).ok());
    head = log->head_hash();
  }
  auto log = open_log(dir.file("log.db"));
  // The close appended a signed checkpoint after the 10 events.
  CHECK(log->last_seq() == 11);
  auto last = log->get(11);
  REQUIRE(last.ok());
  CHECK(last->type == "log.checkpoint");
  CHECK(last->payload["head_seq"] == 10);
  CHECK(last->payload["head_hash"] == head);
  auto r = log->append(samples(10, 1));
  REQUIRE(r.ok());
  CHECK(r->seqs == std::vector<std::int64_t>{12});
}

TEST_CASE("RepeatedIdIsIdempotentAndReturnsTheOriginalSeq", "[event_log]") {
  TempDir dir;
  auto log = open_log(dir.file("log.db"));
  Event e = test::sample(7);
  e.id = new_uuid_v7();
  auto first = log->append({e});
  REQUIRE(first.ok());
  REQUIRE(log->append(samples(0, 2)).ok());
  auto again = log->append({e});
  REQUIRE(again.ok());
  CHECK(again->seqs == first->seqs);
  // Within one batch too; and the next new event still gets the next seq.
  Event f = test::sample(8);
  f.id = new_uuid_v7();
  auto both = log->append({f, f, test::sample(9)});
  REQUIRE(both.ok());
  CHECK(both->seqs == std::vector<std::int64_t>{4, 4, 5});
  CHECK(log->last_seq() == 5);
  // Upper-case ids are the same id.
  Event g = e;
  std::transform(g.id.begin(), g.id.end(), g.id.begin(), ::toupper);
  auto parsed = event_from_json(to_json(g));
  REQUIRE(parsed.ok());
  auto upper = log->append({*parsed});
  REQUIRE(upper.ok());
  CHECK(upper->seqs == first->seqs);
}

TEST_CASE("InvalidBatchAppendsNothingAndNamesTheField", "[event_log]") {
  TempDir dir;
  auto log = open_log(dir.file("log.db"));
  REQUIRE(log->append(samples(0, 1)).ok());
  auto batch = samples(1, 3);
  batch[1].payload["n"] = -4;
  auto r = log->append(batch);
  REQUIRE_FALSE(r.ok());
  CHECK(r.status().code() == Status::Code::kInvalidArgument);
  CHECK(r.status().field() == "/1/payload/n");
  CHECK_THAT(r.status().message(), Catch::Contains(">= 0"));

  Event unknown = test::sample(1);
  unknown.type = "no.such.type";
  r = log->append({unknown});
  REQUIRE_FALSE(r.ok());
  CHECK(r.status().field() == "/type");
  CHECK_THAT(r.status().message(), Catch::Contains("unknown event type 'no.such.type'"));

  Event badver = test::sample(1);
  badver.schema_version = 9;
  r = log->append({badver});
  REQUIRE_FALSE(r.ok());
  CHECK(r.status().field() == "/schema_version");
  CHECK(log->last_seq() == 1);
}

TEST_CASE("ReadFiltersByTypeUserTimeAndRange", "[event_log]") {
  TempDir dir;
  auto log = open_log(dir.file("log.db"));
  std::vector<Event> batch;
  for (int i = 0; i < 20; ++i) {
    Event e = test::sample(i, 1000 + i);
    if (i % 2) e.user_id = "alice";
    if (i % 5 == 0) {
      e.type = "test.personal";
      e.payload = {{"name", "N" + std::to_string(i)}};
    }
    batch.push_back(e);
  }
  REQUIRE(log->append(batch).ok());

  Query q;
  q.types = {"test.personal"};
  auto r = log->read(q);
  REQUIRE(r.ok());
  CHECK(r->size() == 4);

  q = {};
  q.types = {"test.*"};
  CHECK(log->read(q)->size() == 20);
  q.types = {"test.s*"};
  CHECK(log->read(q)->size() == 16);

  q = {};
  q.user = "alice";
  r = log->read(q);
  REQUIRE(r.ok());
  CHECK(r->size() == 10);
  for (const auto& e : *r) CHECK(e.user_id == std::optional<std::string>("alice"));

  q = {};
  q.from = 1005;
  q.to = 1010;
  r = log->read(q);
  REQUIRE(r->size() == 5);
  CHECK(r->front().occurred_at == 1005);
  CHECK(r->back().occurred_at == 1009);

  q = {};
  q.after = 15;
  q.limit = 3;
  r = log->read(q);
  REQUIRE(r->size() == 3);
  CHECK(r->front().seq == 16);
  CHECK(r->back().seq == 18);
}

TEST_CASE("SubscriptionDeliversStoredThenLiveWithoutGapOrDuplicate", "[event_log][subscribe]") {
  TempDir dir;
  LogOptions o;
  o.subscription_buffer = 16;  // small, so the subscriber overflows and catches up from the file
  o.checkpoint_every = 0;
  auto log = open_log(dir.file("log.db"), o);
  REQUIRE(log->append(samples(0, 500)).ok());

  const int kTotal = 3000;
  EventLog::SubscribeOptions so;
  so.after = 0;
  auto sub = log->subscribe(so);
  std::thread producer([&] {
    for (int i = 500; i < kTotal; i += 25) REQUIRE(log->append(samples(i, 25)).ok());
  });
  std::vector<std::int64_t> got;
  while (got.size() < static_cast<size_t>(kTotal)) {
    auto r = sub->next(7, std::chrono::milliseconds(5000));
    REQUIRE(r.ok());
    REQUIRE_FALSE(r->empty());
    for (const auto& e : *r) got.push_back(e->seq);
  }
  producer.join();
  for (int i = 0; i < kTotal; ++i) REQUIRE(got[i] == i + 1);
  // Caught up: the next poll switches to live, and later events come from the live buffer.
  auto none = sub->next(10, std::chrono::milliseconds(20));
  REQUIRE(none.ok());
  CHECK(none->empty());
  CHECK_FALSE(sub->catching_up());
  REQUIRE(log->append(samples(kTotal, 3)).ok());
  auto live = sub->next(10, std::chrono::milliseconds(5000));
  REQUIRE(live.ok());
  REQUIRE(live->size() == 3);
  CHECK((*live)[0]->seq == kTotal + 1);
  CHECK_FALSE(sub->catching_up());
}

TEST_CASE("FilteredSubscriptionSeesOnlyItsTypes", "[event_log][subscribe]") {
  TempDir dir;
  auto log = open_log(dir.file("log.db"));
  EventLog::SubscribeOptions so;
  so.types = {"test.personal"};
  auto sub = log->subscribe(so);
  std::vector<Event> batch = samples(0, 5);
  Event p = test::sample(0);
  p.type = "test.personal";
  p.payload = {{"name", "x"}};
  batch.push_back(p);
  REQUIRE(log->append(batch).ok());
  auto r = sub->next(10, std::chrono::milliseconds(2000));
  REQUIRE(r.ok());
  REQUIRE(r->size() == 1);
  CHECK((*r)[0]->seq == 6);
  CHECK((*r)[0]->payload["name"] == "x");  // live events arrive decrypted, like reads
}

TEST_CASE("SubscriberThatFallsBehindFailsWhenAskedTo", "[event_log][subscribe]") {
  TempDir dir;
  LogOptions o;
  o.subscription_buffer = 8;
  auto log = open_log(dir.file("log.db"), o);
  EventLog::SubscribeOptions so;
  so.fail_when_behind = true;
  auto sub = log->subscribe(so);
  auto first = sub->next(10, std::chrono::milliseconds(10));  // catch up (nothing) and go live
  REQUIRE(first.ok());
  REQUIRE_FALSE(sub->catching_up());
  REQUIRE(log->append(samples(0, 50)).ok());
  auto r = sub->next(100, std::chrono::milliseconds(100));
  REQUIRE_FALSE(r.ok());
  CHECK(r.status().code() == Status::Code::kBusy);
  CHECK_THAT(r.status().message(), Catch::Contains("behind"));
}

TEST_CASE("ClosingTheLogEndsSubscriptions", "[event_log][subscribe]") {
  TempDir dir;
  auto log = open_log(dir.file("log.db"));
  auto sub = log->subscribe({});
  std::thread waiter([&] {
    for (;;) {
      auto r = sub->next(10, std::chrono::milliseconds(5000));
      if (!r.ok()) {
        CHECK(r.status().code() == Status::Code::kUnavailable);
        return;
      }
    }
  });
  log->close();
  waiter.join();
  auto r = log->append(samples(0, 1));
  REQUIRE_FALSE(r.ok());
  CHECK(r.status().code() == Status::Code::kUnavailable);
}

TEST_CASE("EventsTableRefusesUpdateAndDelete", "[event_log][append_only]") {
  TempDir dir;
  std::string path = dir.file("log.db");
  {
    auto log = open_log(path);
    REQUIRE(log->append(samples(0, 3)).ok());
  }
  std::string err;
  CHECK(raw_exec(path, "UPDATE events SET payload='{\"n\":99}' WHERE seq=2", &err) != SQLITE_OK);
  CHECK_THAT(err, Catch::Contains("append-only"));
  CHECK(raw_exec(path, "DELETE FROM events WHERE seq=3", &err) != SQLITE_OK);
  CHECK_THAT(err, Catch::Contains("append-only"));
  VerifyOptions vo;
  vo.path = path;
  auto rep = verify_log(vo);
  REQUIRE(rep.ok());
  CHECK(rep->ok);
}

TEST_CASE("ConcurrentAppendersAreGroupCommitted", "[event_log]") {
  TempDir dir;
  LogOptions o;
  o.checkpoint_every = 0;
  auto log = open_log(dir.file("log.db"), o);
  std::vector<std::thread> threads;
  std::mutex mu;
  std::set<std::int64_t> acked;
  for (int t = 0; t < 8; ++t) {
    threads.emplace_back([&, t] {
      for (int i = 0; i < 50; ++i) {
        auto r = log->append(samples(t * 1000 + i, 2));
        REQUIRE(r.ok());
        std::lock_guard<std::mutex> l(mu);
        acked.insert(r->seqs.begin(), r->seqs.end());
      }
    });
  }
  for (auto& t : threads) t.join();
  CHECK(acked.size() == 800);
  CHECK(*acked.begin() == 1);
  CHECK(*acked.rbegin() == 800);
  // Fewer transactions than batches: appends waiting together were committed together.
  CHECK(log->stats().transactions < 400);
}

TEST_CASE("FullQueueGivesBusyAndStorageFailureAppendsNothing", "[event_log][backpressure]") {
  TempDir dir;
  std::string path = dir.file("log.db");
  LogOptions o;
  o.queue_capacity = 10;
  o.checkpoint_every = 0;
  auto log = open_log(path, o);
  REQUIRE(log->append(samples(0, 1)).ok());

  // Another process holds the write lock: the writer stalls on its busy timeout (5 s) and fails.
  sqlite3* other = nullptr;
  sqlite3_open(path.c_str(), &other);
  REQUIRE(sqlite3_exec(other, "BEGIN IMMEDIATE", nullptr, nullptr, nullptr) == SQLITE_OK);

  std::promise<Status> first_done;
  REQUIRE(log->append_async(samples(1, 5),
                            [&](Result<AppendResult> r) { first_done.set_value(r.status()); })
              .ok());
  // The writer has taken the first batch; queue more until the bound is hit.
  Status busy;
  std::vector<std::future<Status>> pending;
  for (int i = 0; i < 20 && busy.ok(); ++i) {
    auto p = std::make_shared<std::promise<Status>>();
    pending.push_back(p->get_future());
    busy = log->append_async(samples(100 + i, 5),
                             [p](Result<AppendResult> r) { p->set_value(r.status()); });
    if (!busy.ok()) pending.pop_back();
  }
  CHECK(busy.code() == Status::Code::kBusy);
  CHECK_THAT(busy.message(), Catch::Contains("queue is full"));

  Status s = first_done.get_future().get();
  CHECK(s.code() == Status::Code::kIoError);
  sqlite3_exec(other, "ROLLBACK", nullptr, nullptr, nullptr);
  sqlite3_close(other);
  for (auto& f : pending) f.get();  // these may succeed or fail; each gets an answer

  // Whatever failed left nothing behind: seqs stay gap-free and the chain verifies.
  auto r = log->append(samples(500, 1));
  REQUIRE(r.ok());
  auto all = log->read({});
  REQUIRE(all.ok());
  for (size_t i = 0; i < all->size(); ++i) CHECK((*all)[i].seq == static_cast<std::int64_t>(i + 1));
  log->close();
  VerifyOptions vo;
  vo.path = path;
  auto rep = verify_log(vo);
  REQUIRE(rep.ok());
  CHECK(rep->ok);
}

TEST_CASE("PersonalFieldsAreEncryptedAndShreddingErasesThem", "[event_log][personal]") {
  TempDir dir;
  std::string path = dir.file("log.db");
  const std::string secret = "Margaret Hilda Whitcombe";
  auto log = open_log(path);
  Event p = test::sample(0);
  p.type = "test.personal";
  p.user_id = "person-17";
  p.payload = {{"name", secret}, {"note", "visible"}};
  Event other = p;
  other.user_id = "person-18";
  other.payload = {{"name", "Someone Else Entirely"}};
  REQUIRE(log->append({p, other, test::sample(1)}).ok());

  auto r = log->get(1);
  REQUIRE(r.ok());
  CHECK(r->payload["name"] == secret);
  CHECK(r->payload["note"] == "visible");
  Query raw;
  raw.decrypt = false;
  auto stored = log->read(raw);
  REQUIRE(stored.ok());
  CHECK((*stored)[0].payload["name"].contains("$enc"));
  CHECK((*stored)[0].payload["note"] == "visible");
  CHECK(log->has_key("person-17"));

  REQUIRE(log->shred_key("person-17").ok());
  CHECK_FALSE(log->has_key("person-17"));
  r = log->get(1);
  REQUIRE(r.ok());
  CHECK(r->payload["name"] == nlohmann::json{{"$erased", true}});
  CHECK(r->payload["note"] == "visible");
  CHECK(log->get(2)->payload["name"] == "Someone Else Entirely");
  CHECK(log->shred_key("person-17").code() == Status::Code::kNotFound);
  log->close();

  // Nothing personal survives anywhere in the files, and the chain still verifies.
  std::string bytes = slurp(path) + slurp(path + "-wal");
  CHECK(bytes.find(secret) == std::string::npos);
  VerifyOptions vo;
  vo.path = path;
  auto rep = verify_log(vo);
  REQUIRE(rep.ok());
  CHECK(rep->ok);
  CHECK(rep->events == 4);
}

TEST_CASE("SealedFieldCannotBeMovedToAnotherEvent", "[event_log][personal]") {
  TempDir dir;
  std::string path = dir.file("log.db");
  auto log = open_log(path);
  Event a = test::sample(0);
  a.type = "test.personal";
  a.user_id = "u";
  a.payload = {{"name", "A"}};
  Event b = a;
  b.payload = {{"name", "B"}};
  REQUIRE(log->append({a, b}).ok());
  // Ciphertext is not a valid personal field on input: it must be a string.
  Query raw;
  raw.decrypt = false;
  auto stored = log->read(raw);
  REQUIRE(stored.ok());
  Event c = a;
  c.payload = (*stored)[0].payload;
  CHECK(log->append({c}).status().field() == "/payload/name");
  // Someone with the file copies event 1's sealed name into event 2: it does not open there.
  REQUIRE(
      raw_exec(
          path,
          "DROP TRIGGER events_no_update; UPDATE events SET payload = (SELECT payload FROM events "
          "WHERE seq = 1) WHERE seq = 2;") == SQLITE_OK);
  auto got = log->get(2);
  REQUIRE(got.ok());
  CHECK(got->payload["name"].contains("$unreadable"));
  CHECK(log->get(1)->payload["name"] == "A");
}

TEST_CASE("CheckpointsAreAppendedEveryNEvents", "[event_log][chain]") {
  TempDir dir;
  LogOptions o;
  o.checkpoint_every = 100;
  auto log = open_log(dir.file("log.db"), o);
  for (int i = 0; i < 10; ++i) REQUIRE(log->append(samples(i * 30, 30)).ok());
  Query q;
  q.types = {"log.checkpoint"};
  auto cps = log->read(q);
  REQUIRE(cps.ok());
  REQUIRE(cps->size() >= 2);
  for (const auto& cp : *cps) {
    CHECK(cp.payload["head_seq"] == cp.seq - 1);
    CHECK(cp.payload["key_id"] == log->signing_key_id());
  }
}

TEST_CASE("NewerDatabaseIsRefusedWithAClearMessage", "[event_log][migrations]") {
  TempDir dir;
  std::string path = dir.file("log.db");
  { open_log(path); }
  REQUIRE(raw_exec(path, "INSERT INTO schema_migrations VALUES (99, '0099_future.sql', 0)") ==
          SQLITE_OK);
  LogOptions o;
  o.path = path;
  auto r = EventLog::open(o, test::catalogue());
  REQUIRE_FALSE(r.ok());
  CHECK(r.status().code() == Status::Code::kNotSupported);
  CHECK_THAT(r.status().message(), Catch::Contains("newer hri"));
  CHECK_THAT(r.status().message(), Catch::Contains("99"));
}

TEST_CASE("ForeignSqliteFileIsRefused", "[event_log][migrations]") {
  TempDir dir;
  std::string path = dir.file("other.db");
  REQUIRE(raw_exec(path, "CREATE TABLE recipes(x)") == SQLITE_OK);
  LogOptions o;
  o.path = path;
  auto r = EventLog::open(o, test::catalogue());
  REQUIRE_FALSE(r.ok());
  CHECK(r.status().code() == Status::Code::kCorruption);
  CHECK_THAT(r.status().message(), Catch::Contains("not an hri event log"));
}

TEST_CASE("QuarantineKeepsRejectedBytesWithTheReason", "[event_log]") {
  TempDir dir;
  auto log = open_log(dir.file("log.db"));
  std::string raw = "{\"type\": broken";
  REQUIRE(log->quarantine("api:127.0.0.1", "malformed JSON at byte 9", raw).ok());
  auto q = log->read_quarantine(0, 10);
  REQUIRE(q.ok());
  REQUIRE(q->size() == 1);
  CHECK((*q)[0].raw == raw);
  CHECK((*q)[0].reason == "malformed JSON at byte 9");
  CHECK((*q)[0].source == "api:127.0.0.1");
}

TEST_CASE("InvalidUtf8IsRefusedNotFatal", "[event_log]") {
  TempDir dir;
  auto log = open_log(dir.file("log.db"));
  Event e = test::sample(1);
  e.payload["text"] = std::string("caf\xc3", 4);  // a truncated two-byte sequence
  auto r = log->append({e});
  REQUIRE_FALSE(r.ok());
  CHECK(r.status().field() == "/payload");
  Event f = test::sample(2);
  f.session = "s\xff";
  r = log->append({test::sample(0), f});
  REQUIRE_FALSE(r.ok());
  CHECK(r.status().field() == "/1/session");
  Event g = test::sample(3);
  g.payload["text"] = "caf\xc3\xa9 \xe2\x82\xac \xf0\x9f\x98\x80";  // café € and an emoji are fine
  REQUIRE(log->append({g}).ok());
  CHECK(log->get(1)->payload["text"] == g.payload["text"]);
  CHECK(log->last_seq() == 1);
}

TEST_CASE("TheWritersPageCacheGrowsWithTheLogToItsBoundAndNoFurther", "[event_log][memory]") {
  TempDir dir;
  auto log = open_log(dir.file("log.db"));
  constexpr std::uint64_t kBound = EventLog::kWriterCacheKiB * 1024;
  REQUIRE(log->append(samples(0, 10)).ok());
  const std::uint64_t small = log->stats().writer_cache_bytes;
  CHECK(small > 0);
  CHECK(small < kBound / 4);
  // ~24 MB of payloads: more than the bound, so the cache must stop at it (it keeps the pages
  // the writer wrote; without cache_size it would hold the whole log).
  const std::string text(4000, 'x');
  std::uint64_t most = 0;
  for (int b = 0; b < 12; ++b) {
    std::vector<Event> batch;
    for (int i = 0; i < 500; ++i) {
      Event e = test::sample(10 + b * 500 + i);
      e.payload["text"] = text;
      batch.push_back(std::move(e));
    }
    REQUIRE(log->append(std::move(batch)).ok());
    most = std::max(most, log->stats().writer_cache_bytes);
  }
  CHECK(most > kBound / 2);         // it did fill
  CHECK(most <= kBound * 11 / 10);  // to its bound (pages carry a small header each)
  // Read connections: opened on demand, pooled, each with its own (smaller) bound.
  REQUIRE(log->read({}).ok());
  const EventLog::Stats st = log->stats();
  CHECK(st.readers >= 1);
  CHECK(st.cache_limit_bytes ==
        (EventLog::kWriterCacheKiB + st.readers * EventLog::kReaderCacheKiB) * 1024);
}
