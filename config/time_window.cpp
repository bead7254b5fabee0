// learning.idle.window: parsed by the schema's check and by the daemon's idle
// monitor, so both agree on what a window is.
#include <cstdio>

#include "framescope/config/config.h"

namespace framescope::config {
namespace {

// "HH:MM" at text[pos..pos+5).
bool ParseClock(const std::string& text, std::size_t pos, int& minutes) {
  if (pos + 5 > text.size() || text[pos + 2] != ':') return false;
  for (std::size_t i : {pos, pos + 1, pos + 3, pos + 4})
    if (text[i] < '0' || text[i] > '9') return false;
  const int h = (text[pos] - '0') * 10 + (text[pos + 1] - '0');
  const int m = (text[pos + 3] - '0') * 10 + (text[pos + 4] - '0');
  if (h > 23 || m > 59) return false;
  minutes = h * 60 + m;
  return true;
}

}  // namespace

bool ParseTimeWindow(const std::string& text, int& from_min, int& to_min) {
  if (text.size() != 11 || text[5] != '-') return false;
  int from = 0, to = 0;
  if (!ParseClock(text, 0, from) || !ParseClock(text, 6, to) || from == to) return false;
  from_min = from;
  to_min = to;
  return true;
}

bool InTimeWindow(int now_min, int from_min, int to_min) {
  if (from_min < to_min) return now_min >= from_min && now_min < to_min;
  return now_min >= from_min || now_min < to_min;  // wraps midnight
}

}  // namespace framescope::config
