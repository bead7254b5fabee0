#include "framescope/valuation/mmd.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

namespace framescope::valuation {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

Eigen::Map<const VectorXd> AsVector(std::span<const double> u) {
  return {u.data(), static_cast<Eigen::Index>(u.size())};
}

// Median of the pairwise distances between unit rows (the median
// heuristic); `dist` is left holding every distance, in some order
// (reserved to n (n - 1) / 2 by the caller: no allocation). O(n^2 d) by dot products, no matrix
// product (whose blocking buffers Eigen may allocate).
template <class Rows>
double MedianPairwiseDistance(const Rows& r, std::vector<double>& dist) {
  const Eigen::Index n = r.rows();
  dist.clear();
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = i + 1; j < n; ++j)
      dist.push_back(std::sqrt(std::max(0.0, 2.0 - 2.0 * r.row(i).dot(r.row(j)))));
  if (dist.empty()) return 1.0;
  auto mid = dist.begin() + static_cast<std::ptrdiff_t>(dist.size() / 2);
  std::nth_element(dist.begin(), mid, dist.end());
  double median = *mid;
  if (median > 1e-9) return median;
  // Most references identical: fall back to the mean of the non-zero
  // distances, or 1 for a set of one repeated frame.
  double sum = 0;
  std::size_t count = 0;
  for (double d : dist) {
    if (d > 1e-9) {
      sum += d;
      ++count;
    }
  }
  return count ? sum / static_cast<double>(count) : 1.0;
}

std::size_t Pairs(Eigen::Index n) {
  return static_cast<std::size_t>(n * (n - 1) / 2);
}

class RbfMmd final : public Mmd {
 public:
  RbfMmd(const ReferenceSet& ref, double bandwidth_scale)
      : r_(ref.rows()), dots_(ref.size()), bandwidth_scale_(bandwidth_scale) {
    dist_.reserve(Pairs(r_.rows()));
    Fit();
  }
  void Refit(RowsView rows) override {
    r_ = rows;  // the same size: no allocation
    Fit();
  }
  double Distance(std::span<const double> u) override {
    auto v = AsVector(u);
    dots_.noalias() = r_ * v;
    const double uu = v.squaredNorm();
    double cross = 0;
    for (Eigen::Index k = 0; k < r_.rows(); ++k)
      cross += std::exp(-gamma_ * std::max(0.0, uu + 1.0 - 2 * dots_(k)));  // ||r_k|| = 1
    cross /= static_cast<double>(r_.rows());
    return std::sqrt(std::max(0.0, 1.0 - 2 * cross + ref_term_));  // k(u, u) = 1
  }
  double sigma() const override { return sigma_; }
  std::size_t dim() const override { return static_cast<std::size_t>(r_.cols()); }

 private:
  void Fit() {
    sigma_ = bandwidth_scale_ * MedianPairwiseDistance(r_, dist_);
    gamma_ = 1.0 / (2 * sigma_ * sigma_);
    // dist_ still holds every pairwise distance (nth_element only reorders).
    const auto n = static_cast<double>(r_.rows());
    double sum = n;  // the diagonal: k(r, r) = 1
    for (double d : dist_) sum += 2 * std::exp(-gamma_ * d * d);
    ref_term_ = sum / (n * n);
  }

  // Row-major: the refit's n^2 / 2 row dot products read contiguous memory
  // (column-major rows are strided: a refit was 10x slower).
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> r_;
  VectorXd dots_;             // scratch, n
  std::vector<double> dist_;  // scratch, n (n - 1) / 2
  double bandwidth_scale_;    // mmd.bandwidth_scale: sigma over the median distance
  double sigma_ = 1, gamma_ = 0.5, ref_term_ = 0;
};

