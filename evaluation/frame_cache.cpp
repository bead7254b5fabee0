#include "framescope/evaluation/frame_cache.h"

#include <fcntl.h>
#include <openssl/evp.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <sstream>

#include "framescope/base/durable_file.h"
#include "framescope/base/hex.h"
#include "framescope/base/unique_fd.h"
#include "framescope/hal/jpeg_encoder.h"
#include "framescope/hal/source.h"

namespace framescope::evaluation {
namespace {

constexpr int kFormat = 2;  // bump when the files change (2: noise and rain seeded by PixelSeed)

std::string Name(std::size_t i) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%06zu.jpg", i);
  return buf;
}

// Appends floats to a file through one buffered descriptor.
class FloatWriter {
 public:
  Status Open(const std::string& path) {
    path_ = path;
    fd_ = UniqueFd(::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0640));
    return fd_.valid() ? Status::Ok() : ErrnoStatus("cannot write '" + path + "'", errno);
  }
  Status Append(const float* p, std::size_t n) {
    const auto* bytes = reinterpret_cast<const char*>(p);
    std::size_t left = n * sizeof(float);
    while (left > 0) {
      const ssize_t w = ::write(fd_.get(), bytes, left);
      if (w < 0 && errno == EINTR) continue;
      if (w <= 0) return ErrnoStatus("cannot write '" + path_ + "'", errno);
      bytes += w;
      left -= static_cast<std::size_t>(w);
    }
    return Status::Ok();
  }
  Status Finish() {
    if (::fsync(fd_.get()) != 0) return ErrnoStatus("cannot sync '" + path_ + "'", errno);
    fd_ = UniqueFd();
    return Status::Ok();
  }

 private:
  std::string path_;
  UniqueFd fd_;
};

// A cache file: written plainly, made durable in one syncfs before meta.json.
Status WriteCacheFile(const std::string& path, const std::vector<std::uint8_t>& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(bytes.data()),
            static_cast<std::streamsize>(bytes.size()));
  out.close();
  return out ? Status::Ok() : ErrnoStatus("cannot write '" + path + "'", errno);
}

std::string Key(const scenario::Segment& seg, const config::Config& config,
                const std::string& models_dir, const valuation::Backbone& backbone,
                std::uint64_t pixel_seed) {
  const auto& b = config.valuation.backbone;
  const std::string model = valuation::ResolveModelPath(b.model, models_dir);
  struct stat st {};
  ::stat(model.c_str(), &st);
  std::ostringstream k;
  k << "framescope-eval frames v" << kFormat << "\n"
    << seg.source << "\n"
    << seg.frames.first << " " << seg.frames.end << "\n"
    << seg.transform.text() << "\n"
    << model << " " << st.st_size << " " << st.st_mtim.tv_sec << "\n"
    << b.input_width << "x" << b.input_height << " " << b.output << " " << b.scale << "\n"
    << "map " << backbone.map_output() << "\n"
    << config.store.jpeg_quality << "\n";
  if (pixel_seed != 0) k << "pixel seed " << pixel_seed << "\n";  // 0: the keys of before
  const std::string text = k.str();
  return Sha256Hex({reinterpret_cast<const std::uint8_t*>(text.data()), text.size()});
}

Result<std::unique_ptr<PreparedSegment>> Load(const std::string& dir) {
  std::ifstream in(dir + "/meta.json");
  if (!in) return NotFound("no cache at '" + dir + "'");
  const nlohmann::json meta = nlohmann::json::parse(in, nullptr, false);
  if (meta.is_discarded() || !meta.is_object() || meta.value("format", 0) != kFormat)
    return NotFound("stale cache at '" + dir + "'");
  auto p = std::make_unique<PreparedSegment>();
  p->dir = dir;
  const auto* label =
      meta.contains("label") ? meta["label"].get_ptr<const std::string*>() : nullptr;
  p->label = label ? *label : "";
  p->frames = meta.value("frames", std::size_t{0});
  p->width = meta.value("width", 0);
  p->height = meta.value("height", 0);
  p->fps = meta.value("fps", 0.0);
  p->dim = meta.value("dim", std::size_t{0});
  p->channels = meta.value("channels", 0);
  p->grid_height = meta.value("grid_height", 0);
  p->grid_width = meta.value("grid_width", 0);
  const nlohmann::json& sizes = meta["jpeg_bytes"];
  for (const auto& b : sizes) p->jpeg_bytes.push_back(b.get<std::uint64_t>());
  FS_ASSIGN_OR_RETURN(auto pooled, MappedFloats::Open(dir + "/pooled.f32"));
  FS_ASSIGN_OR_RETURN(auto maps, MappedFloats::Open(dir + "/maps.f32"));
  p->pooled = std::move(pooled);
  p->maps = std::move(maps);
  const std::size_t map_floats =
      static_cast<std::size_t>(p->channels) * p->grid_height * p->grid_width;
  if (p->jpeg_bytes.size() != p->frames || p->pooled.size() != p->frames * p->dim ||
      p->maps.size() != p->frames * map_floats)
    return NotFound("damaged cache at '" + dir + "'");
  return p;
}

