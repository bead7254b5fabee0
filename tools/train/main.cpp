// framescope-train: trains the on-vehicle detection head on a dataset
// manifest, at the lowest CPU and I/O priority, resumable. The contract
// (arguments, files, progress lines, exit codes) is docs/learning.md; a
// user's own trainer that keeps it can replace this one
// (learning.trainer).
#include <signal.h>
#include <sys/resource.h>
#include <sys/signalfd.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <string>
#include <vector>

#include "framescope/base/command_line.h"
#include "framescope/base/durable_file.h"
#include "framescope/base/human_format.h"
#include "framescope/base/unique_fd.h"
#include "framescope/learning/head.h"
#include "framescope/learning/manifest.h"
#include "framescope/learning/trainer.h"
#include "framescope/valuation/backbone.h"

namespace {

using namespace framescope;

// The codes a caller can act on (docs/learning.md): a usage error is 2, as
// for every FrameScope program; the others are sysexits.h's.
constexpr int kDone = 0;
constexpr int kUsage = 2;
constexpr int kDataError = 65;   // EX_DATAERR: the manifest or the current model is bad
constexpr int kNoInput = 66;     // EX_NOINPUT: an image cannot be read
constexpr int kCantCreate = 73;  // EX_CANTCREAT: the output directory
constexpr int kStopped = 75;     // EX_TEMPFAIL: stopped on request; run again to resume

struct Args {
  std::string manifest, out, model, init, models_dir;
  int steps = 100, batch = 16, checkpoint_every = 10, negative_cells = 512;
  float learning_rate = 1e-3f;
  std::uint64_t seed = 1;
  std::vector<int> classes = {0, 2};
  std::string backbone = "centernet-backbone.onnx", output = "feature_map";
  int input_width = 384, input_height = 288;
};

// The command line (docs/learning.md, "The trainer's contract"); usage
// errors exit kUsage, as the contract says.
std::optional<int> Parse(int argc, char** argv, Args& a) {
  CLI::App app{
      "framescope-train: trains the detection head on the manifest's \"train\" lines (JSON "
      "lines, docs/learning.md), warm-started from DIR/head.json of --model, else from --init's "
      "(a pretrained head, e.g. centernet-head in the models directory, its --classes taken), "
      "else a fresh head for --classes on --backbone at --input; writes --out/head.json.\n"
      "Checkpoints to --out/checkpoint.json; SIGTERM stops after the current step (exit 75) "
      "and the same command resumes. Exit codes: 0 done, 2 usage, 65 bad manifest or model, "
      "66 unreadable image, 73 output, 75 stopped, 1 other.",
      "framescope-train"};
  app.add_option("--manifest", a.manifest, "the dataset manifest (JSON lines)")->required();
  app.add_option("--out", a.out, "the output directory")->required();
  app.add_option("--model", a.model, "warm start from DIR/head.json");
  app.add_option("--init", a.init, "a pretrained head directory to start from");
  app.add_option("--models-dir", a.models_dir,
                 "where relative model paths are found (default: $FRAMESCOPE_MODELS_DIR, else "
                 "the installed models)");
  app.add_option("--steps", a.steps, "optimiser steps")
      ->check(CLI::Range(1, 1000000))
      ->capture_default_str();
  app.add_option("--batch", a.batch, "frames per step")
      ->check(CLI::Range(1, 4096))
      ->capture_default_str();
  app.add_option("--learning-rate", a.learning_rate, "Adam's step size")
      ->check(CLI::Range(1e-12f, 1.0f))
      ->capture_default_str();
  app.add_option("--seed", a.seed, "the sampling seed")
      ->check(CLI::Range(std::uint64_t{0}, std::uint64_t{0x7fffffff}))
      ->capture_default_str();
  app.add_option("--negative-cells", a.negative_cells,
                 "background cells a step reads per frame (0: every cell)")
      ->check(CLI::Range(0, 1000000))
      ->capture_default_str();
  app.add_option("--checkpoint-every", a.checkpoint_every, "steps between checkpoints")
      ->check(CLI::Range(1, 1000000))
      ->capture_default_str();
  app.add_option("--classes", a.classes, "COCO class ids of a fresh head, comma-separated")
      ->delimiter(',')
      ->check(CLI::Range(0, 1000))
      ->capture_default_str();
  app.add_option("--backbone", a.backbone, "a fresh head's backbone")->capture_default_str();
  app.add_option("--output", a.output, "the backbone output a fresh head reads")
      ->capture_default_str();
  std::string input;
  app.add_option("--input", input, "a fresh head's backbone input, WxH, multiples of 32")
      ->check(
          [&a](const std::string& v) -> std::string {
            int w = 0, h = 0;
            char tail = 0;
            if (std::sscanf(v.c_str(), "%dx%d%c", &w, &h, &tail) != 2 || w < 32 || h < 32 ||
                w % 32 || h % 32)
              return "must be WxH, multiples of 32";
            a.input_width = w;
            a.input_height = h;
            return "";
          },
          "WxH");
  return framescope::ParseCommandLine(app, argc, argv, kUsage);
}

// A low CPU and I/O priority: the idle I/O class, and nice 19 unless the
// process already runs at a lowered priority. The daemon sets both in the
// child before exec (nice = learning.nice), so a plug-in trainer gets them
// too; run by hand at nice 0 this lowers itself to 19, and `nice -n 10
// framescope-train ...` keeps 10.
void LowerPriority() {
  errno = 0;
  const int current = ::getpriority(PRIO_PROCESS, 0);
  if (errno == 0 && current <= 0) ::setpriority(PRIO_PROCESS, 0, 19);
  constexpr int kIoprioWhoProcess = 1, kIoprioClassIdle = 3, kIoprioClassShift = 13;
  ::syscall(SYS_ioprio_set, kIoprioWhoProcess, 0, kIoprioClassIdle << kIoprioClassShift);
}

void Say(const std::string& line) {
  std::fputs((line + "\n").c_str(), stdout);
  std::fflush(stdout);
}

int Fail(int code, const std::string& message) {
  std::fprintf(stderr, "framescope-train: %s\n", message.c_str());
  return code;
}

}  // namespace

