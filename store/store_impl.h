// Private: the state behind a Store, shared by store.cpp (open, add),
// reconcile.cpp (crash reconciliation), reference_row.cpp (the FL-MMD
// reference) and lifecycle.cpp (retention's reads, marks and evictions).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "disk_reserve.h"
#include "framescope/base/durable_file.h"
#include "framescope/store/store.h"
#include "sqlite.h"

namespace framescope::store {

class Store::Impl {
 public:
  std::string dir, spool_name;
  UniqueFd lock_fd;  // store.dir/lock, flock'ed while this store is open
  UniqueFd spool_fd;
  DbHandle db;
  DiskReserve reserve{std::string()};  // store.dir's; held() and FreeBytes() allocate nothing
  std::optional<Stmt> insert;
  std::optional<Stmt> counts;  // prepared once: Counts runs every second, allocating nothing
};

// Which labelled frames a read takes (Store's for retention, ModelRegistry's
// for the learner): those of a closed phase, or those labelled by uploads
// in (after, up_to].
struct LabelledSelection {
  std::string where;  // an SQL condition on `frames` with ? parameters
  std::vector<std::int64_t> args;
  static LabelledSelection Phase(std::int64_t phase) { return {"phase = ?", {phase}}; }
  static LabelledSelection Uploads(std::int64_t after, std::int64_t up_to) {
    return {"upload_id > ? AND upload_id <= ?", {after, up_to}};
  }
};
// Prepares "SELECT columns FROM from WHERE <labelled, not being evicted>
// AND selection ORDER BY order_by" with the selection's parameters bound.
// `from` names the frames table `frames` (an alias must keep that name).
Result<Stmt> PrepareLabelled(sqlite3* db, const std::string& columns, const std::string& from,
                             const LabelledSelection& selection, const std::string& order_by);

// The `phases` rows, by number (Store::MarkedPhases, ModelRegistry::MarkedPhases).
Result<std::vector<PhaseRecord>> ReadMarkedPhases(sqlite3* db);

}  // namespace framescope::store