// The seed of a segment's noise and rain: what decides its pixels (the
// source's file name, the frame range, the transform), and nothing that
// depends on where the checkout is or when the model was built. Before
// 2026-12-23 it was the cache key, which holds the model's absolute path
// and mtime: every new checkout or model build drew other noise and rain,
// so a scenario's noisy phases (and their digests) were not reproducible.
// A non-zero `draw` (PrepareOptions::pixel_seed) adds a line, so draw 0 keeps
// the seeds, and the pixels, every earlier report was made with.
std::uint64_t PixelSeed(const scenario::Segment& seg, std::uint64_t draw) {
  const std::string& src = seg.source;
  const std::string name = src.substr(src.find_last_of("/:") + 1);
  std::ostringstream k;
  k << "framescope-eval pixels v1\n"
    << name << "\n"
    << seg.frames.first << " " << seg.frames.end << "\n"
    << seg.transform.text() << "\n";
  if (draw != 0) k << "draw " << draw << "\n";
  const std::string text = k.str();
  const std::string hex =
      Sha256Hex({reinterpret_cast<const std::uint8_t*>(text.data()), text.size()});
  return std::stoull(hex.substr(0, 16), nullptr, 16);
}

}  // namespace

std::string Sha256Hex(std::span<const std::uint8_t> bytes) {
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  EVP_Digest(bytes.data(), bytes.size(), md, &len, EVP_sha256(), nullptr);
  return LowerHex(std::span<const std::uint8_t>(md, len));
}

Result<MappedFloats> MappedFloats::Open(const std::string& path) {
  UniqueFd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (!fd.valid()) return ErrnoStatus("cannot open '" + path + "'", errno);
  struct stat st {};
  if (::fstat(fd.get(), &st) != 0) return ErrnoStatus("cannot stat '" + path + "'", errno);
  MappedFloats m;
  m.bytes_ = static_cast<std::size_t>(st.st_size);
  m.count_ = m.bytes_ / sizeof(float);
  if (m.bytes_ == 0) return m;
  void* p = ::mmap(nullptr, m.bytes_, PROT_READ, MAP_SHARED, fd.get(), 0);
  if (p == MAP_FAILED) return ErrnoStatus("cannot map '" + path + "'", errno);
  m.data_ = static_cast<const float*>(p);
  return m;
}

MappedFloats::~MappedFloats() {
  if (data_) ::munmap(const_cast<float*>(data_), bytes_);
}

MappedFloats::MappedFloats(MappedFloats&& o) noexcept
    : data_(o.data_), count_(o.count_), bytes_(o.bytes_) {
  o.data_ = nullptr;
  o.count_ = o.bytes_ = 0;
}

MappedFloats& MappedFloats::operator=(MappedFloats&& o) noexcept {
  if (this != &o) {
    if (data_) ::munmap(const_cast<float*>(data_), bytes_);
    data_ = o.data_;
    count_ = o.count_;
    bytes_ = o.bytes_;
    o.data_ = nullptr;
    o.count_ = o.bytes_ = 0;
  }
  return *this;
}

std::string PreparedSegment::Jpeg(std::size_t i) const {
  return dir + "/jpeg/" + Name(i);
}
std::string PreparedSegment::TruthJpeg(std::size_t i) const {
  return dir + "/truth/" + Name(i);
}

