#include "framescope/base/unique_fd.h"

#include <unistd.h>

namespace framescope {

void UniqueFd::Reset(int fd) {
  if (fd_ >= 0 && fd_ != fd) {
    // close() may fail with EINTR, but on Linux the descriptor is released
    // anyway; retrying could close a descriptor another thread just opened.
    ::close(fd_);
  }
  fd_ = fd;
}

}  // namespace framescope
