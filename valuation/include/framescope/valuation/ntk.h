// The window kernel of docs/valuation.md: T = trace((K + eps I)^-1) by Cholesky.
#pragma once

#include <cstddef>

namespace framescope::valuation {

// `k` is an n x n symmetric positive semi-definite matrix, row-major, with
// row stride `stride`; it is read, not changed. `scratch` holds 2 * n * n
// doubles. Returns trace((K + eps I)^-1), or a negative number when the
// matrix is not positive definite even with the ridge (it cannot be, for a
// Gram matrix and eps > 0, unless an input was not finite).
// Cost: O(n^3); allocates nothing.
double TraceOfInverse(const double* k, std::size_t n, std::size_t stride, double eps,
                      double* scratch);

}  // namespace framescope::valuation
