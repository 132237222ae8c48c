// The raw-SQLite baseline the storage benchmarks compare against: the events table of the real
// migrations, written through the sqlite3 C API on the caller's thread with the write
// connection's pragmas, and nothing of the log (no validation, JSON, hashing or writer thread).
//
// Thread: one thread at a time per RawEventTable.
#pragma once

#include <sqlite3.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "storage/events/event.h"
#include "storage/migrations.h"

namespace hri::bench {

// What EventLog::Impl::open sets on its write connection. journal_mode=WAL and synchronous=FULL
// are the durability contract; the rest is copied so that neither side gets a cache or
// checkpoint schedule the other lacks.
constexpr char kLogPragmas[] =
    "PRAGMA journal_mode=WAL; PRAGMA synchronous=FULL; PRAGMA secure_delete=ON; "
    "PRAGMA cache_size=-16000; PRAGMA wal_autocheckpoint=4000;";

inline void sqlite_check(sqlite3* db, int rc, const char* what) {
  if (rc != SQLITE_OK && rc != SQLITE_DONE && rc != SQLITE_ROW) {
    std::fprintf(stderr, "error: raw sqlite: %s: %s\n", what, db ? sqlite3_errmsg(db) : "");
    std::exit(1);
  }
}

// Deterministic filler for the 32-byte hash column (no index covers it, so only its size
// matters).
inline std::string fake_hash(std::uint64_t n) {
  std::string h(32, '\0');
  std::uint64_t z = n;
  for (int i = 0; i < 4; ++i) {
    z += 0x9e3779b97f4a7c15ULL;
    std::uint64_t w = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    w = (w ^ (w >> 27)) * 0x94d049bb133111ebULL;
    w ^= w >> 31;
    std::memcpy(&h[8 * i], &w, 8);
  }
  return h;
}

class RawEventTable {
 public:
  // Creates the database at `path` and applies migrations/*.sql (as embedded in hri_storage).
  explicit RawEventTable(const std::string& path) {
    sqlite_check(
        db_,
        sqlite3_open_v2(path.c_str(), &db_,
                        SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX, nullptr),
        "open");
    sqlite_check(db_, sqlite3_exec(db_, kLogPragmas, nullptr, nullptr, nullptr), "pragmas");
    auto migrated = migrate(db_, builtin_migrations(), path);
    if (!migrated.ok()) {
      std::fprintf(stderr, "error: raw sqlite: %s\n", migrated.status().to_string().c_str());
      std::exit(1);
    }
    sqlite_check(db_,
                 sqlite3_prepare_v3(db_,
                                    "INSERT INTO events(seq, id, mode, type, schema_version, "
                                    "source, session, user_id, occurred_at, recorded_at, "
                                    "caused_by, payload, hash) VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?)",
                                    -1, SQLITE_PREPARE_PERSISTENT, &ins_, nullptr),
                 "prepare");
  }
  ~RawEventTable() {
    sqlite3_finalize(ins_);
    sqlite3_close_v2(db_);
  }
  RawEventTable(const RawEventTable&) = delete;
  RawEventTable& operator=(const RawEventTable&) = delete;

  void begin() {
    sqlite_check(db_, sqlite3_exec(db_, "BEGIN IMMEDIATE", nullptr, nullptr, nullptr), "begin");
  }
  void commit() {
    sqlite_check(db_, sqlite3_exec(db_, "COMMIT", nullptr, nullptr, nullptr), "commit");
  }

  // One row as the log would store event `n`: a new UUIDv7 id (generated here, as the log's
  // writer generates it), `payload_text` as stored, `hash` of 32 bytes.
  void insert(std::int64_t n, const std::string& payload_text, const std::string& hash) {
    const std::string id = uuid_to_bytes(new_uuid_v7()).value();
    sqlite3_bind_int64(ins_, 1, ++seq_);
    sqlite3_bind_blob(ins_, 2, id.data(), 16, SQLITE_STATIC);
    sqlite3_bind_text(ins_, 3, "live", 4, SQLITE_STATIC);
    sqlite3_bind_text(ins_, 4, "test.sample", -1, SQLITE_STATIC);
    sqlite3_bind_int64(ins_, 5, 1);
    sqlite3_bind_text(ins_, 6, "bench", -1, SQLITE_STATIC);
    sqlite3_bind_text(ins_, 7, "bench-session", -1, SQLITE_STATIC);
    sqlite3_bind_null(ins_, 8);
    sqlite3_bind_int64(ins_, 9, 1'700'000'000'000'000 + n);
    sqlite3_bind_int64(ins_, 10, now_micros());
    sqlite3_bind_text(ins_, 11, "[]", 2, SQLITE_STATIC);
    sqlite3_bind_text(ins_, 12, payload_text.data(), static_cast<int>(payload_text.size()),
                      SQLITE_STATIC);
    sqlite3_bind_blob(ins_, 13, hash.data(), static_cast<int>(hash.size()), SQLITE_STATIC);
    sqlite_check(db_, sqlite3_step(ins_), "insert");
    sqlite3_reset(ins_);
  }

 private:
  sqlite3* db_ = nullptr;
  sqlite3_stmt* ins_ = nullptr;
  std::int64_t seq_ = 0;  // last seq written
};

}  // namespace hri::bench
