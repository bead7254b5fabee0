#include <algorithm>
#include <vector>

#include "schema.h"

namespace framescope::config::internal {
namespace {

std::size_t EditDistance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diag = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

std::string LastPart(const std::string& p) {
  auto dot = p.rfind('.');
  return dot == std::string::npos ? p : p.substr(dot + 1);
}

}  // namespace

std::optional<std::string> Suggest(const std::string& path) {
  std::optional<std::string> best;
  std::size_t best_d = 0;
  for (const Key& k : Keys()) {
    std::string cand = k.path;
    // A typo in the full path, or the right key name under the wrong section.
    std::size_t d =
        std::min(EditDistance(path, cand), EditDistance(LastPart(path), LastPart(cand)) + 1);
    if (!best || d < best_d) {
      best = cand;
      best_d = d;
    }
  }
  // Close: at most a third of the key name, and at least one edit allowed.
  std::size_t limit = std::max<std::size_t>(2, LastPart(path).size() / 3);
  if (best && best_d <= limit) return best;
  return std::nullopt;
}

}  // namespace framescope::config::internal
