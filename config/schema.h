// Private: the key table shared by load.cpp (parse, validate) and format.cpp (print).
#pragma once

#include <optional>
#include <span>
#include <string>
#include <variant>
#include <vector>

#include "framescope/config/config.h"

namespace framescope::config::internal {

using Ref = std::variant<std::int64_t*, double*, bool*, std::string*, std::vector<double>*,
                         std::vector<std::int64_t>*, std::optional<double>*>;

struct Key {
  const char* path;  // "section.key" or "section.sub.key"
  const char* doc;
  Ref (*ref)(Config&);
  // "" when the value (seen in the context of the whole config) is valid,
  // else what was expected: "must be an odd integer >= 3".
  std::string (*check)(const Config&);
};

std::span<const Key> Keys();

// Sections that hold keys directly ("camera", "valuation.backbone", ...).
bool IsSection(const std::string& path);

// The closest known key to `path`, if it is close enough to be a likely typo.
std::optional<std::string> Suggest(const std::string& path);

std::string FormatValue(const Ref& ref);

}  // namespace framescope::config::internal
