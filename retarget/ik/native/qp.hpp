// The dense QP call shared by the compiled IK step (step.cpp) and the stance solve (stance.cpp):
// retarget/ik/qp.py's _solve_daqp over the vendored DAQP (daqp/), with the same settings.
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

extern "C" {
#include "api.h"
}

namespace rt {

constexpr double QP_BIG = 1e30;  // qp._BIG: daqp's "infinity" for bounds

/// qp._solve_daqp: min ½xᵀHx + fᵀx, row_lower ≤ C x ≤ row_upper, x_lower ≤ x ≤ x_upper
/// (H (n, n), C (m, n) row-major; C and the row bounds are not read when m = 0). False when DAQP
/// finds no solution or x is not finite (qp.solve's `found`).
inline bool daqp_solve(const double* H, const double* f, const double* C, int n, int m,
                       const double* row_lower, const double* row_upper, const double* x_lower,
                       const double* x_upper, double* x) {
    // workspace kept between calls (no allocation per QP)
    static thread_local std::vector<double> upper, lower, lam;
    static thread_local std::vector<int> sense;
    upper.assign(n + m, 0.0);
    lower.assign(n + m, 0.0);
    lam.assign(n + m, 0.0);
    sense.assign(n + m, 0);
    for (int i = 0; i < n; ++i) {
        upper[i] = std::min(x_upper[i], QP_BIG);
        lower[i] = std::max(x_lower[i], -QP_BIG);
    }
    for (int i = 0; i < m; ++i) {
        upper[n + i] = std::min(row_upper[i], QP_BIG);
        lower[n + i] = std::max(row_lower[i], -QP_BIG);
        if (row_lower[i] == row_upper[i]) sense[n + i] = 5;
    }
    DAQPProblem qp = {n,
                      n + m,
                      n,
                      const_cast<double*>(H),
                      const_cast<double*>(f),
                      m ? const_cast<double*>(C) : nullptr,
                      upper.data(),
                      lower.data(),
                      sense.data(),
                      nullptr,
                      0,
                      0};
    DAQPSettings settings;
    daqp_default_settings(&settings);
    settings.eq_reduction = DAQP_EQ_REDUCTION_OFF;  // as qp.DAQP_EQ_REDUCTION
    DAQPResult res;
    res.x = x;
    res.lam = lam.data();
    res.fval = 0;
    res.soft_slack = 0;
    res.exitflag = 0;
    res.iter = 0;
    res.nodes = 0;
    res.solve_time = 0;
    res.setup_time = 0;
    daqp_quadprog(&res, &qp, &settings);
    if (res.exitflag <= 0) return false;
    for (int i = 0; i < n; ++i)
        if (!std::isfinite(x[i])) return false;
    return true;
}

/// max |v_i| over n values (0 for n = 0).
inline double max_abs(const double* v, int n) {
    double m = 0.0;
    for (int i = 0; i < n; ++i) m = std::max(m, std::abs(v[i]));
    return m;
}

}  // namespace rt
