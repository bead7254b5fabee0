// Private: RAII for sqlite3 handles and statements, errors as Status.
#pragma once

#include <sqlite3.h>

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "framescope/base/status.h"

namespace framescope::store {

struct DbCloser {
  void operator()(sqlite3* db) const { sqlite3_close_v2(db); }
};
using DbHandle = std::unique_ptr<sqlite3, DbCloser>;

// "what: sqlite message (code name)", kCorrupt for a file that is not a database.
Status SqliteError(sqlite3* db, int rc, const std::string& what);

// One prepared statement; reset and re-bound for every use.
class Stmt {
 public:
  static Result<Stmt> Prepare(sqlite3* db, const char* sql);
  Stmt(Stmt&&) noexcept = default;
  Stmt& operator=(Stmt&&) noexcept = default;

  Stmt& Bind(int i, std::int64_t v);
  Stmt& Bind(int i, double v);
  Stmt& Bind(int i, const std::string& v);
  Stmt& Bind(int i, std::span<const std::uint8_t> blob);
  Stmt& BindNull(int i);
  // Runs to completion (a statement without rows).
  Status Run(const std::string& what);
  // Steps once: true with a row, false when done.
  Result<bool> Step(const std::string& what);
  std::int64_t Int(int col) const { return sqlite3_column_int64(stmt_.get(), col); }
  bool IsNull(int col) const { return sqlite3_column_type(stmt_.get(), col) == SQLITE_NULL; }
  double Real(int col) const { return sqlite3_column_double(stmt_.get(), col); }
  std::string Text(int col) const;
  std::span<const std::uint8_t> Blob(int col) const;
  // Copies the blob into `out` as `count` doubles (the row's own counts, so
  // possibly damaged): false, and `out` unchanged, unless 0 <= count <=
  // 2^28 and the blob holds exactly that many. A caller bounds each count
  // before multiplying them, so a product cannot wrap into a match.
  bool ReadDoubles(int col, std::int64_t count, std::vector<double>& out) const;
  void Reset();

 private:
  struct Finalizer {
    void operator()(sqlite3_stmt* s) const { sqlite3_finalize(s); }
  };
  Stmt(sqlite3* db, sqlite3_stmt* s) : db_(db), stmt_(s) {}
  sqlite3* db_ = nullptr;
  std::unique_ptr<sqlite3_stmt, Finalizer> stmt_;
};

// Runs SQL without results (schema, pragmas).
Status Exec(sqlite3* db, const char* sql, const std::string& what);

// Runs `body` (returning Status) inside BEGIN IMMEDIATE ... COMMIT; rolls
// back when the body or the commit fails.
template <typename F>
Status InTransaction(sqlite3* db, const std::string& what, F&& body) {
  FS_RETURN_IF_ERROR(Exec(db, "BEGIN IMMEDIATE", what));
  Status s = body();
  if (s.ok()) s = Exec(db, "COMMIT", what);
  if (!s.ok()) (void)Exec(db, "ROLLBACK", "rollback");
  return s;
}

enum class Access { kReadWrite, kReadOnly };

// A second connection to store.dir's database, which Store::Open created
// and migrated: never created, synchronous = FULL, a 5 s busy wait; refused
// unless its schema version is `schema_version`. `who` prefixes the errors
// ("uplink", "models").
Result<DbHandle> OpenMigrated(const std::string& dir, std::int64_t schema_version,
                              const std::string& who, Access access = Access::kReadWrite);

}  // namespace framescope::store
