#include "storage/migrations.h"

#include <algorithm>
#include <stdexcept>

#include "storage/events/embedded_file.h"
#include "storage/sqlite_util.h"

namespace hri {

extern const EmbeddedFile kEmbeddedMigrations[];

const std::vector<Migration>& builtin_migrations() {
  static const std::vector<Migration> all = [] {
    std::vector<Migration> out;
    for (const EmbeddedFile* f = kEmbeddedMigrations; f->name; ++f) {
      std::string name = f->name;
      if (name.size() < 6 || name[4] != '_')
        throw std::logic_error("migration file not NNNN_name.sql: " + name);
      out.push_back({std::stoi(name.substr(0, 4)), name, f->text});
    }
    std::sort(out.begin(), out.end(),
              [](const Migration& a, const Migration& b) { return a.version < b.version; });
    for (size_t i = 0; i < out.size(); ++i)
      if (out[i].version != static_cast<int>(i) + 1)
        throw std::logic_error("migrations must be numbered 0001, 0002, … without gaps");
    return out;
  }();
  return all;
}

Result<int> schema_version(sqlite3* db) {
  sql::Stmt has(
      db, "SELECT count(*) FROM sqlite_master WHERE type='table' AND name='schema_migrations'");
  if (!has.ok()) return Status::Corruption("not a SQLite database: " + has.prepare_error());
  if (has.step() != SQLITE_ROW) return Status::Corruption("cannot read sqlite_master");
  if (has.col_int(0) == 0) {
    sql::Stmt any(db, "SELECT count(*) FROM sqlite_master WHERE type='table'");
    if (any.ok() && any.step() == SQLITE_ROW && any.col_int(0) > 0)
      return Status::Corruption(
          "this SQLite file has tables but is not an hri event log (no schema_migrations)");
    return 0;
  }
  sql::Stmt v(db, "SELECT coalesce(max(version), 0) FROM schema_migrations");
  if (!v.ok() || v.step() != SQLITE_ROW) return Status::Corruption("cannot read schema_migrations");
  return static_cast<int>(v.col_int(0));
}

Result<int> migrate(sqlite3* db, const std::vector<Migration>& migrations,
                    const std::string& path) {
  auto current = schema_version(db);
  if (!current.ok()) return current.status().with_context(path);
  int known = migrations.empty() ? 0 : migrations.back().version;
  if (*current > known) {
    return Status::NotSupported(path + " has schema version " + std::to_string(*current) +
                                ", written by a newer hri; this binary knows up to version " +
                                std::to_string(known) + ". Upgrade hri to open it.");
  }
  char* err = nullptr;
  auto run = [&](const std::string& s) -> Status {
    int rc = sqlite3_exec(db, s.c_str(), nullptr, nullptr, &err);
    if (rc != SQLITE_OK) {
      std::string msg = err ? err : sqlite3_errstr(rc);
      sqlite3_free(err);
      err = nullptr;
      return Status::IoError(msg);
    }
    return Status::Ok();
  };
  Status s =
      run("CREATE TABLE IF NOT EXISTS schema_migrations (version INTEGER PRIMARY KEY, name TEXT "
          "NOT NULL, "
          "applied_at INTEGER NOT NULL)");
  if (!s.ok()) return s.with_context(path + ": cannot create schema_migrations");
  for (const Migration& m : migrations) {
    if (m.version <= *current) continue;
    s = run("BEGIN IMMEDIATE");
    if (s.ok()) s = run(m.sql);
    if (s.ok()) {
      sql::Stmt rec(db,
                    "INSERT INTO schema_migrations(version, name, applied_at) VALUES (?, ?, "
                    "strftime('%s','now'))");
      rec.bind(1, static_cast<std::int64_t>(m.version));
      rec.bind(2, m.name);
      if (rec.step() != SQLITE_DONE) s = Status::IoError(sqlite3_errmsg(db));
    }
    if (s.ok()) s = run("COMMIT");
    if (!s.ok()) {
      run("ROLLBACK");
      return s.with_context(path + ": migration " + m.name + " failed");
    }
    *current = m.version;
  }
  return *current;
}

}  // namespace hri
