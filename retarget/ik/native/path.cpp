// The path loop (Native::run): each step in its mode, retried in its retry mode, split into
// sub-steps (ModeSolver::split_count, split_step).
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

void Native::run(int k0, int max_steps, double* q, RunOut& out) {
    const int S = std::min(static_cast<int>(path_modes.size()), k0 + max_steps);
    out = RunOut();
    StepOut first, again;
    std::vector<StepOut> subs;
    const double nan = std::numeric_limits<double>::quiet_NaN();
    auto add = [&](const StepOut& r, int k, int mode, double eps, const std::vector<double>& errors,
                   int error_mode) {
        out.increments.insert(out.increments.end(), r.increment.begin(), r.increment.end());
        out.has_midpoint.push_back(r.midpoint.empty() ? 0 : 1);
        out.ticks.push_back(r.ticks);
        if (r.midpoint.empty())
            for (double a : r.increment) out.midpoints.push_back(0.5 * a);
        else
            out.midpoints.insert(out.midpoints.end(), r.midpoint.begin(), r.midpoint.end());
        out.configurations.insert(out.configurations.end(), r.configuration.begin(),
                                  r.configuration.end());
        out.T.push_back(r.step_duration_qp);
        out.duration.push_back(r.step_duration);
        out.solve_time.push_back(r.solve_time);
        out.fallback.push_back(r.fallback ? 1 : 0);
        out.qp_count.push_back(r.qp_count);
        out.owner.push_back(k);
        out.mode.push_back(mode);
        out.epsilon.push_back(eps);
        const size_t base = out.errors.size();
        out.errors.resize(base + error_width, nan);
        const std::vector<int>& columns = error_columns.at(error_mode);
        for (size_t g = 0; g < columns.size(); ++g) out.errors[base + columns[g]] = errors[g];
        ++out.count;
    };
    for (int k = k0; k < S; ++k) {
        step_index = k;
        int mode = path_modes[k];
        const double eps = path_epsilon[k];
        modes.at(mode)->step(q, eps, first);
        const StepOut* res = &first;
        const int retry = path_retry[k];
        if (first.fallback && retry >= 0) {
            modes.at(retry)->step(q, eps, again);
            if (!again.fallback) {
                res = &again;
                mode = retry;
            }
        }
        ModeSolver& solver = *modes.at(mode);
        int count = split_bend > 0.0 ? solver.split_count(q, *res, split_bend) : 1;
        if (count > 1) {
            solver.split_step(q, count, path_has_epsilon ? eps / count : eps, subs);
            bool sub_fallback = false;
            for (const StepOut& r : subs) sub_fallback = sub_fallback || r.fallback;
            // the sub-steps' level 1 out of reach: the step stays as it was
            if (sub_fallback && !res->fallback) count = 1;
        }
        const double share = path_has_epsilon ? eps / count : nan;
        if (count > 1) {
            for (int j = 0; j < count; ++j)
                add(subs[j], k, mode, share, j ? subs[j].errors : first.errors,
                    j ? mode : path_modes[k]);
            const std::vector<double>& last = subs[count - 1].configuration;
            std::copy(last.begin(), last.end(), q);
        } else {
            add(*res, k, mode, share, first.errors, path_modes[k]);
            std::copy(res->configuration.begin(), res->configuration.end(), q);
        }
        ++out.steps;
    }
}


int ModeSolver::split_count(const double* q, const StepOut& res, double split_bend) {
    // tracking._split_count: split when the quadratic through the midpoint takes a level-1 frame
    // further than SPLIT_TOLERANCE from its target at τ plus the share of the start error left
    if (!(res.bend > split_bend) || l1spec.tasks.empty()) return 1;
    const int nv = o->nv;
    static thread_local Rows rows;
    o->forward(q);
    stack(l1spec, -1.0, rows, nullptr, Inequalities::none);
    const std::vector<double> initial = rows.e;
    std::vector<double> path(nv), at(o->nq);
    for (double tau : {0.25, 0.75}) {
        for (int i = 0; i < nv; ++i)
            path[i] = 4.0 * tau * (1.0 - tau) * res.midpoint[i] +
                      tau * (2.0 * tau - 1.0) * res.increment[i];
        o->kin->integrate(q, path.data(), at.data());
        o->forward(at.data());
        stack(l1spec, tau, rows, nullptr, Inequalities::none);
        for (int r = 0; r < rows.m; ++r) {
            const double off = rows.e[r] - (1.0 - tau) * initial[r];
            if (std::abs(off) > SPLIT_TOLERANCE)
                return std::min(MAX_SPLIT,
                                static_cast<int>(std::ceil(res.bend / split_bend - 1e-9)));
        }
    }
    return 1;
}

void ModeSolver::split_step(const double* q0, int count, double epsilon,
                            std::vector<StepOut>& subs) {
    // tracking._split_step: sub-step j moves every frame target from k + j / count to
    // k + (j + 1) / count, the level-1 ones from where their frames are at q0
    o->forward(q0);
    std::vector<std::vector<double>> origins(l1spec.tasks.size());
    for (size_t i = 0; i < l1spec.tasks.size(); ++i) {
        const TaskSpec& t = l1spec.tasks[i];
        if (t.kind != 0) continue;
        const double* p = o->kin->frame_translation(t.frame);
        const double* R = o->kin->frame_rotation(t.frame);
        origins[i].assign(p, p + 3);
        origins[i].insert(origins[i].end(), R, R + 9);
    }
    std::vector<double> q(q0, q0 + o->nq);
    subs.resize(count);
    for (int j = 0; j < count; ++j) {
        const double start = static_cast<double>(j) / count;
        const double stop = static_cast<double>(j + 1) / count;
        narrow(l1spec, narrow1, start, stop, &origins);
        narrow(l2spec, narrow2, start, stop, nullptr);
        narrowed = true;
        step(q.data(), epsilon, subs[j]);
        narrowed = false;
        q = subs[j].configuration;
    }
}

}  // namespace rt
