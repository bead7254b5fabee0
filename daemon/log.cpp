#include "log.h"

#include <unistd.h>

#include <cstdarg>
#include <cstdio>

namespace framescope::daemon {

void Log(Priority priority, const char* format, ...) {
  char line[2048];
  int n = std::snprintf(line, sizeof line, "<%d>", static_cast<int>(priority));
  va_list args;
  va_start(args, format);
  int m = std::vsnprintf(line + n, sizeof line - static_cast<std::size_t>(n) - 1, format, args);
  va_end(args);
  std::size_t len = static_cast<std::size_t>(n) + (m < 0 ? 0 : static_cast<std::size_t>(m));
  if (len > sizeof line - 2) len = sizeof line - 2;  // truncated: still one line
  line[len++] = '\n';
  [[maybe_unused]] ssize_t w = ::write(STDERR_FILENO, line, len);
}

}  // namespace framescope::daemon
