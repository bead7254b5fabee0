// The FL-MMD reference's row: saved when the reservoir fills, loaded at
// start (docs/store-schema.md, "Schema version 1").
#include "framescope/store/store.h"
#include "spool_dir.h"
#include "sqlite.h"
#include "store_impl.h"

namespace framescope::store {
namespace {

// The one reader of the `reference` row: its width and rows; kNotFound
// when none is saved.
Status ReadReferenceRow(sqlite3* db, std::size_t& dim, std::vector<double>& rows) {
  FS_ASSIGN_OR_RETURN(auto st,
                      Stmt::Prepare(db, "SELECT dim, rows, data FROM reference WHERE id = 1"));
  auto has = st.Step("reading the FL-MMD reference");
  if (!has.ok()) return has.status();
  if (!*has) return NotFound("no FL-MMD reference saved yet (the reservoir is not full)");
  // Each count bounded before the product (sqlite.h, ReadDoubles).
  constexpr std::int64_t kMaxCount = std::int64_t{1} << 24;
  const std::int64_t width = st.Int(0);
  const std::int64_t count = st.Int(1);
  if (width <= 0 || width > kMaxCount || count < 0 || count > kMaxCount ||
      !st.ReadDoubles(2, count * width, rows))
    return Corrupt("the saved FL-MMD reference has the wrong size (" + std::to_string(count) +
                   " rows of width " + std::to_string(width) + ", " +
                   std::to_string(st.Blob(2).size()) + " bytes)");
  dim = static_cast<std::size_t>(width);
  return Status::Ok();
}

}  // namespace

Status Store::SaveReference(std::size_t dim, const std::vector<double>& rows) {
  auto st =
      Stmt::Prepare(impl_->db.get(),
                    "INSERT OR REPLACE INTO reference (id, dim, rows, data) VALUES (1, ?, ?, ?)");
  if (!st.ok()) return st.status();
  std::span<const std::uint8_t> blob(reinterpret_cast<const std::uint8_t*>(rows.data()),
                                     rows.size() * sizeof(double));
  st->Bind(1, static_cast<std::int64_t>(dim))
      .Bind(2, static_cast<std::int64_t>(rows.size() / dim))
      .Bind(3, blob);
  return st->Run("saving the FL-MMD reference");
}

Status Store::LoadReference(std::size_t dim, std::vector<double>& rows) {
  std::size_t saved_dim = 0;
  Status s = ReadReferenceRow(impl_->db.get(), saved_dim, rows);
  if (s.code() == Code::kNotFound || (s.ok() && saved_dim != dim)) {
    rows.clear();  // none saved, or saved for another width
    return Status::Ok();
  }
  return s;
}

Status ReadSavedReference(const std::string& dir, std::size_t& dim, std::vector<double>& rows) {
  const std::string path = dir + "/" + kDbName;
  sqlite3* raw = nullptr;
  int rc = sqlite3_open_v2(path.c_str(), &raw, SQLITE_OPEN_READONLY | SQLITE_OPEN_NOMUTEX, nullptr);
  DbHandle db(raw);
  if (rc != SQLITE_OK) return SqliteError(raw, rc, "cannot open '" + path + "'");
  sqlite3_busy_timeout(raw, 5000);
  return ReadReferenceRow(raw, dim, rows);
}

}  // namespace framescope::store
