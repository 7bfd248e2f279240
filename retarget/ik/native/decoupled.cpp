// The decoupled QP of eq. 7 (ModeSolver::solve_decoupled): the joint position bounds with the trust
// region, the velocity rows (joints, screened; floating base), the nominal-pace closed form, the
// level-1 slack fallback.
#include "step.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "qp.hpp"
#include "so3.hpp"
#include "step_common.hpp"

namespace rt {

using namespace detail;

namespace {

/// Weight of a self-collision row's slack where the rows give way to level 1, against a soft
/// task's metre of error [-].
constexpr double YIELD_WEIGHT = 1e4;

}  // namespace

void ModeSolver::position_bounds(const double* theta, double trust, std::vector<double>& lo,
                                 std::vector<double>& hi) const {
    const int n = o->nj;
    const double gain = o->s.position_limit_gain;
    lo.resize(n);
    hi.resize(n);
    for (int i = 0; i < n; ++i) {
        double l = gain * (o->lower[i] - theta[i]);
        double u = gain * (o->upper[i] - theta[i]);
        if (o->s.max_joint_step) {
            const double step = *o->s.max_joint_step * trust;
            const double l2 = std::min(std::max(l, -step), std::max(u, -step));
            u = std::max(std::min(u, step), l2);
            l = l2;
        }
        lo[i] = l;
        hi[i] = u;
    }
}

bool ModeSolver::solve_nominal(const std::vector<double>& H, int n, const std::vector<double>& f,
                               const Rows& l1, const std::vector<double>& lo,
                               const std::vector<double>& hi, double eps,
                               std::vector<double>& dq) {
    const int nv = o->nv;
    const int m1 = l1.m;
    static thread_local std::vector<double> L, X, G, rhs;
    L.assign(static_cast<size_t>(nv) * nv, 0.0);
    for (int i = 0; i < nv; ++i)
        for (int j = 0; j < nv; ++j) L[i * nv + j] = H[static_cast<size_t>(i) * n + j];
    if (!cholesky(L.data(), nv)) return false;
    const int k = 1 + m1;
    X.assign(static_cast<size_t>(nv) * k, 0.0);
    for (int i = 0; i < nv; ++i) {
        X[i * k] = -f[i];
        for (int r = 0; r < m1; ++r) X[i * k + 1 + r] = l1.J[static_cast<size_t>(r) * nv + i];
    }
    cholesky_solve(L.data(), nv, X.data(), k);
    dq.assign(nv, 0.0);
    for (int i = 0; i < nv; ++i) dq[i] = X[i * k];
    if (m1) {
        // (J1 H⁻¹J1ᵀ) λ = target − J1 free
        G.assign(static_cast<size_t>(m1) * m1, 0.0);
        rhs.assign(m1, 0.0);
        for (int a = 0; a < m1; ++a) {
            const double* Ja = &l1.J[static_cast<size_t>(a) * nv];
            for (int b = 0; b < m1; ++b) {
                double v = 0.0;
                for (int i = 0; i < nv; ++i) v += Ja[i] * X[i * k + 1 + b];
                G[a * m1 + b] = v;
            }
            double jf = 0.0;
            for (int i = 0; i < nv; ++i) jf += Ja[i] * X[i * k];
            rhs[a] = l1.r[a] + l1.fb[a] * eps - jf;
        }
        if (!cholesky(G.data(), m1)) return false;
        cholesky_solve(G.data(), m1, rhs.data(), 1);
        for (int i = 0; i < nv; ++i) {
            double v = 0.0;
            for (int b = 0; b < m1; ++b) v += X[i * k + 1 + b] * rhs[b];
            dq[i] += v;
        }
    }
    const int nj = o->nj;
    for (int j = 0; j < nj; ++j) {
        const double d = dq[o->vi[j]];
        const double reach = qp_velocity[j] * eps;
        if (!(d >= lo[j] && d <= hi[j] && std::abs(d) <= reach)) return false;
    }
    for (int r = 0; r < l1.p; ++r) {
        double v = 0.0;
        for (int i = 0; i < nv; ++i) v += l1.A[static_cast<size_t>(r) * nv + i] * dq[i];
        if (!(v <= l1.b[r] * eps + l1.c[r])) return false;
    }
    for (int j = 0; j < nj; ++j)
        state.velocity_watch[j] = std::abs(dq[o->vi[j]]) > WATCH_FRACTION * qp_velocity[j] * eps;
    return true;
}

bool ModeSolver::solve_screened(const std::vector<double>& H, const std::vector<double>& f,
                                int n, const Rows& l1, const Rows& l2,
                                const std::vector<double>& xl, const std::vector<double>& xu,
                                double eps, std::vector<double>& x, int& count) {
    const int nv = o->nv, nj = o->nj, iT = nv;
    const int m1 = l1.m, p1 = l1.p, p2 = l2.p;
    static thread_local std::vector<unsigned char> watch;
    static thread_local std::vector<double> C, lower, upper;
    watch.assign(state.velocity_watch.begin(), state.velocity_watch.end());
    const bool feedback_T = o->s.feedback == "T";
    const int root = o->s.root_velocity_limit ? nv - nj : 0;
    const double root_limit = o->s.root_velocity_limit.value_or(0.0);
    const double root_angular_limit = o->s.root_angular_velocity_limit.value_or(root_limit);
    x.assign(n, 0.0);
    while (true) {
        int w = 0;
        for (int j = 0; j < nj; ++j) w += watch[j] ? 1 : 0;
        const int m = m1 + 2 * (w + root) + p1 + p2;
        C.assign(static_cast<size_t>(m) * n, 0.0);
        lower.assign(m, -INF);
        upper.assign(m, INF);
        for (int r = 0; r < m1; ++r) {
            std::copy(&l1.J[static_cast<size_t>(r) * nv], &l1.J[static_cast<size_t>(r) * nv] + nv,
                      &C[static_cast<size_t>(r) * n]);
            if (feedback_T) {  // J₁Δq − K₁e₁T = Δr₁ (eq. 7 as written)
                C[static_cast<size_t>(r) * n + iT] = -l1.fb[r];
                lower[r] = upper[r] = l1.r[r];
            } else {  // K₁e₁ε: an unreachable level-1 target is infeasible, never a reason to wait
                const double rhs = l1.r[r] + l1.fb[r] * eps;
                lower[r] = rhs;
                upper[r] = rhs;
            }
        }
        int row = m1, mid = m1 + w;
        for (int j = 0; j < nj; ++j) {
            if (!watch[j]) continue;
            C[static_cast<size_t>(row) * n + o->vi[j]] = 1.0;
            C[static_cast<size_t>(row) * n + iT] = -1.0 * qp_velocity[j];
            upper[row] = 0.0;
            C[static_cast<size_t>(mid) * n + o->vi[j]] = 1.0;
            C[static_cast<size_t>(mid) * n + iT] = qp_velocity[j];
            lower[mid] = 0.0;
            ++row;
            ++mid;
        }
        // the floating base's tangent within ± root_velocity_limit T
        row = m1 + 2 * w;
        mid = row + root;
        for (int i = 0; i < root; ++i, ++row, ++mid) {
            const double limit = i < 3 ? root_limit : root_angular_limit;  // [v (3), ω (3)]
            C[static_cast<size_t>(row) * n + i] = 1.0;
            C[static_cast<size_t>(row) * n + iT] = -1.0 * limit;
            upper[row] = 0.0;
            C[static_cast<size_t>(mid) * n + i] = 1.0;
            C[static_cast<size_t>(mid) * n + iT] = limit;
            lower[mid] = 0.0;
        }
        row = m1 + 2 * (w + root);
        for (int r = 0; r < p1; ++r, ++row) {
            std::copy(&l1.A[static_cast<size_t>(r) * nv], &l1.A[static_cast<size_t>(r) * nv] + nv,
                      &C[static_cast<size_t>(row) * n]);
            C[static_cast<size_t>(row) * n + iT] = -l1.b[r];
            upper[row] = l1.c[r];
        }
        for (int r = 0; r < p2; ++r, ++row) {
            std::copy(&l2.A[static_cast<size_t>(r) * nv], &l2.A[static_cast<size_t>(r) * nv] + nv,
                      &C[static_cast<size_t>(row) * n]);
            C[static_cast<size_t>(row) * n + iT] = -l2.b[r];
            C[static_cast<size_t>(row) * n + nv + 1 + r] = -1.0;
            upper[row] = l2.c[r];
        }
        const bool found = o->solve_qp(H.data(), f.data(), C.data(), n, m, lower.data(),
                                      upper.data(), xl.data(), xu.data(), x.data());
        ++count;
        if (!found) return false;
        bool any = false;
        for (int j = 0; j < nj; ++j) {
            const double speed = std::abs(x[o->vi[j]]);
            const double reach = qp_velocity[j] * x[nv];
            if (speed > reach * (1.0 + 1e-9) && !watch[j]) {
                watch[j] = 1;
                any = true;
            }
        }
        if (!any) {
            for (int j = 0; j < nj; ++j)
                state.velocity_watch[j] =
                    std::abs(x[o->vi[j]]) > WATCH_FRACTION * qp_velocity[j] * x[nv];
            return true;
        }
    }
}

bool ModeSolver::solve_decoupled(const Rows& l1, const Rows& l2, const double* theta,
                                 double eps, std::vector<double>& dq, double& T, int& extra) {
    const Settings& s = o->s;
    const int nv = o->nv, nj = o->nj;
    const int p2 = l2.p;
    const int n = nv + 1 + p2;
    const int iT = nv;
    const bool feedback_T = s.feedback == "T";
    static thread_local std::vector<double> H, f, WJ, rhs, JtWJ, fsum, xl, xu, lo, hi, x;
    static thread_local std::vector<int> nonzero;
    H.assign(static_cast<size_t>(n) * n, 0.0);
    f.assign(n, 0.0);
    for (int i = 0; i < nv; ++i) H[static_cast<size_t>(i) * n + i] = o->Q[i];
    H[static_cast<size_t>(iT) * n + iT] = s.time_weight;
    const int m2 = l2.m;
    if (m2) {
        WJ.resize(static_cast<size_t>(m2) * nv);  // every entry written below
        rhs.assign(m2, 0.0);
        for (int r = 0; r < m2; ++r) {
            const double W = s.slack_weight * l2.w[r];
            for (int c = 0; c < nv; ++c)
                WJ[static_cast<size_t>(r) * nv + c] = W * l2.J[static_cast<size_t>(r) * nv + c];
            // eq. 7's K₂e₂T (its T terms below), or K₂e₂ε: the feedback of a step at the
            // nominal pace, so a persistent soft-task error does not make a longer step cheaper
            rhs[r] = feedback_T ? l2.r[r] : l2.r[r] + l2.fb[r] * eps;
        }
        // H[:nv,:nv] += J2ᵀ W J2; f -= (WJ)ᵀ rhs. Row by row (contiguous), over the nonzero
        // entries of J2's row only (a posture row has one, a limb's rows those of its chain):
        // each sum still runs over the rows in order, the terms left out are zeros.
        JtWJ.assign(static_cast<size_t>(nv) * nv, 0.0);
        fsum.assign(nv, 0.0);
        nonzero.resize(nv);
        for (int r = 0; r < m2; ++r) {
            const double* Jr = &l2.J[static_cast<size_t>(r) * nv];
            const double* WJr = &WJ[static_cast<size_t>(r) * nv];
            int count = 0;
            for (int a = 0; a < nv; ++a)
                if (Jr[a] != 0.0) nonzero[count++] = a;
            const double rr = rhs[r];
            for (int i = 0; i < count; ++i) {
                const int a = nonzero[i];
                const double Ja = Jr[a];
                double* row = &JtWJ[static_cast<size_t>(a) * nv];
                for (int k = 0; k < count; ++k) {
                    const int b = nonzero[k];
                    row[b] += Ja * WJr[b];
                }
                fsum[a] += WJr[a] * rr;
            }
        }
        for (int a = 0; a < nv; ++a) {
            double* Ha = &H[static_cast<size_t>(a) * n];
            const double* Sa = &JtWJ[static_cast<size_t>(a) * nv];
            for (int b = 0; b < nv; ++b) Ha[b] += Sa[b];
            f[a] -= fsum[a];
        }
        if (feedback_T) {  // J₂Δq = Δr₂ + K₂e₂T + w₀: T has the column −K₂e₂
            double tt = 0.0, ft = 0.0;
            for (int r = 0; r < m2; ++r) {
                const double WKe = s.slack_weight * l2.w[r] * l2.fb[r];
                tt += l2.fb[r] * WKe;
                ft += WKe * l2.r[r];
            }
            for (int a = 0; a < nv; ++a) {
                double cross = 0.0;
                for (int r = 0; r < m2; ++r)
                    cross += l2.J[static_cast<size_t>(r) * nv + a] * s.slack_weight * l2.w[r] *
                             l2.fb[r];
                H[static_cast<size_t>(a) * n + iT] -= cross;
                H[static_cast<size_t>(iT) * n + a] -= cross;
            }
            H[static_cast<size_t>(iT) * n + iT] += tt;
            f[iT] += ft;
        }
    }
    for (int i = nv + 1; i < n; ++i) H[static_cast<size_t>(i) * n + i] += s.slack_weight;
    xl.assign(n, 0.0);
    xu.assign(n, 0.0);
    for (int i = 0; i < nv; ++i) {
        xl[i] = -INF;
        xu[i] = INF;
    }
    position_bounds(theta, 1.0, lo, hi);
    for (int j = 0; j < nj; ++j) {
        xl[o->vi[j]] = lo[j];
        xu[o->vi[j]] = hi[j];
    }
    xl[iT] = eps;
    xu[iT] = std::max(s.max_step_duration, eps);
    for (int i = nv + 1; i < n; ++i) {
        xl[i] = 0.0;
        xu[i] = INF;
    }
    extra = 0;
    // the closed form holds for K e ε feedback and joint bounds only
    // the nominal step keeps the floating base within its bound (root_velocity_limit over ε)
    auto root_within = [this](const std::vector<double>& step, double duration) {
        if (!o->s.root_velocity_limit) return true;
        const double linear = *o->s.root_velocity_limit * duration;
        const double angular =
            o->s.root_angular_velocity_limit.value_or(*o->s.root_velocity_limit) * duration;
        const int root = o->nv - o->nj;
        for (int i = 0; i < root; ++i)
            if (std::abs(step[i]) > (i < 3 ? linear : angular)) return false;
        return true;
    };
    if (state.try_nominal && !p2 && !feedback_T) {
        if (solve_nominal(H, n, f, l1, lo, hi, eps, dq) && root_within(dq, eps)) {
            T = eps;
            return false;
        }
    }
    int count = 0;
    const bool found = solve_screened(H, f, n, l1, l2, xl, xu, eps, x, count);
    // a step slowed by a limit is mostly followed by another: try the closed form again only once
    // the QP finds a step at the nominal pace
    state.try_nominal = found && x[iT] <= eps * (1.0 + 1e-9);
    if (found) {
        dq.assign(x.begin(), x.begin() + nv);
        T = x[iT];
        extra = count - 1;
        return false;
    }
    if (s.max_joint_step) {
        // level 1 may be out of reach only within the trust region (a leg driven onto its stops
        // that needs one larger move): meeting level 1 comes before the trust region
        position_bounds(theta, TRUST_WIDENING, lo, hi);
        for (int j = 0; j < nj; ++j) {
            xl[o->vi[j]] = lo[j];
            xu[o->vi[j]] = hi[j];
        }
        int more = 0;
        const bool widened = solve_screened(H, f, n, l1, l2, xl, xu, eps, x, more);
        count += more;
        if (widened) {
            dq.assign(x.begin(), x.begin() + nv);
            T = x[iT];
            extra = count - 1;
            return false;
        }
    }
    if (l1.yielding > 0) {
        // level 1 out of reach with the self-collision rows: those rows give way to the feet,
        // each only as far as level 1 needs (elastic: a slack per row at YIELD_WEIGHT times a
        // soft task's, so the pairs that leave level 1 room keep their bounds). Level 1 keeps
        // its other rows; the self-collision rows join level 2's inequalities, H, f, xl, xu
        // grown by their slacks.
        const int y = l1.yielding, n2 = n + y;
        const size_t kept = static_cast<size_t>(l1.p - y) * nv;
        static thread_local Rows firm, elastic;
        static thread_local std::vector<double> H2, f2, xl2, xu2;
        firm.m = l1.m;
        firm.J.assign(l1.J.begin(), l1.J.end());
        firm.r.assign(l1.r.begin(), l1.r.end());
        firm.fb.assign(l1.fb.begin(), l1.fb.end());
        firm.w.assign(l1.w.begin(), l1.w.end());
        firm.p = l1.p - y;
        firm.A.assign(l1.A.begin(), l1.A.begin() + kept);
        firm.b.assign(l1.b.begin(), l1.b.begin() + firm.p);
        firm.c.assign(l1.c.begin(), l1.c.begin() + firm.p);
        firm.yielding = 0;
        elastic.m = 0;
        elastic.p = l2.p + y;
        elastic.A.assign(l2.A.begin(), l2.A.end());
        elastic.b.assign(l2.b.begin(), l2.b.end());
        elastic.c.assign(l2.c.begin(), l2.c.end());
        const double scale = std::sqrt(YIELD_WEIGHT);
        for (size_t i = kept; i < l1.A.size(); ++i) elastic.A.push_back(scale * l1.A[i]);
        for (int r = firm.p; r < l1.p; ++r) {
            elastic.b.push_back(scale * l1.b[r]);
            elastic.c.push_back(scale * l1.c[r]);
        }
        H2.assign(static_cast<size_t>(n2) * n2, 0.0);
        for (int a = 0; a < n; ++a)
            std::copy(&H[static_cast<size_t>(a) * n], &H[static_cast<size_t>(a) * n] + n,
                      &H2[static_cast<size_t>(a) * n2]);
        for (int i = n; i < n2; ++i) H2[static_cast<size_t>(i) * n2 + i] = o->s.slack_weight;
        f2.assign(f.begin(), f.end());
        f2.resize(n2, 0.0);
        xl2.assign(xl.begin(), xl.end());
        xl2.resize(n2, 0.0);
        xu2.assign(xu.begin(), xu.end());
        xu2.resize(n2, INF);
        int more = 0;
        bool yielded = solve_screened(H2, f2, n2, firm, elastic, xl2, xu2, eps, x, more);
        // numerically out of reach: every self-collision row gives way for this step
        if (!yielded) yielded = solve_screened(H, f, n, firm, l2, xl, xu, eps, x, more);
        count += more;
        if (yielded) {
            dq.assign(x.begin(), x.begin() + nv);
            T = x[iT];
            extra = count - 1;
            return false;
        }
    }
    // level 1 infeasible even with free T: level 1 as a heavily weighted slack,
    // H[:nv+1, :nv+1] += M₁ᵀ W₁ M₁, f[:nv+1] -= (W₁M₁)ᵀ Δr₁ with M₁ = [J₁, −K₁e₁]
    const int m1 = l1.m;
    if (m1) {
        std::vector<double> M(static_cast<size_t>(m1) * (nv + 1)), WM(M.size());
        for (int r = 0; r < m1; ++r) {
            const double W = s.level1_slack_weight * l1.w[r];
            double* Mr = &M[static_cast<size_t>(r) * (nv + 1)];
            std::copy(&l1.J[static_cast<size_t>(r) * nv], &l1.J[static_cast<size_t>(r) * nv] + nv,
                      Mr);
            Mr[nv] = -l1.fb[r];
            for (int c = 0; c <= nv; ++c) WM[static_cast<size_t>(r) * (nv + 1) + c] = W * Mr[c];
        }
        for (int a = 0; a <= nv; ++a) {
            double* Ha = &H[static_cast<size_t>(a) * n];
            for (int b = 0; b <= nv; ++b) {
                double v = 0.0;
                for (int r = 0; r < m1; ++r)
                    v += M[static_cast<size_t>(r) * (nv + 1) + a] *
                         WM[static_cast<size_t>(r) * (nv + 1) + b];
                Ha[b] += v;
            }
            double g = 0.0;
            for (int r = 0; r < m1; ++r) g += WM[static_cast<size_t>(r) * (nv + 1) + a] * l1.r[r];
            f[a] -= g;
        }
    }
    static thread_local Rows soft;  // level 1's inequalities, no equality rows
    soft.m = 0;
    soft.p = l1.p - l1.yielding;  // without the self-collision rows, which gave way
    soft.A.assign(l1.A.begin(), l1.A.begin() + static_cast<size_t>(soft.p) * nv);
    soft.b.assign(l1.b.begin(), l1.b.begin() + soft.p);
    soft.c.assign(l1.c.begin(), l1.c.begin() + soft.p);
    int more = 0;
    const bool relaxed = solve_screened(H, f, n, soft, l2, xl, xu, eps, x, more);
    extra = count + more - 1;
    if (relaxed) {
        dq.assign(x.begin(), x.begin() + nv);
        T = x[iT];
    } else {  // nothing admissible (inconsistent hard inequalities): stand still, slowest step
        dq.assign(nv, 0.0);
        T = eps;
    }
    return true;
}

}  // namespace rt
