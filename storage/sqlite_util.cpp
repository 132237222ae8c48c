#include "storage/sqlite_util.h"

namespace hri::sql {

Db::~Db() {
  if (db_) sqlite3_close_v2(db_);
}

Db& Db::operator=(Db&& o) noexcept {
  if (this != &o) {
    if (db_) sqlite3_close_v2(db_);
    db_ = o.db_;
    o.db_ = nullptr;
  }
  return *this;
}

Result<Db> Db::open(const std::string& path, bool read_only, bool create) {
  Db db;
  int flags = read_only ? SQLITE_OPEN_READONLY : SQLITE_OPEN_READWRITE;
  if (create && !read_only) flags |= SQLITE_OPEN_CREATE;
  flags |= SQLITE_OPEN_NOMUTEX;
  int rc = sqlite3_open_v2(path.c_str(), &db.db_, flags, nullptr);
  if (rc != SQLITE_OK) {
    std::string msg = db.db_ ? sqlite3_errmsg(db.db_) : sqlite3_errstr(rc);
    return Status::IoError("cannot open " + path + ": " + msg);
  }
  sqlite3_busy_timeout(db.db_, 5000);
  sqlite3_extended_result_codes(db.db_, 1);
  return db;
}

Status Db::exec(const std::string& sql) {
  char* err = nullptr;
  int rc = sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &err);
  if (rc != SQLITE_OK) {
    std::string msg = err ? err : sqlite3_errstr(rc);
    sqlite3_free(err);
    if ((rc & 0xff) == SQLITE_FULL) return Status::IoError("disk full: " + msg);
    return Status::IoError(msg);
  }
  return Status::Ok();
}

Stmt::Stmt(sqlite3* db, std::string_view sql) {
  if (sqlite3_prepare_v3(db, sql.data(), static_cast<int>(sql.size()), SQLITE_PREPARE_PERSISTENT,
                         &s_, nullptr) != SQLITE_OK) {
    err_ = sqlite3_errmsg(db);
    s_ = nullptr;
  }
}

Stmt& Stmt::operator=(Stmt&& o) noexcept {
  if (this != &o) {
    sqlite3_finalize(s_);
    s_ = o.s_;
    err_ = std::move(o.err_);
    o.s_ = nullptr;
  }
  return *this;
}

std::string Stmt::col_text(int i) const {
  const auto* p = reinterpret_cast<const char*>(sqlite3_column_text(s_, i));
  return p ? std::string(p, sqlite3_column_bytes(s_, i)) : std::string();
}

std::string Stmt::col_blob(int i) const {
  const auto* p = static_cast<const char*>(sqlite3_column_blob(s_, i));
  return p ? std::string(p, sqlite3_column_bytes(s_, i)) : std::string();
}

std::string read_envelope(const Stmt& st, Event* e) {
  e->seq = st.col_int(0);
  const std::string id = st.col_blob(1);
  if (id.size() != 16) return "id is not 16 bytes";
  e->id = uuid_from_bytes(id);
  const std::string mode_text = st.col_text(2);
  auto mode = parse_mode(mode_text);
  if (!mode) return "mode '" + mode_text + "' is not live, simulated or replay";
  e->mode = *mode;
  e->type = st.col_text(3);
  e->schema_version = static_cast<int>(st.col_int(4));
  e->source = st.col_text(5);
  e->session = st.col_text(6);
  if (!st.col_null(7)) e->user_id = st.col_text(7);
  e->occurred_at = st.col_int(8);
  e->recorded_at = st.col_int(9);
  return "";
}

Status error_status(sqlite3* db, int rc, std::string_view what) {
  std::string msg = std::string(what) + ": " + (db ? sqlite3_errmsg(db) : sqlite3_errstr(rc));
  if ((rc & 0xff) == SQLITE_FULL) return Status::IoError("disk full: " + msg);
  if ((rc & 0xff) == SQLITE_CORRUPT || (rc & 0xff) == SQLITE_NOTADB) return Status::Corruption(msg);
  return Status::IoError(msg);
}

}  // namespace hri::sql
