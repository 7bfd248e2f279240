// The corrective solves (ModeSolver::correct: bounded least-norm closed form, KKT with the soft
// tasks, the QP) and the corrected step midpoint (ModeSolver::midpoint).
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

bool ModeSolver::min_norm(const double* J, int m, int ncols, const double* error,
                          const double* Qinv, double* out) const {
    // Q⁻¹Jᵀ(JQ⁻¹Jᵀ)⁻¹ e, over the columns where J has a nonzero (the feet's chains): the
    // terms of the others are zeros
    static thread_local std::vector<double> G, y;
    static thread_local std::vector<int> cols;
    cols.clear();
    for (int c = 0; c < ncols; ++c)
        for (int a = 0; a < m; ++a)
            if (J[static_cast<size_t>(a) * ncols + c] != 0.0) {
                cols.push_back(c);
                break;
            }
    G.assign(static_cast<size_t>(m) * m, 0.0);
    y.assign(error, error + m);
    for (int a = 0; a < m; ++a) {
        const double* Ja = J + static_cast<size_t>(a) * ncols;
        for (int b = 0; b <= a; ++b) {
            const double* Jb = J + static_cast<size_t>(b) * ncols;
            double v = 0.0;
            for (int c : cols) v += Ja[c] * Qinv[c] * Jb[c];
            G[a * m + b] = v;
            G[b * m + a] = v;
        }
    }
    if (!cholesky(G.data(), m)) return false;
    cholesky_solve(G.data(), m, y.data(), 1);
    std::fill(out, out + ncols, 0.0);
    for (int c : cols) {
        double v = 0.0;
        for (int a = 0; a < m; ++a) v += J[static_cast<size_t>(a) * ncols + c] * y[a];
        out[c] = Qinv[c] * v;
    }
    return true;
}

bool ModeSolver::min_norm_within_bounds(const Rows& l1, const std::vector<double>& lower,
                                        const std::vector<double>& upper,
                                        std::vector<double>& delta) {
    const int nv = o->nv, nj = o->nj, m = l1.m;
    delta.assign(nv, 0.0);
    if (!min_norm(l1.J.data(), m, nv, l1.e.data(), o->Qinv.data(), delta.data())) return false;
    std::vector<unsigned char> held_low(nj, 0), held_high(nj, 0);
    bool inside = true;
    for (int j = 0; j < nj; ++j) {
        const double dj = delta[o->vi[j]];
        const double slack = BOUND_TOLERANCE * (1.0 + std::abs(dj));
        held_low[j] = dj < lower[j] - slack;
        held_high[j] = dj > upper[j] + slack;
        if (!(dj >= lower[j] - slack) || !(dj <= upper[j] + slack)) inside = false;
    }
    if (inside) return true;
    std::vector<unsigned char> free(nv);
    std::vector<int> cols;
    std::vector<double> Jf, Qf, rest, err(m);
    for (int round = 0; round < BOUND_ROUNDS; ++round) {
        std::fill(free.begin(), free.end(), 1);
        std::fill(delta.begin(), delta.end(), 0.0);
        for (int j = 0; j < nj; ++j) {
            if (held_low[j] || held_high[j]) free[o->vi[j]] = 0;
            if (held_low[j]) delta[o->vi[j]] = lower[j];
            if (held_high[j]) delta[o->vi[j]] = upper[j];
        }
        cols.clear();
        for (int c = 0; c < nv; ++c)
            if (free[c]) cols.push_back(c);
        const int nf = static_cast<int>(cols.size());
        Jf.assign(static_cast<size_t>(m) * nf, 0.0);
        Qf.assign(nf, 0.0);
        for (int a = 0; a < m; ++a) {
            double v = 0.0;
            for (int c = 0; c < nv; ++c) v += l1.J[static_cast<size_t>(a) * nv + c] * delta[c];
            err[a] = l1.e[a] - v;
            for (int i = 0; i < nf; ++i)
                Jf[static_cast<size_t>(a) * nf + i] = l1.J[static_cast<size_t>(a) * nv + cols[i]];
        }
        for (int i = 0; i < nf; ++i) Qf[i] = o->Qinv[cols[i]];
        rest.assign(nf, 0.0);
        if (!min_norm(Jf.data(), m, nf, err.data(), Qf.data(), rest.data())) return false;
        for (int i = 0; i < nf; ++i) delta[cols[i]] = rest[i];
        bool more = false;
        for (int j = 0; j < nj; ++j) {
            const double dj = delta[o->vi[j]];
            const double slack = BOUND_TOLERANCE * (1.0 + std::abs(dj));
            const bool held = held_low[j] || held_high[j];
            const bool below = (dj < lower[j] - slack) && !held;
            const bool above = (dj > upper[j] + slack) && !held;
            if (below) held_low[j] = 1;
            if (above) held_high[j] = 1;
            more = more || below || above;
        }
        if (!more) return true;
    }
    return false;
}

