// Log lines on stderr with sd-daemon priority prefixes ("<4>..."), which
// journald turns into priorities (systemd's daemon(7)). One write(2) per
// line, so lines from different threads never interleave. Events
// (LogEvent) go to the journal natively, with fields, when stderr is the
// journal's stream.
#pragma once

#include <initializer_list>
#include <string>

#include "framescope/config/choices.h"

namespace framescope::journal {

enum Priority { kErr = 3, kWarning = 4, kNotice = 5, kInfo = 6, kDebug = 7 };

[[gnu::format(printf, 2, 3)]] void Log(Priority priority, const char* format, ...);

// A structured field of a journal entry, e.g. {"FRAMESCOPE_SEQ", "1234"}.
struct LogField {
  const char* name;
  std::string value;
};
// An event an operator acts on: with stderr connected to the journal
// ($JOURNAL_STREAM), one sd_journal_send entry with MESSAGE_ID (see
// message_ids.h) and the fields; otherwise the same line as Log.
[[gnu::format(printf, 4, 5)]] void LogEvent(Priority priority, const char* message_id,
                                            std::initializer_list<LogField> fields,
                                            const char* format, ...);

// Lines less important than `threshold` are dropped (log.level). The one
// process-wide setting of the logger: every thread logs through it, and a
// reload changes it live.
void SetLogThreshold(Priority threshold);
// The priority of log.level's choice.
Priority PriorityOf(config::LogLevel level);

}  // namespace framescope::journal
