// Frame-level domain discrepancy, FL-MMD (paper Eq. 10, docs/valuation.md):
//   d_i = sqrt(max(0, k(u,u) - 2/n sum_k k(u, r_k) + 1/n^2 sum_kl k(r_k, r_l)))
// against a reference set R of unit features of the target domain.
//
// Kernels: "rbf" exact, sigma by the median heuristic on R (the median of the
// pairwise distances, times mmd.bandwidth_scale), O(n d) per frame; "rff" D
// random Fourier features of the same RBF with R's mean embedding
// precomputed, O(D d); "linear" ||u - mean(R)||, O(d).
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

// Unit reference rows, row-major n x d, as a rolling ring holds them.
using RowsView =
    Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>;

class Mmd {
 public:
  virtual ~Mmd() = default;
  // REQUIRES: u is a unit vector of width dim().
  virtual double Distance(std::span<const double> u) = 0;
  // Fits the kernel to new reference rows in place (bandwidth, reference
  // term, mean embedding): allocates nothing. REQUIRES: unit rows, the same
  // n and d as the reference it was made with.
  virtual void Refit(RowsView rows) = 0;
  virtual double sigma() const = 0;  // the RBF bandwidth (0 for "linear")
  virtual std::size_t dim() const = 0;
};

Result<std::unique_ptr<Mmd>> MakeMmd(const config::MmdConfig& config,
                                     const ReferenceSet& reference);

// The reference as the scorer sees it (docs/valuation-notes.md, "The FL-MMD
// reference"):
//  - a profile, frozen;
//  - "first": the first `reservoir` frames of the stream, frozen once full
//    (release 1; its rows are saved so a restart keeps it);
//  - "rolling": the last `reservoir` frames offered, in a ring; the kernel
//    (and the median-heuristic bandwidth) is rebuilt from the ring once it is
//    full and then every `refresh_frames` frames, so the reference follows
//    where the vehicle drives now and does not saturate after a shift.
// Not ready until the first build: the value has no FL-MMD term before.
// Memory: the n * d ring plus the kernel's own copy; a rebuild costs
// O(n^2 d) (rbf, the median) or O(n D d) (rff) and reallocates that copy.
class MmdReference {
 public:
  static Result<MmdReference> FromProfile(const config::MmdConfig& config, const ReferenceSet& ref);
  static MmdReference Reservoir(const config::MmdConfig& config, std::size_t dim);
  static MmdReference Rolling(const config::MmdConfig& config, std::size_t dim);

  // Adds u (a unit vector of width dim) to a reservoir or ring; no-op for a
  // frozen reference. Returns an error only if building the kernel failed.
  Status Offer(std::span<const double> u);
  bool ready() const { return mmd_ != nullptr; }
  bool rolling() const { return kind_ == Kind::kRolling; }
  // REQUIRES: ready().
  double Distance(std::span<const double> u) { return mmd_->Distance(u); }
  const Mmd* mmd() const { return mmd_.get(); }
  // Rows to save for a restart: the collected "first" reservoir (n * d);
  // empty for a profile and for a rolling ring (it refills after a restart).
  const std::vector<double>& reservoir_rows() const {
    return kind_ == Kind::kFirst ? rows_ : empty_;
  }
  std::uint64_t builds() const { return builds_; }

 private:
  enum class Kind { kProfile, kFirst, kRolling };
  Status Build();

  config::MmdConfig config_;
  Kind kind_ = Kind::kProfile;
  std::size_t dim_ = 0;
  std::vector<double> rows_;  // reserved to n * d up front; a ring when rolling
  std::size_t filled_ = 0;    // rows written (at most n)
  std::size_t next_ = 0;      // the ring's next row
  std::size_t since_build_ = 0;
  std::uint64_t builds_ = 0;
  std::unique_ptr<Mmd> mmd_;
  std::vector<double> empty_;
};

}  // namespace framescope::valuation
