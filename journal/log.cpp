#include "framescope/journal/log.h"

#include <sys/stat.h>
#include <sys/uio.h>
#include <systemd/sd-journal.h>
#include <unistd.h>

#include <atomic>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <iterator>

namespace framescope::journal {
namespace {

// relaxed: a filter level; a line logged just before a change may pass the old one.
std::atomic<int> g_threshold{kInfo};

}  // namespace

void SetLogThreshold(Priority threshold) {
  g_threshold.store(threshold, std::memory_order_relaxed);
}

Priority PriorityOf(config::LogLevel level) {
  switch (level) {
    case config::LogLevel::kErr:
      return kErr;
    case config::LogLevel::kWarning:
      return kWarning;
    case config::LogLevel::kNotice:
      return kNotice;
    case config::LogLevel::kInfo:
      return kInfo;
    case config::LogLevel::kDebug:
      return kDebug;
  }
  return kInfo;
}

namespace {

// True when stderr is the journal's stream ($JOURNAL_STREAM = "dev:ino" of it).
bool StderrIsJournal() {
  const char* env = std::getenv("JOURNAL_STREAM");
  if (!env) return false;
  unsigned long long dev = 0, ino = 0;
  if (std::sscanf(env, "%llu:%llu", &dev, &ino) != 2) return false;
  struct stat st;
  return ::fstat(STDERR_FILENO, &st) == 0 && st.st_dev == dev && st.st_ino == ino;
}

void WriteLine(Priority priority, const char* format, va_list args) {
  char line[2048];
  int n = std::snprintf(line, sizeof line, "<%d>", static_cast<int>(priority));
  int m = std::vsnprintf(line + n, sizeof line - static_cast<std::size_t>(n) - 1, format, args);
  std::size_t len = static_cast<std::size_t>(n) + (m < 0 ? 0 : static_cast<std::size_t>(m));
  if (len > sizeof line - 2) len = sizeof line - 2;  // truncated: still one line
  line[len++] = '\n';
  [[maybe_unused]] ssize_t w = ::write(STDERR_FILENO, line, len);
}

}  // namespace

void Log(Priority priority, const char* format, ...) {
  if (static_cast<int>(priority) > g_threshold.load(std::memory_order_relaxed)) return;
  va_list args;
  va_start(args, format);
  WriteLine(priority, format, args);
  va_end(args);
}

void LogEvent(Priority priority, const char* message_id, std::initializer_list<LogField> fields,
              const char* format, ...) {
  if (static_cast<int>(priority) > g_threshold.load(std::memory_order_relaxed)) return;
  // Decided once: where stderr goes does not change while the process runs.
  static const bool journal = StderrIsJournal();
  va_list args;
  va_start(args, format);
  if (!journal) {
    WriteLine(priority, format, args);
    va_end(args);
    return;
  }
  char message[2048];
  std::vsnprintf(message, sizeof message, format, args);
  va_end(args);
  std::string entries[32];
  std::size_t n = 0;
  entries[n++] = std::string("MESSAGE=") + message;
  entries[n++] = "PRIORITY=" + std::to_string(static_cast<int>(priority));
  entries[n++] = std::string("MESSAGE_ID=") + message_id;
  entries[n++] = "SYSLOG_IDENTIFIER=framescoped";
  for (const LogField& f : fields)
    if (n < std::size(entries)) entries[n++] = std::string(f.name) + "=" + f.value;
  iovec iov[std::size(entries)];
  for (std::size_t i = 0; i < n; ++i) iov[i] = {entries[i].data(), entries[i].size()};
  sd_journal_sendv(iov, static_cast<int>(n));
}

}  // namespace framescope::journal
