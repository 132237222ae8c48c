#include "storage/chain.h"

#include <sqlite3.h>

#include <catch2/catch.hpp>
#include <fstream>

#include "storage/crypto.h"
#include "storage/event_log.h"
#include "storage/events/foundation_events.h"
#include "tests/test_util.h"

using namespace hri;
using hri::test::TempDir;

namespace {

void fill(const std::string& path, int n, std::int64_t checkpoint_every = 50) {
  LogOptions o;
  o.path = path;
  o.checkpoint_every = checkpoint_every;
  auto log = EventLog::open(o, test::catalogue());
  REQUIRE(log.ok());
  for (int i = 0; i < n; i += 10) {
    std::vector<Event> b;
    for (int k = i; k < i + 10 && k < n; ++k) b.push_back(test::sample(k));
    REQUIRE((*log)->append(b).ok());
  }
}

VerifyReport verify(const std::string& path, std::optional<std::string> key = std::nullopt) {
  VerifyOptions o;
  o.path = path;
  o.public_key = key;
  auto r = verify_log(o);
  REQUIRE(r.ok());
  return *r;
}

// Edits one payload directly in the file, the way an intruder with the file would: the
// append-only triggers must be dropped first and put back after.
void tamper_payload(const std::string& path, std::int64_t seq, const std::string& payload) {
  sqlite3* db = nullptr;
  REQUIRE(sqlite3_open(path.c_str(), &db) == SQLITE_OK);
  std::string sql =
      "DROP TRIGGER events_no_update;"
      "UPDATE events SET payload='" +
      payload + "' WHERE seq=" + std::to_string(seq) +
      ";"
      "CREATE TRIGGER events_no_update BEFORE UPDATE ON events "
      "BEGIN SELECT RAISE(ABORT, 'events are append-only: UPDATE refused'); END;";
  REQUIRE(sqlite3_exec(db, sql.c_str(), nullptr, nullptr, nullptr) == SQLITE_OK);
  sqlite3_close(db);
}

}  // namespace

TEST_CASE("IntactLogVerifies", "[chain]") {
  TempDir dir;
  std::string path = dir.file("log.db");
  fill(path, 200);
  auto rep = verify(path);
  CHECK(rep.ok);
  CHECK(rep.events >= 200);
  CHECK(rep.checkpoints >= 4);
  CHECK(rep.unsigned_tail == 0);  // close() signed the head
  // With the trusted public key file written beside the signing key.
  auto rep2 = verify(path, path + ".signing-key.pub");
  CHECK(rep2.ok);
}

TEST_CASE("RowEditedInTheFileIsCaughtAtItsSeq", "[chain]") {
  TempDir dir;
  std::string path = dir.file("log.db");
  fill(path, 100);
  tamper_payload(path, 37, "{\"n\":1000}");
  auto rep = verify(path);
  CHECK_FALSE(rep.ok);
  CHECK(rep.bad_seq == 37);
  CHECK_THAT(rep.problem, Catch::Contains("hash mismatch"));
}

TEST_CASE("DroppedTriggersAreCaught", "[chain]") {
  TempDir dir;
  std::string path = dir.file("log.db");
  fill(path, 10);
  sqlite3* db = nullptr;
  sqlite3_open(path.c_str(), &db);
  sqlite3_exec(db, "DROP TRIGGER events_no_delete", nullptr, nullptr, nullptr);
  sqlite3_close(db);
  auto rep = verify(path);
  CHECK_FALSE(rep.ok);
  CHECK_THAT(rep.problem, Catch::Contains("append-only triggers"));
}

