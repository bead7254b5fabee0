#include "json_file.h"

#include "framescope/base/read_file.h"

namespace framescope::learning {

Result<nlohmann::json> ReadJsonObject(const std::string& path, const std::string& what) {
  FS_ASSIGN_OR_RETURN(auto text, ReadFile(path, what));
  auto j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) return Corrupt(path + ": not a JSON object");
  return j;
}

}  // namespace framescope::learning
