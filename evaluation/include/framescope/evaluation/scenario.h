// An evaluation scenario (docs/evaluation.md): which recordings stream
// through the vehicle in which order (the phases), in which conditions,
// which selection methods run at which rates and seeds, where the first
// head comes from, how validation frames are held out and who labels.
//
//   [scenario]      name, seeds, rates, methods, config (a framescope.toml),
//                   reference (the FL-MMD reference: "stream" or "source_domain")
//   [source_domain] source, frames, transform, every, steps
//   [validation]    share, chunk_frames, ground_truth
//   [oracle]        url (empty: framescope-oracle on loopback), ca_file,
//                   token_file, insecure
//   [[phase]]       name, source, frames, transform (at least one phase)
//   [[validation.segment]]  phase, source, frames, transform: held-out
//                   recordings instead of validation.share
//   [bdd100k]       root, split, domain, phases, validation_videos,
//                   max_videos: the phases and held-out records of BDD100K
//                   MOT 2020 (bdd100k.h) instead of [[phase]]
//
// Load reports every problem at once, each naming the file, the line and
// the key: "time.toml:12: phase[2].transform = "gama:2": transform
// 'gama:2' ...". Paths in the file are relative to the file's folder.
// Thread-safety: a loaded Scenario is plain data.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "framescope/base/boxes.h"
#include "framescope/base/status.h"
#include "framescope/config/config.h"
#include "framescope/evaluation/transform.h"

namespace framescope::scenario {

// One selection method and its variant. Written as
//   random | periodic | event[:oracle] | density[:oracle] |
//   framescope:VARIANT[/key=value...]
// event:oracle and density:oracle rank by the oracle's labels of every
// frame (the paper's density baseline: it needs every frame up, as
// filter-on-cloud does), event and density by the vehicle's own head;
// with VARIANT paper (the paper's dynamics), value (the value-difference
// dynamics), tntk-only (mu = 0), mmd-only (kappa = 0), v1 (release 1's
// valuation), logdet or gap (paper with selection.diversity "logdet", the
// default, or "gap", the default before 2026-12-24), strata, or
// head-gradient (paper on the head's gradient), and key one of the
// valuation keys kappa ("auto" or a number), mu, window, stride, lambda,
// theta, eps, beta, standardise (standardise_frames), centre
// (centre_frames), settle (settle_frames), misfit (settle_misfit), features, reference
// (mmd.reference), bandwidth (mmd.bandwidth_scale), kappa_update, the
// selection keys diversity, value_weight (logdet_value_weight), objects
// (logdet_objects_weight), changes (logdet_changes_weight), softrank
// (sampling = "softrank" with this softrank_beta) and min_gap
// (min_gap_frames), with the daemon's names for choices, or one of the arm's
// own options ranked_replay and reverse (0 or 1, below):
// "framescope:value/kappa=0.5", "framescope:paper/features=raw".
struct Method {
  std::string name;    // as written, the label in results.csv
  std::string family;  // random | periodic | event | density | framescope
  std::string variant;
  std::vector<std::pair<std::string, std::string>> overrides;  // option key, value
  // framescope only: replay an earlier phase's frames from its highest-valued
  // ones, as the daemon does (learning/replay.h); false (option
  // ranked_replay=0) gives them random keys, as every baseline's are.
  bool ranked_replay = true;
  // framescope only, a diagnostic (option reverse=1): the selector and the
  // replay rank by the value negated, so the arm takes the frames the value
  // likes least. Against random it says whether the value's ranking holds
  // information about what teaches the head, and of which sign.
  bool reversed = false;

  // REQUIRES: a method from ParseMethod. Sets selection.policy (random is
  // block-random: the same count a block as the others), rate and
  // seed, the variant's valuation keys and the overrides, then checks the
  // result as the daemon would check its config file.
  Status ApplyTo(config::Config& config, double rate, std::int64_t seed) const;
};
Result<Method> ParseMethod(const std::string& text);

// Frames [first, end) of a source, counted from 0 in delivery order; end
// -1: to the source's end.
struct FrameRange {
  std::int64_t first = 0;
  std::int64_t end = -1;
};

// The ground-truth boxes a dataset ships for a frame, in its pixels, with
// the detector's (COCO) class ids and score 1.
struct FrameTruth {
  std::int64_t frame = 0;  // index in the source, as FrameRange counts
  std::vector<Box> boxes;
};

// A run of frames from one source, in one condition.
struct Segment {
  std::string source;  // camera.source syntax: file:PATH or images:DIR
  FrameRange frames;
  Transform transform;
  std::string label;  // for reports: "vtest.avi 0-600 gain:0.45"
  // The dataset's own boxes (BDD100K); empty when the recording has none.
  std::vector<FrameTruth> truth;
};

struct Phase {
  std::string name;
  std::vector<Segment> segments;  // streamed in order, each its own camera segment
};

// A recording held out for validation only, counted for one phase.
struct ValidationSegment {
  int phase = 1;  // 1-based
  Segment segment;
};

struct SourceDomain {
  std::vector<Segment> segments;
  std::int64_t every = 1;    // every n-th frame goes into the first head's training set
  std::int64_t steps = 300;  // trainer steps for the first head
};

struct Validation {
  double share = 0.2;  // of each phase's frames, held out from the stream
  // Held out in runs of this many consecutive frames, evenly spread (a
  // neighbour of a training frame is nearly the same picture).
  std::int64_t chunk_frames = 30;
  // "oracle": the oracle's labels on the frame before the phase's
  // transform; "dataset": the segments' own boxes (every segment must have them).
  std::string ground_truth = "oracle";
  // Separate recordings instead of a share of each phase ([[validation.segment]]
  // or the BDD100K loader's held-out records): when given, no frame of a
  // phase is held out.
  std::vector<ValidationSegment> segments;
};

struct OracleSpec {
  std::string url;  // empty: the harness starts framescope-oracle on loopback
  std::string ca_file;
  std::string token_file;
  bool insecure = false;
};

struct Scenario {
  std::string name;
  std::string path;  // the file it was loaded from
  std::vector<std::int64_t> seeds = {1};
  std::vector<double> rates = {0.1};
  std::vector<Method> methods;
  std::string config_path;  // empty: the built-in defaults
  // The FL-MMD reference: "stream", what the daemon does (valuation.mmd.profile
  // if the config sets one, else a reservoir of the first streamed frames),
  // or "source_domain" (a profile of the source domain's frames).
  std::string reference = "stream";
  config::Config config;  // the daemon config every arm starts from
  SourceDomain source_domain;
  Validation validation;
  OracleSpec oracle;
  std::vector<Phase> phases;
};

Result<Scenario> LoadScenario(const std::string& path);
Result<Scenario> LoadScenarioString(const std::string& toml, const std::string& display_name,
                                    const std::string& base_dir);

}  // namespace framescope::scenario