TEST_CASE("ChainRecomputedWithoutTheKeyFailsVerifyWithKey", "[chain]") {
  TempDir dir;
  std::string path = dir.file("log.db");
  fill(path, 60, 20);
  const std::string trusted = path + ".signing-key.pub";

  // The intruder edits event 5, then recomputes every hash after it and re-signs every
  // checkpoint with a key of their own, registering that key in the file.
  sqlite3* db = nullptr;
  REQUIRE(sqlite3_open(path.c_str(), &db) == SQLITE_OK);
  sqlite3_exec(db, "DROP TRIGGER events_no_update", nullptr, nullptr, nullptr);
  auto forged = crypto::SigningKey::load_or_create(dir.file("intruder.key"), true);
  REQUIRE(forged.ok());
  std::string prev = crypto::genesis_hash();
  sqlite3_stmt* rd = nullptr;
  sqlite3_prepare_v2(
      db,
      "SELECT seq, id, mode, type, schema_version, source, session, user_id, occurred_at, "
      "recorded_at, caused_by, payload FROM events ORDER BY seq",
      -1, &rd, nullptr);
  struct Row {
    Event e;
    std::string payload;
  };
  std::vector<Row> rows;
  while (sqlite3_step(rd) == SQLITE_ROW) {
    Row r;
    r.e.seq = sqlite3_column_int64(rd, 0);
    r.e.id = uuid_from_bytes(std::string(static_cast<const char*>(sqlite3_column_blob(rd, 1)), 16));
    r.e.mode = *parse_mode(reinterpret_cast<const char*>(sqlite3_column_text(rd, 2)));
    r.e.type = reinterpret_cast<const char*>(sqlite3_column_text(rd, 3));
    r.e.schema_version = sqlite3_column_int(rd, 4);
    r.e.source = reinterpret_cast<const char*>(sqlite3_column_text(rd, 5));
    r.e.session = reinterpret_cast<const char*>(sqlite3_column_text(rd, 6));
    r.e.occurred_at = sqlite3_column_int64(rd, 8);
    r.e.recorded_at = sqlite3_column_int64(rd, 9);
    r.e.caused_by =
        nlohmann::json::parse(reinterpret_cast<const char*>(sqlite3_column_text(rd, 10)))
            .get<std::vector<std::int64_t>>();
    r.payload = reinterpret_cast<const char*>(sqlite3_column_text(rd, 11));
    rows.push_back(r);
  }
  sqlite3_finalize(rd);
  sqlite3_exec(db, "BEGIN", nullptr, nullptr, nullptr);
  for (auto& r : rows) {
    if (r.e.seq == 5) r.payload = "{\"n\":424242}";
    if (r.e.type == "log.checkpoint") {
      auto j = nlohmann::json::parse(r.payload);
      std::string head = crypto::to_hex(prev);
      j["head_hash"] = head;
      j["key_id"] = forged->key_id();
      j["signature"] = crypto::to_hex(forged->sign(checkpoint_message(r.e.seq - 1, head)));
      r.payload = j.dump();
    }
    std::string h = crypto::sha256(prev, canonical_envelope(r.e, r.payload));
    sqlite3_stmt* up = nullptr;
    sqlite3_prepare_v2(db, "UPDATE events SET payload=?, hash=? WHERE seq=?", -1, &up, nullptr);
    sqlite3_bind_text(up, 1, r.payload.c_str(), -1, SQLITE_TRANSIENT);
    sqlite3_bind_blob(up, 2, h.data(), 32, SQLITE_TRANSIENT);
    sqlite3_bind_int64(up, 3, r.e.seq);
    REQUIRE(sqlite3_step(up) == SQLITE_DONE);
    sqlite3_finalize(up);
    prev = h;
  }
  std::string meta =
      "DELETE FROM log_meta WHERE key LIKE 'public_key.%'; INSERT INTO log_meta VALUES "
      "('public_key." +
      forged->key_id() + "', '" + crypto::to_hex(forged->public_key()) + "');";
  REQUIRE(sqlite3_exec(db, meta.c_str(), nullptr, nullptr, nullptr) == SQLITE_OK);
  sqlite3_exec(db, "COMMIT", nullptr, nullptr, nullptr);
  sqlite3_exec(db,
               "CREATE TRIGGER events_no_update BEFORE UPDATE ON events "
               "BEGIN SELECT RAISE(ABORT, 'events are append-only: UPDATE refused'); END;",
               nullptr, nullptr, nullptr);
  sqlite3_close(db);

  // Self-consistent without the key: that is exactly why auditors pass --key.
  CHECK(verify(path).ok);
  auto rep = verify(path, trusted);
  CHECK_FALSE(rep.ok);
  CHECK_THAT(rep.problem, Catch::Contains("not by the trusted key"));
}

TEST_CASE("ExportedRangeVerifiesOnItsOwn", "[chain][export]") {
  TempDir dir;
  std::string path = dir.file("log.db");
  fill(path, 120, 25);
  ExportOptions o;
  o.path = path;
  o.out = dir.file("range.db");
  o.from = 30;
  o.to = 90;
  auto n = export_log(o);
  REQUIRE(n.ok());
  CHECK(*n == 61);
  auto rep = verify(o.out, path + ".signing-key.pub");
  CHECK(rep.ok);
  CHECK(rep.first_seq == 30);
  CHECK(rep.last_seq == 90);
  CHECK(rep.checkpoints >= 2);

  // The export keeps seqs and hashes, so tampering there is caught too.
  tamper_payload(o.out, 44, "{\"n\":0}");
  CHECK(verify(o.out).bad_seq == 44);

  // Refuses to overwrite, and an empty range.
  CHECK_FALSE(export_log(o).ok());
  o.out = dir.file("bad.db");
  o.from = 500;
  o.to = 0;
  CHECK(export_log(o).status().code() == Status::Code::kInvalidArgument);
}

TEST_CASE("VerifyOfAMissingOrForeignFileSaysSo", "[chain]") {
  TempDir dir;
  VerifyOptions o;
  o.path = dir.file("none.db");
  auto r = verify_log(o);
  REQUIRE_FALSE(r.ok());
  CHECK(r.status().code() == Status::Code::kNotFound);
  std::ofstream(dir.file("junk.db")) << "this is not sqlite at all, not even slightly";
  o.path = dir.file("junk.db");
  r = verify_log(o);
  REQUIRE_FALSE(r.ok());
}
