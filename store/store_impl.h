// Private: the state behind a Store, shared by store.cpp (open, add),
// reconcile.cpp (crash reconciliation), reference_row.cpp (the FL-MMD
// reference) and lifecycle.cpp (retention's reads, marks and evictions).
#pragma once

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

// The `phases` rows, by number (Store::MarkedPhases, ModelRegistry::MarkedPhases).
Result<std::vector<PhaseRecord>> ReadMarkedPhases(sqlite3* db);

}  // namespace framescope::store
