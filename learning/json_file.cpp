#include "json_file.h"

#include <fstream>
#include <sstream>

namespace framescope::learning {

Result<nlohmann::json> ReadJsonObject(const std::string& path, const std::string& what) {
  std::ifstream in(path);
  if (!in) return NotFound("cannot open " + what + " '" + path + "'");
  std::stringstream text;
  text << in.rdbuf();
  auto j = nlohmann::json::parse(text.str(), nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) return Corrupt(path + ": not a JSON object");
  return j;
}

}  // namespace framescope::learning
