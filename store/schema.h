// Private: the database's schema and its migrations (docs/store-schema.md).
#pragma once

#include <string>

#include "framescope/base/status.h"
#include "sqlite.h"

namespace framescope::store {

// Takes the database from its user_version to Store::kSchemaVersion, each
// step in a transaction of its own (a failed step leaves the version
// before it). A database newer than this build is refused. Errors name
// `key` (store.dir = "...").
Status MigrateSchema(sqlite3* db, const std::string& key);

}  // namespace framescope::store
