#include "framescope/evaluation/evaluation_files.h"

#include <fstream>
#include <nlohmann/json.hpp>

#include "framescope/base/durable_file.h"
#include "framescope/evaluation/results.h"

namespace framescope::evaluation {
namespace {

nlohmann::json Boxes(const std::vector<learning::Box>& boxes) {
  nlohmann::json a = nlohmann::json::array();
  for (const auto& b : boxes) a.push_back({b.class_id, b.score, b.x1, b.y1, b.x2, b.y2});
  return a;
}

// REQUIRES: j is an array of [class, score, x1, y1, x2, y2].
bool ParseBoxes(const nlohmann::json& j, std::vector<learning::Box>& out) {
  if (!j.is_array()) return false;
  for (const auto& b : j) {
    if (!b.is_array() || b.size() != 6) return false;
    for (const auto& x : b)
      if (!x.is_number()) return false;
    out.push_back({b[0].get<std::int32_t>(), b[1].get<float>(), b[2].get<float>(),
                   b[3].get<float>(), b[4].get<float>(), b[5].get<float>()});
  }
  return true;
}

// A string member, "" when absent (no json::value: GCC 12 at -O3 sees a
// null dereference inside it).
std::string StringField(const nlohmann::json& j, const char* key) {
  auto it = j.find(key);
  if (it == j.end()) return "";
  const auto* s = it->get_ptr<const std::string*>();
  return s ? *s : "";
}

Result<nlohmann::json> ReadJson(const std::string& path) {
  std::ifstream in(path);
  if (!in) return NotFound("cannot read '" + path + "'");
  nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  if (j.is_discarded()) return InvalidArgument(path + ": not JSON");
  return j;
}

}  // namespace

std::vector<std::string> ClassNames(const scenario::Scenario& sc) {
  std::vector<std::string> names;
  for (auto c : sc.config.learning.classes) names.push_back(ClassName(static_cast<int>(c)));
  return names;
}

Status WriteValidation(const std::string& path, const scenario::Scenario& sc,
                       const PreparedScenario& prepared) {
  nlohmann::json frames = nlohmann::json::array(), names = nlohmann::json::array();
  // A unit: a run of consecutive held-out frames of one segment.
  int unit = -1;
  const PreparedSegment* last_segment = nullptr;
  std::size_t last_index = 0;
  for (std::size_t p = 0; p < prepared.phases.size(); ++p) {
    const auto& pp = prepared.phases[p];
    names.push_back(pp.name);
    for (std::size_t k = 0; k < pp.validation.size(); ++k) {
      const FrameRef& f = pp.validation[k];
      if (f.segment != last_segment || f.index != last_index + 1) ++unit;
      last_segment = f.segment;
      last_index = f.index;
      frames.push_back({{"phase", p + 1},
                        {"unit", unit},
                        {"segment", f.segment->label},
                        {"frame", f.index},
                        {"truth", Boxes(pp.truth[k])}});
    }
  }
  const nlohmann::json j = {{"scenario", sc.name},
                            {"truth_source", prepared.truth_source},
                            {"oracle_version", prepared.oracle_version},
                            {"reference", prepared.reference},
                            {"pixel_seed", prepared.pixel_seed},
                            {"train_labels", TrainLabelsName(prepared.labels)},
                            {"block_frames", sc.config.selection.block_frames},
                            {"classes", sc.config.learning.classes},
                            {"phase_names", names},
                            {"frames", frames}};
  return WriteFileDurably(path, j.dump() + "\n");
}

Result<ValidationSet> ReadValidation(const std::string& path) {
  FS_ASSIGN_OR_RETURN(auto j, ReadJson(path));
  ValidationSet v;
  const nlohmann::json& root = j;
  if (!root.is_object() || !root.contains("frames") || !root["frames"].is_array())
    return InvalidArgument(path + ": not a framescope-eval validation.json");
  v.scenario = StringField(root, "scenario");
  v.truth_source = StringField(root, "truth_source");
  v.oracle_version = StringField(root, "oracle_version");
  v.reference = StringField(root, "reference");
  if (root.contains("pixel_seed") && root["pixel_seed"].is_number_unsigned())  // from 2026-12-23
    v.pixel_seed = root["pixel_seed"].get<std::uint64_t>();
  if (root.contains("train_labels")) {  // from 2026-12-24; before, every run's were "sent"
    const auto* labels = root["train_labels"].get_ptr<const std::string*>();
    if (!labels || (*labels != "sent" && *labels != "clean"))
      return InvalidArgument(path + ": train_labels is " + root["train_labels"].dump() +
                             ", not \"sent\" or \"clean\"");
    v.train_labels = *labels;
  }
  if (root.contains("block_frames") && root["block_frames"].is_number_integer())
    v.block_frames = root["block_frames"].get<std::int64_t>();
  // A missing key is an empty list (operator[] on a const json must not be
  // asked for a key it lacks: that is undefined behaviour in nlohmann).
  if (root.contains("classes")) {
    const nlohmann::json& classes = root["classes"];
    if (!classes.is_array()) return InvalidArgument(path + ": classes is not an array");
    for (const auto& c : classes) {
      if (!c.is_number_integer())
        return InvalidArgument(path + ": classes holds " + c.dump() + ", not a class id");
      v.classes.push_back(c.get<int>());
    }
  }
  if (root.contains("phase_names") && root["phase_names"].is_array()) {
    for (const auto& n : root["phase_names"]) {
      const auto* name = n.get_ptr<const std::string*>();
      v.phase_names.push_back(name ? *name : "");
    }
  }
  const nlohmann::json& frames = root["frames"];
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const nlohmann::json& f = frames[i];
    std::vector<learning::Box> truth;
    if (!f.is_object() || !f.contains("truth") || !ParseBoxes(f["truth"], truth) ||
        !f.contains("phase") || !f["phase"].is_number_integer())
      return InvalidArgument(path + ": frames[" + std::to_string(i) + "] is malformed");
    v.phases.push_back(f["phase"].get<int>());
    v.units.push_back(f.contains("unit") && f["unit"].is_number_integer() ? f["unit"].get<int>()
                                                                          : static_cast<int>(i));
    v.truth.push_back(std::move(truth));
  }
  return v;
}

Status WriteDetections(const std::string& path,
                       const std::vector<std::vector<learning::Box>>& detections) {
  nlohmann::json a = nlohmann::json::array();
  for (const auto& d : detections) a.push_back(Boxes(d));
  return WriteFileDurably(path, a.dump() + "\n");
}

Result<std::vector<std::vector<learning::Box>>> ReadDetections(const std::string& path) {
  FS_ASSIGN_OR_RETURN(auto j, ReadJson(path));
  if (!j.is_array()) return InvalidArgument(path + ": expected an array of frames");
  std::vector<std::vector<learning::Box>> out;
  const nlohmann::json& frames = j;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    std::vector<learning::Box> boxes;
    if (!ParseBoxes(frames[i], boxes))
      return InvalidArgument(path + ": frame " + std::to_string(i) + " is malformed");
    out.push_back(std::move(boxes));
  }
  return out;
}

}  // namespace framescope::evaluation