class RffMmd final : public Mmd {
 public:
  RffMmd(const ReferenceSet& ref, std::size_t features, std::uint64_t seed, double bandwidth_scale)
      : bandwidth_scale_(bandwidth_scale),
        w_(static_cast<Eigen::Index>(features), static_cast<Eigen::Index>(ref.dim())),
        b_(static_cast<Eigen::Index>(features)),
        z_(static_cast<Eigen::Index>(features)),
        mean_embedding_(static_cast<Eigen::Index>(features)) {
    // Bochner: the RBF with bandwidth sigma is E[cos(w.(a-b))], w ~ N(0, I / sigma^2);
    // w_ holds N(0, I) draws and Embed divides by sigma, so a refit keeps them.
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> normal(0.0, 1.0);
    std::uniform_real_distribution<double> phase(0.0, 2 * std::numbers::pi);
    for (Eigen::Index i = 0; i < w_.rows(); ++i) {
      for (Eigen::Index j = 0; j < w_.cols(); ++j) w_(i, j) = normal(rng);
      b_(i) = phase(rng);
    }
    scale_ = std::sqrt(2.0 / static_cast<double>(features));
    dist_.reserve(Pairs(ref.rows().rows()));
    Fit(ref.rows());
  }
  void Refit(RowsView rows) override { Fit(rows); }
  double Distance(std::span<const double> u) override {
    Embed(AsVector(u));
    return std::sqrt(std::max(0.0, (z_ - mean_embedding_).squaredNorm()));
  }
  double sigma() const override { return sigma_; }
  std::size_t dim() const override { return static_cast<std::size_t>(w_.cols()); }

 private:
  template <class Rows>
  void Fit(const Rows& rows) {
    sigma_ = bandwidth_scale_ * MedianPairwiseDistance(rows, dist_);
    mean_embedding_.setZero();
    for (Eigen::Index k = 0; k < rows.rows(); ++k) {
      Embed(rows.row(k).transpose());
      mean_embedding_ += z_;
    }
    mean_embedding_ /= static_cast<double>(rows.rows());
  }
  template <class V>
  void Embed(const V& u) {
    z_.noalias() = w_ * u;
    for (Eigen::Index i = 0; i < z_.size(); ++i) z_(i) = scale_ * std::cos(z_(i) / sigma_ + b_(i));
  }
  double bandwidth_scale_;  // as RbfMmd's
  MatrixXd w_;
  VectorXd b_, z_, mean_embedding_;
  std::vector<double> dist_;  // scratch, n (n - 1) / 2
  double sigma_ = 1, scale_ = 1;
};

class LinearMmd final : public Mmd {
 public:
  explicit LinearMmd(const ReferenceSet& ref) : mean_(ref.rows().colwise().mean().transpose()) {}
  void Refit(RowsView rows) override {
    mean_.setZero();
    for (Eigen::Index k = 0; k < rows.rows(); ++k) mean_ += rows.row(k).transpose();
    mean_ /= static_cast<double>(rows.rows());
  }
  double Distance(std::span<const double> u) override { return (AsVector(u) - mean_).norm(); }
  double sigma() const override { return 0; }
  std::size_t dim() const override { return static_cast<std::size_t>(mean_.size()); }

 private:
  VectorXd mean_;
};

}  // namespace

Result<ReferenceSet> ReferenceSet::FromRows(const std::vector<double>& rows, std::size_t dim) {
  if (dim == 0 || rows.size() % dim != 0)
    return InvalidArgument("reference set: " + std::to_string(rows.size()) +
                           " values do not form rows of width " + std::to_string(dim));
  const std::size_t n = rows.size() / dim;
  if (n < 2)
    return InvalidArgument("reference set: needs at least 2 rows, has " + std::to_string(n));
  ReferenceSet set;
  set.rows_.resize(static_cast<Eigen::Index>(n), static_cast<Eigen::Index>(dim));
  for (std::size_t i = 0; i < n; ++i) {
    Eigen::Map<const VectorXd> row(rows.data() + i * dim, static_cast<Eigen::Index>(dim));
    double norm = row.norm();
    if (!std::isfinite(norm) || norm < 1e-12)
      return InvalidArgument("reference set: row " + std::to_string(i + 1) +
                             " is zero or not finite (a degenerate feature)");
    set.rows_.row(static_cast<Eigen::Index>(i)) = row.transpose() / norm;
  }
  return set;
}

