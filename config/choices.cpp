#include "framescope/config/choices.h"

namespace framescope::config {

std::string ChoiceList(std::span<const std::string_view> names) {
  std::string list;
  for (std::string_view n : names) {
    if (!list.empty()) list += " | ";
    list += '"';
    list += n;
    list += '"';
  }
  return list;
}

}  // namespace framescope::config
