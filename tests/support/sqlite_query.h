// Test helpers: the first column of the first row of `sql` on a database
// opened read-only, as text ("" when there is none) or as a count (-1 when
// the query fails); and a statement run read-write.
#pragma once

#include <sqlite3.h>

#include <cstdint>
#include <string>

namespace framescope::testing {

inline std::string QueryText(const std::string& db_path, const char* sql) {
  sqlite3* db = nullptr;
  std::string out;
  if (sqlite3_open_v2(db_path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) == SQLITE_OK) {
    // The daemon may be committing, or checkpointing its WAL as it stops:
    // wait for it as its own connections do, instead of reading "".
    sqlite3_busy_timeout(db, 10000);
    sqlite3_stmt* st = nullptr;
    if (sqlite3_prepare_v2(db, sql, -1, &st, nullptr) == SQLITE_OK &&
        sqlite3_step(st) == SQLITE_ROW && sqlite3_column_text(st, 0))
      out = reinterpret_cast<const char*>(sqlite3_column_text(st, 0));
    sqlite3_finalize(st);
  }
  sqlite3_close(db);
  return out;
}

// The count `sql` (a SELECT count(*) ...) gives, or -1 when the query
// fails: the database not created yet, or its schema not yet written, as
// a daemon that has just started leaves it. For polling a starting daemon.
inline std::int64_t QueryCount(const std::string& db_path, const char* sql) {
  const std::string text = QueryText(db_path, sql);
  if (text.empty() || text.find_first_not_of("0123456789") != std::string::npos) return -1;
  return std::stoll(text);
}

// Runs `sql` read-write (what a crash would have left behind); false on error.
inline bool ExecSql(const std::string& db_path, const char* sql) {
  sqlite3* db = nullptr;
  bool ok = sqlite3_open_v2(db_path.c_str(), &db, SQLITE_OPEN_READWRITE, nullptr) == SQLITE_OK &&
            sqlite3_busy_timeout(db, 10000) == SQLITE_OK &&
            sqlite3_exec(db, sql, nullptr, nullptr, nullptr) == SQLITE_OK;
  sqlite3_close(db);
  return ok;
}

}  // namespace framescope::testing
