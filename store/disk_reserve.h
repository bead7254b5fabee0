// The disk reserve: a file of store.reserve_bytes in store.dir that the
// daemon holds back so that, on a full disk, the database can still record,
// reconcile and evict (docs/store-schema.md, "A full disk"). Selected JPEGs
// never use it: selection resumes only once the reserve is held again.
//
// Not thread-safe as an object; Release may run from any thread that has
// its own DiskReserve for the same directory (unlinking a file that is
// gone is not an error), Hold only from the store's owner.
#pragma once

#include <cstdint>
#include <string>

#include "framescope/base/status.h"

namespace framescope::store {

inline constexpr const char* kReserveName = "reserve";

class DiskReserve {
 public:
  explicit DiskReserve(std::string dir);

  // Makes sure the reserve exists at `bytes` (0: none is kept, and any
  // reserve is removed). Creates it only if the filesystem has room for
  // that and 1 MiB more, so holding it never fills the disk itself. Crash-safe: a
  // partial file is ".reserve.tmp", removed by the next Hold. Returns
  // whether the reserve is held.
  Result<bool> Hold(std::int64_t bytes);
  // Removes the reserve, if there is one; true if this call removed it.
  bool Release();
  // held() and FreeBytes() allocate nothing: the spool thread asks every
  // second, and its steady state allocates nothing
  // (tests/daemon/allocation_test.cpp).
  bool held() const;
  // Bytes free to this process on store.dir's filesystem (statvfs
  // f_bavail), or -1 if that cannot be read.
  std::int64_t FreeBytes() const;

 private:
  std::string dir_, path_, tmp_;  // the directory, the reserve, a reserve being made
};

}  // namespace framescope::store
