// Constants and small dense kernels shared by the compiled step's sources (step.cpp, rows.cpp,
// decoupled.cpp, correction.cpp, path.cpp).
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

namespace rt::detail {

constexpr double INF = std::numeric_limits<double>::infinity();
constexpr double BOUND_TOLERANCE = 1e-10;  // bound excess accepted (then clipped) in the closed-form corrective step [rad]
constexpr int BOUND_ROUNDS = 3;            // rounds of holding joints at their bounds in the closed-form correction
constexpr double WATCH_FRACTION = 0.25;    // velocity rows kept while a joint moves above this fraction of its limit
constexpr double TRUST_WIDENING = 4.0;     // trust region widening of a level 1 out of reach
constexpr double SPLIT_TOLERANCE = 1e-4;   // a bent step is split beyond this level-1 miss inside it [m or rad]
constexpr int MAX_SPLIT = 8;               // most sub-steps of one path step (tracking.MAX_SPLIT)

/// Solve the (n, n) row-major system A x = b in place (Gaussian elimination, partial pivoting);
/// false when A is singular.
inline bool solve_linear(double* A, int n, double* b) {
    for (int c = 0; c < n; ++c) {
        int pivot = c;
        for (int r = c + 1; r < n; ++r)
            if (std::abs(A[r * n + c]) > std::abs(A[pivot * n + c])) pivot = r;
        if (!(std::abs(A[pivot * n + c]) > 0.0)) return false;
        if (pivot != c) {
            for (int k = 0; k < n; ++k) std::swap(A[c * n + k], A[pivot * n + k]);
            std::swap(b[c], b[pivot]);
        }
        for (int r = c + 1; r < n; ++r) {
            const double factor = A[r * n + c] / A[c * n + c];
            if (factor == 0.0) continue;
            for (int k = c; k < n; ++k) A[r * n + k] -= factor * A[c * n + k];
            b[r] -= factor * b[c];
        }
    }
    for (int r = n - 1; r >= 0; --r) {
        double v = b[r];
        for (int k = r + 1; k < n; ++k) v -= A[r * n + k] * b[k];
        b[r] = v / A[r * n + r];
    }
    return true;
}

/// n of eq. 10 for a step duration T [s] and control period Ts [s] (timing.discretize_step).
inline int discretize_step(double T, double Ts, int minimum) {
    const int n = static_cast<int>(std::ceil(T / Ts - 0.5 - 1e-9));
    return std::max(minimum, n);
}

/// In-place lower Cholesky of the (n, n) row-major SPD matrix A (upper triangle ignored).
inline bool cholesky(double* A, int n) {
    for (int j = 0; j < n; ++j) {
        double d = A[j * n + j];
        for (int k = 0; k < j; ++k) d -= A[j * n + k] * A[j * n + k];
        if (!(d > 0.0)) return false;
        d = std::sqrt(d);
        A[j * n + j] = d;
        for (int i = j + 1; i < n; ++i) {
            double v = A[i * n + j];
            for (int k = 0; k < j; ++k) v -= A[i * n + k] * A[j * n + k];
            A[i * n + j] = v / d;
        }
    }
    return true;
}

/// Solve L Lᵀ x = b in place (b: (n, k) row-major, k right-hand sides), all columns at once.
inline void cholesky_solve(const double* L, int n, double* b, int k) {
    for (int i = 0; i < n; ++i) {
        double* bi = b + static_cast<size_t>(i) * k;
        for (int j = 0; j < i; ++j) {
            const double l = L[i * n + j];
            const double* bj = b + static_cast<size_t>(j) * k;
            for (int c = 0; c < k; ++c) bi[c] -= l * bj[c];
        }
        const double d = L[i * n + i];
        for (int c = 0; c < k; ++c) bi[c] /= d;
    }
    for (int i = n - 1; i >= 0; --i) {
        double* bi = b + static_cast<size_t>(i) * k;
        for (int j = i + 1; j < n; ++j) {
            const double l = L[j * n + i];
            const double* bj = b + static_cast<size_t>(j) * k;
            for (int c = 0; c < k; ++c) bi[c] -= l * bj[c];
        }
        const double d = L[i * n + i];
        for (int c = 0; c < k; ++c) bi[c] /= d;
    }
}

/// A damper point's world offset R p from its frame's origin (constraints.py's ``arms``).
inline void corner_arm(const double R[9], const double p[3], double arm[3]) {
    for (int r = 0; r < 3; ++r) arm[r] = R[3 * r] * p[0] + R[3 * r + 1] * p[1] + R[3 * r + 2] * p[2];
}

}  // namespace rt::detail
