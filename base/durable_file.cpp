#include "framescope/base/durable_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>

namespace framescope {
namespace {

Status FileError(const std::string& what, int err) {
  Status s = ErrnoStatus(what, err);
  if (err == ENOSPC || err == EDQUOT) return Unavailable(s.message());
  return s;
}

enum class Sync { kDurable, kAtomicOnly };

Status WriteViaRename(int dir_fd, const std::string& dir_name, const std::string& name,
                      std::span<const std::uint8_t> bytes, FileAccess access, Sync sync) {
  const std::string tmp = kTempPrefix + name + kTempSuffix;
  const std::string where = dir_name + "/" + name;
  const bool world = access == FileAccess::kWorldReadable;
  UniqueFd fd(
      ::openat(dir_fd, tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, world ? 0644 : 0640));
  if (!fd.valid()) return FileError("cannot create '" + dir_name + "/" + tmp + "'", errno);
  const auto fail = [&](const std::string& what) {
    const int err = errno;
    ::unlinkat(dir_fd, tmp.c_str(), 0);
    return FileError(what, err);
  };
  std::size_t done = 0;
  while (done < bytes.size()) {
    ssize_t n = ::write(fd.get(), bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return fail("cannot write '" + where + "'");
    done += static_cast<std::size_t>(n);
  }
  // The umask narrows open()'s mode; a reader of another user needs 0644.
  // (Only then: a store on a filesystem without modes keeps working.)
  if (world && ::fchmod(fd.get(), 0644) != 0) return fail("cannot chmod '" + where + "'");
  if (sync == Sync::kDurable && ::fsync(fd.get()) != 0) return fail("cannot fsync '" + where + "'");
  fd.Reset();
  if (::renameat(dir_fd, tmp.c_str(), dir_fd, name.c_str()) != 0)
    return fail("cannot rename into '" + where + "'");
  // The rename is durable only once the directory entry is.
  if (sync == Sync::kDurable && ::fsync(dir_fd) != 0)
    return FileError("cannot fsync directory '" + dir_name + "'", errno);
  return Status::Ok();
}

Status WriteViaRename(const std::string& path, std::span<const std::uint8_t> bytes,
                      FileAccess access, Sync sync) {
  const auto slash = path.rfind('/');
  const std::string dir = slash == std::string::npos ? "."
                          : slash == 0               ? "/"
                                                     : path.substr(0, slash);
  const std::string name = slash == std::string::npos ? path : path.substr(slash + 1);
  if (name.empty()) return InvalidArgument("'" + path + "' names a directory, not a file");
  int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return ErrnoStatus("cannot open directory '" + dir + "'", errno);
  UniqueFd dir_fd(fd);
  return WriteViaRename(dir_fd.get(), dir, name, bytes, access, sync);
}

std::span<const std::uint8_t> Bytes(std::string_view text) {
  return {reinterpret_cast<const std::uint8_t*>(text.data()), text.size()};
}

}  // namespace

Result<UniqueFd> OpenDir(const std::string& path) {
  if (::mkdir(path.c_str(), 0750) != 0 && errno != EEXIST)
    return ErrnoStatus("cannot create directory '" + path + "'", errno);
  int fd = ::open(path.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return ErrnoStatus("cannot open directory '" + path + "'", errno);
  return UniqueFd(fd);
}

Status WriteFileDurably(int dir_fd, const std::string& dir_name, const std::string& name,
                        std::span<const std::uint8_t> bytes, FileAccess access) {
  return WriteViaRename(dir_fd, dir_name, name, bytes, access, Sync::kDurable);
}

Status WriteFileDurably(const std::string& path, std::span<const std::uint8_t> bytes,
                        FileAccess access) {
  return WriteViaRename(path, bytes, access, Sync::kDurable);
}

Status WriteFileDurably(const std::string& path, std::string_view text, FileAccess access) {
  return WriteViaRename(path, Bytes(text), access, Sync::kDurable);
}

Status WriteFileAtomically(const std::string& path, std::string_view text, FileAccess access) {
  return WriteViaRename(path, Bytes(text), access, Sync::kAtomicOnly);
}

}  // namespace framescope
