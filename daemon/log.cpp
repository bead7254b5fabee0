#include "log.h"

#include <unistd.h>

#include <atomic>
#include <cstdarg>
#include <cstdio>

namespace framescope::daemon {
namespace {

// relaxed: a filter level; a line logged just before a change may pass the old one.
std::atomic<int> g_threshold{kInfo};

}  // namespace

void SetLogThreshold(Priority threshold) {
  g_threshold.store(threshold, std::memory_order_relaxed);
}

bool ParsePriority(const std::string& name, Priority& out) {
  static constexpr struct {
    const char* name;
    Priority p;
  } kNames[] = {{"err", kErr},
                {"warning", kWarning},
                {"notice", kNotice},
                {"info", kInfo},
                {"debug", kDebug}};
  for (const auto& n : kNames)
    if (name == n.name) {
      out = n.p;
      return true;
    }
  return false;
}

void Log(Priority priority, const char* format, ...) {
  if (static_cast<int>(priority) > g_threshold.load(std::memory_order_relaxed)) return;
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
