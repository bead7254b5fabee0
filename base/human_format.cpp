#include "framescope/base/human_format.h"

#include <cmath>
#include <cstdio>

namespace framescope {

std::string FormatBytes(double bytes) {
  if (!(bytes > 0)) bytes = 0;  // also NaN
  static const char* const kUnits[] = {"B", "KiB", "MiB", "GiB", "TiB"};
  int unit = 0;
  while (bytes >= 1024 && unit < 4) {
    bytes /= 1024;
    ++unit;
  }
  char out[48];
  std::snprintf(out, sizeof out, unit ? "%.1f %s" : "%.0f %s", bytes, kUnits[unit]);
  return out;
}

std::string FormatFixed(double v, int decimals) {
  char out[352];  // %.*f of DBL_MAX with a few decimals fits
  std::snprintf(out, sizeof out, "%.*f", decimals, v);
  return out;
}

std::string FormatDuration(double seconds) {
  if (!(seconds > 0)) seconds = 0;
  char out[48];
  if (seconds < 120)
    std::snprintf(out, sizeof out, "%.0f s", seconds);
  else if (seconds < 7200)
    std::snprintf(out, sizeof out, "%.0f min", seconds / 60);
  else
    std::snprintf(out, sizeof out, "%.1f h", seconds / 3600);
  return out;
}

}  // namespace framescope
