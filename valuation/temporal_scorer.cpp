#include "framescope/valuation/temporal_scorer.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "framescope/valuation/ntk.h"

namespace framescope::valuation {
namespace {
// Pending frames: at most w + 1 that wait for their last window, plus room
// for degenerate frames between them. A longer run of degenerate frames ends
// the segment (the camera is delivering garbage; windows should not span it).
std::size_t PendingCapacity(std::size_t w) {
  return 4 * w + 8;
}
}  // namespace

Result<TemporalScorer> TemporalScorer::Create(const config::ValuationConfig& config,
                                              std::size_t dim, MmdReference reference,
                                              std::int64_t kappa_block_frames) {
  if (kappa_block_frames < 1)
    return InvalidArgument(
        "valuation: the kappa block must be >= 1 frame (selection.block_frames)");
  if (dim == 0) return InvalidArgument("valuation: feature width must be > 0");
  if (config.window < 3 || config.window % 2 == 0)
    return InvalidArgument("valuation.window = " + std::to_string(config.window) +
                           ": must be an odd integer >= 3");
  TemporalScorer s;
  s.config_ = config;
  s.dim_ = dim;
  s.w_ = static_cast<std::size_t>(config.window);
  s.s_ = static_cast<std::size_t>(config.stride > 0 ? config.stride : config.window / 2);
  if (s.s_ > s.w_) return InvalidArgument("valuation.stride: larger than valuation.window");
  s.lambda_pow_.resize(s.w_ + 1);
  for (std::size_t k = 0; k <= s.w_; ++k)
    s.lambda_pow_[k] = std::pow(config.lambda, static_cast<double>(k));
  s.features_.assign(s.w_ * dim, 0.0);
  s.gram_.assign(s.w_ * s.w_, 0.0);
  s.window_k_.assign(s.w_ * s.w_, 0.0);
  s.chol_scratch_.assign(2 * s.w_ * s.w_, 0.0);
  s.unit_.assign(dim, 0.0);
  s.kernel_.assign(dim, 0.0);
  s.mean_.assign(dim, 0.0);
  s.var_.assign(dim, 0.0);
  s.kappa_block_frames_ = kappa_block_frames;
  s.standardise_ = config.features == config::FeatureScaling::kStandardised;
  s.kappa_per_block_ = config.kappa_update == config::KappaUpdate::kBlock;
  s.block_kappa_ = config.eps;  // the first block: TNTK alone
  s.pending_.resize(PendingCapacity(s.w_));
  s.pending_kernel_.assign(s.pending_.size() * dim, 0.0);
  s.emitted_kernel_.assign((s.pending_.size() + 1) * dim, 0.0);
  if (reference.ready() && reference.mmd()->dim() != dim)
    return InvalidArgument("valuation.mmd.profile: reference features have width " +
                           std::to_string(reference.mmd()->dim()) + ", the backbone gives " +
                           std::to_string(dim));
  s.reference_ = std::move(reference);
  return s;
}

double TemporalScorer::KernelFeature() {
  if (!standardise_) {
    std::copy(unit_.begin(), unit_.end(), kernel_.begin());
    return 0;
  }
  // z = (u - mean) / sd with the statistics of the frames before this one; a
  // dimension whose variance is below 1e-3 of the average is damped instead
  // of amplified. The first frame has no statistics: z = u.
  double mean_var = 0;
  for (double v : var_) mean_var += v;
  mean_var /= static_cast<double>(dim_);
  const double floor = 1e-3 * mean_var + 1e-30;
  double sq = 0;
  for (std::size_t k = 0; k < dim_; ++k) {
    kernel_[k] = standardised_ == 0 ? unit_[k] : (unit_[k] - mean_[k]) / std::sqrt(var_[k] + floor);
    sq += kernel_[k] * kernel_[k];
  }
  const double norm = std::sqrt(sq);
  if (norm > 1e-12 && std::isfinite(norm)) {
    for (double& z : kernel_) z /= norm;
  } else {
    std::copy(unit_.begin(), unit_.end(), kernel_.begin());  // the frame is the mean
  }
  // EWMA mean and variance, alpha = 1 / n up to the span (the exact mean and
  // population variance of the frames so far), then fixed. With a shorter
  // centre_frames the mean follows faster than the variance, which is then
  // the spread about the recent mean (docs/valuation-notes.md, "A faster
  // centre"); with the same span this is the textbook update.
  const auto alpha_of = [this](std::int64_t span) {
    return 1.0 / static_cast<double>(
                     std::min<std::uint64_t>(standardised_ + 1, static_cast<std::uint64_t>(span)));
  };
  const double alpha_var = alpha_of(config_.standardise_frames);
  const double alpha_mean =
      alpha_of(config_.centre_frames > 0 ? config_.centre_frames : config_.standardise_frames);
  for (std::size_t k = 0; k < dim_; ++k) {
    const double delta = unit_[k] - mean_[k];
    mean_[k] += alpha_mean * delta;
    var_[k] = (1 - alpha_var) * (var_[k] + alpha_var * delta * delta);
  }
  const bool first = standardised_ == 0;
  ++standardised_;
  return first ? 0 : sq / static_cast<double>(dim_);
}

bool TemporalScorer::CopyStatistics(KernelStatistics& out) const {
  if (!standardise_) return false;
  out.frames = standardised_;
  out.mean.assign(mean_.begin(), mean_.end());  // same size: no allocation
  out.var.assign(var_.begin(), var_.end());
  return true;
}

Status TemporalScorer::RestoreStatistics(const KernelStatistics& saved) {
  const auto refuse = [](const std::string& why) {
    return InvalidArgument("valuation: cannot restore the kernel statistics: " + why);
  };
  if (!standardise_) return refuse("valuation.features = \"raw\" keeps none");
  if (counters_.pushed > 0)
    return refuse("this scorer has valued " + std::to_string(counters_.pushed) + " frames");
  if (saved.mean.size() != dim_ || saved.var.size() != dim_)
    return refuse("they have width " + std::to_string(saved.mean.size()) + "/" +
                  std::to_string(saved.var.size()) + ", the kernel feature " +
                  std::to_string(dim_));
  if (saved.frames == 0) return refuse("they cover no frames");
  for (std::size_t k = 0; k < dim_; ++k) {
    if (!std::isfinite(saved.mean[k]))
      return refuse("mean " + std::to_string(k) + " is not finite");
    if (!std::isfinite(saved.var[k]) || saved.var[k] < 0)
      return refuse("variance " + std::to_string(k) + " is " + std::to_string(saved.var[k]));
  }
  std::copy(saved.mean.begin(), saved.mean.end(), mean_.begin());
  std::copy(saved.var.begin(), saved.var.end(), var_.begin());
  standardised_ = saved.frames;
  return Status::Ok();
}

TemporalScorer::Pending* TemporalScorer::FindPending(std::int64_t pos) {
  for (std::size_t k = 0; k < pending_count_; ++k) {
    Pending& p = pending_[(pending_head_ + k) % pending_.size()];
    if (p.pos == pos) return &p;
  }
  return nullptr;
}

void TemporalScorer::AddPending(const Pending& p, const double* kernel) {
  const std::size_t slot = (pending_head_ + pending_count_) % pending_.size();
  pending_[slot] = p;
  if (kernel) std::copy(kernel, kernel + dim_, pending_kernel_.begin() + slot * dim_);
  ++pending_count_;
}

double TemporalScorer::WindowTrace(std::int64_t first, std::size_t n) {
  for (std::size_t a = 0; a < n; ++a) {
    std::size_t ra = static_cast<std::size_t>(first + static_cast<std::int64_t>(a)) % w_;
    for (std::size_t b = 0; b < n; ++b) {
      std::size_t rb = static_cast<std::size_t>(first + static_cast<std::int64_t>(b)) % w_;
      window_k_[a * n + b] = gram_[ra * w_ + rb] + config_.beta;
    }
  }
  // eps relative to the kernel's scale, its mean diagonal (1 + beta for unit
  // features), so that beta does not change how much the ridge decides.
  double diag = 0;
  for (std::size_t a = 0; a < n; ++a) diag += window_k_[a * n + a];
  const double eps = config_.eps * std::max(diag / static_cast<double>(n), 1e-12);
  return TraceOfInverse(window_k_.data(), n, n, eps, chol_scratch_.data());
}

void TemporalScorer::ApplyWindow(std::int64_t first, std::size_t n, std::int64_t centre,
                                 bool only_uncovered) {
  double t = WindowTrace(first, n);
  if (t < 0) {
    // Cannot happen for finite unit features and eps > 0; if it does, treat
    // the window as fully redundant (the largest T possible) and count it.
    ++counters_.cholesky_failures;
    t = static_cast<double>(n) / (config_.eps * (1 + config_.beta));
  }
  ++counters_.windows_closed;
  for (std::size_t a = 0; a < n; ++a) {
    std::int64_t i = first + static_cast<std::int64_t>(a);
    Pending* p = FindPending(i);
    if (!p || (only_uncovered && p->windows > 0)) continue;
    double wp = lambda_pow_[static_cast<std::size_t>(std::llabs(i - centre))];
    p->num += t * wp;
    p->den += wp;
    ++p->windows;
  }
}

FrameScore TemporalScorer::Finalise(const Pending& p, std::uint64_t final_at) {
  FrameScore f;
  f.seq = p.seq;
  f.segment = p.segment;
  f.stream_time = p.stream_time;
  f.final_at = final_at;
  if (p.pos < 0) {
    f.degenerate = true;
    return f;
  }
  const double m = p.dynamics;
  const double ws = m > config_.theta ? 1 + m / config_.theta : 1.0;
  f.dynamics = m;
  f.w_s = ws;
  f.windows = p.windows;
  if (config_.dynamics == config::Dynamics::kPaper) {
    // Eq. 9 as printed: sum_j T_j w_p w_s / sum_j w_p w_s. w_s cancels.
    f.tntk = (p.num * ws) / (p.den * ws);
  } else {
    // "value": the weight acts on the frame; dynamic frames cost less.
    f.tntk = (p.num / p.den) / ws;
  }
  f.mmd = p.mmd;
  f.mmd_ready = p.mmd_ready;
  f.settled = p.settled;
  f.misfit = p.misfit;
  if (config_.kappa) {
    f.kappa = *config_.kappa;
    f.mmd_in_value = p.mmd_ready;
  } else if (kappa_per_block_) {
    f.kappa = block_kappa_;
    f.mmd_in_value = block_mmd_ && p.mmd_ready;
  } else {
    // kappa = mean(MMD) / mean(TNTK), as DAVINZ scales, with running means.
    const double a = config_.kappa_ewma_alpha;
    ewma_tntk_ = have_ewma_tntk_ ? (1 - a) * ewma_tntk_ + a * f.tntk : f.tntk;
    have_ewma_tntk_ = true;
    if (p.mmd_ready) {
      ewma_mmd_ = have_ewma_mmd_ ? (1 - a) * ewma_mmd_ + a * f.mmd : f.mmd;
      have_ewma_mmd_ = true;
    }
    // Before any FL-MMD exists the TNTK term alone ranks frames; scale it to
    // about 1 so the value does not jump by orders of magnitude later.
    f.kappa = have_ewma_mmd_ && ewma_mmd_ > 0 ? ewma_mmd_ / ewma_tntk_ : 1.0 / ewma_tntk_;
    f.mmd_in_value = p.mmd_ready;
  }
  f.value = -(f.kappa * f.tntk + (f.mmd_in_value ? config_.mu * f.mmd : 0.0));
  return f;
}

void TemporalScorer::CountFinal(const FrameScore& f) {
  // An unsettled TNTK is on another scale; the next block's kappa is the
  // settled frames' (a block with none keeps kappa as it was).
  if (!f.degenerate && f.settled) {
    block_.tntk += f.tntk;
    ++block_.frames;
    if (f.mmd_ready) {
      block_.mmd += f.mmd;
      ++block_.mmd_frames;
    }
  }
  if (++finals_in_block_ >= kappa_block_frames_) RestartBlock();
}

void TemporalScorer::RestartBlock() {
  // The block that ends sets the next one's kappa: its mean FL-MMD over its
  // mean TNTK (DAVINZ's scaling), or, without FL-MMD, 1 / mean TNTK. A block
  // without a scored frame leaves kappa as it was.
  if (block_.frames > 0 && block_.tntk > 0) {
    const double mean_t = block_.tntk / static_cast<double>(block_.frames);
    const double mean_d =
        block_.mmd_frames ? block_.mmd / static_cast<double>(block_.mmd_frames) : 0.0;
    block_mmd_ = mean_d > 0;
    block_kappa_ = block_mmd_ ? mean_d / mean_t : 1.0 / mean_t;
  }
  block_ = {};
  finals_in_block_ = 0;
}

void TemporalScorer::EmitFinal(std::int64_t up_to_pos, std::uint64_t final_at, bool all,
                               std::vector<FrameScore>& out) {
  while (pending_count_ > 0) {
    const Pending& front = pending_[pending_head_];
    if (!all && front.pos >= 0) {
      // Final once the last window containing it has closed (at position
      // floor(i/s)*s + w - 1) and its successor has given M_i.
      std::int64_t i = front.pos;
      std::int64_t s = static_cast<std::int64_t>(s_), w = static_cast<std::int64_t>(w_);
      if (!front.has_dynamics || up_to_pos < (i / s) * s + w - 1) break;
    }
    out.push_back(Finalise(front, final_at));
    // emitted_ < max_final_per_call(): one call frees at most the whole
    // queue and then finalises at most the frame it added. Checked all the
    // same: a score without a feature is safe, a write past the rows is not.
    if (!out.back().degenerate && emitted_ < pending_.size() + 1) {
      double* row = emitted_kernel_.data() + emitted_++ * dim_;
      const double* from = pending_kernel_.data() + pending_head_ * dim_;
      std::copy(from, from + dim_, row);
      out.back().kernel_feature = std::span<const double>(row, dim_);
    }
    CountFinal(out.back());
    pending_head_ = (pending_head_ + 1) % pending_.size();
    --pending_count_;
  }
}

Status TemporalScorer::Push(std::uint64_t seq, std::uint64_t segment,
                            std::chrono::nanoseconds stream_time, std::span<const double> feature,
                            std::vector<FrameScore>& out) {
  if (feature.size() != dim_)
    return InvalidArgument("feature of width " + std::to_string(feature.size()) + ", expected " +
                           std::to_string(dim_));
  emitted_ = 0;  // the kernel features of the last call's scores are out of use
  if (in_segment_ && segment != segment_) EndSegmentNow(out);
  if (pending_count_ == pending_.size()) {
    ++counters_.forced_segment_ends;
    EndSegmentNow(out);
  }
  if (!in_segment_) {
    in_segment_ = true;
    segment_ = segment;
    ++counters_.segments;
  }
  last_seq_ = seq;
  ++counters_.pushed;

  double sq = 0;
  for (double v : feature) sq += v * v;
  const double norm = std::sqrt(sq);
  if (!std::isfinite(norm) || norm < 1e-12) {
    ++counters_.degenerate;
    Pending p;
    p.seq = seq;
    p.segment = segment;
    p.stream_time = stream_time;
    AddPending(p, nullptr);
    EmitFinal(pos_ - 1, seq, false, out);
    return Status::Ok();
  }
  for (std::size_t k = 0; k < dim_; ++k) unit_[k] = feature[k] / norm;
  // The frames of this one's windows are at most w - 1 pushes before it, so
  // w - 1 more frames of statistics than settle_frames cover them all.
  const bool covered = !standardise_ || config_.settle_frames == 0 ||
                       standardised_ >= static_cast<std::uint64_t>(config_.settle_frames) + w_ - 1;
  const double misfit = KernelFeature();
  // A frame the statistics do not describe is on another scale too: every
  // dimension off by the same shift points its windows' kernel features one
  // way, and its TNTK is high (docs/valuation-notes.md, "Misfit").
  const bool settled = covered && (config_.settle_misfit == 0 || !(misfit > config_.settle_misfit));

  // The new Gram row: w - 1 dot products, O(w d). Features are never
  // recomputed per window.
  const std::size_t row = static_cast<std::size_t>(pos_) % w_;
  std::copy(kernel_.begin(), kernel_.end(),
            features_.begin() + static_cast<std::ptrdiff_t>(row * dim_));
  const std::int64_t oldest = std::max<std::int64_t>(0, pos_ - static_cast<std::int64_t>(w_) + 1);
  for (std::int64_t q = oldest; q <= pos_; ++q) {
    const std::size_t rq = static_cast<std::size_t>(q) % w_;
    const double* fq = features_.data() + rq * dim_;
    double dot = 0;
    for (std::size_t k = 0; k < dim_; ++k) dot += fq[k] * kernel_[k];
    gram_[row * w_ + rq] = dot;
    gram_[rq * w_ + row] = dot;
  }
  if (pos_ >= 1) {
    const double m = 1 - gram_[row * w_ + static_cast<std::size_t>(pos_ - 1) % w_];
    if (Pending* prev = FindPending(pos_ - 1)) {
      prev->dynamics = m;
      prev->has_dynamics = true;
    }
    last_dynamics_ = m;
  }

  // A rolling reference lives in the kernel's space; a profile and a "first"
  // reservoir in the unit features' (their rows are saved and reloaded).
  const std::vector<double>& mmd_feature = reference_.rolling() ? kernel_ : unit_;
  FS_RETURN_IF_ERROR(reference_.Offer(mmd_feature));
  Pending p;
  p.seq = seq;
  p.segment = segment;
  p.stream_time = stream_time;
  p.pos = pos_;
  p.settled = settled;
  p.misfit = misfit;
  if (reference_.ready()) {
    p.mmd = reference_.Distance(mmd_feature);
    p.mmd_ready = true;
  }
  AddPending(p, kernel_.data());

  const std::int64_t w = static_cast<std::int64_t>(w_), s = static_cast<std::int64_t>(s_);
  if (pos_ >= w - 1 && (pos_ - w + 1) % s == 0) {
    const std::int64_t first = pos_ - w + 1;
    ApplyWindow(first, w_, first + w / 2, false);
    ++windows_in_segment_;
  }
  EmitFinal(pos_, seq, false, out);
  ++pos_;
  return Status::Ok();
}

void TemporalScorer::EndSegment(std::vector<FrameScore>& out) {
  emitted_ = 0;
  EndSegmentNow(out);
}

void TemporalScorer::EndSegmentNow(std::vector<FrameScore>& out) {
  if (!in_segment_) return;
  const std::int64_t len = pos_;
  if (len >= 1) {
    // The last frame has no successor: M_last = M_{last-1}, or 0 alone.
    if (Pending* last = FindPending(len - 1); last && !last->has_dynamics) {
      last->dynamics = len >= 2 ? last_dynamics_ : 0.0;
      last->has_dynamics = true;
    }
    const std::size_t n = std::min<std::size_t>(w_, static_cast<std::size_t>(len));
    const std::int64_t first = len - static_cast<std::int64_t>(n);
    if (windows_in_segment_ == 0) {
      ApplyWindow(first, n, first + static_cast<std::int64_t>(n - 1) / 2, false);
    } else {
      bool uncovered = false;
      for (std::size_t k = 0; k < pending_count_; ++k) {
        const Pending& p = pending_[(pending_head_ + k) % pending_.size()];
        uncovered |= p.pos >= 0 && p.windows == 0;
      }
      if (uncovered) ApplyWindow(first, n, first + static_cast<std::int64_t>(n) / 2, true);
    }
  }
  EmitFinal(pos_, last_seq_, true, out);
  in_segment_ = false;
  pos_ = 0;
  windows_in_segment_ = 0;
  last_dynamics_ = 0;
}

}  // namespace framescope::valuation
