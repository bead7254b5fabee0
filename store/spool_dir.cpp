#include "spool_dir.h"

#include <dirent.h>
#include <unistd.h>

#include <cerrno>
#include <memory>

#include "framescope/base/durable_file.h"

namespace framescope::store {

Status ForEachName(int dir_fd, const std::string& dir_name,
                   const std::function<void(const std::string&)>& fn) {
  int dup = ::dup(dir_fd);
  if (dup < 0) return ErrnoStatus("cannot read '" + dir_name + "'", errno);
  std::unique_ptr<DIR, int (*)(DIR*)> d(::fdopendir(dup), &::closedir);
  if (!d) {
    ::close(dup);
    return ErrnoStatus("cannot read '" + dir_name + "'", errno);
  }
  ::rewinddir(d.get());
  while (dirent* e = ::readdir(d.get())) {
    const std::string name = e->d_name;
    if (name != "." && name != "..") fn(name);
  }
  return Status::Ok();
}

Result<std::size_t> CountSpoolJpegs(int spool_fd, const std::string& spool_name) {
  std::size_t n = 0;
  FS_RETURN_IF_ERROR(ForEachName(spool_fd, spool_name, [&](const std::string& name) {
    n += name.ends_with(".jpg") && !name.starts_with(kTempPrefix);
  }));
  return n;
}

}  // namespace framescope::store
