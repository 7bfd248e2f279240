// The compiled IK step (see step.hpp): settings, the model, one mode's step (ModeSolver::step).
#include "step.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "qp.hpp"
#include "so3.hpp"
#include "step_common.hpp"

namespace rt {

using namespace detail;

// ---------------------------------------------------------------------------------- Settings
std::string Settings::unsupported() const {
    auto is = [](const char* name, const auto& value) {
        std::ostringstream out;
        out << name << "=" << value;
        return out.str();
    };
    if (method != "decoupled") return is("method", method);
    if (feedback != "epsilon" && feedback != "T") return is("feedback", feedback);
    if (soft_correction) return is("soft_correction", soft_correction);
    return "";
}

// ---------------------------------------------------------------------------------- Native
Native::Native(std::shared_ptr<Kinematics> kin_, Settings settings, std::vector<int> q_index,
               std::vector<int> v_index, std::vector<double> lower_,
               std::vector<double> upper_, std::vector<double> velocity_)
    : kin(std::move(kin_)),
      s(std::move(settings)),
      qi(std::move(q_index)),
      vi(std::move(v_index)),
      lower(std::move(lower_)),
      upper(std::move(upper_)),
      velocity(std::move(velocity_)) {
    const std::string reason = s.unsupported();
    if (!reason.empty())
        throw std::invalid_argument("the compiled IK step does not support " + reason);
    nq = kin->nq();
    nv = kin->nv();
    nj = static_cast<int>(qi.size());
    // Q: the joints' regularisation, the root's on the other (free-flyer) coordinates
    Q.assign(nv, s.root_regularization);
    for (int j = 0; j < nj; ++j) Q[vi[j]] = s.regularization;
    Qinv.resize(nv);
    for (int i = 0; i < nv; ++i) Qinv[i] = 1.0 / Q[i];
    observed.assign(nq, 0.0);
    const int frames = kin->nframes();
    jac_cache.assign(frames, std::vector<double>(6 * nv, 0.0));
    jac_stamp.assign(frames, -1);
}

bool Native::solve_qp(const double* H, const double* f, const double* C, int n, int m,
                      const double* row_lower, const double* row_upper, const double* x_lower,
                      const double* x_upper, double* x) const {
    if (qp_backend) return qp_backend(H, f, C, n, m, row_lower, row_upper, x_lower, x_upper, x);
    return daqp_solve(H, f, C, n, m, row_lower, row_upper, x_lower, x_upper, x);
}

void Native::forward(const double* q) {
    kin->forward(q);
    ++stamp;
}

int Native::add_damper(DamperSpec d) {
    if (d.kind == 2) {
        if (d.points.size() != 12)
            throw std::invalid_argument("a capsule pair damper needs 4 points (12 values)");
        auto capsule = [this](int frame, const double* ends) {
            for (size_t c = 0; c < capsules.size(); ++c)
                if (capsules[c].frame == frame && std::equal(ends, ends + 6, capsules[c].ends))
                    return static_cast<int>(c);
            Capsule k;
            k.frame = frame;
            std::copy(ends, ends + 6, k.ends);
            capsules.push_back(k);
            capsule_cache.resize(10 * capsules.size(), 0.0);
            capsule_stamp.push_back(-1);
            return static_cast<int>(capsules.size()) - 1;
        };
        d.capsule_a = capsule(d.frame, &d.points[0]);
        d.capsule_b = capsule(d.frame_end, &d.points[6]);
    }
    dampers.push_back(std::move(d));
    return static_cast<int>(dampers.size()) - 1;
}

const double* Native::jacobian(int frame) {
    if (jac_stamp[frame] != stamp) {
        // the cache's other columns stay the zeros they were filled with (one frame: one support)
        kin->frame_jacobian_support(frame, jac_cache[frame].data());
        jac_stamp[frame] = stamp;
    }
    return jac_cache[frame].data();
}


// ---------------------------------------------------------------------------------- ModeSolver
ModeSolver::ModeSolver(Native* owner, LevelSpec level1, LevelSpec level2,
                       std::vector<int> inequalities, std::vector<int> soft_inequalities)
    : o(owner), l1spec(std::move(level1)), l2spec(std::move(level2)) {
    l1spec.dampers = std::move(inequalities);
    l2spec.dampers = std::move(soft_inequalities);
    // the shortcut midpoint can verify every level-1 inequality (sole corners) cheaply
    heights_checkable = true;
    // (self-collision capsules, kind 2, are not checked there: the damper's margin d_s covers
    // the half step)
    for (int d : l1spec.dampers)
        heights_checkable = heights_checkable && (o->dampers.at(d).kind == 2 ||
                                                  (o->dampers.at(d).kind == 0 &&
                                                   o->dampers.at(d).geometric));
    state.velocity_watch.assign(o->nj, true);
    // part of every velocity limit kept free for the corrective solve
    const double headroom =
        o->s.corrective_solve && !l1spec.tasks.empty() ? o->s.corrective_headroom : 0.0;
    qp_velocity.resize(o->nj);
    for (int j = 0; j < o->nj; ++j) qp_velocity[j] = o->velocity[j] * (1.0 - headroom);
    corrected_at.assign(o->nq, 0.0);
}


void ModeSolver::step(const double* q, double epsilon, StepOut& out) {
    const int nv = o->nv, nj = o->nj;
    o->forward(q);
    std::copy(q, q + o->nq, o->observed.begin());
    out.errors.clear();
    static thread_local Rows l1, l2;
    stack(l1spec, -1.0, l1, &out.errors);
    stack(l2spec, -1.0, l2, &out.errors);
    std::vector<double> theta(nj);
    for (int j = 0; j < nj; ++j) theta[j] = q[o->qi[j]];
    const auto start = std::chrono::steady_clock::now();
    std::vector<double> dq;
    double T = epsilon;
    int extra = 0;
    bool fallback = solve_decoupled(l1, l2, theta.data(), epsilon, dq, T, extra);
    int qp_count = 1 + extra;
    const Settings& s = o->s;
    // eqs. 10-11: T becomes n T_s, Δq is modulated by n T_s / T
    int ticks = 1;
    double duration = T, factor = 1.0;
    if (s.control_period) {
        const double Ts = *s.control_period;
        if (s.carry_rounding) {  // the cumulative QP time rounded, the remainder carried
            state.qp_time += T;
            const int target = discretize_step(state.qp_time, Ts, 0);
            ticks = std::max(1, target - state.grid_ticks);
            state.grid_ticks += ticks;
        } else {
            ticks = discretize_step(T, Ts, 1);
        }
        duration = ticks * Ts;
        factor = s.modulation ? duration / T : 1.0;
    }
    std::vector<double> applied(dq), correction, composed(nv);
    for (double& a : applied) a *= factor;
    out.midpoint.clear();
    if (s.corrective_solve && !l1spec.tasks.empty()) {
        const bool extend = s.corrective_extends_time && !s.control_period;
        const std::optional<double> budget =
            extend ? std::nullopt : std::optional<double>(duration);
        has_end_level = false;
        bool converged = false;
        for (int it = 0; it < s.corrective_iterations; ++it) {
            if (!correct(q, applied, 1.0, budget, correction)) break;
            end_level_exact = false;  // a correction followed the last evaluation
            compose(q, corrected_at.data(), correction.data(), composed.data());
            applied = composed;
            ++qp_count;
            // Newton converges quadratically: after a correction this small the remainder is far
            // below the tolerance, and checking it would cost another FK pass
            if (max_abs(correction.data(), nv) < s.corrective_converged_step) {
                converged = true;
                break;
            }
        }
        // the corrections did not converge: reported like a fallback
        if (s.level1_miss && !converged && level1_error > *s.level1_miss) fallback = true;
        if (extend && s.midpoint_correction) {
            int mid_extra = 0;
            midpoint(q, l1, applied, out.midpoint, mid_extra);
            qp_count += mid_extra;
        }
        if (extend) {  // the time the corrected increment needs at the velocity limits
            const bool mid = !out.midpoint.empty();
            for (int j = 0; j < nj; ++j) {
                const double a = applied[o->vi[j]];
                double peak = std::abs(a);
                if (mid) {  // quadratic through the midpoint: speed extremes at the step ends
                    const double m = out.midpoint[o->vi[j]];
                    peak = std::max(std::abs(4.0 * m - a), std::abs(3.0 * a - 4.0 * m));
                }
                duration = std::max(duration, peak / o->velocity[j]);
            }
            // the floating base too: the corrections and the midpoint bend its tangent as well,
            // which the QP's bound (root_velocity_limit T) did not see
            if (s.root_velocity_limit) {
                const double angular = s.root_angular_velocity_limit.value_or(*s.root_velocity_limit);
                for (int i = 0; i < nv - nj; ++i) {  // [v (3), ω (3)] first
                    const double a = applied[i];
                    double peak = std::abs(a);
                    if (mid) {
                        const double m = out.midpoint[i];
                        peak = std::max(std::abs(4.0 * m - a), std::abs(3.0 * a - 4.0 * m));
                    }
                    duration = std::max(duration, peak / (i < 3 ? *s.root_velocity_limit : angular));
                }
            }
        }
    }
    const auto stop = std::chrono::steady_clock::now();
    out.bend = 0.0;
    for (int i = 0; i < static_cast<int>(out.midpoint.size()); ++i)
        out.bend = std::max(out.bend, std::abs(out.midpoint[i] - 0.5 * applied[i]));
    out.configuration.assign(o->nq, 0.0);
    o->kin->integrate(q, applied.data(), out.configuration.data());
    out.increment = applied;
    out.step_duration_qp = T;
    out.step_duration = duration;
    out.ticks = ticks;
    out.fallback = fallback;
    out.qp_count = qp_count;
    out.solve_time = std::chrono::duration<double>(stop - start).count();
}


void ModeSolver::rows(const double* q, int level, double fraction, Rows& out) {
    o->forward(q);
    std::copy(q, q + o->nq, o->observed.begin());
    stack(level == 1 ? l1spec : l2spec, fraction, out, nullptr);
}

}  // namespace rt