bool ModeSolver::correct(const double* q, const std::vector<double>& applied, double fraction,
                         std::optional<double> duration, std::vector<double>& delta,
                         bool include_soft) {
    const int nv = o->nv, nj = o->nj;
    o->kin->integrate(q, applied.data(), corrected_at.data());
    o->forward(corrected_at.data());
    if (include_soft) std::copy(corrected_at.begin(), corrected_at.end(), o->observed.begin());
    static thread_local Rows l1;
    // the self-collision rows are left to the step (below): only whether a pair is near, which
    // the midpoint asks of the end level
    stack(l1spec, fraction, l1, nullptr, Inequalities::no_capsules);
    const double largest = max_abs(l1.e.data(), l1.m);
    has_end_level = fraction == 1.0;
    if (has_end_level) end_level = l1;
    level1_error = largest;
    end_level_exact = true;
    if (!include_soft && largest < o->s.corrective_tolerance) return false;
    std::vector<double> jl(nj), ju(nj);
    for (int j = 0; j < nj; ++j) {
        const double th = corrected_at[o->qi[j]];
        jl[j] = o->lower[j] - th;
        ju[j] = o->upper[j] - th;
    }
    if (duration) {  // what is left of the velocity budget over the step
        for (int j = 0; j < nj; ++j) {
            const double budget = o->velocity[j] * *duration;
            const double dtheta = applied[o->vi[j]];
            jl[j] = std::max(jl[j], -budget - dtheta);
            ju[j] = std::min(ju[j], budget - dtheta);
        }
        for (int j = 0; j < nj; ++j)
            if (jl[j] > ju[j]) return false;
    }
    // (the self-collision rows, not stacked here, are left to the step: a correction is small,
    // and one bounded by a gap already closed could not remove level 1's error)
    const int p1 = l1.p;
    std::vector<double> ineq_upper(p1);
    bool any_b = false;
    for (int r = 0; r < p1; ++r) any_b = any_b || l1.b[r] != 0.0;
    for (int r = 0; r < p1; ++r) {
        if (any_b && l1.b[r] != 0.0) {
            double v = 0.0;
            for (int c = 0; c < nv; ++c) v += l1.A[static_cast<size_t>(r) * nv + c] * applied[c];
            ineq_upper[r] = std::max(0.0, l1.b[r] * duration.value_or(0.0) - v);
        } else {
            ineq_upper[r] = l1.c[r];
        }
    }
    // the cost: δᵀQδ, with the soft tasks α‖J₂δ − e₂‖² (include_soft); formed where it is
    // used (the KKT system, the QP), not for the bounded least-norm closed form that mostly
    // settles the step
    static thread_local std::vector<double> H, f;
    auto form_cost = [&]() {
        H.assign(static_cast<size_t>(nv) * nv, 0.0);
        f.assign(nv, 0.0);
        for (int i = 0; i < nv; ++i) H[static_cast<size_t>(i) * nv + i] = o->Q[i];
    };
    if (include_soft) form_cost();
    if (include_soft && !l2spec.tasks.empty()) {
        static thread_local Rows l2;
        stack(l2spec, fraction, l2, nullptr, Inequalities::none);
        for (int r = 0; r < l2.m; ++r) {
            const double W = o->s.slack_weight * l2.w[r];
            const double* Jr = &l2.J[static_cast<size_t>(r) * nv];
            for (int a = 0; a < nv; ++a) {
                if (Jr[a] == 0.0) continue;
                for (int b = 0; b < nv; ++b) H[static_cast<size_t>(a) * nv + b] += Jr[a] * W * Jr[b];
                f[a] -= W * Jr[a] * l2.e[r];
            }
        }
    }
    bool closed = false;
    if (include_soft) {  // [H J₁ᵀ; J₁ 0] [δ; λ] = [−f; e₁]
        const int k = nv + l1.m;
        std::vector<double> K(static_cast<size_t>(k) * k, 0.0), x(k, 0.0);
        for (int a = 0; a < nv; ++a) {
            for (int b = 0; b < nv; ++b) K[static_cast<size_t>(a) * k + b] = H[a * nv + b];
            x[a] = -f[a];
        }
        for (int r = 0; r < l1.m; ++r) {
            for (int c = 0; c < nv; ++c) {
                K[static_cast<size_t>(nv + r) * k + c] = l1.J[static_cast<size_t>(r) * nv + c];
                K[static_cast<size_t>(c) * k + nv + r] = l1.J[static_cast<size_t>(r) * nv + c];
            }
            x[nv + r] = l1.e[r];
        }
        if (solve_linear(K.data(), k, x.data())) {
            delta.assign(x.begin(), x.begin() + nv);
            closed = true;
            for (int j = 0; j < nj && closed; ++j) {  // bound excesses at rounding level only
                const double dj = delta[o->vi[j]];
                const double slack = BOUND_TOLERANCE * (1.0 + std::abs(dj));
                closed = dj >= jl[j] - slack && dj <= ju[j] + slack;
            }
        }
    } else {
        closed = min_norm_within_bounds(l1, jl, ju, delta);
    }
    if (closed) {
        bool ok = true;
        for (int r = 0; r < p1 && ok; ++r) {
            double v = 0.0;
            for (int c = 0; c < nv; ++c) v += l1.A[static_cast<size_t>(r) * nv + c] * delta[c];
            ok = v <= ineq_upper[r] + 1e-12;
        }
        if (ok) {
            for (int j = 0; j < nj; ++j) {
                double& d = delta[o->vi[j]];
                d = std::min(std::max(d, jl[j]), ju[j]);
            }
            return true;
        }
    }
    // the QP: min δᵀHδ/2 + fᵀδ s.t. J₁δ = e₁, A₁δ ≤ ineq_upper, joints within bounds
    if (!include_soft) form_cost();
    std::vector<double> xl(nv, -INF), xu(nv, INF);
    for (int j = 0; j < nj; ++j) {
        xl[o->vi[j]] = jl[j];
        xu[o->vi[j]] = ju[j];
    }
    const int m = l1.m + p1;
    std::vector<double> C(static_cast<size_t>(m) * nv), lower(m), upper(m);
    std::copy(l1.J.begin(), l1.J.end(), C.begin());
    std::copy(l1.A.begin(), l1.A.begin() + static_cast<size_t>(p1) * nv,
              C.begin() + static_cast<size_t>(l1.m) * nv);
    for (int r = 0; r < l1.m; ++r) lower[r] = upper[r] = l1.e[r];
    for (int r = 0; r < p1; ++r) {
        lower[l1.m + r] = -INF;
        upper[l1.m + r] = ineq_upper[r];
    }
    delta.assign(nv, 0.0);
    return o->solve_qp(H.data(), f.data(), C.data(), nv, m, lower.data(), upper.data(), xl.data(),
                      xu.data(), delta.data());
}

