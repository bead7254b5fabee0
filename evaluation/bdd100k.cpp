#include "framescope/evaluation/bdd100k.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>

namespace framescope::scenario {
namespace {

namespace fs = std::filesystem;

// Easy to hard, as the paper orders Table 1; a value not listed goes after
// the listed ones and before "undefined".
const std::vector<std::string>& Order(const std::string& domain) {
  static const std::vector<std::string> kScene = {"highway", "residential", "city street",
                                                  "tunnel",  "parking lot", "gas stations"};
  static const std::vector<std::string> kWeather = {"clear", "partly cloudy", "overcast",
                                                    "rainy", "snowy",         "foggy"};
  static const std::vector<std::string> kTime = {"daytime", "dawn/dusk", "night"};
  return domain == "scene" ? kScene : domain == "weather" ? kWeather : kTime;
}

int Rank(const std::string& domain, const std::string& value) {
  const auto& order = Order(domain);
  auto it = std::find(order.begin(), order.end(), value);
  if (it != order.end()) return static_cast<int>(it - order.begin());
  return value == "undefined" || value.empty() ? 1000 : 999;
}

std::string AttributeKey(const std::string& domain) {
  return domain == "time" ? "timeofday" : domain;
}

const std::string* StringMember(const nlohmann::json& j, const char* key) {
  auto it = j.find(key);
  return it == j.end() ? nullptr : it->get_ptr<const std::string*>();
}

struct Video {
  std::string name;
  std::string attribute;
  std::vector<FrameTruth> truth;  // by frame index (the sorted image list)
  std::size_t frames = 0;
};

// `key`: the frame attribute that orders the records (the first frame that has it).
Result<Video> ReadVideo(const fs::path& labels, const fs::path& images, const std::string& key) {
  Video v;
  v.name = labels.stem().string();
  std::ifstream in(labels);
  if (!in) return NotFound("cannot read '" + labels.string() + "'");
  const nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  if (j.is_discarded() || !j.is_array())
    return InvalidArgument(labels.string() + ": not a JSON array of Scalabel frames");
  std::error_code ec;
  if (!fs::is_directory(images, ec))
    return NotFound(labels.string() + ": its frames '" + images.string() + "' are missing");
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(images, ec))
    if (e.is_regular_file()) files.push_back(e.path().filename().string());
  std::sort(files.begin(), files.end());
  v.frames = files.size();
  std::map<std::string, std::size_t> index;
  for (std::size_t i = 0; i < files.size(); ++i) index[files[i]] = i;
  for (std::size_t f = 0; f < j.size(); ++f) {
    const nlohmann::json& frame = j[f];
    const std::string where = labels.string() + ": frame " + std::to_string(f);
    if (!frame.is_object()) return InvalidArgument(where + ": not an object");
    const std::string* name = StringMember(frame, "name");
    if (!name) return InvalidArgument(where + ": no \"name\"");
    if (v.attribute.empty() && frame.contains("attributes")) {
      const nlohmann::json& a = frame["attributes"];
      const std::string* value = a.is_object() ? StringMember(a, key.c_str()) : nullptr;
      if (value) v.attribute = *value;
    }
    auto it = index.find(*name);
    if (it == index.end())
      return InvalidArgument(where + ": image '" + *name + "' is not in " + images.string());
    FrameTruth t;
    t.frame = static_cast<std::int64_t>(it->second);
    if (frame.contains("labels") && !frame["labels"].is_null()) {
      const nlohmann::json& labels_json = frame["labels"];
      if (!labels_json.is_array()) return InvalidArgument(where + ": \"labels\" is not an array");
      for (const auto& l : labels_json) {
        const std::string* category = l.is_object() ? StringMember(l, "category") : nullptr;
        if (!category) return InvalidArgument(where + ": a label without \"category\"");
        const int coco = Bdd100kCategoryToCoco(*category);
        if (coco < 0 || !l.contains("box2d")) continue;
        const nlohmann::json& b = l["box2d"];
        bool ok = b.is_object();
        for (const char* k : {"x1", "y1", "x2", "y2"}) ok = ok && b.contains(k) && b[k].is_number();
        if (!ok) return InvalidArgument(where + ": a box2d without numbers x1, y1, x2, y2");
        t.boxes.push_back({coco, 1.0f, b["x1"].get<float>(), b["y1"].get<float>(),
                           b["x2"].get<float>(), b["y2"].get<float>()});
      }
    }
    v.truth.push_back(std::move(t));
  }
  return v;
}

}  // namespace

