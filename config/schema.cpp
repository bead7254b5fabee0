// The one schema: every key, its doc line and its constraint. Defaults are the
// member initialisers in config.h.
#include "schema.h"

#include <cmath>
#include <sstream>
#include <string>

#include "framescope/base/identity.h"

namespace framescope::config::internal {
namespace {

std::string IntRange(std::int64_t v, std::int64_t lo, std::int64_t hi) {
  if (v >= lo && v <= hi) return "";
  return "out of range [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
}

std::string Positive(double v) {
  return std::isfinite(v) && v > 0 ? "" : "must be a finite number > 0";
}

// [lo, hi], finite: the numbers whose extremes make every frame's value
// non-finite or degenerate, so the pipeline would run and select nothing.
std::string Within(double v, double lo, double hi) {
  if (std::isfinite(v) && v >= lo && v <= hi) return "";
  std::ostringstream out;
  out << "must be a finite number in [" << lo << ", " << hi << "]";
  return out.str();
}

std::string UnitInterval(double v) {  // (0, 1]
  return std::isfinite(v) && v > 0 && v <= 1 ? "" : "must be in (0, 1]";
}

std::string ZeroToOne(double v) {  // [0, 1]
  return std::isfinite(v) && v >= 0 && v <= 1 ? "" : "must be in [0, 1]";
}

std::string Weight(double v) {  // [0, 100]: logdet's weights of its quality's terms
  return std::isfinite(v) && v >= 0 && v <= 100 ? "" : "must be in [0, 100]";
}

std::string NonEmpty(const std::string& v) {
  return v.empty() ? "must not be empty" : "";
}

std::string TimeWindow(const std::string& v) {
  int from = 0, to = 0;
  return v.empty() || ParseTimeWindow(v, from, to)
             ? ""
             : "must be \"HH:MM-HH:MM\" (00:00 to 23:59, two different times)";
}

#define FS_KEY(path, field, doc, check)                                  \
  Key {                                                                  \
    path, doc, [](Config& c) -> Ref { return MakeRef(&c.field); }, check \
  }

const Key kKeys[] = {
    // [camera]
    FS_KEY("camera.name", camera.name,
           "the camera's name in requests to the oracle; empty: from camera.source",
           [](const Config& c) -> std::string {
             return c.camera.name.empty() ? "" : IdentityError(c.camera.name);
           }),
    FS_KEY("camera.source", camera.source,
           "\"file:PATH\" (any video OpenCV reads), \"images:DIR\" (sorted image files), "
           "\"v4l2:DEVICE\" (a V4L2 capture device, /dev/video0 or /dev/v4l/by-id/...)",
           [](const Config& c) -> std::string {
             const std::string& s = c.camera.source;
             for (const char* p : {"file:", "images:", "v4l2:"})
               if (s.rfind(p, 0) == 0 && s.size() > std::string(p).size()) return "";
             return "must be \"file:PATH\", \"images:DIR\" or \"v4l2:DEVICE\"";
           }),
    FS_KEY(
        "camera.fps", camera.fps,
        "frames per second; 0 takes the video's own rate (image folders: 10); V4L2: asked of the "
        "driver, which may grant another",
        [](const Config& c) -> std::string {
          double v = c.camera.fps;
          return std::isfinite(v) && v >= 0 && v <= 240 ? "" : "out of range [0, 240]";
        }),
    FS_KEY("camera.pace", camera.pace,
           "\"native\": real time at the source's rate; \"max\": as fast as valuation takes frames",
           nullptr),
    FS_KEY("camera.at_end", camera.at_end,
           "what a file source does at its end: \"exit\", \"idle\" (wait for stop) or \"loop\"",
           nullptr),
    FS_KEY("camera.gap_timeout_ms", camera.gap_timeout_ms,
           "a gap between two frames longer than this ends the segment (windows never span it)",
           [](const Config& c) { return IntRange(c.camera.gap_timeout_ms, 1, 3600000); }),
    FS_KEY("camera.ring_frames", camera.ring_frames,
           "frame pool slots between capture and valuation (fixed at start-up)",
           [](const Config& c) { return IntRange(c.camera.ring_frames, 2, 1024); }),
    FS_KEY("camera.format", camera.format,
           "V4L2 pixel format: \"auto\" (MJPEG if offered, stored byte for byte), \"mjpeg\", "
           "\"yuyv\" or \"nv12\"",
           nullptr),
    FS_KEY("camera.width", camera.width,
           "V4L2 frame width to ask for; 0 keeps the driver's (it may grant another)",
           [](const Config& c) { return IntRange(c.camera.width, 0, 16384); }),
    FS_KEY("camera.height", camera.height, "V4L2 frame height to ask for; 0 keeps the driver's",
           [](const Config& c) { return IntRange(c.camera.height, 0, 16384); }),
    FS_KEY("camera.buffers", camera.buffers,
           "V4L2 mmap buffers queued to the driver (fixed at start-up)",
           [](const Config& c) { return IntRange(c.camera.buffers, 2, 32); }),
    FS_KEY("camera.timeout_ms", camera.timeout_ms,
           "V4L2: no frame for this long means the device is lost; it is reopened",
           [](const Config& c) { return IntRange(c.camera.timeout_ms, 100, 600000); }),
    FS_KEY("camera.reopen_backoff_max_ms", camera.reopen_backoff_max_ms,
           "V4L2: attempts to reopen a lost device back off (doubling from 100 ms) up to this",
           [](const Config& c) { return IntRange(c.camera.reopen_backoff_max_ms, 100, 600000); }),

    // [valuation]
    FS_KEY("valuation.window", valuation.window, "frames per window, w",
           [](const Config& c) -> std::string {
             std::int64_t w = c.valuation.window;
             return w >= 3 && w % 2 == 1 && w <= 63 ? ""
                                                    : "must be an odd integer >= 3 (at most 63)";
           }),
    FS_KEY("valuation.stride", valuation.stride,
           "frames between window starts, s; 0 means floor(window / 2)",
           [](const Config& c) -> std::string {
             std::int64_t s = c.valuation.stride;
             if (s == 0 || (s >= 1 && s <= c.valuation.window)) return "";
             return "must be 0 or in [1, valuation.window = " + std::to_string(c.valuation.window) +
                    "] (a larger stride leaves frames outside every window)";
           }),
    FS_KEY("valuation.lambda", valuation.lambda, "temporal position decay, w_p = lambda^|i - c|",
           [](const Config& c) { return UnitInterval(c.valuation.lambda); }),
    FS_KEY("valuation.theta", valuation.theta, "scene dynamics threshold, in (0, 1e6]",
           [](const Config& c) {
             return c.valuation.theta > 0 ? Within(c.valuation.theta, 0, 1e6)
                                          : std::string("must be a finite number > 0");
           }),
    FS_KEY("valuation.eps", valuation.eps,
           "ridge added to each window's NTK Gram before Cholesky, in [1e-9, 1e6]",
           [](const Config& c) { return Within(c.valuation.eps, 1e-9, 1e6); }),
    FS_KEY("valuation.beta", valuation.beta,
           "constant added to every Gram entry (bias term), in [0, 1e6]",
           [](const Config& c) { return Within(c.valuation.beta, 0, 1e6); }),
    FS_KEY("valuation.dynamics", valuation.dynamics,
           "\"paper\": Eq. 9 verbatim (w_s cancels); \"value\": TNTK divided by w_s", nullptr),
    FS_KEY("valuation.features", valuation.features,
           "\"standardised\": the kernel sees features centred and scaled by running "
           "per-dimension statistics; \"raw\": the pooled features as they are (release 1)",
           nullptr),
    FS_KEY("valuation.standardise_frames", valuation.standardise_frames,
           "frames the running mean and variance of features = \"standardised\" span",
           [](const Config& c) { return IntRange(c.valuation.standardise_frames, 2, 1000000); }),
    FS_KEY("valuation.centre_frames", valuation.centre_frames,
           "features = \"standardised\": frames the running mean alone spans (the centre can "
           "follow a change faster than the scale); 0: standardise_frames",
           [](const Config& c) {
             return c.valuation.centre_frames == 0
                        ? std::string()
                        : IntRange(c.valuation.centre_frames, 2, 1000000);
           }),
    FS_KEY("valuation.settle_frames", valuation.settle_frames,
           "features = \"standardised\": frames of statistics a frame's windows need before its "
           "value ranks with later ones (before, block-topk picks such frames one per stratum); "
           "0: none",
           [](const Config& c) { return IntRange(c.valuation.settle_frames, 0, 1000000); }),
    FS_KEY("valuation.settle_misfit", valuation.settle_misfit,
           "features = \"standardised\": a frame whose mean squared standardised feature is "
           "above this is not settled either (the running statistics do not describe it, as "
           "after a change of condition); 0: off",
           [](const Config& c) {
             return c.valuation.settle_misfit == 0 ? std::string()
                                                   : Within(c.valuation.settle_misfit, 1, 1e6);
           }),
    FS_KEY("valuation.kernel", valuation.kernel,
           "what the window kernel compares: \"pooled\" (the backbone's pooled feature) or "
           "\"head-gradient\" (the on-vehicle head's loss gradient at its own detections; needs "
           "learning.head and a rolling FL-MMD reference)",
           [](const Config& c) -> std::string {
             const auto& v = c.valuation;
             if (v.kernel == KernelFeature::kPooled) return "";
             // The feature is the head's: without one from the start there
             // is nothing to value with, and a frozen reference (a profile or
             // the first frames) would hold another head's gradients.
             if (!c.learning.enabled || c.learning.head.empty())
               return "\"head-gradient\" needs learning.enabled = true and a learning.head";
             if (!v.mmd.profile.empty() || v.mmd.reference != MmdReferenceSource::kRolling)
               return "\"head-gradient\" needs valuation.mmd.reference = \"rolling\" and no "
                      "valuation.mmd.profile";
             return "";
           }),
    FS_KEY("valuation.kappa", valuation.kappa,
           "\"auto\" (mean(MMD) / mean(TNTK), updated as kappa_update says) or a fixed number "
           "in [0, 1e6] (0: FL-MMD alone)",
           [](const Config& c) -> std::string {
             // Past 1e6 kappa times a window's TNTK overflows to -inf.
             return !c.valuation.kappa || Within(*c.valuation.kappa, 0, 1e6).empty()
                        ? ""
                        : "must be \"auto\" or a finite number in [0, 1e+06]";
           }),
    FS_KEY("valuation.kappa_update", valuation.kappa_update,
           "kappa = \"auto\": \"block\" (one kappa per selection block, from the block "
           "before) or \"frame\" (running means, per frame; release 1)",
           nullptr),
    FS_KEY("valuation.kappa_ewma_alpha", valuation.kappa_ewma_alpha,
           "smoothing of the running means behind kappa_update = \"frame\"",
           [](const Config& c) { return UnitInterval(c.valuation.kappa_ewma_alpha); }),
    FS_KEY("valuation.mu", valuation.mu,
           "weight of FL-MMD, in [-1e6, 1e6]; negative rewards novelty instead of target-domain "
           "alignment",
           [](const Config& c) -> std::string { return Within(c.valuation.mu, -1e6, 1e6); }),
    FS_KEY("valuation.score_every", valuation.score_every,
           "score every N-th frame (a slow box can skip frames on purpose)",
           [](const Config& c) { return IntRange(c.valuation.score_every, 1, 1000); }),

    // [valuation.backbone]
    FS_KEY("valuation.backbone.model", valuation.backbone.model,
           "ONNX model (relative: in the models directory), or \"builtin:thumbnail\"",
           [](const Config& c) { return NonEmpty(c.valuation.backbone.model); }),
    FS_KEY("valuation.backbone.input_width", valuation.backbone.input_width,
           "network input width in pixels",
           [](const Config& c) -> std::string {
             std::int64_t v = c.valuation.backbone.input_width;
             return v >= 32 && v <= 2048 && v % 32 == 0 ? ""
                                                        : "must be a multiple of 32 in [32, 2048]";
           }),
    FS_KEY("valuation.backbone.input_height", valuation.backbone.input_height,
           "network input height in pixels",
           [](const Config& c) -> std::string {
             std::int64_t v = c.valuation.backbone.input_height;
             return v >= 32 && v <= 2048 && v % 32 == 0 ? ""
                                                        : "must be a multiple of 32 in [32, 2048]";
           }),
    FS_KEY("valuation.backbone.output", valuation.backbone.output,
           "output layer whose (globally average-pooled) value is the feature",
           [](const Config& c) { return NonEmpty(c.valuation.backbone.output); }),
    FS_KEY("valuation.backbone.mean", valuation.backbone.mean,
           "per-channel mean subtracted before scaling, in the network's channel order; each in "
           "[-1000, 1000]",
           [](const Config& c) -> std::string {
             const auto& mean = c.valuation.backbone.mean;
             bool ok = mean.size() == 3;
             for (double m : mean) ok = ok && Within(m, -1000, 1000).empty();
             return ok ? "" : "must be an array of 3 finite numbers in [-1000, 1000]";
           }),
    FS_KEY("valuation.backbone.scale", valuation.backbone.scale,
           "pixel scale after the mean, in (0, 1000]",
           [](const Config& c) -> std::string {
             // 8-bit pixels times more than 1000 only saturate the network.
             return c.valuation.backbone.scale > 0
                        ? Within(c.valuation.backbone.scale, 0, 1000)
                        : std::string("must be a finite number in (0, 1000]");
           }),
    FS_KEY("valuation.backbone.swap_rb", valuation.backbone.swap_rb,
           "feed RGB (true) or BGR (false)", nullptr),

    // [valuation.mmd]
    FS_KEY("valuation.mmd.kernel", valuation.mmd.kernel,
           "\"rbf\" (exact, O(n d)), \"rff\" (random Fourier features, O(D d)), \"linear\" (O(d))",
           nullptr),
    FS_KEY("valuation.mmd.profile", valuation.mmd.profile,
           "reference set of the target domain, frozen; empty: taken from the stream "
           "(valuation.mmd.reference)",
           nullptr),
    FS_KEY("valuation.mmd.reservoir", valuation.mmd.reservoir,
           "reference size n taken from the stream when no profile is set (frames)",
           [](const Config& c) { return IntRange(c.valuation.mmd.reservoir, 2, 65536); }),
    FS_KEY("valuation.mmd.reference", valuation.mmd.reference,
           "without a profile: \"rolling\" (the last `reservoir` frames, refreshed) or "
           "\"first\" (the first `reservoir` frames, frozen; release 1)",
           nullptr),
    FS_KEY("valuation.mmd.refresh_frames", valuation.mmd.refresh_frames,
           "reference = \"rolling\": frames between rebuilds of the reference's kernel",
           [](const Config& c) { return IntRange(c.valuation.mmd.refresh_frames, 1, 1000000); }),
    FS_KEY("valuation.mmd.bandwidth_scale", valuation.mmd.bandwidth_scale,
           "rbf and rff: the bandwidth sigma over the median pairwise distance of the "
           "reference (1: the median heuristic)",
           [](const Config& c) -> std::string {
             const double v = c.valuation.mmd.bandwidth_scale;
             return std::isfinite(v) && v >= 0.01 && v <= 100 ? "" : "must be in [0.01, 100]";
           }),
    FS_KEY("valuation.mmd.rff_features", valuation.mmd.rff_features,
           "random Fourier features D for kernel = \"rff\"",
           [](const Config& c) { return IntRange(c.valuation.mmd.rff_features, 16, 65536); }),
    FS_KEY("valuation.mmd.seed", valuation.mmd.seed, "seed of the random Fourier features",
           nullptr),

    // [selection]
    FS_KEY("selection.policy", selection.policy,
           "\"block-topk\", \"threshold\", \"random\" (each frame with probability rate), "
           "\"block-random\" (exactly block-topk's count a block, at random), \"periodic\", or "
           "the detector baselines \"event\" and \"density\" (they need learning.enabled and a "
           "model)",
           nullptr),
    FS_KEY("selection.rate", selection.rate, "share of frames selected",
           [](const Config& c) { return UnitInterval(c.selection.rate); }),
    FS_KEY("selection.block_frames", selection.block_frames,
           "block-topk: frames per block (the paper's phase length reproduces it exactly)",
           [](const Config& c) { return IntRange(c.selection.block_frames, 1, 1000000); }),
    FS_KEY("selection.frames_per_hour", selection.frames_per_hour,
           "at most this many selections per hour of stream time; 0: no limit",
           [](const Config& c) { return IntRange(c.selection.frames_per_hour, 0, 100000000); }),
    FS_KEY("selection.uplink_bytes_per_hour", selection.uplink_bytes_per_hour,
           "at most this many JPEG bytes selected per hour of stream time; 0: no limit",
           [](const Config& c) {
             return IntRange(c.selection.uplink_bytes_per_hour, 0, std::int64_t{1} << 50);
           }),
    FS_KEY("selection.quantile_window", selection.quantile_window,
           "threshold: recent values the running quantile is taken over",
           [](const Config& c) { return IntRange(c.selection.quantile_window, 10, 1000000); }),
    FS_KEY("selection.seed", selection.seed, "seed of the random policy", nullptr),
    FS_KEY("selection.min_gap_frames", selection.min_gap_frames,
           "block-topk: no two picks of a block closer than this many frames (0: off)",
           [](const Config& c) { return IntRange(c.selection.min_gap_frames, 0, 1000); }),
    FS_KEY("selection.diversity", selection.diversity,
           "block-topk: \"gap\" (picks best value first), \"logdet\" (greedy log-determinant "
           "of the picks' kernel features, with the value as quality) or \"strata\" (the block "
           "cut into one stratum of consecutive frames a pick, each stratum's best value)",
           nullptr),
    FS_KEY("selection.logdet_value_weight", selection.logdet_value_weight,
           "diversity = \"logdet\": weight of the value's robust z-score against the "
           "log-determinant (0: diversity alone)",
           [](const Config& c) { return Weight(c.selection.logdet_value_weight); }),
    FS_KEY("selection.logdet_objects_weight", selection.logdet_objects_weight,
           "diversity = \"logdet\": weight of the robust z-score of the objects the "
           "on-vehicle head found in a frame, beside the value's (0: left out)",
           [](const Config& c) { return Weight(c.selection.logdet_objects_weight); }),
    FS_KEY("selection.logdet_changes_weight", selection.logdet_changes_weight,
           "diversity = \"logdet\": weight of the robust z-score of the objects that "
           "appeared or disappeared since the head's last frame, beside the value's (0: left out)",
           [](const Config& c) { return Weight(c.selection.logdet_changes_weight); }),
    FS_KEY("selection.sampling", selection.sampling,
           "block-topk by value: \"greedy\" (the best values) or \"softrank\" (the block's "
           "frames sampled, the r-th best with weight r^-softrank_beta)",
           nullptr),
    FS_KEY("selection.softrank_beta", selection.softrank_beta,
           "sampling = \"softrank\": how sharply the sample favours the best ranks (large: "
           "greedy; near 0: at random)",
           [](const Config& c) -> std::string {
             const double v = c.selection.softrank_beta;
             return std::isfinite(v) && v > 0 && v <= 100 ? "" : "must be in (0, 100]";
           }),

    // [store]
    FS_KEY("store.dir", store.dir, "spool directory of selected JPEGs and the database",
           [](const Config& c) { return NonEmpty(c.store.dir); }),
    FS_KEY("store.quota_bytes", store.quota_bytes,
           "the spool never holds more (selection pauses); \"1 GiB\", \"500 MB\" or bytes",
           [](const Config& c) {
             return IntRange(c.store.quota_bytes, 1 << 20, std::int64_t{1} << 50);
           }),
    FS_KEY("store.retain_high_water", store.retain_high_water,
           "labelled frames are evicted once the spool passes this share of store.quota_bytes",
           [](const Config& c) { return UnitInterval(c.store.retain_high_water); }),
    FS_KEY("store.retain_low_water", store.retain_low_water,
           "eviction stops at this share of store.quota_bytes",
           [](const Config& c) -> std::string {
             const double v = c.store.retain_low_water;
             if (std::isfinite(v) && v > 0 && v < c.store.retain_high_water) return "";
             return "must be in (0, store.retain_high_water = " +
                    std::to_string(c.store.retain_high_water) + ")";
           }),
    FS_KEY("store.retain_learning_share", store.retain_learning_share,
           "share of store.quota_bytes kept for the learning loop's validation and replay frames",
           [](const Config& c) { return ZeroToOne(c.store.retain_learning_share); }),
    FS_KEY("store.retain_max_age_hours", store.retain_max_age_hours,
           "labelled frames older than this are evicted unless retained; 0: no age limit",
           [](const Config& c) { return IntRange(c.store.retain_max_age_hours, 0, 1000000); }),
    FS_KEY(
        "store.reserve_bytes", store.reserve_bytes,
        "disk held back in store.dir/reserve so a full disk can still record and evict; 0: none",
        [](const Config& c) { return IntRange(c.store.reserve_bytes, 0, std::int64_t{1} << 40); }),
    FS_KEY("store.jpeg_quality", store.jpeg_quality,
           "quality of frames that arrive unencoded (MJPEG is stored as it came)",
           [](const Config& c) { return IntRange(c.store.jpeg_quality, 1, 100); }),

    // [oracle]
    FS_KEY("oracle.url", oracle.url, "base URL of the Open Inference Protocol server",
           [](const Config& c) -> std::string {
             const std::string& u = c.oracle.url;
             if (u.empty() || u.rfind("https://", 0) == 0 || u.rfind("http://", 0) == 0) return "";
             return "must start with https:// (or http:// for loopback tests)";
           }),
    FS_KEY("oracle.model", oracle.model, "model name in /v2/models/{model}/infer",
           [](const Config& c) { return NonEmpty(c.oracle.model); }),
    FS_KEY("oracle.token_file", oracle.token_file, "bearer token file (never logged)", nullptr),
    FS_KEY("oracle.ca_file", oracle.ca_file, "CA bundle; empty: the system store", nullptr),
    FS_KEY("oracle.insecure", oracle.insecure, "skip TLS verification (lab use; warns)", nullptr),
    FS_KEY("oracle.batch_frames", oracle.batch_frames, "frames per request",
           [](const Config& c) { return IntRange(c.oracle.batch_frames, 1, 256); }),
    FS_KEY("oracle.timeout_ms", oracle.timeout_ms, "whole-request timeout",
           [](const Config& c) { return IntRange(c.oracle.timeout_ms, 100, 600000); }),
    FS_KEY("oracle.connect_timeout_ms", oracle.connect_timeout_ms, "TCP and TLS connect timeout",
           [](const Config& c) { return IntRange(c.oracle.connect_timeout_ms, 100, 600000); }),
    FS_KEY("oracle.batch_max_delay_ms", oracle.batch_max_delay_ms,
           "a smaller batch goes once its first frame has waited this long",
           [](const Config& c) { return IntRange(c.oracle.batch_max_delay_ms, 0, 3600000); }),
    FS_KEY("oracle.backoff_max_ms", oracle.backoff_max_ms, "longest wait between failed attempts",
           [](const Config& c) { return IntRange(c.oracle.backoff_max_ms, 100, 3600000); }),
    FS_KEY("oracle.drain_timeout_ms", oracle.drain_timeout_ms,
           "when the camera source ends: how long to keep uploading before exiting",
           [](const Config& c) { return IntRange(c.oracle.drain_timeout_ms, 0, 86400000); }),
    FS_KEY("oracle.client_cert", oracle.client_cert, "client certificate (PEM) for mTLS",
           [](const Config& c) -> std::string {
             return c.oracle.client_cert.empty() == c.oracle.client_key.empty()
                        ? ""
                        : "oracle.client_cert and oracle.client_key go together";
           }),
    FS_KEY("oracle.client_key", oracle.client_key, "client private key (PEM) for mTLS", nullptr),

    // [learning]
    FS_KEY("learning.enabled", learning.enabled,
           "run the on-vehicle detector and retrain it in idle windows", nullptr),
    FS_KEY("learning.classes", learning.classes, "COCO class ids the on-vehicle head detects",
           [](const Config& c) -> std::string {
             if (c.learning.classes.empty()) return "must name at least one class";
             for (std::int64_t v : c.learning.classes)
               if (v < 0 || v > 79) return "every id must be a COCO class in [0, 79]";
             return "";
           }),
    FS_KEY("learning.head", learning.head,
           "model directory (head.json) to start from when the store has no active model: "
           "centernet-head (the pretrained CenterNet's own output layers, in the models "
           "directory, as a relative path is), or one from framescope-eval bootstrap; a head "
           "with every class of learning.classes is narrowed to them; empty: the first retrain "
           "trains a fresh head",
           nullptr),
    FS_KEY("learning.detect_every", learning.detect_every,
           "run the head on every n-th scored frame",
           [](const Config& c) { return IntRange(c.learning.detect_every, 1, 1000); }),
    FS_KEY("learning.score_threshold", learning.score_threshold,
           "lowest heatmap score the head reports as an object",
           [](const Config& c) { return UnitInterval(c.learning.score_threshold); }),
    FS_KEY("learning.replay_gamma", learning.replay_gamma,
           "replay weight of phase i in phase p: gamma^(p - i)",
           [](const Config& c) { return UnitInterval(c.learning.replay_gamma); }),
    FS_KEY("learning.replay_share", learning.replay_share, "share of replayed frames per retrain",
           [](const Config& c) -> std::string {
             double v = c.learning.replay_share;
             return v >= 0 && v < 1 ? "" : "must be in [0, 1)";
           }),
    FS_KEY("learning.min_new_labels", learning.min_new_labels,
           "labelled frames since the last retrain needed to start one",
           [](const Config& c) { return IntRange(c.learning.min_new_labels, 1, 1000000); }),
    FS_KEY("learning.validation_share", learning.validation_share,
           "share of each phase's labelled frames held out for validation, never trained on",
           [](const Config& c) -> std::string {
             double v = c.learning.validation_share;
             return v > 0 && v < 1 ? "" : "must be in (0, 1)";
           }),
    FS_KEY("learning.max_regression", learning.max_regression,
           "AP@50 a candidate may lose against the active model and still be promoted",
           [](const Config& c) { return ZeroToOne(c.learning.max_regression); }),
    FS_KEY("learning.keep_models", learning.keep_models,
           "model versions besides the active one that keep their directories (rollback "
           "targets); older directories are removed",
           [](const Config& c) { return IntRange(c.learning.keep_models, 1, 10000); }),
    FS_KEY("learning.steps", learning.steps, "trainer steps per retrain (the paper: 100)",
           [](const Config& c) { return IntRange(c.learning.steps, 1, 1000000); }),
    FS_KEY("learning.batch", learning.batch, "frames per trainer step",
           [](const Config& c) { return IntRange(c.learning.batch, 1, 4096); }),
    FS_KEY("learning.learning_rate", learning.learning_rate, "the trainer's Adam step size",
           [](const Config& c) { return Positive(c.learning.learning_rate); }),
    FS_KEY("learning.negative_cells", learning.negative_cells,
           "background cells per frame a trainer step reads, a uniform sample weighted to "
           "stand for all of them; 0: every cell",
           [](const Config& c) { return IntRange(c.learning.negative_cells, 0, 1000000); }),
    FS_KEY("learning.nice", learning.nice,
           "CPU priority (nice value) of the trainer and of validation: 19 the lowest; "
           "lower it only on a box with CPU to spare",
           [](const Config& c) { return IntRange(c.learning.nice, 1, 19); }),
    FS_KEY("learning.trainer", learning.trainer,
           "trainer command (docs/learning.md); empty: framescope-train next to framescoped",
           [](const Config& c) -> std::string {
             return c.learning.trainer.empty() || c.learning.trainer[0] == '/'
                        ? ""
                        : "must be an absolute path";
           }),
    FS_KEY("learning.max_train_frames", learning.max_train_frames,
           "most frames in one training set (new and replay; bounds the trainer's memory)",
           [](const Config& c) { return IntRange(c.learning.max_train_frames, 10, 100000); }),
    FS_KEY(
        "learning.seed", learning.seed,
        "seed of the replay draws and the trainer (reproducible retrains); 0: from the clock",
        [](const Config& c) -> std::string { return c.learning.seed >= 0 ? "" : "must be >= 0"; }),
    FS_KEY("learning.idle.no_frames_s", learning.idle.no_frames_s,
           "parked: no camera frame for this long",
           [](const Config& c) { return IntRange(c.learning.idle.no_frames_s, 1, 86400); }),
    FS_KEY("learning.idle.on_source_end", learning.idle.on_source_end,
           "a file source that has ended (camera.at_end = \"idle\") counts as parked", nullptr),
    FS_KEY("learning.idle.max_load", learning.idle.max_load,
           "1-minute load average (as in /proc/loadavg) must be below this",
           [](const Config& c) { return Positive(c.learning.idle.max_load); }),
    FS_KEY("learning.idle.require_mains", learning.idle.require_mains,
           "retrain only on mains power (/sys/class/power_supply)", nullptr),
    FS_KEY("learning.idle.window", learning.idle.window,
           "local time window \"HH:MM-HH:MM\" (may wrap midnight); empty: any time",
           [](const Config& c) { return TimeWindow(c.learning.idle.window); }),
    FS_KEY("learning.idle.min_duration_s", learning.idle.min_duration_s,
           "how long every condition must hold before a retrain starts",
           [](const Config& c) { return IntRange(c.learning.idle.min_duration_s, 0, 86400); }),

    // [control]
    FS_KEY("control.socket", control.socket, "Unix socket of framescopectl",
           [](const Config& c) -> std::string {
             return !c.control.socket.empty() && c.control.socket[0] == '/'
                        ? ""
                        : "must be an absolute path";
           }),

    // [metrics]
    FS_KEY("metrics.textfile", metrics.textfile,
           "Prometheus text file for node_exporter's textfile collector; empty: off",
           [](const Config& c) -> std::string {
             return c.metrics.textfile.empty() || c.metrics.textfile[0] == '/'
                        ? ""
                        : "must be an absolute path";
           }),
    FS_KEY("metrics.interval_ms", metrics.interval_ms, "how often the metrics file is rewritten",
           [](const Config& c) { return IntRange(c.metrics.interval_ms, 500, 3600000); }),

    // [fleet]
    FS_KEY("fleet.vehicle_id", fleet.vehicle_id,
           "the vehicle's name to the oracle; empty: derived from /etc/machine-id (never the "
           "raw id)",
           [](const Config& c) -> std::string {
             return c.fleet.vehicle_id.empty() ? "" : IdentityError(c.fleet.vehicle_id);
           }),

    // [log]
    FS_KEY("log.level", log.level, "err | warning | notice | info | debug (changes live on reload)",
           nullptr),
};

#undef FS_KEY

}  // namespace

std::span<const Key> Keys() {
  return kKeys;
}

bool IsSection(const std::string& path) {
  for (const Key& k : kKeys) {
    std::string p = k.path;
    if (p.size() > path.size() && p.compare(0, path.size(), path) == 0 && p[path.size()] == '.')
      return true;
  }
  return false;
}

}  // namespace framescope::config::internal
