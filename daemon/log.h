// Log lines on stderr with sd-daemon priority prefixes ("<4>..."), which
// journald turns into priorities (systemd's daemon(7)). One write(2) per
// line, so lines from different threads never interleave.
#pragma once

#include <string>

namespace framescope::daemon {

enum Priority { kErr = 3, kWarning = 4, kNotice = 5, kInfo = 6, kDebug = 7 };

[[gnu::format(printf, 2, 3)]] void Log(Priority priority, const char* format, ...);

// Lines less important than `threshold` are dropped (log.level). The one
// process-wide setting of the logger: every thread logs through it, and a
// reload changes it live.
void SetLogThreshold(Priority threshold);
// "err" | "warning" | "notice" | "info" | "debug"; false for anything else.
bool ParsePriority(const std::string& name, Priority& out);

}  // namespace framescope::daemon
