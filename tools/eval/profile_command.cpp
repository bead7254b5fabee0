// framescope-eval profile build: a reference set for FL-MMD from
// target-domain footage. Every frame goes through the configured backbone;
// a uniform reservoir sample (Algorithm R, seeded by valuation.mmd.seed) of
// valuation.mmd.reservoir unit features is kept, so memory is fixed however
// long the footage, and written as a feature CSV that valuation.mmd.profile
// (or --reference) reads.
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include "commands.h"
#include "footage.h"
#include "framescope/config/config.h"
#include "framescope/hal/source.h"
#include "framescope/valuation/backbone.h"
#include "progress.h"

namespace framescope::tools {
namespace {

int Fail(const Status& s) {
  std::fprintf(stderr, "framescope-eval: %s\n", s.message().c_str());
  return 1;
}

Status WriteCsv(const std::string& path, const std::vector<std::vector<float>>& rows) {
  const std::string tmp = path + ".tmp";
  std::FILE* f = std::fopen(tmp.c_str(), "w");
  if (!f) return ErrnoStatus("cannot write '" + tmp + "'", errno);
  std::fputs("# framescope FL-MMD profile: one unit backbone feature per line\n", f);
  for (const auto& row : rows) {
    for (std::size_t k = 0; k < row.size(); ++k)
      std::fprintf(f, k ? ",%.9g" : "%.9g", static_cast<double>(row[k]));
    std::fputc('\n', f);
  }
  bool ok = std::fflush(f) == 0 && std::ferror(f) == 0;
  ok = std::fclose(f) == 0 && ok;
  if (!ok || std::rename(tmp.c_str(), path.c_str()) != 0)
    return ErrnoStatus("cannot write '" + path + "'", errno);
  return Status::Ok();
}

}  // namespace

int ProfileCommand(int argc, char** argv) {
  if (argc < 1 || std::string(argv[0]) != "build")
    return Fail(
        InvalidArgument("profile: usage: profile build --video PATH|--images DIR --out PROFILE "
                        "[--config FILE] [--models-dir DIR]"));
  std::string video, images, out, config_path, models_dir;
  for (int i = 1; i < argc; ++i) {
    std::string flag = argv[i];
    std::string* target = flag == "--video"        ? &video
                          : flag == "--images"     ? &images
                          : flag == "--out"        ? &out
                          : flag == "--config"     ? &config_path
                          : flag == "--models-dir" ? &models_dir
                                                   : nullptr;
    if (!target) return Fail(InvalidArgument("profile build: unknown flag '" + flag + "'"));
    if (i + 1 >= argc) return Fail(InvalidArgument("profile build: " + flag + " needs a value"));
    *target = argv[++i];
  }
  if (video.empty() == images.empty() || out.empty())
    return Fail(InvalidArgument(
        "profile build: give --out and exactly one of --video PATH or --images DIR"));
  auto footage = OpenFootage(video, images, config_path, models_dir);
  if (!footage.ok()) return Fail(footage.status());
  const config::Config& cfg = footage->config;
  models_dir = footage->models_dir;
  auto& source = footage->source;
  auto backbone = valuation::Backbone::Load(cfg.valuation.backbone, models_dir);
  if (!backbone.ok()) return Fail(backbone.status());

  const auto n = static_cast<std::size_t>(cfg.valuation.mmd.reservoir);
  std::vector<std::vector<float>> sample;
  sample.reserve(n);
  std::vector<float> feature(backbone->dim());
  std::mt19937_64 rng(static_cast<std::uint64_t>(cfg.valuation.mmd.seed));
  hal::Frame frame;
  Progress progress;
  std::uint64_t seen = 0, degenerate = 0;
  while (true) {
    Status s = source->Read(frame);
    if (s.code() == Code::kEndOfStream) break;
    if (s.code() == Code::kCorrupt) continue;
    if (!s.ok()) return Fail(s);
    if (Status e = backbone->Extract(frame.bgr, feature); !e.ok()) return Fail(e);
    double norm = 0;
    for (float v : feature) norm += static_cast<double>(v) * static_cast<double>(v);
    norm = std::sqrt(norm);
    if (!std::isfinite(norm) || norm < 1e-12) {
      ++degenerate;
      continue;
    }
    for (float& v : feature) v = static_cast<float>(static_cast<double>(v) / norm);
    ++seen;
    if (sample.size() < n) {
      sample.push_back(feature);
    } else {
      std::uniform_int_distribution<std::uint64_t> pick(0, seen - 1);
      if (auto j = pick(rng); j < n) sample[j] = feature;
    }
    const std::uint64_t expected = source->frames_expected();
    progress.Update(seen,
                    expected ? static_cast<double>(seen) / static_cast<double>(expected) : -1);
  }
  if (sample.size() < 2) return Fail(InvalidArgument("profile build: fewer than 2 usable frames"));
  if (Status w = WriteCsv(out, sample); !w.ok()) return Fail(w);
  std::fprintf(stderr, "framescope-eval: %s: %zu of %" PRIu64 " frames (d = %zu)%s\n", out.c_str(),
               sample.size(), seen, backbone->dim(),
               degenerate ? ", degenerate frames skipped" : "");
  return 0;
}

}  // namespace framescope::tools
