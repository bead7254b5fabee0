#include "framescope/learning/manifest.h"

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

#include "framescope/base/durable_file.h"

namespace framescope::learning {
namespace {

Status LineError(const std::string& path, int line, const std::string& what) {
  return Corrupt(path + ":" + std::to_string(line) + ": " + what);
}

}  // namespace

std::string FormatManifestLine(const ManifestEntry& e) {
  nlohmann::json j;
  j["frame_id"] = e.frame_id;
  j["image"] = e.image;
  j["split"] = e.split == Split::kTrain ? "train" : "validation";
  j["phase"] = e.phase;
  j["replay"] = e.replay;
  j["value"] = std::isfinite(e.value) ? e.value : 0.0;
  j["width"] = e.width;
  j["height"] = e.height;
  nlohmann::json boxes = nlohmann::json::array();
  for (const Box& b : e.boxes)
    boxes.push_back({{"class", b.class_id},
                     {"score", b.score},
                     {"x1", b.x1},
                     {"y1", b.y1},
                     {"x2", b.x2},
                     {"y2", b.y2}});
  j["boxes"] = std::move(boxes);
  return j.dump();
}

Status WriteManifest(const std::string& path, const std::vector<ManifestEntry>& entries) {
  std::string text;
  for (const auto& e : entries) text += FormatManifestLine(e) + "\n";
  return WriteFileDurably(path, text);
}

Result<std::vector<ManifestEntry>> ReadManifest(const std::string& path) {
  std::ifstream in(path);
  if (!in) return NotFound("cannot open manifest '" + path + "'");
  std::vector<ManifestEntry> out;
  std::string text;
  for (int line = 1; std::getline(in, text); ++line) {
    if (text.empty()) continue;
    const auto j = nlohmann::json::parse(text, nullptr, false);
    if (j.is_discarded() || !j.is_object()) return LineError(path, line, "not a JSON object");
    ManifestEntry e;
    auto need = [&](const char* key, auto check) -> Status {
      const auto it = j.find(key);
      if (it == j.end() || !check(*it))
        return LineError(path, line, std::string("'") + key + "' is missing or has the wrong type");
      return Status::Ok();
    };
    const auto is_int = [](const nlohmann::json& v) { return v.is_number_integer(); };
    FS_RETURN_IF_ERROR(need("image", [](const nlohmann::json& v) { return v.is_string(); }));
    FS_RETURN_IF_ERROR(need("split", [](const nlohmann::json& v) { return v.is_string(); }));
    FS_RETURN_IF_ERROR(need("phase", is_int));
    FS_RETURN_IF_ERROR(need("width", is_int));
    FS_RETURN_IF_ERROR(need("height", is_int));
    FS_RETURN_IF_ERROR(need("boxes", [](const nlohmann::json& v) { return v.is_array(); }));
    e.image = j["image"].get<std::string>();
    if (e.image.empty() || e.image[0] != '/')
      return LineError(path, line, "'image' must be an absolute path");
    const std::string split = j["split"].get<std::string>();
    if (split == "train") {
      e.split = Split::kTrain;
    } else if (split == "validation") {
      e.split = Split::kValidation;
    } else {
      return LineError(path, line,
                       "'split' = \"" + split + "\": must be \"train\" or \"validation\"");
    }
    e.phase = j["phase"].get<int>();
    e.width = j["width"].get<int>();
    e.height = j["height"].get<int>();
    if (e.width <= 0 || e.height <= 0)
      return LineError(path, line, "'width' and 'height' must be positive");
    e.frame_id = j.value("frame_id", std::int64_t{0});
    // Not j.value("replay", false): GCC 12 at -O3 sees a null dereference
    // in its inlined bool conversion.
    const auto replay = j.find("replay");
    e.replay = replay != j.end() && *replay == true;
    if (j.contains("value") && j["value"].is_number()) e.value = j["value"].get<double>();
    int index = 0;
    for (const auto& b : j["boxes"]) {
      const std::string where = "boxes[" + std::to_string(index++) + "]";
      if (!b.is_object()) return LineError(path, line, where + " is not an object");
      Box box;
      for (const char* k : {"class", "x1", "y1", "x2", "y2"})
        if (!b.contains(k) || !b[k].is_number())
          return LineError(path, line, where + "." + k + " is missing or not a number");
      if (!b["class"].is_number_integer() || b["class"].get<int>() < 0)
        return LineError(path, line, where + ".class must be a class id");
      box.class_id = b["class"].get<int>();
      box.score = b.contains("score") && b["score"].is_number() ? b["score"].get<float>() : 1.0f;
      box.x1 = b["x1"].get<float>();
      box.y1 = b["y1"].get<float>();
      box.x2 = b["x2"].get<float>();
      box.y2 = b["y2"].get<float>();
      if (!(box.x2 >= box.x1) || !(box.y2 >= box.y1) || !std::isfinite(box.x1) ||
          !std::isfinite(box.y1) || !std::isfinite(box.x2) || !std::isfinite(box.y2))
        return LineError(path, line, where + " is not a box (x1 <= x2, y1 <= y2, finite)");
      e.boxes.push_back(box);
    }
    out.push_back(std::move(e));
  }
  return out;
}

}  // namespace framescope::learning