Result<std::unique_ptr<Mmd>> MakeMmd(const config::MmdConfig& config,
                                     const ReferenceSet& reference) {
  switch (config.kernel) {
    case config::MmdKernel::kRbf:
      return std::unique_ptr<Mmd>(new RbfMmd(reference, config.bandwidth_scale));
    case config::MmdKernel::kRff:
      return std::unique_ptr<Mmd>(
          new RffMmd(reference, static_cast<std::size_t>(config.rff_features),
                     static_cast<std::uint64_t>(config.seed), config.bandwidth_scale));
    case config::MmdKernel::kLinear:
      return std::unique_ptr<Mmd>(new LinearMmd(reference));
  }
  return InvalidArgument("valuation.mmd.kernel: not one of " +
                         config::ChoiceList<config::MmdKernel>());
}

Result<MmdReference> MmdReference::FromProfile(const config::MmdConfig& config,
                                               const ReferenceSet& ref) {
  MmdReference r;
  r.config_ = config;
  r.kind_ = Kind::kProfile;
  r.dim_ = ref.dim();
  r.builds_ = 1;
  FS_ASSIGN_OR_RETURN(auto mmd, MakeMmd(config, ref));
  r.mmd_ = std::move(mmd);
  return r;
}

MmdReference MmdReference::Reservoir(const config::MmdConfig& config, std::size_t dim) {
  MmdReference r;
  r.config_ = config;
  r.kind_ = Kind::kFirst;
  r.dim_ = dim;
  r.rows_.reserve(static_cast<std::size_t>(config.reservoir) * dim);
  return r;
}

MmdReference MmdReference::Rolling(const config::MmdConfig& config, std::size_t dim) {
  MmdReference r;
  r.config_ = config;
  r.kind_ = Kind::kRolling;
  r.dim_ = dim;
  r.rows_.assign(static_cast<std::size_t>(config.reservoir) * dim, 0.0);
  return r;
}

Status MmdReference::Build() {
  ++builds_;
  since_build_ = 0;
  if (mmd_) {
    // A rolling ring's later builds: in place.
    mmd_->Refit(RowsView(rows_.data(), static_cast<Eigen::Index>(filled_),
                         static_cast<Eigen::Index>(dim_)));
    return Status::Ok();
  }
  FS_ASSIGN_OR_RETURN(auto set, ReferenceSet::FromRows(rows_, dim_));
  FS_ASSIGN_OR_RETURN(auto mmd, MakeMmd(config_, set));
  mmd_ = std::move(mmd);
  return Status::Ok();
}

Status MmdReference::Offer(std::span<const double> u) {
  const std::size_t n = static_cast<std::size_t>(config_.reservoir);
  switch (kind_) {
    case Kind::kProfile:
      return Status::Ok();
    case Kind::kFirst:
      if (mmd_) return Status::Ok();
      rows_.insert(rows_.end(), u.begin(), u.end());  // within the reserved capacity
      return rows_.size() < n * dim_ ? Status::Ok() : Build();
    case Kind::kRolling:
      std::copy(u.begin(), u.end(), rows_.begin() + static_cast<std::ptrdiff_t>(next_ * dim_));
      next_ = (next_ + 1) % n;
      filled_ = std::min(filled_ + 1, n);
      ++since_build_;
      if (filled_ < n) return Status::Ok();
      // The first build when the ring is full, then every refresh_frames.
      if (mmd_ && since_build_ < static_cast<std::size_t>(config_.refresh_frames))
        return Status::Ok();
      return Build();
  }
  return Status::Ok();
}

}  // namespace framescope::valuation
