// Byte sizes in the config: an integer number of bytes, or a string with a
// unit ("1 GiB", "500 MB"), so a quota reads as what it is.
#include <cctype>
#include <charconv>
#include <cmath>
#include <string_view>

#include "framescope/config/config.h"

namespace framescope::config {
namespace {

struct Unit {
  std::string_view name;  // compared case-insensitively
  double bytes;
};

// SI units are powers of 1000 and IEC units powers of 1024, as both
// standards define them; no bare "K" or "G", which mean either.
constexpr Unit kUnits[] = {
    {"b", 1},           {"kb", 1e3},           {"mb", 1e6},
    {"gb", 1e9},        {"tb", 1e12},          {"kib", 1024.0},
    {"mib", 1048576.0}, {"gib", 1073741824.0}, {"tib", 1099511627776.0},
};

bool SameLetters(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (std::tolower(static_cast<unsigned char>(a[i])) != b[i]) return false;
  return true;
}

}  // namespace

bool ParseByteSize(const std::string& text, std::int64_t& bytes) {
  std::string_view s(text);
  while (!s.empty() && s.front() == ' ') s.remove_prefix(1);
  while (!s.empty() && s.back() == ' ') s.remove_suffix(1);
  double number = 0;
  auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), number);
  if (ec != std::errc() || end == s.data() || !std::isfinite(number) || number < 0) return false;
  std::string_view unit(end, static_cast<std::size_t>(s.data() + s.size() - end));
  while (!unit.empty() && unit.front() == ' ') unit.remove_prefix(1);
  double scale = unit.empty() ? 1 : 0;
  for (const Unit& u : kUnits)
    if (SameLetters(unit, u.name)) scale = u.bytes;
  if (scale == 0) return false;
  const double value = std::round(number * scale);
  if (value > 4.6e18) return false;  // below INT64_MAX with room for rounding
  bytes = static_cast<std::int64_t>(value);
  return true;
}

}  // namespace framescope::config
