#include "disk_reserve.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <cerrno>

#include "framescope/base/durable_file.h"
#include "framescope/base/unique_fd.h"

namespace framescope::store {
namespace {

// Room left beside a new reserve, so that holding it never fills the disk.
constexpr std::int64_t kHoldMarginBytes = 1 << 20;

Status SyncDir(const std::string& dir) {
  UniqueFd fd(::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
  if (!fd.valid() || ::fsync(fd.get()) != 0)
    return ErrnoStatus("store: cannot fsync '" + dir + "'", errno);
  return Status::Ok();
}

}  // namespace

DiskReserve::DiskReserve(std::string dir)
    : dir_(std::move(dir)),
      path_(dir_ + "/" + kReserveName),
      tmp_(dir_ + "/" + kTempPrefix + kReserveName + kTempSuffix) {}

std::int64_t DiskReserve::FreeBytes() const {
  struct statvfs st;
  if (::statvfs(dir_.c_str(), &st) != 0) return -1;
  return static_cast<std::int64_t>(st.f_bavail) * static_cast<std::int64_t>(st.f_frsize);
}

bool DiskReserve::held() const {
  struct stat st;
  return ::stat(path_.c_str(), &st) == 0;
}

bool DiskReserve::Release() {
  if (::unlink(path_.c_str()) != 0) return false;
  // Best effort: the space is free once unlinked; a crash before the
  // directory reaches the disk brings the file back, which is harmless.
  (void)SyncDir(dir_);
  return true;
}

Result<bool> DiskReserve::Hold(std::int64_t bytes) {
  const std::string& path = path_;
  const std::string& tmp = tmp_;
  if (bytes <= 0) {
    Release();
    return false;
  }
  struct stat st;
  if (::stat(path.c_str(), &st) == 0) {
    if (st.st_size == bytes) return true;
    Release();  // store.reserve_bytes changed: made again at the new size
  }
  if (FreeBytes() < bytes + kHoldMarginBytes) return false;
  (void)::unlink(tmp.c_str());  // a creation a crash interrupted
  UniqueFd fd(::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600));
  if (!fd.valid()) return ErrnoStatus("store: cannot create '" + tmp + "'", errno);
  // posix_fallocate allocates the blocks (ext4, xfs, tmpfs), or glibc
  // writes them: either way the space is taken now, not at the first write.
  if (int err = ::posix_fallocate(fd.get(), 0, bytes); err != 0) {
    ::unlink(tmp.c_str());
    if (err == ENOSPC || err == EDQUOT) return false;
    return ErrnoStatus("store: cannot allocate " + std::to_string(bytes) + " bytes for '" + tmp +
                           "' (store.reserve_bytes)",
                       err);
  }
  if (::fsync(fd.get()) != 0 || ::rename(tmp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    return ErrnoStatus("store: cannot make '" + path + "'", err);
  }
  FS_RETURN_IF_ERROR(SyncDir(dir_));
  return true;
}

}  // namespace framescope::store
