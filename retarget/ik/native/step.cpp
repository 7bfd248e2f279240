// The compiled IK step (see step.hpp); each function mirrors the retarget/ik/solver.py function
// of the same name, whose docstrings give the maths.
#include "step.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "qp.hpp"
#include "so3.hpp"

namespace rt {

namespace {

constexpr double INF = std::numeric_limits<double>::infinity();
constexpr double BOUND_TOLERANCE = 1e-10;  // solver._BOUND_TOLERANCE
constexpr int BOUND_ROUNDS = 3;            // solver._BOUND_ROUNDS
constexpr double WATCH_FRACTION = 0.25;    // solver._WATCH_FRACTION
constexpr double TRUST_WIDENING = 4.0;     // solver._TRUST_WIDENING
constexpr double SPLIT_TOLERANCE = 1e-4;   // tracking.SPLIT_TOLERANCE [m or rad]
constexpr int MAX_SPLIT = 8;               // tracking.MAX_SPLIT

/// Solve the (n, n) row-major system A x = b in place (Gaussian elimination, partial pivoting);
/// false when A is singular.
bool solve_linear(double* A, int n, double* b) {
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
int discretize_step(double T, double Ts, int minimum) {
    const int n = static_cast<int>(std::ceil(T / Ts - 0.5 - 1e-9));
    return std::max(minimum, n);
}

/// In-place lower Cholesky of the (n, n) row-major SPD matrix A (upper triangle ignored).
bool cholesky(double* A, int n) {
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
void cholesky_solve(const double* L, int n, double* b, int k) {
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
void corner_arm(const double R[9], const double p[3], double arm[3]) {
    for (int r = 0; r < 3; ++r) arm[r] = R[3 * r] * p[0] + R[3 * r + 1] * p[1] + R[3 * r + 2] * p[2];
}

}  // namespace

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

const double* Native::jacobian(int frame) {
    if (jac_stamp[frame] != stamp) {
        kin->frame_jacobian(frame, jac_cache[frame].data());
        jac_stamp[frame] = stamp;
    }
    return jac_cache[frame].data();
}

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

// ---------------------------------------------------------------------------------- ModeSolver
ModeSolver::ModeSolver(Native* owner, LevelSpec level1, LevelSpec level2,
                       std::vector<int> inequalities, std::vector<int> soft_inequalities)
    : o(owner), l1spec(std::move(level1)), l2spec(std::move(level2)) {
    l1spec.dampers = std::move(inequalities);
    l2spec.dampers = std::move(soft_inequalities);
    // the shortcut midpoint can verify every level-1 inequality (sole corners) cheaply
    heights_checkable = true;
    for (int d : l1spec.dampers)
        heights_checkable = heights_checkable && o->dampers.at(d).kind == 0 &&
                            o->dampers.at(d).geometric;
    state.velocity_watch.assign(o->nj, true);
    // part of every velocity limit kept free for the corrective solve
    const double headroom =
        o->s.corrective_solve && !l1spec.tasks.empty() ? o->s.corrective_headroom : 0.0;
    qp_velocity.resize(o->nj);
    for (int j = 0; j < o->nj; ++j) qp_velocity[j] = o->velocity[j] * (1.0 - headroom);
    corrected_at.assign(o->nq, 0.0);
}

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
        if (t.kind != 0) continue;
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
        if (origins != nullptr && !(*origins)[i].empty()) {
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
                       std::vector<double>* errors) {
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
    for (int di : spec.dampers) {
        const DamperSpec& d = o->dampers[di];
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
}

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
            C[static_cast<size_t>(row) * n + i] = 1.0;
            C[static_cast<size_t>(row) * n + iT] = -1.0 * root_limit;
            upper[row] = 0.0;
            C[static_cast<size_t>(mid) * n + i] = 1.0;
            C[static_cast<size_t>(mid) * n + iT] = root_limit;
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
    H.assign(static_cast<size_t>(n) * n, 0.0);
    f.assign(n, 0.0);
    for (int i = 0; i < nv; ++i) H[static_cast<size_t>(i) * n + i] = o->Q[i];
    H[static_cast<size_t>(iT) * n + iT] = s.time_weight;
    const int m2 = l2.m;
    if (m2) {
        WJ.assign(static_cast<size_t>(m2) * nv, 0.0);
        rhs.assign(m2, 0.0);
        for (int r = 0; r < m2; ++r) {
            const double W = s.slack_weight * l2.w[r];
            for (int c = 0; c < nv; ++c)
                WJ[static_cast<size_t>(r) * nv + c] = W * l2.J[static_cast<size_t>(r) * nv + c];
            // eq. 7's K₂e₂T (its T terms below), or K₂e₂ε: the feedback of a step at the
            // nominal pace, so a persistent soft-task error does not make a longer step cheaper
            rhs[r] = feedback_T ? l2.r[r] : l2.r[r] + l2.fb[r] * eps;
        }
        // H[:nv,:nv] += J2ᵀ W J2; f -= (WJ)ᵀ rhs. Row by row (contiguous), skipping the zero
        // entries of J2 (a posture row has one): each sum still runs over the rows in order.
        JtWJ.assign(static_cast<size_t>(nv) * nv, 0.0);
        fsum.assign(nv, 0.0);
        for (int r = 0; r < m2; ++r) {
            const double* Jr = &l2.J[static_cast<size_t>(r) * nv];
            const double* WJr = &WJ[static_cast<size_t>(r) * nv];
            for (int a = 0; a < nv; ++a) {
                const double Ja = Jr[a];
                if (Ja == 0.0) continue;
                double* row = &JtWJ[static_cast<size_t>(a) * nv];
                for (int b = 0; b < nv; ++b) row[b] += Ja * WJr[b];
            }
            const double rr = rhs[r];
            for (int c = 0; c < nv; ++c) fsum[c] += WJr[c] * rr;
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
    if (state.try_nominal && !p2 && !feedback_T && !s.root_velocity_limit) {
        if (solve_nominal(H, n, f, l1, lo, hi, eps, dq)) {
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
    soft.p = l1.p;
    soft.A = l1.A;
    soft.b = l1.b;
    soft.c = l1.c;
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

bool ModeSolver::min_norm(const double* J, int m, int ncols, const double* error,
                          const double* Qinv, double* out) const {
    // Q⁻¹Jᵀ(JQ⁻¹Jᵀ)⁻¹ e
    static thread_local std::vector<double> G, y;
    G.assign(static_cast<size_t>(m) * m, 0.0);
    y.assign(error, error + m);
    for (int a = 0; a < m; ++a)
        for (int b = 0; b <= a; ++b) {
            double v = 0.0;
            for (int c = 0; c < ncols; ++c)
                v += J[static_cast<size_t>(a) * ncols + c] * Qinv[c] *
                     J[static_cast<size_t>(b) * ncols + c];
            G[a * m + b] = v;
            G[b * m + a] = v;
        }
    if (!cholesky(G.data(), m)) return false;
    cholesky_solve(G.data(), m, y.data(), 1);
    for (int c = 0; c < ncols; ++c) {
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
    stack(l1spec, fraction, l1, nullptr);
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
    // the cost: δᵀQδ, with the soft tasks α‖J₂δ − e₂‖² (include_soft)
    std::vector<double> H(static_cast<size_t>(nv) * nv, 0.0), f(nv, 0.0);
    for (int i = 0; i < nv; ++i) H[static_cast<size_t>(i) * nv + i] = o->Q[i];
    if (include_soft && !l2spec.tasks.empty()) {
        static thread_local Rows l2;
        stack(l2spec, fraction, l2, nullptr);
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
    std::vector<double> xl(nv, -INF), xu(nv, INF);
    for (int j = 0; j < nj; ++j) {
        xl[o->vi[j]] = jl[j];
        xu[o->vi[j]] = ju[j];
    }
    const int m = l1.m + p1;
    std::vector<double> C(static_cast<size_t>(m) * nv), lower(m), upper(m);
    std::copy(l1.J.begin(), l1.J.end(), C.begin());
    std::copy(l1.A.begin(), l1.A.end(), C.begin() + static_cast<size_t>(l1.m) * nv);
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
            if (within && (!(start.p || end.p) || clear_of_floor(q, out.data()))) {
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

int ModeSolver::split_count(const double* q, const StepOut& res, double split_bend) {
    // tracking._split_count: split when the quadratic through the midpoint takes a level-1 frame
    // further than SPLIT_TOLERANCE from its target at τ plus the share of the start error left
    if (!(res.bend > split_bend) || l1spec.tasks.empty()) return 1;
    const int nv = o->nv;
    static thread_local Rows rows;
    o->forward(q);
    stack(l1spec, -1.0, rows, nullptr);
    const std::vector<double> initial = rows.e;
    std::vector<double> path(nv), at(o->nq);
    for (double tau : {0.25, 0.75}) {
        for (int i = 0; i < nv; ++i)
            path[i] = 4.0 * tau * (1.0 - tau) * res.midpoint[i] +
                      tau * (2.0 * tau - 1.0) * res.increment[i];
        o->kin->integrate(q, path.data(), at.data());
        o->forward(at.data());
        stack(l1spec, tau, rows, nullptr);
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

void ModeSolver::rows(const double* q, int level, double fraction, Rows& out) {
    o->forward(q);
    std::copy(q, q + o->nq, o->observed.begin());
    stack(level == 1 ? l1spec : l2spec, fraction, out, nullptr);
}

}  // namespace rt
