#include "schema.h"

#include <iterator>

#include "framescope/store/store.h"

namespace framescope::store {
namespace {

// Migrations from the first release on: kMigrations[v] takes user_version
// v to v + 1. Never edit a released step; add one.
const char* const kMigrations[] = {
    R"sql(
CREATE TABLE frames (
  id          INTEGER PRIMARY KEY,
  segment     INTEGER NOT NULL,
  seq         INTEGER NOT NULL,
  captured_at INTEGER NOT NULL,
  value       REAL,
  tntk        REAL,
  mmd         REAL,
  dynamics    REAL,
  w_s         REAL,
  selected    INTEGER NOT NULL DEFAULT 1,
  state       TEXT NOT NULL CHECK (state IN ('pending', 'uploading', 'labeled', 'failed')),
  jpeg_path   TEXT NOT NULL UNIQUE,
  jpeg_bytes  INTEGER NOT NULL,
  note        TEXT
);
CREATE INDEX frames_by_state ON frames (state, id);
CREATE TABLE reference (
  id   INTEGER PRIMARY KEY CHECK (id = 1),
  dim  INTEGER NOT NULL,
  rows INTEGER NOT NULL,
  data BLOB NOT NULL
);
)sql",
    // 2: the uplink (issue 4): attempts and the successful upload per frame,
    // every upload attempt with its bytes, and the labels.
    R"sql(
ALTER TABLE frames ADD COLUMN attempts INTEGER NOT NULL DEFAULT 0;
ALTER TABLE frames ADD COLUMN upload_id INTEGER;
CREATE TABLE uploads (
  id            INTEGER PRIMARY KEY,
  started_at    INTEGER NOT NULL,
  frames        INTEGER NOT NULL,
  bytes_up      INTEGER NOT NULL,
  bytes_down    INTEGER NOT NULL,
  latency_ms    INTEGER NOT NULL,
  http_status   INTEGER NOT NULL,
  outcome       TEXT NOT NULL CHECK (outcome IN ('labeled', 'partial', 'retry', 'rejected')),
  model_version TEXT,
  error         TEXT
);
CREATE TABLE labels (
  id            INTEGER PRIMARY KEY,
  frame_id      INTEGER NOT NULL REFERENCES frames (id),
  class         INTEGER NOT NULL,
  score         REAL NOT NULL,
  x1            REAL NOT NULL,
  y1            REAL NOT NULL,
  x2            REAL NOT NULL,
  y2            REAL NOT NULL,
  model_version TEXT NOT NULL
);
CREATE INDEX labels_by_frame ON labels (frame_id);
)sql",
    // 3: the learning loop (issue 7): model versions.
    R"sql(
CREATE TABLE models (
  version           INTEGER PRIMARY KEY,
  created_at        INTEGER NOT NULL,
  state             TEXT NOT NULL CHECK (state IN ('candidate', 'active', 'rejected', 'retired')),
  parent            INTEGER REFERENCES models (version),
  phase             INTEGER NOT NULL,
  dir               TEXT NOT NULL UNIQUE,
  last_upload_id    INTEGER NOT NULL,
  train_frames      INTEGER NOT NULL,
  replay_frames     INTEGER NOT NULL,
  validation_frames INTEGER NOT NULL,
  map50             REAL,
  parent_map50      REAL,
  metrics           TEXT,
  note              TEXT
);
CREATE UNIQUE INDEX models_one_active ON models (state) WHERE state = 'active';
CREATE INDEX frames_by_upload ON frames (upload_id) WHERE state = 'labeled';
)sql",
    // 4: the spool lifecycle (issue 18): what retention keeps, evictions in
    // progress, the phases it has marked, and the totals of upload rows
    // folded away (UploadQueue keeps the newest history_rows).
    R"sql(
ALTER TABLE frames ADD COLUMN keep TEXT CHECK (keep IN ('validation', 'replay'));
ALTER TABLE frames ADD COLUMN evicting INTEGER;
CREATE INDEX frames_evicting ON frames (id) WHERE evicting IS NOT NULL;
CREATE TABLE phases (
  number          INTEGER PRIMARY KEY,
  after_upload_id INTEGER NOT NULL,
  last_upload_id  INTEGER NOT NULL,
  marked_at       INTEGER NOT NULL,
  replay_cap      INTEGER
);
CREATE TABLE upload_totals (
  id         INTEGER PRIMARY KEY CHECK (id = 1),
  uploads    INTEGER NOT NULL,
  frames     INTEGER NOT NULL,
  bytes_up   INTEGER NOT NULL,
  bytes_down INTEGER NOT NULL
);
INSERT INTO upload_totals VALUES (1, 0, 0, 0, 0);
)sql",
    // 5: the learning phase as a column (issue 20): the phase whose retrain
    // covered a labelled frame, NULL while none has (the open phase). The
    // backfill is kAssignPhasesSql as it was when this step was released.
    R"sql(
ALTER TABLE frames ADD COLUMN phase INTEGER;
UPDATE frames SET phase = 1 + (SELECT count(DISTINCT m.last_upload_id) FROM models m
    WHERE m.last_upload_id > 0 AND m.last_upload_id < frames.upload_id)
  WHERE state = 'labeled' AND phase IS NULL AND
    upload_id <= (SELECT coalesce(max(last_upload_id), 0) FROM models);
CREATE INDEX frames_by_phase ON frames (phase, id) WHERE state = 'labeled';
)sql",
    // 6: the valuation's kernel statistics (issue 17), so that a restart
    // starts where the last run's standardisation stopped.
    R"sql(
CREATE TABLE kernel_statistics (
  id       INTEGER PRIMARY KEY CHECK (id = 1),
  feature  TEXT NOT NULL,
  saved_at INTEGER NOT NULL,
  dim      INTEGER NOT NULL,
  frames   INTEGER NOT NULL,
  mean     BLOB NOT NULL,
  var      BLOB NOT NULL
);
)sql",
};
static_assert(std::size(kMigrations) == Store::kSchemaVersion);

}  // namespace

Status MigrateSchema(sqlite3* db, const std::string& key) {
  FS_ASSIGN_OR_RETURN(auto version_stmt, Stmt::Prepare(db, "PRAGMA user_version"));
  FS_RETURN_IF_ERROR(version_stmt.Step("schema version").status());
  std::int64_t version = version_stmt.Int(0);
  version_stmt.Reset();
  if (version > Store::kSchemaVersion)
    return InvalidArgument(key + ": database schema version " + std::to_string(version) +
                           " is newer than this framescoped (" +
                           std::to_string(Store::kSchemaVersion) + ")");
  for (std::int64_t v = version; v < Store::kSchemaVersion; ++v) {
    std::string sql = std::string("BEGIN IMMEDIATE;") + kMigrations[v] +
                      "PRAGMA user_version = " + std::to_string(v + 1) + "; COMMIT;";
    Status m = Exec(db, sql.c_str(), "migrating the database to schema " + std::to_string(v + 1));
    if (!m.ok()) {
      (void)Exec(db, "ROLLBACK", "rollback");
      return m.WithContext(key);
    }
  }
  return Status::Ok();
}

}  // namespace framescope::store
