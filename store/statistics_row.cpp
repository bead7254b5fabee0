// The valuation's kernel statistics row: saved while the daemon runs,
// loaded at start (docs/store-schema.md, "Schema version 6").
#include "framescope/store/store.h"
#include "sqlite.h"
#include "store_impl.h"

namespace framescope::store {
namespace {

std::span<const std::uint8_t> Bytes(const std::vector<double>& v) {
  return {reinterpret_cast<const std::uint8_t*>(v.data()), v.size() * sizeof(double)};
}

}  // namespace

Status Store::SaveStatistics(const SavedStatistics& s) {
  if (s.mean.size() != s.var.size() || s.mean.empty())
    return InvalidArgument("kernel statistics: mean and variance need the same width > 0");
  auto st = Stmt::Prepare(impl_->db.get(),
                          "INSERT OR REPLACE INTO kernel_statistics "
                          "(id, feature, saved_at, dim, frames, mean, var) "
                          "VALUES (1, ?, ?, ?, ?, ?, ?)");
  if (!st.ok()) return st.status();
  st->Bind(1, s.feature)
      .Bind(2, s.saved_at_ms)
      .Bind(3, static_cast<std::int64_t>(s.mean.size()))
      .Bind(4, static_cast<std::int64_t>(s.frames))
      .Bind(5, Bytes(s.mean))
      .Bind(6, Bytes(s.var));
  // Static: a save every few seconds allocates nothing of its own
  // (tests/pipeline/allocation_test.cpp counts the process's allocations).
  static const std::string kWhat = "saving the kernel statistics";
  return st->Run(kWhat);
}

Result<SavedStatistics> Store::LoadStatistics() {
  FS_ASSIGN_OR_RETURN(auto st, Stmt::Prepare(impl_->db.get(),
                                             "SELECT feature, saved_at, dim, frames, mean, var "
                                             "FROM kernel_statistics WHERE id = 1"));
  FS_ASSIGN_OR_RETURN(bool has, st.Step("reading the kernel statistics"));
  if (!has) return NotFound("no kernel statistics saved yet");
  SavedStatistics s;
  s.feature = st.Text(0);
  s.saved_at_ms = st.Int(1);
  const std::int64_t dim = st.Int(2);
  const std::int64_t frames = st.Int(3);
  if (dim <= 0 || frames < 0 || !st.ReadDoubles(4, dim, s.mean) || !st.ReadDoubles(5, dim, s.var))
    return Corrupt("the saved kernel statistics have the wrong size (width " + std::to_string(dim) +
                   ", " + std::to_string(st.Blob(4).size()) + " and " +
                   std::to_string(st.Blob(5).size()) + " bytes)");
  s.frames = static_cast<std::uint64_t>(frames);
  return s;
}

}  // namespace framescope::store
