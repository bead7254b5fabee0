// framescope-eval score: the valuation library end to end on a feature file
// or a video, printing every frame's score and whether it was selected.
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <memory>
#include <optional>
#include <string>

#include "commands.h"
#include "framescope/config/config.h"
#include "framescope/evaluation/progress.h"
#include "framescope/hal/source.h"
#include "framescope/valuation/backbone.h"
#include "framescope/valuation/feature_csv.h"
#include "framescope/valuation/mmd.h"
#include "framescope/valuation/reference_loader.h"
#include "framescope/valuation/selector.h"
#include "framescope/valuation/temporal_scorer.h"

namespace framescope::evaluation {
namespace {

struct ScoreArgs {
  std::string features, video, reference, config, models_dir;
};

int Fail(const Status& s) {
  std::fprintf(stderr, "framescope-eval: %s\n", s.message().c_str());
  return 1;
}

// Rows wait here, in frame order, until the selector has decided them.
// Bounded: the selector holds at most max_held() frames undecided and the
// scorer emits each frame once, so the queue never exceeds the block length
// plus the scorer's pending frames.
class Printer {
 public:
  void Add(const valuation::FrameScore& s) { rows_.push_back({s, std::nullopt}); }
  void Decide(const valuation::Decision& d) {
    // Binary search: seqs are increasing (not contiguous with score_every).
    auto it = std::lower_bound(rows_.begin(), rows_.end(), d.seq,
                               [](const Row& r, std::uint64_t seq) { return r.score.seq < seq; });
    if (it != rows_.end() && it->score.seq == d.seq) it->selected = d.selected;
    while (!rows_.empty() && rows_.front().selected) {
      Print(rows_.front());
      rows_.pop_front();
    }
  }
  std::uint64_t selected() const { return selected_; }
  static void Header() { std::puts("seq,tntk,dynamics,w_s,mmd,value,final_at,selected"); }

 private:
  struct Row {
    valuation::FrameScore score;
    std::optional<bool> selected;
  };
  void Print(const Row& r) {
    const valuation::FrameScore& s = r.score;
    if (*r.selected) ++selected_;
    if (s.degenerate) {
      std::printf("%" PRIu64 ",nan,nan,nan,nan,nan,%" PRIu64 ",0\n", s.seq, s.final_at);
      return;
    }
    std::printf("%" PRIu64 ",%.10g,%.10g,%.10g,%.10g,%.10g,%" PRIu64 ",%d\n", s.seq, s.tntk,
                s.dynamics, s.w_s, s.mmd, s.value, s.final_at, *r.selected ? 1 : 0);
  }
  std::deque<Row> rows_;
  std::uint64_t selected_ = 0;
};

// Scorer + selector + printer, fed one feature at a time.
class Run {
 public:
  Run(valuation::TemporalScorer scorer, std::unique_ptr<valuation::Selector> selector)
      : scorer_(std::move(scorer)), selector_(std::move(selector)) {
    scores_.reserve(scorer_.max_final_per_call());
    decisions_.reserve(selector_->max_decisions_per_call() * scores_.capacity());
  }
  Status Push(std::uint64_t seq, std::uint64_t segment, std::chrono::nanoseconds t,
              std::span<const double> feature) {
    scores_.clear();
    FS_RETURN_IF_ERROR(scorer_.Push(seq, segment, t, feature, scores_));
    Deliver();
    return Status::Ok();
  }
  void Finish() {
    scores_.clear();
    scorer_.EndSegment(scores_);
    Deliver();
    decisions_.clear();
    selector_->Flush(decisions_);
    for (const auto& d : decisions_) printer_.Decide(d);
  }
  std::uint64_t selected() const { return printer_.selected(); }

