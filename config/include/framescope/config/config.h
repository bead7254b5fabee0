// FrameScope's configuration: one schema, documented defaults, validated at
// load. Every error names the file, the line, the key and what was expected:
//   framescope.toml:12: valuation.window = 1: must be an odd integer >= 3
// Unknown keys are errors, with a "did you mean" when a known key is close.
//
// The schema (keys, types, defaults, constraints, one line of doc each) lives
// in schema.cpp; packaging/framescope.toml is the commented default file and
// a test checks that the two agree.
//
// Every key with a fixed list of values is an enum (choices.h).
//
// Thread-safety: Config is a plain value; Load is reentrant.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "framescope/base/status.h"
#include "framescope/config/choices.h"

namespace framescope::config {

struct CameraConfig {
  std::string source = "file:/usr/share/doc/opencv-doc/examples/data/vtest.avi";
  // How the oracle knows this camera (base/identity.h); empty: from the
  // source ("video0" for v4l2:/dev/video0, "vtest" for file:.../vtest.avi).
  std::string name;
  double fps = 0;  // 0: the source's own rate (images: 10)
  Pace pace = Pace::kNative;
  AtEnd at_end = AtEnd::kExit;
  std::int64_t gap_timeout_ms = 1000;  // a longer gap between frames ends the segment
  std::int64_t ring_frames = 8;        // frame pool slots between capture and valuation
  // V4L2 only.
  CaptureFormat format = CaptureFormat::kAuto;
  std::int64_t width = 0;  // 0: the driver's current size
  std::int64_t height = 0;
  std::int64_t buffers = 4;                   // mmap buffers queued to the driver
  std::int64_t timeout_ms = 2000;             // no frame for this long: the device is lost
  std::int64_t reopen_backoff_max_ms = 5000;  // reopen attempts back off up to this
};

struct BackboneConfig {
  std::string model = "centernet-backbone.onnx";  // relative: to the models directory
  std::int64_t input_width = 384;
  std::int64_t input_height = 288;
  std::string output = "feature_map";
  std::vector<double> mean = {0, 0, 0};
  double scale = 1.0;
  bool swap_rb = true;  // the default backbone wants RGB; OpenCV decodes BGR
};

struct MmdConfig {
  MmdKernel kernel = MmdKernel::kRbf;
  std::string profile;  // reference set file; empty: from mmd.reference
  std::int64_t reservoir = 256;
  std::int64_t rff_features = 512;
  std::int64_t seed = 1;
  // rbf and rff: sigma is this times the median pairwise distance of the
  // reference (the median heuristic at 1; docs/valuation-notes.md, "FL-MMD").
  double bandwidth_scale = 1.0;
  // "rolling": the last `reservoir` kernel features, rebuilt every
  // `refresh_frames` frames (where the vehicle drives now); "first": the
  // first `reservoir` frames, frozen (release 1). A profile overrides both.
  MmdReferenceSource reference = MmdReferenceSource::kRolling;
  std::int64_t refresh_frames = 64;
};

struct ValuationConfig {
  std::int64_t window = 5;
  std::int64_t stride = 0;  // 0: floor(window / 2)
  double lambda = 0.8;
  double theta = 0.1;
  double eps = 1e-3;
  double beta = 0.0;
  Dynamics dynamics = Dynamics::kPaper;
  // "standardised": features centred and scaled by running per-dimension
  // statistics over about `standardise_frames` frames before the kernel;
  // "raw": the pooled features as they are (release 1). The span's default
  // was chosen on time of day (docs/valuation-notes.md, "Kernel features"):
  // with a short one the value takes dark frames with nothing in them.
  FeatureScaling features = FeatureScaling::kStandardised;
  std::int64_t standardise_frames = 1024;
  // features = "standardised": the span of the running mean alone, so that
  // the centre can follow a change of condition faster than the scale
  // (docs/valuation-notes.md, "A faster centre"); 0: standardise_frames.
  std::int64_t centre_frames = 0;
  // features = "standardised": a frame is settled (FrameScore::settled) once
  // every frame of its windows was standardised with the statistics of at
  // least this many frames before it; 0: every frame is.
  std::int64_t settle_frames = 128;
  // features = "standardised": a frame whose misfit (FrameScore::misfit, the
  // mean squared standardised feature: about 1 when the statistics describe
  // it) exceeds this is not settled either: after a change of condition or
  // of scene the statistics have not caught up with, its TNTK is high on
  // another scale (docs/valuation-notes.md, "Misfit"). 0: off, the default:
  // measured on every shipped scenario, it helped time of day only.
  double settle_misfit = 0;
  // What a frame's kernel feature is: "pooled", the backbone's pooled
  // feature; "head-gradient", the on-vehicle head's loss gradient at its own
  // detections (learning/head_gradient.h), which needs learning.head.
  KernelFeature kernel = KernelFeature::kPooled;
  std::optional<double> kappa;  // empty: "auto"
  // kappa = "auto": "block" re-estimates kappa once per selection block,
  // from the block before; "frame": a running mean per frame (release 1).
  KappaUpdate kappa_update = KappaUpdate::kBlock;
  double kappa_ewma_alpha = 0.01;
  double mu = 1.0;
  std::int64_t score_every = 1;
  BackboneConfig backbone;
  MmdConfig mmd;
};

struct SelectionConfig {
  Policy policy = Policy::kBlockTopk;
  double rate = 0.10;
  std::int64_t block_frames = 300;
  std::int64_t frames_per_hour = 0;        // 0: no limit
  std::int64_t uplink_bytes_per_hour = 0;  // 0: no limit
  std::int64_t quantile_window = 1000;
  std::int64_t seed = 1;
  // block-topk: no two picks of a block closer than this many frames,
  // unless the block has too few frames apart to fill its count.
  std::int64_t min_gap_frames = 2;
  // block-topk: how a block's picks are taken from its candidates
  // (docs/valuation-notes.md, "Selection"): "gap" best value first;
  // "logdet" greedily by the value's robust z-score times
  // logdet_value_weight plus the log-determinant gain of the picks' kernel
  // features (a k-DPP's greedy MAP); "strata" the best value in each
  // stretch of N / k frames. min_gap_frames holds in gap and logdet.
  // logdet is the default since 2026-12-24, chosen on the time-of-day
  // scenario (docs/evaluation.md, "logdet as the default"); gap was before.
  Diversity diversity = Diversity::kLogdet;
  double logdet_value_weight = 1.0;
  // diversity = "logdet": weights of the on-vehicle detector's view in the
  // log-quality beside the value's (docs/valuation-notes.md, "Selection"):
  // the robust z-score of the objects it found in a frame, and of the
  // objects that appeared or disappeared since the frame it ran on before
  // (the density and event baselines' keys). 0, the default, leaves them
  // out; above 0 the pool is the whole block, not the best by value.
  double logdet_objects_weight = 0.0;
  double logdet_changes_weight = 0.0;
  // block-topk, ranked by value, with gap or logdet (docs/valuation-notes.md,
  // "Selection"): "greedy" takes the best; "softrank" samples the
  // block's frames, the r-th best with weight r^-softrank_beta (Gumbel keys
  // from selection.seed and the frame's seq, so the picks do not depend on
  // arrival order), and gap or logdet choose among the sampled keys. A
  // large beta is greedy, 0 would be block-random.
  Sampling sampling = Sampling::kGreedy;
  double softrank_beta = 1.0;
};

struct StoreConfig {
  std::string dir = "/var/lib/framescope";
  std::int64_t quota_bytes = 1LL << 30;
  std::int64_t jpeg_quality = 90;
  // Retention (docs/store-schema.md, "Lifecycle"): labelled frames are
  // evicted once the spool passes retain_high_water * quota_bytes, down to
  // retain_low_water * quota_bytes, and whenever they are older than
  // retain_max_age_hours (0: no age limit). The frames the learning loop
  // needs are kept, within retain_learning_share * quota_bytes.
  double retain_high_water = 0.9;
  double retain_low_water = 0.8;
  double retain_learning_share = 0.5;
  std::int64_t retain_max_age_hours = 0;
  // Held back as the file store.dir/reserve so that a full disk still lets
  // the database record, reconcile and evict (docs/store-schema.md, "A
  // full disk"); outside the quota. 0: none.
  std::int64_t reserve_bytes = 8LL << 20;
};

struct OracleConfig {
  std::string url;
  std::string model = "framescope-oracle";
  std::string token_file;
  std::string ca_file;
  bool insecure = false;
  std::int64_t batch_frames = 16;
  std::int64_t timeout_ms = 30000;
  std::int64_t connect_timeout_ms = 5000;
  std::int64_t batch_max_delay_ms = 2000;
  std::int64_t backoff_max_ms = 60000;
  std::int64_t drain_timeout_ms = 60000;
  std::string client_cert;
  std::string client_key;
};

// When the vehicle may retrain (every enabled condition, for min_duration_s).
struct IdleConfig {
  std::int64_t no_frames_s = 60;  // parked: no camera frame for this long
  bool on_source_end = true;      // a file source that ended (at_end = "idle") counts as parked
  double max_load = 1.5;          // 1-minute load average below this
  bool require_mains = false;     // on mains power (/sys/class/power_supply)
  std::string window;             // "HH:MM-HH:MM" local time, may wrap midnight; empty: any time
  std::int64_t min_duration_s = 30;
};

struct LearningConfig {
  bool enabled = true;  // the learning thread (detect, retrain, swap)
  std::vector<std::int64_t> classes = {0, 2};
  std::string head;               // a model directory with head.json to start from; empty: none
  std::int64_t detect_every = 1;  // run the head on every n-th scored frame
  double score_threshold = 0.3;
  double replay_gamma = 0.7;
  double replay_share = 0.3;
  std::int64_t min_new_labels = 50;
  double validation_share = 0.2;
  double max_regression = 0.02;  // AP@50 the candidate may lose against the active model
  // Model versions besides the active one that keep their directories
  // (rollback targets); older directories are removed (docs/learning.md).
  std::int64_t keep_models = 10;
  std::int64_t steps = 100;
  std::int64_t batch = 16;
  double learning_rate = 1e-3;
  // Background cells per frame a trainer step reads (learning/trainer.h);
  // 0: every cell.
  std::int64_t negative_cells = 512;
  std::string trainer;  // empty: the framescope-train next to framescoped
  // CPU priority (nice value, 1-19) of the trainer child and of the
  // learning thread's validation: 19 the lowest, the default.
  std::int64_t nice = 19;
  std::int64_t max_train_frames = 400;
  std::int64_t seed = 0;  // replay draws and trainer seeds; 0: from the clock
  IdleConfig idle;
};

struct ControlConfig {
  std::string socket = "/run/framescope/control.sock";
};

// Who this vehicle is to the oracle (docs/oracle-protocol.md, "Who is calling").
struct FleetConfig {
  // An identity (base/identity.h); empty: derived from /etc/machine-id
  // (an application-specific hash of it, never the id itself).
  std::string vehicle_id;
};

struct MetricsConfig {
  std::string textfile;  // empty: off; e.g. /var/lib/prometheus/node-exporter/framescope.prom
  std::int64_t interval_ms = 5000;
};

struct LogConfig {
  LogLevel level = LogLevel::kInfo;
};

struct Config {
  CameraConfig camera;
  ValuationConfig valuation;
  SelectionConfig selection;
  StoreConfig store;
  OracleConfig oracle;
  FleetConfig fleet;
  LearningConfig learning;
  ControlConfig control;
  LogConfig log;
  MetricsConfig metrics;

