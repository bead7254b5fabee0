// Private: reads a whole JSON file. Errors name the file.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "framescope/base/status.h"

namespace framescope::learning {

// kNotFound when the file cannot be opened ("cannot open <what> '<path>'");
// kCorrupt when it is not a JSON object ("<path>: not a JSON object").
Result<nlohmann::json> ReadJsonObject(const std::string& path, const std::string& what);

}  // namespace framescope::learning