int Bdd100kCategoryToCoco(const std::string& c) {
  if (c == "pedestrian" || c == "rider" || c == "person") return 0;
  if (c == "bicycle" || c == "bike") return 1;
  if (c == "car") return 2;
  if (c == "motorcycle" || c == "motor") return 3;
  if (c == "bus") return 5;
  if (c == "train") return 6;
  if (c == "truck") return 7;
  return -1;
}

Result<Bdd100kScenario> LoadBdd100k(const Bdd100kOptions& o) {
  if (o.domain != "scene" && o.domain != "weather" && o.domain != "time")
    return InvalidArgument("bdd100k.domain = \"" + o.domain +
                           "\": must be \"scene\", \"weather\" or \"time\"");
  const fs::path labels_dir = fs::path(o.root) / "labels" / "box_track_20" / o.split;
  const fs::path images_dir = fs::path(o.root) / "images" / "track" / o.split;
  std::error_code ec;
  if (!fs::is_directory(labels_dir, ec))
    return NotFound("bdd100k.root: no '" + labels_dir.string() +
                    "' (the MOT 2020 labels, box_track_20)");
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(labels_dir, ec))
    if (e.is_regular_file() && e.path().extension() == ".json") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  if (o.max_videos > 0 && files.size() > static_cast<std::size_t>(o.max_videos))
    files.resize(static_cast<std::size_t>(o.max_videos));
  std::vector<Video> videos;
  const std::string key = AttributeKey(o.domain);
  for (const auto& f : files) {
    FS_ASSIGN_OR_RETURN(auto v, ReadVideo(f, images_dir / f.stem(), key));
    if (v.attribute.empty()) v.attribute = "undefined";
    videos.push_back(std::move(v));
  }
  const std::size_t needed = static_cast<std::size_t>(o.phases + o.validation_videos);
  if (o.phases < 1 || o.validation_videos < 1 || videos.size() < needed)
    return InvalidArgument("bdd100k: " + std::to_string(videos.size()) + " videos in '" +
                           labels_dir.string() + "'; " + std::to_string(o.phases) + " phases and " +
                           std::to_string(o.validation_videos) + " held-out videos need at least " +
                           std::to_string(needed));
  std::stable_sort(videos.begin(), videos.end(), [&](const Video& a, const Video& b) {
    return Rank(o.domain, a.attribute) < Rank(o.domain, b.attribute);
  });

  // Held out: evenly over the order (so in proportion to every value).
  const std::size_t n = videos.size(), held = static_cast<std::size_t>(o.validation_videos);
  std::vector<bool> is_held(n, false);
  for (std::size_t k = 0; k < held; ++k) is_held[(2 * k + 1) * n / (2 * held)] = true;
  const std::size_t streamed = n - held;
  Bdd100kScenario out;
  out.phases.resize(static_cast<std::size_t>(o.phases));
  std::size_t position = 0;  // among the streamed records
  for (std::size_t i = 0; i < n; ++i) {
    const Video& v = videos[i];
    // The phase of this place in the order: a held-out record counts for
    // the phase of the streamed record after it.
    const std::size_t at = std::min(position, streamed - 1);
    const int phase = static_cast<int>(at * static_cast<std::size_t>(o.phases) / streamed) + 1;
    Segment seg;
    seg.source = "images:" + (images_dir / v.name).string();
    seg.label = v.name + " (" + v.attribute + ")";
    seg.truth = v.truth;
    out.records.push_back({v.name, v.attribute, phase});
    if (is_held[i]) {
      out.validation.push_back({phase, std::move(seg)});
    } else {
      Phase& p = out.phases[static_cast<std::size_t>(phase - 1)];
      p.segments.push_back(std::move(seg));
      ++position;
    }
  }
  for (std::size_t p = 0; p < out.phases.size(); ++p) {
    // Name a phase by the values it holds, in order.
    std::string name;
    for (const auto& r : out.records)
      if (r.phase == static_cast<int>(p + 1) && name.find(r.attribute) == std::string::npos)
        name += (name.empty() ? "" : " + ") + r.attribute;
    out.phases[p].name = name;
  }
  return out;
}

}  // namespace framescope::scenario
