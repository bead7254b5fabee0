// Private: the key table shared by load.cpp (parse, validate) and format.cpp (print).
#pragma once

#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <type_traits>
#include <variant>
#include <vector>

#include "framescope/config/config.h"

namespace framescope::config::internal {

// A choice key's field (choices.h), seen through its enumerator's index.
struct ChoiceRef {
  std::span<const std::string_view> names;
  void* field;
  std::size_t (*get)(const void* field);
  void (*set)(void* field, std::size_t index);
};

using Ref = std::variant<std::int64_t*, double*, bool*, std::string*, std::vector<double>*,
                         std::vector<std::int64_t>*, std::optional<double>*, ChoiceRef>;

template <typename T>
Ref MakeRef(T* field) {
  if constexpr (std::is_enum_v<T>) {
    return ChoiceRef{
        ChoiceNames<T>(), field,
        [](const void* f) { return static_cast<std::size_t>(*static_cast<const T*>(f)); },
        [](void* f, std::size_t i) { *static_cast<T*>(f) = static_cast<T>(i); }};
  } else {
    return field;
  }
}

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
