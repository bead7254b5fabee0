#include "framescope/evaluation/labeler.h"

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

#include "framescope/base/durable_file.h"
#include "framescope/base/read_file.h"
#include "framescope/evaluation/frame_cache.h"

namespace framescope::evaluation {
namespace {

constexpr int kAttempts = 5;

std::string EntryPath(const std::string& cache_dir, const std::string& sha) {
  return cache_dir + "/labels/" + sha.substr(0, 2) + "/" + sha + ".json";
}

// `version` gets the entry's model_version ("" when absent), so that a run
// served wholly from the cache still names the oracle that labelled it.
bool ReadEntry(const std::string& path, FrameLabels& out, std::string& version) {
  std::ifstream in(path);
  if (!in) return false;
  const nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  if (j.is_discarded() || !j.is_object()) return false;
  out = {};
  // A byte count that is there but not a number is damage: a miss, not a throw.
  for (auto [key, field] :
       {std::pair{"bytes_up", &out.bytes_up}, {"bytes_down", &out.bytes_down}}) {
    const auto n = j.find(key);
    if (n == j.end()) continue;
    if (!n->is_number_integer()) return false;
    *field = n->get<std::int64_t>();
  }
  // find + get_ptr, not json::value: GCC 12 at -O3 warns inside it for strings.
  const auto v = j.find("model_version");
  const auto* s = v == j.end() ? nullptr : v->get_ptr<const std::string*>();
  version = s ? *s : "";
  const auto boxes = j.find("boxes");
  if (boxes == j.end() || !boxes->is_array()) return false;
  for (const auto& b : *boxes) {
    if (!b.is_array() || b.size() != 6) return false;
    for (const auto& x : b)
      if (!x.is_number()) return false;  // a damaged entry is a miss, not a throw
    out.boxes.push_back({b[0].get<std::int32_t>(), b[1].get<float>(), b[2].get<float>(),
                         b[3].get<float>(), b[4].get<float>(), b[5].get<float>()});
  }
  return true;
}

Status WriteEntry(const std::string& path, const FrameLabels& l, const std::string& version) {
  nlohmann::json boxes = nlohmann::json::array();
  for (const auto& b : l.boxes) boxes.push_back({b.class_id, b.score, b.x1, b.y1, b.x2, b.y2});
  const nlohmann::json j = {{"model_version", version},
                            {"bytes_up", l.bytes_up},
                            {"bytes_down", l.bytes_down},
                            {"boxes", boxes}};
  std::error_code ec;
  std::filesystem::create_directories(std::filesystem::path(path).parent_path(), ec);
  return WriteFileDurably(path, j.dump() + "\n");
}

Result<std::vector<std::uint8_t>> ReadBytes(const std::string& path) {
  std::vector<std::uint8_t> bytes;
  if (Status s = ReadFileInto(path, bytes); !s.ok()) return s;
  return bytes;
}

}  // namespace

Labeler::Labeler(LabelerOptions options, std::string cache_dir)
    : options_(std::move(options)), cache_dir_(std::move(cache_dir)) {}

Result<std::vector<FrameLabels>> Labeler::Label(const std::vector<std::string>& jpeg_paths,
                                                Progress& progress) {
  std::vector<FrameLabels> out(jpeg_paths.size());
  std::vector<std::string> shas(jpeg_paths.size());
  std::vector<std::size_t> missing;
  for (std::size_t i = 0; i < jpeg_paths.size(); ++i) {
    FS_ASSIGN_OR_RETURN(auto bytes, ReadBytes(jpeg_paths[i]));
    shas[i] = Sha256Hex(bytes);
    std::string version;
    if (!ReadEntry(EntryPath(cache_dir_, shas[i]), out[i], version))
      missing.push_back(i);
    else if (version_.empty())
      version_ = version;
  }
  if (missing.empty()) return out;
  if (!client_) {
    if (!options_.connect) return Internal("labels missing from the cache and no oracle to ask");
    FS_ASSIGN_OR_RETURN(auto c, options_.connect());
    client_ = std::move(c);
  }
  const oracle::ClientOptions& client_options = *client_;

  // Misses, in batches, over several connections. Each batch writes only
  // its own frames' slots of `out`; the first error wins.
  const std::size_t batch = static_cast<std::size_t>(std::max(1, options_.batch_frames));
  const std::size_t batches = (missing.size() + batch - 1) / batch;
  std::atomic<std::size_t> next{0}, done{0};
  std::mutex mu;
  Status first_error;
  std::string version;
  auto worker = [&] {
    auto client = oracle::Client::Create(client_options);
    if (!client.ok()) {
      std::lock_guard<std::mutex> lock(mu);
      if (first_error.ok()) first_error = client.status();
      return;
    }
    for (;;) {
      const std::size_t b = next.fetch_add(1);
      if (b >= batches) return;
      {
        std::lock_guard<std::mutex> lock(mu);
        if (!first_error.ok()) return;
      }
      const std::size_t from = b * batch, to = std::min(missing.size(), from + batch);
      std::vector<std::vector<std::uint8_t>> images;
      std::vector<std::span<const std::uint8_t>> spans;
      std::uint64_t total_bytes = 0;
      Status failed;
      for (std::size_t k = from; k < to && failed.ok(); ++k) {
        auto bytes = ReadBytes(jpeg_paths[missing[k]]);
        if (!bytes.ok())
          failed = bytes.status();
        else
          images.push_back(std::move(*bytes));
      }
      for (const auto& im : images) {
        spans.emplace_back(im);
        total_bytes += im.size();
      }
      oracle::Reply reply;
      for (int attempt = 1; failed.ok() && attempt <= kAttempts; ++attempt) {
        reply = (*client)->Infer(spans);
        if (reply.status.code() != Code::kUnavailable) break;
        std::this_thread::sleep_for(std::chrono::seconds(1));
      }
      if (failed.ok() && !reply.status.ok())
        failed = Status(reply.status.code(), "oracle " + client_options.url + ": " +
                                                 reply.status.message() + " (after " +
                                                 std::to_string(kAttempts) + " attempts at most)");
      for (std::size_t k = 0; failed.ok() && k < reply.response.errors.size(); ++k)
        if (!reply.response.errors[k].empty())
          failed = InvalidArgument("oracle refused '" + jpeg_paths[missing[from + k]] +
                                   "': " + reply.response.errors[k]);
      if (failed.ok()) {
        const std::size_t n = to - from;
        for (std::size_t k = 0; k < n; ++k) {
          FrameLabels& l = out[missing[from + k]];
          l = {};
          l.bytes_up =
              total_bytes
                  ? static_cast<std::int64_t>(static_cast<double>(reply.bytes_up) *
                                              static_cast<double>(images[k].size()) / total_bytes)
                  : 0;
          l.bytes_down = reply.bytes_down / static_cast<std::int64_t>(n);
        }
        for (const auto& d : reply.response.detections) {
          if (d.image < 0 || static_cast<std::size_t>(d.image) >= n) continue;
          out[missing[from + static_cast<std::size_t>(d.image)]].boxes.push_back(d);
        }
        for (std::size_t k = 0; k < n && failed.ok(); ++k)
          failed = WriteEntry(EntryPath(cache_dir_, shas[missing[from + k]]),
                              out[missing[from + k]], reply.response.model_version);
      }
      std::lock_guard<std::mutex> lock(mu);
      if (!failed.ok()) {
        if (first_error.ok()) first_error = failed;
        return;
      }
      if (version.empty()) version = reply.response.model_version;
      done.fetch_add(to - from);
    }
  };
  const int threads = std::max(1, std::min<int>(options_.connections, static_cast<int>(batches)));
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) pool.emplace_back(worker);
  // Progress from this thread while the clients work.
  for (;;) {
    const std::size_t d = done.load();
    progress.Update(d, static_cast<double>(d) / static_cast<double>(missing.size()));
    {
      std::lock_guard<std::mutex> lock(mu);
      if (!first_error.ok() || d >= missing.size()) break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  for (auto& t : pool) t.join();
  if (!first_error.ok()) return first_error;
  sent_ += missing.size();
  if (!version.empty()) version_ = version;
  return out;
}

}  // namespace framescope::evaluation
