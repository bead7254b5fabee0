#include "framescope/base/read_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>

#include "framescope/base/unique_fd.h"

namespace framescope {
namespace {

std::string Named(const std::string& path, std::string_view what) {
  std::string s(what);
  if (!s.empty()) s += ' ';
  return s + "'" + path + "'";
}

// Reads the file into `out` (a std::string or a byte vector; its capacity
// is kept), growing it as the file turns out longer than stat said.
template <class Buffer>
Status ReadAll(const std::string& path, std::string_view what, std::size_t max_bytes, Buffer& out) {
  out.clear();
  UniqueFd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (!fd.valid()) return ErrnoStatus("cannot read " + Named(path, what), errno);
  struct stat st {};
  if (::fstat(fd.get(), &st) != 0) return ErrnoStatus("cannot read " + Named(path, what), errno);
  if (S_ISDIR(st.st_mode)) return ErrnoStatus("cannot read " + Named(path, what), EISDIR);
  const auto too_large = [&](std::size_t bytes) {
    return TooLarge(Named(path, what) + " is " + std::to_string(bytes) +
                    " bytes, over the limit of " + std::to_string(max_bytes));
  };
  const auto stat_size = st.st_size > 0 ? static_cast<std::size_t>(st.st_size) : 0;
  if (stat_size > max_bytes) return too_large(stat_size);
  // One byte more than stat says, so that end of file is seen without a
  // second growth when the size was right.
  out.resize(std::max<std::size_t>(stat_size + 1, 4096));
  std::size_t got = 0;
  for (;;) {
    if (got == out.size()) {
      if (got > max_bytes) return too_large(got);
      out.resize(std::min(out.size() * 2, max_bytes + 1));
    }
    const ssize_t n = ::read(fd.get(), out.data() + got, out.size() - got);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return ErrnoStatus("cannot read " + Named(path, what), errno);
    if (n == 0) break;
    got += static_cast<std::size_t>(n);
  }
  if (got > max_bytes) return too_large(got);
  out.resize(got);
  return Status::Ok();
}

}  // namespace

Result<std::string> ReadFile(const std::string& path, std::string_view what,
                             std::size_t max_bytes) {
  std::string text;
  if (Status s = ReadAll(path, what, max_bytes, text); !s.ok()) return s;
  return text;
}

Status ReadFileInto(const std::string& path, std::vector<std::uint8_t>& out, std::string_view what,
                    std::size_t max_bytes) {
  return ReadAll(path, what, max_bytes, out);
}

}  // namespace framescope
