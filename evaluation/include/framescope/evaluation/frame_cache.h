// Frames prepared once per scenario segment and cached on disk, so that
// every arm (method, rate, seed) reads the same frames and no arm runs the
// backbone again (it is frozen):
//
//   CACHE/frames/KEY/jpeg/NNNNNN.jpg   the frame after the segment's transform,
//                                      JPEG at store.jpeg_quality (what the
//                                      vehicle stores and uploads)
//   CACHE/frames/KEY/truth/NNNNNN.jpg  the frame with only the transform's
//                                      geometric steps (crop, flip): what the
//                                      oracle labels for ground truth
//   CACHE/frames/KEY/pooled.f32        frames x d: the backbone's pooled
//                                      feature (the valuation's input)
//   CACHE/frames/KEY/maps.f32          frames x C x H x W: its map output
//                                      (Backbone::feature_map, the detection
//                                      head's input)
//   CACHE/frames/KEY/meta.json         written last: a cache without it is
//                                      rebuilt
//
// The backbone runs on the decoded JPEG, as framescope-train and validation
// do in the daemon; the valuation reads the same feature (the daemon values
// the frame before its JPEG round trip: at quality 90 the two differ by far
// less than one frame from the next). KEY is a SHA-256 of everything that
// changes the frames: the source, range, transform, the backbone file (size
// and time), its input size, layer and map output, the JPEG quality. Transform noise is
// seeded from KEY: the same segment always gives the same frames.
// Thread-safety: a loaded PreparedSegment is read-only and may be shared.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "framescope/base/status.h"
#include "framescope/config/config.h"
#include "framescope/evaluation/progress.h"
#include "framescope/evaluation/scenario.h"
#include "framescope/learning/feature_map.h"
#include "framescope/valuation/backbone.h"

namespace framescope::evaluation {

// A read-only mapping of a file of floats.
class MappedFloats {
 public:
  static Result<MappedFloats> Open(const std::string& path);
  MappedFloats() = default;
  ~MappedFloats();
  MappedFloats(MappedFloats&& o) noexcept;
  MappedFloats& operator=(MappedFloats&& o) noexcept;
  MappedFloats(const MappedFloats&) = delete;
  MappedFloats& operator=(const MappedFloats&) = delete;
  const float* data() const { return data_; }
  std::size_t size() const { return count_; }

 private:
  const float* data_ = nullptr;
  std::size_t count_ = 0;
  std::size_t bytes_ = 0;
};

struct PreparedSegment {
  std::string dir;
  std::string label;
  std::size_t frames = 0;
  int width = 0, height = 0;  // after the transform
  double fps = 0;
  std::size_t dim = 0;  // pooled feature width
  int channels = 0, grid_height = 0, grid_width = 0;
  std::vector<std::uint64_t> jpeg_bytes;  // per frame
  MappedFloats pooled, maps;

  std::string Jpeg(std::size_t i) const;
  std::string TruthJpeg(std::size_t i) const;
  std::span<const float> Pooled(std::size_t i) const { return {pooled.data() + i * dim, dim}; }
  learning::FeatureMapView Map(std::size_t i) const {
    const std::size_t n = static_cast<std::size_t>(channels) * grid_height * grid_width;
    return {maps.data() + i * n, channels, grid_height, grid_width};
  }
};

// Loads the segment from the cache, or prepares it (reads the source,
// transforms, encodes, runs `backbone`) and then loads it. `config` gives
// the backbone keys and store.jpeg_quality. The noise and rain are drawn
// from the segment and `pixel_seed` (PrepareOptions::pixel_seed; 0 is the
// shipped reports' draw), which is part of the cache key.
Result<std::unique_ptr<PreparedSegment>> PrepareSegment(
    const scenario::Segment& segment, const config::Config& config, const std::string& models_dir,
    valuation::Backbone& backbone, const std::string& cache_dir, std::uint64_t pixel_seed,
    Progress& progress);

// Lowercase hex SHA-256 of `bytes`.
std::string Sha256Hex(std::span<const std::uint8_t> bytes);

}  // namespace framescope::evaluation