  // The stride in effect (valuation.stride, or floor(window / 2)).
  std::int64_t EffectiveStride() const {
    return valuation.stride > 0 ? valuation.stride : valuation.window / 2;
  }
};

// Parses and validates a TOML file. Every problem found is reported, one per
// line, in the returned error; `display_name` is what messages call the file.
Result<Config> LoadFile(const std::string& path);
Result<Config> LoadString(const std::string& toml, const std::string& display_name);

// learning.idle.window: "HH:MM-HH:MM" as minutes since midnight. False when
// malformed, out of range, or from == to (an empty window). from > to wraps
// midnight ("22:00-06:00").
bool ParseTimeWindow(const std::string& text, int& from_min, int& to_min);
// Whether minute-of-day `now_min` is in [from_min, to_min), wrapping midnight.
bool InTimeWindow(int now_min, int from_min, int to_min);

// A byte size: "1 GiB", "500 MB", "1.5 kB" or a plain number of bytes. SI
// units (kB, MB, GB, TB) are powers of 1000, IEC units (KiB, MiB, GiB, TiB)
// powers of 1024; letters in any case. False when malformed or negative.
// Every key whose name ends in _bytes or _bytes_per_hour accepts this form.
bool ParseByteSize(const std::string& text, std::int64_t& bytes);

// The effective configuration as TOML, every key with its value.
std::string ToToml(const Config& config);

// A key whose value differs between two configs (a reload), values as TOML.
struct KeyChange {
  std::string path;
  std::string before;
  std::string after;
};
// In schema order.
std::vector<KeyChange> Diff(const Config& before, const Config& after);

// One entry per key: "section.key", its default as TOML, and its doc line.
struct KeyDoc {
  std::string path;
  std::string default_toml;
  std::string doc;
};
std::vector<KeyDoc> Schema();

}  // namespace framescope::config
