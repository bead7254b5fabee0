// Frame-level domain discrepancy, FL-MMD (paper Eq. 10, VALUATION.md):
//   d_i = sqrt(max(0, k(u,u) - 2/n sum_k k(u, r_k) + 1/n^2 sum_kl k(r_k, r_l)))
// against a reference set R of unit features of the target domain.
//
// Kernels: "rbf" exact, sigma by the median heuristic on R (the median of the
// pairwise distances), O(n d) per frame; "rff" D random Fourier features of
// the same RBF with R's mean embedding precomputed, O(D d); "linear"
// ||u - mean(R)||, O(d).
//
// Memory is fixed at construction: n * d (rbf) or D * d (rff) doubles.
// Thread-safety: Distance uses internal scratch; one thread per object.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "framescope/base/status.h"
#include "framescope/config/config.h"

namespace framescope::valuation {

// n unit-normalised feature rows of width d.
class ReferenceSet {
 public:
  // Normalises each row; a zero or non-finite row is an error naming its index.
  static Result<ReferenceSet> FromRows(const std::vector<double>& rows, std::size_t dim);
  std::size_t size() const { return static_cast<std::size_t>(rows_.rows()); }
  std::size_t dim() const { return static_cast<std::size_t>(rows_.cols()); }
  const Eigen::MatrixXd& rows() const { return rows_; }

 private:
  Eigen::MatrixXd rows_;  // n x d
};

class Mmd {
 public:
  virtual ~Mmd() = default;
  // REQUIRES: u is a unit vector of width dim().
  virtual double Distance(std::span<const double> u) = 0;
  virtual double sigma() const = 0;  // the RBF bandwidth (0 for "linear")
  virtual std::size_t dim() const = 0;
};

Result<std::unique_ptr<Mmd>> MakeMmd(const config::MmdConfig& config,
                                     const ReferenceSet& reference);

// The reference as the scorer sees it: frozen from a profile, or filled from
// the first `reservoir` frames of the stream and frozen once full (the
// kernel is built once, then).
class MmdReference {
 public:
  static Result<MmdReference> FromProfile(const config::MmdConfig& config, const ReferenceSet& ref);
  static MmdReference Reservoir(const config::MmdConfig& config, std::size_t dim);

  // Adds u to a reservoir that is not yet full; no-op when frozen.
  // Returns an error only if building the kernel failed.
  Status Offer(std::span<const double> u);
  bool ready() const { return mmd_ != nullptr; }
  // REQUIRES: ready().
  double Distance(std::span<const double> u) { return mmd_->Distance(u); }
  const Mmd* mmd() const { return mmd_.get(); }
  // The collected reservoir rows (n * d), for saving it; empty for a profile.
  const std::vector<double>& reservoir_rows() const { return rows_; }

 private:
  config::MmdConfig config_;
  std::size_t dim_ = 0;
  std::vector<double> rows_;  // reserved to n * d up front
  std::unique_ptr<Mmd> mmd_;
};

}  // namespace framescope::valuation