Result<std::unique_ptr<PreparedSegment>> PrepareSegment(
    const scenario::Segment& segment, const config::Config& config, const std::string& models_dir,
    valuation::Backbone& backbone, const std::string& cache_dir, std::uint64_t pixel_seed,
    Progress& progress) {
  const std::string key = Key(segment, config, models_dir, backbone, pixel_seed);
  const std::string dir = cache_dir + "/frames/" + key.substr(0, 32);
  if (auto cached = Load(dir); cached.ok()) return cached;

  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
  for (const char* sub : {"/jpeg", "/truth"}) {
    std::filesystem::create_directories(dir + sub, ec);
    if (ec) return IoError("cannot create '" + dir + sub + "': " + ec.message());
  }
  config::CameraConfig camera = config.camera;
  camera.source = segment.source;
  camera.pace = config::Pace::kMax;
  camera.at_end = config::AtEnd::kExit;
  auto source = hal::OpenSource(camera);
  if (!source.ok()) return source.status();
  const scenario::Transform geometric = segment.transform.Geometric();
  const bool same_truth = geometric.text() == segment.transform.text();
  // Noise and rain are seeded by what decides the pixels: the same segment,
  // the same frames, in any checkout and with any build of the model.
  std::mt19937_64 rng(PixelSeed(segment, pixel_seed));
  std::mt19937_64 unused_rng(0);
  FloatWriter pooled_out, maps_out;
  FS_RETURN_IF_ERROR(pooled_out.Open(dir + "/pooled.f32"));
  FS_RETURN_IF_ERROR(maps_out.Open(dir + "/maps.f32"));
  const int quality = static_cast<int>(config.store.jpeg_quality);
  std::vector<float> pooled(backbone.dim());
  std::vector<std::uint8_t> jpeg, truth;
  nlohmann::json sizes = nlohmann::json::array();
  hal::Frame frame;
  std::int64_t index = -1;
  std::size_t frames = 0;
  int width = 0, height = 0, channels = 0, grid_h = 0, grid_w = 0;
  const std::uint64_t expected =
      segment.frames.end > 0 ? static_cast<std::uint64_t>(segment.frames.end - segment.frames.first)
                             : (*source)->frames_expected();
  for (;;) {
    if (segment.frames.end >= 0 && index + 1 >= segment.frames.end) break;
    Status s = index + 1 < segment.frames.first ? (*source)->Skip(frame) : (*source)->Read(frame);
    if (s.code() == Code::kEndOfStream) break;
    if (s.code() == Code::kCorrupt) continue;
    if (!s.ok()) return Status(s.code(), segment.label + ": " + s.message());
    if (++index < segment.frames.first) continue;
    cv::Mat original = frame.bgr.clone();
    FS_RETURN_IF_ERROR(segment.transform.Apply(frame.bgr, rng));
    if (Status e = hal::EncodeJpeg(frame.bgr, quality, jpeg); !e.ok())
      return e.WithContext(segment.label);
    FS_RETURN_IF_ERROR(WriteCacheFile(dir + "/jpeg/" + Name(frames), jpeg));
    if (!same_truth) {
      FS_RETURN_IF_ERROR(geometric.Apply(original, unused_rng));
      if (Status e = hal::EncodeJpeg(original, quality, truth); !e.ok())
        return e.WithContext(segment.label);
      FS_RETURN_IF_ERROR(WriteCacheFile(dir + "/truth/" + Name(frames), truth));
    }
    // The backbone reads what a trainer reads: the stored JPEG.
    const cv::Mat decoded = cv::imdecode(jpeg, cv::IMREAD_COLOR);
    FS_RETURN_IF_ERROR(backbone.Extract(decoded, pooled));
    const cv::Mat& map = backbone.feature_map();
    if (map.dims != 4)
      return InvalidArgument("valuation.backbone.output '" + config.valuation.backbone.output +
                             "' is not a feature map: the evaluation trains the head on it");
    if (frames == 0) {
      width = decoded.cols;
      height = decoded.rows;
      channels = map.size[1];
      grid_h = map.size[2];
      grid_w = map.size[3];
    } else if (decoded.cols != width || decoded.rows != height) {
      return InvalidArgument(segment.label + ": frame " + std::to_string(index) + " is " +
                             std::to_string(decoded.cols) + "x" + std::to_string(decoded.rows) +
                             ", the segment's first was " + std::to_string(width) + "x" +
                             std::to_string(height));
    }
    FS_RETURN_IF_ERROR(pooled_out.Append(pooled.data(), pooled.size()));
    FS_RETURN_IF_ERROR(maps_out.Append(map.ptr<float>(), map.total()));
    sizes.push_back(jpeg.size());
    ++frames;
    progress.Update(frames, expected ? static_cast<double>(frames) / expected : -1);
  }
  if (frames == 0)
    return InvalidArgument(segment.label + ": no frames in the range (the source has " +
                           std::to_string(index + 1) + ")");
  FS_RETURN_IF_ERROR(pooled_out.Finish());
  FS_RETURN_IF_ERROR(maps_out.Finish());
  if (same_truth) {
    // Ground truth is taken on the very frame: link rather than copy.
    for (std::size_t i = 0; i < frames; ++i)
      if (::symlink(("../jpeg/" + Name(i)).c_str(), (dir + "/truth/" + Name(i)).c_str()) != 0)
        return ErrnoStatus("cannot link the ground-truth frame in '" + dir + "'", errno);
  }
  {
    UniqueFd d(::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
    if (!d.valid() || ::syncfs(d.get()) != 0)
      return ErrnoStatus("cannot sync the cache '" + dir + "'", errno);
  }
  const nlohmann::json meta = {{"format", kFormat},        {"label", segment.label},
                               {"source", segment.source}, {"transform", segment.transform.text()},
                               {"frames", frames},         {"width", width},
                               {"height", height},         {"fps", (*source)->fps()},
                               {"dim", backbone.dim()},    {"channels", channels},
                               {"grid_height", grid_h},    {"grid_width", grid_w},
                               {"jpeg_bytes", sizes}};
  FS_RETURN_IF_ERROR(WriteFileDurably(dir + "/meta.json", meta.dump() + "\n"));
  return Load(dir);
}

}  // namespace framescope::evaluation
