#include "storage/migrations.h"

#include <sqlite3.h>

#include <catch2/catch.hpp>

#include "tests/test_util.h"

using namespace hri;

namespace {

struct RawDb {
  explicit RawDb(const std::string& path) { sqlite3_open(path.c_str(), &db); }
  ~RawDb() { sqlite3_close(db); }
  bool has_table(const std::string& name) const {
    sqlite3_stmt* st = nullptr;
    sqlite3_prepare_v2(db, "SELECT 1 FROM sqlite_master WHERE type='table' AND name=?", -1, &st,
                       nullptr);
    sqlite3_bind_text(st, 1, name.c_str(), -1, SQLITE_TRANSIENT);
    bool found = sqlite3_step(st) == SQLITE_ROW;
    sqlite3_finalize(st);
    return found;
  }
  sqlite3* db = nullptr;
};

}  // namespace

TEST_CASE("MigrationsAreNumberedWithoutGaps", "[migrations]") {
  const auto& all = builtin_migrations();
  REQUIRE(all.size() >= 2);
  for (size_t i = 0; i < all.size(); ++i) CHECK(all[i].version == static_cast<int>(i) + 1);
  CHECK(all[0].name == "0001_create_events.sql");
}

TEST_CASE("FreshDatabaseGetsEveryMigration", "[migrations]") {
  test::TempDir dir;
  RawDb db(dir.file("a.db"));
  auto v = migrate(db.db, builtin_migrations(), "a.db");
  REQUIRE(v.ok());
  CHECK(*v == builtin_migrations().back().version);
  CHECK(db.has_table("events"));
  CHECK(db.has_table("subject_keys"));
  // Running again changes nothing.
  auto again = migrate(db.db, builtin_migrations(), "a.db");
  REQUIRE(again.ok());
  CHECK(*again == *v);
}

TEST_CASE("OlderDatabaseIsUpgradedInOrder", "[migrations]") {
  test::TempDir dir;
  RawDb db(dir.file("a.db"));
  std::vector<Migration> first = {builtin_migrations().front()};
  REQUIRE(migrate(db.db, first, "a.db").ok());
  CHECK(db.has_table("events"));
  CHECK_FALSE(db.has_table("log_meta"));
  CHECK(*schema_version(db.db) == 1);
  auto v = migrate(db.db, builtin_migrations(), "a.db");
  REQUIRE(v.ok());
  CHECK(db.has_table("log_meta"));
  CHECK(*schema_version(db.db) == builtin_migrations().back().version);
}

TEST_CASE("FailingMigrationLeavesTheDatabaseAsItWas", "[migrations]") {
  test::TempDir dir;
  RawDb db(dir.file("a.db"));
  std::vector<Migration> ms = {builtin_migrations().front(),
                               {2, "0002_bad.sql", "CREATE TABLE half(x); SELECT * FROM nowhere;"}};
  auto v = migrate(db.db, ms, "a.db");
  REQUIRE_FALSE(v.ok());
  CHECK_THAT(v.status().message(), Catch::Contains("0002_bad.sql"));
  CHECK_FALSE(db.has_table("half"));
  CHECK(*schema_version(db.db) == 1);
}

TEST_CASE("NewerSchemaIsRefused", "[migrations]") {
  test::TempDir dir;
  RawDb db(dir.file("a.db"));
  REQUIRE(migrate(db.db, builtin_migrations(), "a.db").ok());
  std::vector<Migration> older = {builtin_migrations().front()};
  auto v = migrate(db.db, older, "a.db");
  REQUIRE_FALSE(v.ok());
  CHECK(v.status().code() == Status::Code::kNotSupported);
  CHECK_THAT(v.status().message(), Catch::Contains("newer hri"));
}