 private:
  void Deliver() {
    for (const valuation::FrameScore& s : scores_) {
      printer_.Add(s);
      decisions_.clear();
      valuation::Candidate c{s.seq, s.value, s.stream_time, 0, !s.degenerate};
      c.settled = s.settled;
      c.feature = s.kernel_feature;
      selector_->Offer(c, decisions_);
      for (const auto& d : decisions_) printer_.Decide(d);
    }
  }
  valuation::TemporalScorer scorer_;
  std::unique_ptr<valuation::Selector> selector_;
  std::vector<valuation::FrameScore> scores_;
  std::vector<valuation::Decision> decisions_;
  Printer printer_;
};

Result<Run> MakeRun(const config::Config& cfg, const std::string& ref, std::size_t dim) {
  FS_ASSIGN_OR_RETURN(auto reference, valuation::LoadReference(cfg.valuation.mmd, ref, dim));
  FS_ASSIGN_OR_RETURN(auto scorer,
                      valuation::TemporalScorer::Create(cfg.valuation, dim, std::move(reference),
                                                        cfg.selection.block_frames));
  FS_ASSIGN_OR_RETURN(auto selector, valuation::MakeSelector(cfg.selection, dim));
  return Run(std::move(scorer), std::move(selector));
}

int ScoreFeatures(const ScoreArgs& args, const config::Config& cfg) {
  auto reader = valuation::FeatureCsvReader::Open(args.features);
  if (!reader.ok()) return Fail(reader.status());
  std::vector<double> row;
  Status s = reader->Next(row);
  if (s.code() == Code::kEndOfStream)
    return Fail(InvalidArgument(args.features + ": no feature rows"));
  if (!s.ok()) return Fail(s);
  auto run = MakeRun(cfg, args.reference, reader->dim());
  if (!run.ok()) return Fail(run.status());
  const double fps = cfg.camera.fps > 0 ? cfg.camera.fps : 30.0;
  Printer::Header();
  Progress progress;
  std::uint64_t seq = 0;
  const auto every = static_cast<std::uint64_t>(cfg.valuation.score_every);
  while (s.ok()) {
    if (seq % every == 0) {
      auto t =
          std::chrono::nanoseconds(static_cast<std::int64_t>(1e9 * static_cast<double>(seq) / fps));
      if (Status p = run->Push(seq, 0, t, row); !p.ok()) return Fail(p.WithContext(args.features));
    }
    ++seq;
    progress.Update(seq, reader->progress());
    s = reader->Next(row);
  }
  if (s.code() != Code::kEndOfStream) return Fail(s);
  run->Finish();
  std::fflush(stdout);
  return 0;
}

int ScoreVideo(const ScoreArgs& args, config::Config cfg) {
  cfg.camera.source = "file:" + args.video;
  cfg.camera.pace = config::Pace::kMax;
  cfg.camera.at_end = config::AtEnd::kExit;
  auto source = hal::OpenSource(cfg.camera);
  if (!source.ok()) return Fail(source.status());
  auto backbone = valuation::Backbone::Load(cfg.valuation.backbone, args.models_dir);
  if (!backbone.ok()) return Fail(backbone.status());
  const std::size_t dim = backbone->dim();
  auto run = MakeRun(cfg, args.reference, dim);
  if (!run.ok()) return Fail(run.status());
  Printer::Header();
  Progress progress;
  hal::Frame frame;
  std::vector<float> feature(dim);
  std::vector<double> feature64(dim);
  const auto every = static_cast<std::uint64_t>(cfg.valuation.score_every);
  while (true) {
    Status s = (*source)->Read(frame);
    if (s.code() == Code::kEndOfStream) break;
    if (s.code() == Code::kCorrupt) continue;
    if (!s.ok()) return Fail(s);
    if (frame.seq % every != 0) continue;
    if (Status e = backbone->Extract(frame.bgr, feature); !e.ok()) return Fail(e);
    for (std::size_t k = 0; k < dim; ++k) feature64[k] = feature[k];
    if (Status p = run->Push(frame.seq, frame.segment, frame.stream_time, feature64); !p.ok())
      return Fail(p);
    const std::uint64_t expected = (*source)->frames_expected();
    progress.Update(
        frame.seq + 1,
        expected ? static_cast<double>(frame.seq + 1) / static_cast<double>(expected) : -1);
  }
  run->Finish();
  std::fflush(stdout);
  const auto& c = (*source)->counters();
  if (c.corrupt > 0)
    std::fprintf(stderr, "framescope-eval: %" PRIu64 " corrupt frames skipped\n", c.corrupt);
  return 0;
}

}  // namespace

void AddScoreCommand(CLI::App& app, CommandRun& run) {
  auto a = std::make_shared<ScoreArgs>();
  auto* cmd = app.add_subcommand(
      "score", "prints one CSV line per frame: seq,tntk,dynamics,w_s,mmd,value,final_at,selected");
  auto* features = cmd->add_option("--features", a->features,
                                   "one feature vector per line (comma-separated floats, frame "
                                   "order)");
  auto* video = cmd->add_option("--video", a->video,
                                "runs the configured backbone on every frame of a video");
  features->excludes(video);
  cmd->add_option("--reference", a->reference,
                  "FL-MMD reference features (default: valuation.mmd.profile, else the first "
                  "valuation.mmd.reservoir frames)");
  cmd->add_option("--config", a->config, "a framescope.toml (default: built-in defaults)");
  cmd->add_option("--models-dir", a->models_dir,
                  "where relative model paths are found (default: $FRAMESCOPE_MODELS_DIR, else "
                  "the installed models)");
  cmd->callback([a, &run] {
    if (a->features.empty() == a->video.empty())
      throw CLI::ValidationError("score", "give exactly one of --features FILE or --video PATH");
    run = [a] {
      if (a->models_dir.empty()) {
        const char* env = std::getenv("FRAMESCOPE_MODELS_DIR");
        a->models_dir = env && *env ? env : FRAMESCOPE_DEFAULT_MODELS_DIR;
      }
      config::Config cfg;
      if (!a->config.empty()) {
        auto loaded = config::LoadFile(a->config);
        if (!loaded.ok()) return Fail(loaded.status());
        cfg = *loaded;
      }
      return a->video.empty() ? ScoreFeatures(*a, cfg) : ScoreVideo(*a, cfg);
    };
  });
}

}  // namespace framescope::evaluation
