// framescope-eval bootstrap: the first head, from source-domain footage
// labelled by the oracle's detector, so that a fresh install starts with a
// working on-vehicle detector (learning.head = OUT).
//
//   1. every --every-th frame, at most --max-frames, is JPEG-encoded into
//      OUT/data/ and labelled by oracle::Detector (the code framescope-oracle
//      serves, run in-process on the JPEG it would receive);
//   2. OUT/data/manifest.jsonl holds them (docs/learning.md), an evenly
//      spaced --validation-share as "validation";
//   3. the trainer (framescope-train, or --trainer) trains a fresh head into
//      OUT for --steps steps;
//   4. the head is validated on the held-out frames (AP@50 per class, as the
//      daemon's promotion does) and OUT/bootstrap.json records it.
// Frames are written as they come: memory does not grow with the footage.
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "commands.h"
#include "framescope/base/command_line.h"
#include "framescope/base/durable_file.h"
#include "framescope/config/config.h"
#include "framescope/evaluation/footage.h"
#include "framescope/evaluation/local_oracle.h"
#include "framescope/evaluation/progress.h"
#include "framescope/hal/jpeg_encoder.h"
#include "framescope/hal/source.h"
#include "framescope/learning/manifest.h"
#include "framescope/learning/replay.h"
#include "framescope/learning/validation.h"
#include "framescope/oracle/detector.h"
#include "framescope/valuation/backbone.h"

