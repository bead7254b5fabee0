#include "sqlite.h"

#include <cerrno>
#include <cstring>

namespace framescope::store {

Status SqliteError(sqlite3* db, int rc, const std::string& what) {
  std::string msg = db ? what + ": " + sqlite3_errmsg(db) : what;
  int primary = rc & 0xff;
  if (primary == SQLITE_NOTADB || primary == SQLITE_CORRUPT) return Corrupt(msg);
  if (primary == SQLITE_FULL) return Unavailable(msg);
  // An I/O error from a full disk (the WAL index cannot be made, say) is a
  // full disk too: try again later, after the reserve or the operator.
  if (db && (primary == SQLITE_IOERR || primary == SQLITE_CANTOPEN)) {
    const int err = sqlite3_system_errno(db);
    if (err == ENOSPC || err == EDQUOT) return Unavailable(msg + " (no space left on device)");
  }
  return IoError(msg);
}

Result<Stmt> Stmt::Prepare(sqlite3* db, const char* sql) {
  sqlite3_stmt* s = nullptr;
  int rc = sqlite3_prepare_v3(db, sql, -1, SQLITE_PREPARE_PERSISTENT, &s, nullptr);
  if (rc != SQLITE_OK) return SqliteError(db, rc, std::string("prepare '") + sql + "'");
  return Stmt(db, s);
}

Stmt& Stmt::Bind(int i, std::int64_t v) {
  sqlite3_bind_int64(stmt_.get(), i, v);
  return *this;
}
Stmt& Stmt::Bind(int i, double v) {
  sqlite3_bind_double(stmt_.get(), i, v);
  return *this;
}
Stmt& Stmt::Bind(int i, const std::string& v) {
  sqlite3_bind_text(stmt_.get(), i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
  return *this;
}
Stmt& Stmt::Bind(int i, std::span<const std::uint8_t> blob) {
  sqlite3_bind_blob64(stmt_.get(), i, blob.data(), blob.size(), SQLITE_TRANSIENT);
  return *this;
}
Stmt& Stmt::BindNull(int i) {
  sqlite3_bind_null(stmt_.get(), i);
  return *this;
}

Status Stmt::Run(const std::string& what) {
  FS_RETURN_IF_ERROR(Step(what).status());
  Reset();
  return Status::Ok();
}

Result<bool> Stmt::Step(const std::string& what) {
  int rc = sqlite3_step(stmt_.get());
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  Status s = SqliteError(db_, rc, what);
  Reset();
  return s;
}

std::string Stmt::Text(int col) const {
  const unsigned char* t = sqlite3_column_text(stmt_.get(), col);
  return t ? std::string(reinterpret_cast<const char*>(t)) : std::string();
}

std::span<const std::uint8_t> Stmt::Blob(int col) const {
  const void* p = sqlite3_column_blob(stmt_.get(), col);
  int n = sqlite3_column_bytes(stmt_.get(), col);
  return {static_cast<const std::uint8_t*>(p), static_cast<std::size_t>(n)};
}

bool Stmt::ReadDoubles(int col, std::int64_t count, std::vector<double>& out) const {
  constexpr std::int64_t kMaxDoubles = std::int64_t{1} << 28;
  const auto blob = Blob(col);
  if (count < 0 || count > kMaxDoubles ||
      blob.size() != static_cast<std::size_t>(count) * sizeof(double))
    return false;
  out.resize(static_cast<std::size_t>(count));
  if (count > 0) std::memcpy(out.data(), blob.data(), blob.size());
  return true;
}

void Stmt::Reset() {
  sqlite3_reset(stmt_.get());
  sqlite3_clear_bindings(stmt_.get());
}

Status Exec(sqlite3* db, const char* sql, const std::string& what) {
  char* err = nullptr;
  int rc = sqlite3_exec(db, sql, nullptr, nullptr, &err);
  if (rc == SQLITE_OK) return Status::Ok();
  std::string msg = err ? err : sqlite3_errstr(rc);
  sqlite3_free(err);
  return SqliteError(nullptr, rc, what + ": " + msg);
}

Result<DbHandle> OpenMigrated(const std::string& dir, std::int64_t schema_version,
                              const std::string& who, Access access) {
  const std::string path = dir + "/framescope.db";
  sqlite3* raw = nullptr;
  // No SQLITE_OPEN_CREATE: the store must exist already.
  const int mode = access == Access::kReadOnly ? SQLITE_OPEN_READONLY : SQLITE_OPEN_READWRITE;
  int rc = sqlite3_open_v2(path.c_str(), &raw, mode | SQLITE_OPEN_NOMUTEX, nullptr);
  DbHandle db(raw);
  if (rc != SQLITE_OK) return SqliteError(raw, rc, who + ": cannot open '" + path + "'");
  sqlite3_busy_timeout(raw, 5000);
  FS_RETURN_IF_ERROR(Exec(raw, "PRAGMA synchronous = FULL", who + ": '" + path + "'"));
  auto version = Stmt::Prepare(raw, "PRAGMA user_version");
  if (!version.ok()) return version.status();
  FS_RETURN_IF_ERROR(version->Step(who + ": schema version").status());
  if (version->Int(0) != schema_version)
    return InvalidArgument(who + ": '" + path + "' has schema version " +
                           std::to_string(version->Int(0)) + ", expected " +
                           std::to_string(schema_version));
  return db;
}

}  // namespace framescope::store