int main(int argc, char** argv) {
  Args args;
  if (auto exit = Parse(argc, argv, args)) return *exit;
  if (args.models_dir.empty()) {
    const char* env = std::getenv("FRAMESCOPE_MODELS_DIR");
    args.models_dir = env && *env ? env : FRAMESCOPE_DEFAULT_MODELS_DIR;
  }
  LowerPriority();
  // SIGTERM and SIGINT are read between steps, through a signalfd: no
  // handler, no global flag.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGTERM);
  sigaddset(&stop_signals, SIGINT);
  sigprocmask(SIG_BLOCK, &stop_signals, nullptr);
  UniqueFd stop_fd(::signalfd(-1, &stop_signals, SFD_NONBLOCK | SFD_CLOEXEC));
  auto stop_requested = [&] {
    signalfd_siginfo info;
    return stop_fd.valid() && ::read(stop_fd.get(), &info, sizeof info) == sizeof info;
  };

  const auto t0 = std::chrono::steady_clock::now();
  auto manifest = learning::ReadManifest(args.manifest);
  if (!manifest.ok()) return Fail(kDataError, manifest.status().message());
  std::vector<const learning::ManifestEntry*> train;
  for (const auto& e : *manifest)
    if (e.split == learning::Split::kTrain) train.push_back(&e);
  if (train.empty()) return Fail(kDataError, args.manifest + ": no \"train\" lines");

  std::optional<learning::DetectionHead> current;
  if (!args.model.empty()) {
    auto h = learning::DetectionHead::Load(args.model + "/head.json");
    if (!h.ok()) return Fail(kDataError, "--model: " + h.status().message());
    current = std::move(*h);
  } else if (!args.init.empty()) {
    // A relative --init is a model directory of the models directory.
    const std::string dir = valuation::ResolveModelPath(args.init, args.models_dir);
    auto h = learning::DetectionHead::Load(dir + "/head.json");
    if (!h.ok()) return Fail(kDataError, "--init: " + h.status().message());
    auto selected = h->WithClasses(args.classes);
    if (!selected.ok())
      return Fail(kDataError, "--init " + dir + ": " + selected.status().message());
    current = std::move(*selected);
  }
  learning::BackboneInfo info =
      current
          ? current->backbone()
          : learning::BackboneInfo{args.backbone, args.output, args.input_width, args.input_height};
  config::BackboneConfig bc;
  bc.model = info.model;
  bc.output = info.output;
  bc.input_width = info.input_width;
  bc.input_height = info.input_height;
  auto backbone = valuation::Backbone::Load(bc, args.models_dir);
  if (!backbone.ok()) return Fail(kDataError, backbone.status().message());
  const std::vector<int> classes = current ? current->class_ids() : args.classes;

  // Features once per frame: the backbone is frozen.
  std::vector<std::vector<float>> maps(train.size());
  std::vector<learning::Targets> targets(train.size());
  std::vector<std::pair<int, int>> frame_sizes(train.size());  // width, height
  int channels = 0, grid_h = 0, grid_w = 0;
  std::vector<float> pooled(backbone->dim());
  for (std::size_t i = 0; i < train.size(); ++i) {
    const auto& e = *train[i];
    cv::Mat bgr = cv::imread(e.image, cv::IMREAD_COLOR);
    if (bgr.empty())
      return Fail(kNoInput,
                  "cannot read image '" + e.image + "' (frame " + std::to_string(e.frame_id) + ")");
    auto s = backbone->Extract(bgr, pooled);
    if (!s.ok()) return Fail(1, e.image + ": " + s.message());
    const cv::Mat& map = backbone->feature_map();
    if (map.dims != 4)
      return Fail(kDataError, "backbone output '" + info.output + "' is not a map");
    channels = map.size[1];
    grid_h = map.size[2];
    grid_w = map.size[3];
    maps[i].assign(map.ptr<float>(), map.ptr<float>() + map.total());
    frame_sizes[i] = {bgr.cols, bgr.rows};
    if (stop_requested()) {
      Say("stopped step=0");
      return kStopped;
    }
  }
  if (current && current->channels() != channels)
    return Fail(kDataError, "--model: head reads " + std::to_string(current->channels()) +
                                " channels, the backbone gives " + std::to_string(channels));
  if (!current) {
    // Standardisation from every cell of the training set, fixed for good.
    std::vector<learning::FeatureMapView> views;
    for (const auto& m : maps) views.push_back({m.data(), channels, grid_h, grid_w});
    current = learning::DetectionHead::FreshFromMaps(classes, views, info);
  }
  // Targets in the head's own box encoding.
  for (std::size_t i = 0; i < train.size(); ++i)
    targets[i] = learning::EncodeTargets(train[i]->boxes, *current, grid_w, grid_h,
                                         frame_sizes[i].first, frame_sizes[i].second);
  std::vector<learning::Example> examples;
  for (std::size_t i = 0; i < maps.size(); ++i)
    examples.push_back({{maps[i].data(), channels, grid_h, grid_w}, &targets[i]});

  if (::mkdir(args.out.c_str(), 0750) != 0 && errno != EEXIST)
    return Fail(kCantCreate, "cannot create '" + args.out + "': " + std::strerror(errno));
  const std::string checkpoint = args.out + "/checkpoint.json";
  learning::TrainOptions options;
  options.learning_rate = args.learning_rate;
  options.batch = args.batch;
  options.negative_cells = args.negative_cells;
  options.seed = args.seed;
  learning::HeadTrainer trainer(*current, options);
  if (::access(checkpoint.c_str(), F_OK) == 0) {
    auto s = trainer.LoadCheckpoint(checkpoint);
    if (!s.ok())
      return Fail(kDataError, "cannot resume: " + s.message() + " (delete it to start over)");
    Say("resumed step=" + std::to_string(trainer.step()));
  }
  const double first_loss = trainer.Loss(examples);
  Say("start frames=" + std::to_string(examples.size()) + " steps=" + std::to_string(args.steps) +
      " loss=" + framescope::FormatFixed(first_loss, 4));
  while (trainer.step() < args.steps) {
    const double loss = trainer.Step(examples);
    const int step = trainer.step();
    if (step % args.checkpoint_every == 0 || step == args.steps) {
      auto s = trainer.SaveCheckpoint(checkpoint);
      if (!s.ok()) return Fail(kCantCreate, s.message());
      Say("progress step=" + std::to_string(step) + " steps=" + std::to_string(args.steps) +
          " loss=" + framescope::FormatFixed(loss, 4));
    }
    if (stop_requested()) {
      auto s = trainer.SaveCheckpoint(checkpoint);
      if (!s.ok()) return Fail(kCantCreate, s.message());
      Say("stopped step=" + std::to_string(step));
      return kStopped;
    }
  }
  const double last_loss = trainer.Loss(examples);
  auto s = trainer.head().Save(args.out + "/head.json");
  if (!s.ok()) return Fail(kCantCreate, s.message());
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const std::string summary = nlohmann::json{{"frames", examples.size()},
                                             {"steps", trainer.step()},
                                             {"loss_before", first_loss},
                                             {"loss_after", last_loss},
                                             {"seconds", seconds}}
                                  .dump() +
                              "\n";
  s = WriteFileDurably(args.out + "/train.json", summary);
  if (!s.ok()) return Fail(kCantCreate, s.message());
  ::unlink(checkpoint.c_str());
  Say("done steps=" + std::to_string(trainer.step()) +
      " loss=" + framescope::FormatFixed(last_loss, 4) + " head=" + args.out + "/head.json");
  return kDone;
}
