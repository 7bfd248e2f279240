// Every task and constraint kind's rows, written once: frame tasks (position, orientation, masked),
// posture, the sole-height and segment-sphere velocity dampers (ModeSolver::stack); targets of a
// (sub-)step (frame_target, narrow).
#include "step.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "qp.hpp"
#include "segment.hpp"
#include "so3.hpp"
#include "step_common.hpp"

namespace rt {

using namespace detail;

void ModeSolver::frame_target(const TaskSpec& t, const Target* nt, double fraction,
                              const double*& p, const double*& R, double p_buf[3],
                              double R_buf[9]) const {
    const int k = o->step_index;
    const int pair = nt ? 1 : o->body_pair[t.body];
    const double* p_now = nt ? nt->p_now : o->body_p[t.body] + 3 * pair * k;
    const double* R_now = nt ? nt->R_now : o->body_R[t.body] + 9 * pair * k;
    if (fraction < 0.0 || fraction == 0.0) {
        p = p_now;
        R = R_now;
        return;
    }
    const double* p_next = nt ? nt->p_next : p_now + 3;
    const double* R_next = nt ? nt->R_next : R_now + 9;
    if (fraction == 1.0) {
        p = p_next;
        R = R_next;
        return;
    }
    const double* inc = nt ? nt->inc : o->body_inc[t.body] + 6 * k;
    for (int i = 0; i < 3; ++i) p_buf[i] = p_now[i] + fraction * (p_next[i] - p_now[i]);
    const double w[3] = {fraction * inc[3], fraction * inc[4], fraction * inc[5]};
    double E[9];
    exp3(w, E);
    mul(E, R_now, R_buf);
    p = p_buf;
    R = R_buf;
}

void ModeSolver::narrow(const LevelSpec& spec, std::vector<Target>& out, double start,
                        double stop, const std::vector<std::vector<double>>* origins) {
    // FrameTask.narrow on the table's targets of step k (origins: per task, the frame's pose
    // [p (3), R (9)] the path starts from instead of the sample-k target; empty: none)
    const int k = o->step_index;
    out.resize(spec.tasks.size());
    for (size_t i = 0; i < spec.tasks.size(); ++i) {
        const TaskSpec& t = spec.tasks[i];
        if (t.kind == 1) continue;  // frame tasks (0) and segment directions (2) read tables
        Target full;
        const int pair = o->body_pair[t.body];
        const double* p_now = o->body_p[t.body] + 3 * pair * k;
        const double* R_now = o->body_R[t.body] + 9 * pair * k;
        std::copy(p_now, p_now + 3, full.p_now);
        std::copy(R_now, R_now + 9, full.R_now);
        std::copy(p_now + 3, p_now + 6, full.p_next);
        std::copy(R_now + 9, R_now + 18, full.R_next);
        const double* inc = o->body_inc[t.body] + 6 * k;
        std::copy(inc, inc + 6, full.inc);
        if (t.kind == 0 && origins != nullptr && !(*origins)[i].empty()) {
            const std::vector<double>& origin = (*origins)[i];
            std::copy(origin.begin(), origin.begin() + 3, full.p_now);
            std::copy(origin.begin() + 3, origin.begin() + 12, full.R_now);
            for (int a = 0; a < 3; ++a) full.inc[a] = full.p_next[a] - full.p_now[a];
            double M[9];  // R_next R_nowᵀ
            mul_transposed(full.R_next, 3, full.R_now, 3, M);
            log3(M, full.inc + 3);
        }
        Target& n = out[i];
        const double* p;
        const double* R;
        double p_buf[3], R_buf[9];
        frame_target(t, &full, start, p, R, p_buf, R_buf);
        std::copy(p, p + 3, n.p_now);
        std::copy(R, R + 9, n.R_now);
        frame_target(t, &full, stop, p, R, p_buf, R_buf);
        std::copy(p, p + 3, n.p_next);
        std::copy(R, R + 9, n.R_next);
        for (int a = 0; a < 6; ++a) n.inc[a] = (stop - start) * full.inc[a];
    }
}

void ModeSolver::stack(const LevelSpec& spec, double fraction, Rows& out,
                       std::vector<double>* errors, Inequalities inequalities) {
    const int nv = o->nv;
    const int m = spec.size;
    const int k = o->step_index;
    out.m = m;
    out.J.assign(static_cast<size_t>(m) * nv, 0.0);
    out.r.assign(m, 0.0);
    out.e.assign(m, 0.0);
    const bool first = &spec == &l1spec;
    const std::vector<Target>* targets = narrowed        ? (first ? &narrow1 : &narrow2)
                                         : given_targets ? (first ? &given1 : &given2)
                                                         : nullptr;
    for (size_t ti = 0; ti < spec.tasks.size(); ++ti) {
        const TaskSpec& t = spec.tasks[ti];
        const int off = t.offset;
        if (t.kind == 0) {
            const double* jac = o->jacobian(t.frame);
            const Target* nt = targets ? &(*targets)[ti] : nullptr;
            const double* inc = nt ? nt->inc : o->body_inc[t.body] + 6 * k;
            const double* p;
            const double* Rd;
            double p_buf[3], R_buf[9];
            frame_target(t, nt, fraction, p, Rd, p_buf, R_buf);
            const double* pf = o->kin->frame_translation(t.frame);
            const double* Rf = o->kin->frame_rotation(t.frame);
            if (!t.rows.empty()) {  // a mask keeping some axes: row by row
                double lg[3] = {0.0, 0.0, 0.0};
                if (t.orientation) {
                    double M[9];  // R_d R_fᵀ
                    mul_transposed(Rd, 3, Rf, 3, M);
                    log3(M, lg);
                }
                for (size_t i = 0; i < t.rows.size(); ++i) {
                    const int a = t.rows[i];
                    const int row = off + static_cast<int>(i);
                    std::copy(jac + a * nv, jac + (a + 1) * nv,
                              out.J.begin() + static_cast<size_t>(row) * nv);
                    out.r[row] = inc[a];
                    out.e[row] = a < 3 ? p[a] - pf[a] : lg[a - 3];
                }
                continue;
            }
            int row = off;
            if (t.position) {
                std::copy(jac, jac + 3 * nv, out.J.begin() + static_cast<size_t>(row) * nv);
                for (int i = 0; i < 3; ++i) {
                    out.r[row + i] = inc[i];
                    out.e[row + i] = p[i] - pf[i];
                }
                row += 3;
            }
            if (t.orientation) {
                std::copy(jac + 3 * nv, jac + 6 * nv,
                          out.J.begin() + static_cast<size_t>(row) * nv);
                double M[9];  // R_d R_fᵀ
                mul_transposed(Rd, 3, Rf, 3, M);
                double lg[3];
                log3(M, lg);
                for (int i = 0; i < 3; ++i) {
                    out.r[row + i] = inc[3 + i];
                    out.e[row + i] = lg[i];
                }
            }
        } else if (t.kind == 2) {  // segment direction (segment.cpp)
            const Target* nt = targets ? &(*targets)[ti] : nullptr;
            const double* inc = nt ? nt->inc : o->body_inc[t.body] + 6 * k;
            const double* d;
            const double* Rd;
            double p_buf[3], R_buf[9];
            frame_target(t, nt, fraction, d, Rd, p_buf, R_buf);
            segment_direction_rows(o->kin->frame_translation(t.frame),
                                   o->kin->frame_translation(t.frame_end),
                                   o->jacobian(t.frame), o->jacobian(t.frame_end), nv, d, inc,
                                   &out.J[static_cast<size_t>(off) * nv], &out.r[off],
                                   &out.e[off]);
        } else {
            const int n = o->nj;
            for (int i = 0; i < n; ++i) {
                out.J[static_cast<size_t>(off + i) * nv + o->vi[i]] = 1.0;
                double e = t.posture_target[i] - o->observed[o->qi[i]];
                if (fraction >= 0.0) e += fraction * t.posture_increment[i];
                out.e[off + i] = e;
                out.r[off + i] = t.posture_increment[i];
            }
        }
    }
    out.fb.resize(m);
    for (int i = 0; i < m; ++i) out.fb[i] = spec.gains[i] * out.e[i];
    out.w = spec.weights;
    if (errors != nullptr) {
        const int g = static_cast<int>(spec.group_starts.size());
        for (int i = 0; i < g; ++i) {
            const int a = spec.group_starts[i];
            const int b = i + 1 < g ? spec.group_starts[i + 1] : m;
            double sq = 0.0;
            for (int r = a; r < b; ++r) sq += out.e[r] * out.e[r];
            errors->push_back(std::sqrt(sq));
        }
    }
    // inequalities: FramePointHeightDamper rows
    out.p = 0;
    out.A.clear();
    out.b.clear();
    out.c.clear();
    out.yielding = 0;
    out.capsules_near = false;
    if (inequalities == Inequalities::none) return;
    for (int di : spec.dampers) {
        const DamperSpec& d = o->dampers[di];
        if (d.kind == 2) continue;  // after the others (collide.cpp)
        if (d.kind == 1) {  // segment between two frame origins against a sphere
            const double* p0 = o->kin->frame_translation(d.frame);
            const double* p1 = o->kin->frame_translation(d.frame_end);
            double seg[3], rel[3];
            for (int i = 0; i < 3; ++i) {
                seg[i] = p1[i] - p0[i];
                rel[i] = d.centre[i] - p0[i];
            }
            const double length2 = seg[0] * seg[0] + seg[1] * seg[1] + seg[2] * seg[2];
            double t = 0.0;
            if (!(length2 < 1e-18)) {
                t = (rel[0] * seg[0] + rel[1] * seg[1] + rel[2] * seg[2]) / length2;
                t = std::min(std::max(t, 0.0), 1.0);
            }
            double normal[3], dist2 = 0.0;
            for (int i = 0; i < 3; ++i) {
                normal[i] = p0[i] + t * seg[i] - d.centre[i];
                dist2 += normal[i] * normal[i];
            }
            const double centre_distance = std::sqrt(dist2);
            const double dist = centre_distance - d.radius;
            if (dist >= d.influence) continue;
            const double norm = std::max(centre_distance, 1e-12);
            for (double& v : normal) v /= norm;
            const double* J0 = o->jacobian(d.frame);
            const double* J1 = o->jacobian(d.frame_end);
            const size_t base = out.A.size();
            out.A.resize(base + nv);
            for (int c = 0; c < nv; ++c) {
                double v = 0.0;  // normal · ((1 − t) J0 + t J1) (linear rows)
                for (int i = 0; i < 3; ++i)
                    v += normal[i] * ((1.0 - t) * J0[i * nv + c] + t * J1[i * nv + c]);
                out.A[base + c] = -v;
            }
            out.b.push_back(d.damping * (dist - d.security) / (d.influence - d.security));
            out.c.push_back(0.0);
            ++out.p;
            continue;
        }
        double security = d.security, influence = d.influence;
        if (d.floor >= 0) {
            security = o->floors[d.floor][k];
            influence = security + d.band;
        }
        const double* Rf = o->kin->frame_rotation(d.frame);
        const double* pf = o->kin->frame_translation(d.frame);
        const int P = static_cast<int>(d.points.size() / 3);
        const double* jac = nullptr;
        for (int i = 0; i < P; ++i) {
            double arm[3];
            corner_arm(Rf, &d.points[3 * i], arm);
            const double h = arm[2] + (pf[2] - d.plane);
            if (!(h < influence)) continue;
            if (jac == nullptr) jac = o->jacobian(d.frame);
            // -(J_z + a_y J_wx - a_x J_wy), scaled
            const size_t base = out.A.size();
            out.A.resize(base + nv);
            for (int c = 0; c < nv; ++c) {
                double v = -1.0 * jac[2 * nv + c] + (-arm[1]) * jac[3 * nv + c] +
                           arm[0] * jac[4 * nv + c];
                out.A[base + c] = d.scale != 1.0 ? v * d.scale : v;
            }
            if (d.geometric) {
                out.b.push_back(0.0);
                out.c.push_back(d.scale * (h - security));
            } else {
                out.b.push_back(d.scale * d.damping * (h - security) / (influence - security));
                out.c.push_back(0.0);
            }
            ++out.p;
        }
    }
    // two link capsules (collide.cpp): the last rows, which may give way to level 1
    const int before = out.p;
    if (inequalities == Inequalities::no_capsules) {
        for (int di : spec.dampers)
            if (o->dampers[di].kind == 2 && capsule_pair_rows(*o, o->dampers[di], out, false)) {
                out.capsules_near = true;
                break;
            }
        return;
    }
    for (int di : spec.dampers)
        if (o->dampers[di].kind == 2) capsule_pair_rows(*o, o->dampers[di], out);
    out.yielding = out.p - before;
}

}  // namespace rt