void ModeSolver::compose(const double* q, const double* at, const double* correction,
                         double* out) {
    static thread_local std::vector<double> moved;
    moved.assign(o->nq, 0.0);
    o->kin->integrate(at, correction, moved.data());
    o->kin->difference(q, moved.data(), out);
}

bool ModeSolver::clear_of_floor(const double* q, const double* tangent) {
    std::vector<double> at(o->nq);
    o->kin->integrate(q, tangent, at.data());
    o->forward(at.data());
    for (int di : l1spec.dampers) {
        const DamperSpec& d = o->dampers[di];
        if (d.kind == 2) continue;  // a self-collision capsule pair: not a floor
        const double* Rf = o->kin->frame_rotation(d.frame);
        const double* pf = o->kin->frame_translation(d.frame);
        const int P = static_cast<int>(d.points.size() / 3);
        double lowest = INF;
        for (int i = 0; i < P; ++i) {
            double arm[3];
            corner_arm(Rf, &d.points[3 * i], arm);
            lowest = std::min(lowest, pf[2] + arm[2] - d.plane);
        }
        double security = d.security;
        if (d.floor >= 0) security = o->floors[d.floor][o->step_index];
        if (!(lowest >= security)) return false;
    }
    return true;
}

void ModeSolver::midpoint(const double* q, const Rows& start, const std::vector<double>& applied,
                          std::vector<double>& out, int& qp_extra) {
    const int nv = o->nv, nj = o->nj;
    std::vector<double> half(nv);
    for (int i = 0; i < nv; ++i) half[i] = 0.5 * applied[i];
    out.assign(nv, 0.0);
    if (has_end_level && end_level.m == start.m && heights_checkable) {
        const Rows& end = end_level;
        const int m = start.m;
        std::vector<double> e_mid(m), J(static_cast<size_t>(m) * nv), corr(nv);
        for (int r = 0; r < m; ++r) {
            double dj = 0.0;
            for (int c = 0; c < nv; ++c) {
                const size_t i = static_cast<size_t>(r) * nv + c;
                dj += (start.J[i] - end.J[i]) * applied[c];
                J[i] = 0.5 * (start.J[i] + end.J[i]);
            }
            const double e_end = end_level_exact ? end.e[r] : 0.0;
            e_mid[r] = 0.5 * (start.e[r] + e_end) - 0.125 * dj;
        }
        if (min_norm(J.data(), m, nv, e_mid.data(), o->Qinv.data(), corr.data())) {
            std::vector<double> at(o->nq);
            o->kin->integrate(q, half.data(), at.data());
            compose(q, at.data(), corr.data(), out.data());
            bool within = true;
            for (int j = 0; j < nj && within; ++j) {
                const double th = q[o->qi[j]] + out[o->vi[j]];
                within = th >= o->lower[j] && th <= o->upper[j];
            }
            if (within && (!(start.p || end.p || end.capsules_near) ||
                           clear_of_floor(q, out.data()))) {
                qp_extra = 1;
                return;
            }
        }
    }
    std::vector<double> delta;
    qp_extra = 1;
    if (!correct(q, half, 0.5, std::nullopt, delta)) {
        out = half;
        return;
    }
    compose(q, corrected_at.data(), delta.data(), out.data());
}

}  // namespace rt
