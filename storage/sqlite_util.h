// Small RAII helpers over the SQLite C API (internal to hri_storage).
#pragma once

#include <sqlite3.h>

#include <cstdint>
#include <string>
#include <string_view>

#include "storage/events/event.h"
#include "storage/events/status.h"

namespace hri::sql {

// Owns a connection. Not thread-safe: one thread at a time.
class Db {
 public:
  Db() = default;
  ~Db();
  Db(Db&& o) noexcept : db_(o.db_) { o.db_ = nullptr; }
  Db& operator=(Db&& o) noexcept;
  static Result<Db> open(const std::string& path, bool read_only, bool create);
  sqlite3* get() const { return db_; }
  Status exec(const std::string& sql);
  std::string error() const { return db_ ? sqlite3_errmsg(db_) : "no database"; }

 private:
  sqlite3* db_ = nullptr;
};

// Owns a prepared statement; reset() between uses.
class Stmt {
 public:
  Stmt() = default;
  Stmt(sqlite3* db, std::string_view sql);  // check ok()
  ~Stmt() { sqlite3_finalize(s_); }
  Stmt(Stmt&& o) noexcept : s_(o.s_), err_(std::move(o.err_)) { o.s_ = nullptr; }
  Stmt& operator=(Stmt&& o) noexcept;
  bool ok() const { return s_ != nullptr; }
  const std::string& prepare_error() const { return err_; }
  sqlite3_stmt* get() const { return s_; }

  void bind(int i, std::int64_t v) { sqlite3_bind_int64(s_, i, v); }
  void bind(int i, std::string_view v) {
    sqlite3_bind_text(s_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
  }
  void bind_static(int i, std::string_view v) {
    sqlite3_bind_text(s_, i, v.data(), static_cast<int>(v.size()), SQLITE_STATIC);
  }
  void bind_blob(int i, std::string_view v) {
    sqlite3_bind_blob(s_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
  }
  void bind_blob_static(int i, std::string_view v) {
    sqlite3_bind_blob(s_, i, v.data(), static_cast<int>(v.size()), SQLITE_STATIC);
  }
  void bind_null(int i) { sqlite3_bind_null(s_, i); }
  int step() { return sqlite3_step(s_); }
  void reset() {
    sqlite3_reset(s_);
    sqlite3_clear_bindings(s_);
  }
  std::int64_t col_int(int i) const { return sqlite3_column_int64(s_, i); }
  std::string col_text(int i) const;
  std::string col_blob(int i) const;
  bool col_null(int i) const { return sqlite3_column_type(s_, i) == SQLITE_NULL; }

 private:
  sqlite3_stmt* s_ = nullptr;
  std::string err_;
};

// The events table's columns, in the order every reader selects them.
inline constexpr char kEventColumns[] =
    "seq, id, mode, type, schema_version, source, session, user_id, occurred_at, recorded_at, "
    "caused_by, payload, hash";
inline constexpr int kCausedByColumn = 10, kPayloadColumn = 11, kHashColumn = 12;

// Reads the envelope columns 0-9 of a row selected with kEventColumns into *e (caused_by,
// payload and hash are left to the caller, who decodes or hashes them). Returns what is
// malformed (id not 16 bytes, unknown mode), or "" when the row is well formed.
std::string read_envelope(const Stmt& st, Event* e);

// Maps a failed SQLite call to an IoError naming what was attempted; SQLITE_FULL says the disk
// is full in so many words.
Status error_status(sqlite3* db, int rc, std::string_view what);

}  // namespace hri::sql
