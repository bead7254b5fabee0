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

// Gives every labelled frame that a model version's last_upload_id covers,
// and that has no phase yet, its phase: 1 + the number of distinct cuts
// (model versions' last_upload_id) below its upload (docs/store-schema.md,
// "Schema version 5"). Run by migration 5 and by ModelRegistry::Add, in
// the insert's transaction; idempotent.
inline constexpr const char* kAssignPhasesSql =
    "UPDATE frames SET phase = 1 + (SELECT count(DISTINCT m.last_upload_id) FROM models m "
    "WHERE m.last_upload_id > 0 AND m.last_upload_id < frames.upload_id) "
    "WHERE state = 'labeled' AND phase IS NULL AND "
    "upload_id <= (SELECT coalesce(max(last_upload_id), 0) FROM models);";

}  // namespace framescope::store