namespace framescope::evaluation {
namespace {

int Fail(const Status& s) {
  std::fprintf(stderr, "framescope-eval: %s\n", s.message().c_str());
  return s.code() == Code::kInvalidArgument ? 2 : 1;
}

// framescope-train installed next to this binary (or in the build tree's tools/train).
std::string DefaultTrainer() {
  return SiblingBinary("framescope-train", "train", "/usr/bin/framescope-train");
}

// Runs argv with our stdout and stderr; its exit code (128 + signal if killed).
int RunTrainer(const std::vector<std::string>& argv) {
  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  std::fflush(stdout);
  const pid_t pid = ::fork();
  if (pid < 0) return 1;
  if (pid == 0) {
    ::execv(args[0], args.data());
    std::fprintf(stderr, "framescope-eval: cannot run the trainer '%s': %s\n", args[0],
                 std::strerror(errno));
    ::_exit(127);
  }
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

struct BootstrapArgs {
  std::string video, images, out, config_path, models_dir, trainer = DefaultTrainer();
  long long every = 1, max_frames = 400, steps = 300;
  double validation_share = 0.2;
};

int Bootstrap(BootstrapArgs& a) {
  auto& [video, images, out, config_path, models_dir, trainer, every, max_frames, steps,
         validation_share] = a;
  auto footage = OpenFootage(video, images, config_path, models_dir);
  if (!footage.ok()) return Fail(footage.status());
  const config::Config& cfg = footage->config;
  models_dir = footage->models_dir;
  auto& source = footage->source;
  oracle::DetectorOptions d;
  d.model_path = models_dir + "/centernet.onnx";
  auto detector = oracle::Detector::Load(d);
  if (!detector.ok()) return Fail(detector.status());
  const std::string data = out + "/data";
  std::error_code ec;
  std::filesystem::create_directories(data, ec);
  if (ec) return Fail(IoError("cannot create '" + data + "': " + ec.message()));

  // 1. Frames and their labels.
  std::vector<learning::ManifestEntry> entries;
  hal::Frame frame;
  Progress progress;
  std::uint64_t index = 0;
  std::size_t labels = 0;
  std::vector<std::uint8_t> jpeg;
  char name[32];
  while (entries.size() < static_cast<std::size_t>(max_frames)) {
    Status s = source->Read(frame);
    if (s.code() == Code::kEndOfStream) break;
    if (s.code() == Code::kCorrupt) continue;
    if (!s.ok()) return Fail(s);
    if (index++ % static_cast<std::uint64_t>(every) != 0) continue;
    if (Status e = hal::EncodeJpeg(frame.bgr, 90, jpeg); !e.ok())
      return Fail(e.WithContext("bootstrap"));
    auto found = (*detector)->DetectEncoded(jpeg);
    if (!found.ok()) return Fail(found.status());
    learning::ManifestEntry e;
    e.frame_id = static_cast<std::int64_t>(entries.size() + 1);
    std::snprintf(name, sizeof name, "/%06lld.jpg", static_cast<long long>(e.frame_id));
    e.image = std::filesystem::absolute(data + name).string();
    if (Status w = WriteFileDurably(e.image, jpeg); !w.ok()) return Fail(w);
    e.width = frame.bgr.cols;
    e.height = frame.bgr.rows;
    for (const auto& det : *found)
      for (std::int64_t c : cfg.learning.classes)
        if (det.class_id == c) e.boxes.push_back(det);
    labels += e.boxes.size();
    entries.push_back(std::move(e));
    progress.Update(entries.size(),
                    static_cast<double>(entries.size()) / static_cast<double>(max_frames));
  }
  if (entries.size() < 5)
    return Fail(InvalidArgument("bootstrap: only " + std::to_string(entries.size()) +
                                " frames; a head needs at least 5"));
  for (std::size_t i : learning::EvenlySpaced(entries.size(), validation_share))
    entries[i].split = learning::Split::kValidation;
  const std::string manifest = data + "/manifest.jsonl";
  if (Status w = learning::WriteManifest(manifest, entries); !w.ok()) return Fail(w);
  std::fprintf(stderr, "framescope-eval: bootstrap: %zu frames, %zu labels of classes",
               entries.size(), labels);
  for (std::int64_t c : cfg.learning.classes)
    std::fprintf(stderr, " %lld", static_cast<long long>(c));
  std::fprintf(stderr, " by %s; training\n", (*detector)->version().c_str());

  // 2. The trainer.
  const auto& b = cfg.valuation.backbone;
  std::string classes;
  for (std::int64_t c : cfg.learning.classes)
    classes += (classes.empty() ? "" : ",") + std::to_string(c);
  const int rc = RunTrainer({trainer,
                             "--manifest",
                             manifest,
                             "--out",
                             out,
                             "--steps",
                             std::to_string(steps),
                             "--batch",
                             std::to_string(cfg.learning.batch),
                             "--classes",
                             classes,
                             "--models-dir",
                             models_dir,
                             "--backbone",
                             b.model,
                             "--output",
                             b.output,
                             "--input",
                             std::to_string(b.input_width) + "x" + std::to_string(b.input_height),
                             "--seed",
                             "1"});
  if (rc != 0) {
    std::fprintf(stderr, "framescope-eval: bootstrap: the trainer exited with status %d\n", rc);
    return rc;
  }

  // 3. Validation on the held-out frames.
  auto head = learning::DetectionHead::Load(out + "/head.json");
  if (!head.ok()) return Fail(head.status());
  auto backbone = valuation::Backbone::Load(b, models_dir);
  if (!backbone.ok()) return Fail(backbone.status());
  auto report = learning::Validate(entries, *head, nullptr, *backbone,
                                   static_cast<float>(cfg.learning.score_threshold), nullptr);
  if (!report.ok()) return Fail(report.status());
  const nlohmann::json summary = {{"frames", entries.size()},
                                  {"validation_frames", report->frames},
                                  {"labels", labels},
                                  {"labelled_by", (*detector)->version()},
                                  {"steps", steps},
                                  {"source", cfg.camera.source},
                                  {"validation", report->candidate.ToJson()}};
  if (Status w = WriteFileDurably(out + "/bootstrap.json", summary.dump(2) + "\n"); !w.ok())
    return Fail(w);
  std::printf("bootstrap: %s/head.json, %d held-out frames, AP@50", out.c_str(), report->frames);
  for (const auto& [c, ap] : report->candidate.ap50) std::printf(" class %d %.3f", c, ap);
  if (report->candidate.map50) std::printf(", mean %.3f", *report->candidate.map50);
  std::printf("\nuse it: [learning] head = \"%s\"\n",
              std::filesystem::absolute(out).string().c_str());
  return 0;
}

}  // namespace

void AddBootstrapCommand(CLI::App& app, CommandRun& run) {
  auto a = std::make_shared<BootstrapArgs>();
  auto* cmd = app.add_subcommand(
      "bootstrap",
      "the first on-vehicle head, for learning.head: every N-th frame labelled by the oracle's "
      "detector in-process, trained with framescope-train, validated on an evenly spaced "
      "share; MODEL/head.json, MODEL/bootstrap.json, the frames and manifest in MODEL/data/");
  auto* video = cmd->add_option("--video", a->video, "the footage, a video file");
  cmd->add_option("--images", a->images, "the footage, a directory of images")->excludes(video);
  cmd->add_option("--out", a->out, "the model directory to write")->required();
  cmd->add_option("--every", a->every, "label every N-th frame")
      ->check(framescope::PositiveInteger())
      ->capture_default_str();
  cmd->add_option("--max-frames", a->max_frames, "frames labelled, at most")
      ->check(framescope::PositiveInteger())
      ->capture_default_str();
  cmd->add_option("--steps", a->steps, "framescope-train --steps")
      ->check(framescope::PositiveInteger())
      ->capture_default_str();
  cmd->add_option("--validation-share", a->validation_share, "share held out for validation")
      ->check(CLI::Range(1e-9, 1 - 1e-9))
      ->capture_default_str();
  cmd->add_option("--trainer", a->trainer, "the trainer to run")->capture_default_str();
  cmd->add_option("--config", a->config_path, "a framescope.toml (default: built-in defaults)");
  cmd->add_option("--models-dir", a->models_dir, "where relative model paths are found");
  cmd->callback([a, &run] {
    if (a->video.empty() == a->images.empty())
      throw CLI::ValidationError("bootstrap", "give exactly one of --video PATH or --images DIR");
    run = [a] { return Bootstrap(*a); };
  });
}

}  // namespace framescope::evaluation
