#include "framescope/valuation/ntk.h"

#include <cmath>

namespace framescope::valuation {

double TraceOfInverse(const double* k, std::size_t n, std::size_t stride, double eps,
                      double* scratch) {
  double* l = scratch;            // lower Cholesky factor, n x n
  double* inv = scratch + n * n;  // L^-1, lower triangular
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = 0; j <= i; ++j) {
      double sum = k[i * stride + j] + (i == j ? eps : 0.0);
      for (std::size_t p = 0; p < j; ++p) sum -= l[i * n + p] * l[j * n + p];
      if (i == j) {
        if (!(sum > 0) || !std::isfinite(sum)) return -1;
        l[i * n + i] = std::sqrt(sum);
      } else {
        l[i * n + j] = sum / l[j * n + j];
      }
    }
  }
  // (K + eps I)^-1 = L^-T L^-1, so its trace is the squared Frobenius norm of
  // L^-1: no explicit inverse of K is ever formed.
  double trace = 0;
  for (std::size_t c = 0; c < n; ++c) {
    for (std::size_t i = c; i < n; ++i) {
      double sum = i == c ? 1.0 : 0.0;
      for (std::size_t p = c; p < i; ++p) sum -= l[i * n + p] * inv[p * n + c];
      inv[i * n + c] = sum / l[i * n + i];
      trace += inv[i * n + c] * inv[i * n + c];
    }
  }
  return trace;
}

}  // namespace framescope::valuation
