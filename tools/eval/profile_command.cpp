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
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "commands.h"
#include "framescope/base/durable_file.h"
#include "framescope/config/config.h"
#include "framescope/evaluation/footage.h"
#include "framescope/evaluation/progress.h"
#include "framescope/hal/source.h"
#include "framescope/valuation/backbone.h"
#include "framescope/valuation/feature_csv.h"

namespace framescope::evaluation {
namespace {

int Fail(const Status& s) {
  std::fprintf(stderr, "framescope-eval: %s\n", s.message().c_str());
  return 1;
}

Status WriteCsv(const std::string& path, const std::vector<std::vector<float>>& rows) {
  std::vector<double> flat;
  flat.reserve(rows.size() * rows.front().size());
  for (const auto& row : rows) flat.insert(flat.end(), row.begin(), row.end());
  // 0644: the daemon's own user reads the profile (valuation.mmd.profile).
  return WriteFileDurably(
      path, valuation::FeatureCsvText(flat, rows.front().size(), valuation::kProfileComment),
      FileAccess::kWorldReadable);
}

struct ProfileArgs {
  std::string video, images, out, config_path, models_dir;
};

int BuildProfile(ProfileArgs& a) {
  auto& [video, images, out, config_path, models_dir] = a;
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

}  // namespace

void AddProfileCommand(CLI::App& app, CommandRun& run) {
  auto a = std::make_shared<ProfileArgs>();
  auto* profile = app.add_subcommand("profile", "FL-MMD profiles");
  profile->require_subcommand(1);
  auto* cmd = profile->add_subcommand(
      "build",
      "a FL-MMD reference from target-domain footage: a uniform sample of "
      "valuation.mmd.reservoir unit backbone features, as a feature CSV for "
      "valuation.mmd.profile or --reference");
  auto* video = cmd->add_option("--video", a->video, "the footage, a video file");
  cmd->add_option("--images", a->images, "the footage, a directory of images")->excludes(video);
  cmd->add_option("--out", a->out, "the profile CSV to write")->required();
  cmd->add_option("--config", a->config_path, "a framescope.toml (default: built-in defaults)");
  cmd->add_option("--models-dir", a->models_dir, "where relative model paths are found");
  cmd->callback([a, &run] {
    if (a->video.empty() == a->images.empty())
      throw CLI::ValidationError("profile build",
                                 "give exactly one of --video PATH or --images DIR");
    run = [a] { return BuildProfile(*a); };
  });
}

}  // namespace framescope::evaluation
