// Applies migrations/NNNN_name.sql in order at start-up (embedded at build time), each in its own
// transaction, recorded in schema_migrations. A database that has a migration this binary does
// not know was written by a newer hri and is refused.
#pragma once

#include <sqlite3.h>

#include <string>
#include <vector>

#include "storage/events/status.h"

namespace hri {

struct Migration {
  int version = 0;   // NNNN of the file name
  std::string name;  // the file name
  std::string sql;
};

// The migrations embedded in this build, in version order.
const std::vector<Migration>& builtin_migrations();

// Brings `db` up to the last of `migrations`. Returns the resulting schema version.
Result<int> migrate(sqlite3* db, const std::vector<Migration>& migrations, const std::string& path);

// The highest applied version (0 for an empty database); Corruption for a non-hri database.
Result<int> schema_version(sqlite3* db);

}  // namespace hri
