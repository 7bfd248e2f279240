// The IK step, its one implementation: the decoupled QP of eq. 7 with its rare branches (level 1
// out of reach: the trust region widened, then level 1 as a heavily weighted slack; nothing
// admissible: standing still), the Newton corrections, the corrected midpoint, the control period
// (eqs. 10-11), and the path loop (retried and split steps). Sources by responsibility:
//   step.cpp        settings, the model, one mode's step (ModeSolver::step)
//   rows.cpp        every task and constraint kind's rows (ModeSolver::stack)
//   decoupled.cpp   the QP of eq. 7: position/velocity/root bounds, closed form, fallback
//   correction.cpp  the corrective solves and the corrected midpoint
//   path.cpp        the path loop (Native::run), split steps
// Driven from Python by retarget/ik/native_step.py (bindings: step_bindings.cpp).
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "kinematics.hpp"

namespace rt {

/// One task's rows in a level. kind 0: frame task (position and/or orientation rows, world
/// aligned); kind 1: posture (the actuated joints towards reference angles); kind 2: segment
/// direction (the unit vector frame -> frame_end towards the table's positions, segment.cpp). A new kind (the next
/// issue's segment direction) is a kind number here, its rows in ModeSolver::stack (rows.cpp),
/// its fields set in retarget/ik/native_step.py (_build) and a finite-difference test in
/// tests/ik/test_native_rows.py.
struct TaskSpec {
    int kind = 0;
    int frame = -1;  // registered kinematics frame (kind 0; kind 2: the segment's start)
    int frame_end = -1;  // kind 2, segment direction: the segment's end frame (segment.cpp)
    int body = -1;   // target table row (kind 0)
    bool position = true;
    bool orientation = true;
    std::vector<int> rows;  // kept rows of [x, y, z, rx, ry, rz] (empty: the whole blocks above)
    int offset = 0;
    int dim = 0;
    std::vector<double> posture_target;     // (J,) [rad] (kind 1)
    std::vector<double> posture_increment;  // (J,) [rad] (kind 1)
};

/// A velocity damper. kind 0, FramePointHeightDamper: points of a frame kept above a plane;
/// kind 1, SegmentSphereDamper: the segment between two frames' origins kept off a sphere;
/// kind 2, CapsulePairDamper: two link capsules kept apart (collide.cpp; `points` the segment
/// ends [a0, a1] in `frame`, [b0, b1] in `frame_end`, `radius` the sum of their radii).
struct DamperSpec {
    int kind = 0;
    int frame = -1;
    int frame_end = -1;           // kind 1: the segment's other end
    std::vector<double> centre;   // kind 1: (3,) sphere centre [m]
    double radius = 0.0;          // kind 1 [m]
    std::vector<double> points;  // (P, 3) in the frame [m]
    double plane = 0.0;
    double influence = 0.02;
    double security = 0.0;
    double damping = 0.5;
    double scale = 1.0;  // sqrt(weight)
    bool geometric = false;
    int floor = -1;       // per-step security distance table (-1: fixed)
    double band = 0.0;    // influence = security + band with a floor table
    int capsule_a = -1, capsule_b = -1;  // kind 2: its two Native::capsules (Native::add_damper)
};

/// A capsule's axis, a segment fixed on a link (collide.cpp): its ends in the frame [m]. The
/// pairs of one capsule share it, so its world ends are placed once per kinematics pass.
struct Capsule {
    int frame = -1;
    double ends[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
};

/// Which inequality rows ModeSolver::stack builds.
enum class Inequalities {
    all,        // every damper's rows
    no_capsules,  // not the self-collision rows: only whether some pair is within its influence
                  // distance (Rows::capsules_near)
    none,       // no inequality rows (the task rows and errors only)
};

struct LevelSpec {
    std::vector<TaskSpec> tasks;
    int size = 0;
    std::vector<double> weights;  // (m,)
    std::vector<double> gains;    // (m,)
    std::vector<int> group_starts;
    std::vector<int> dampers;  // indices into Native::dampers
};

/// Stacked rows of a level at one configuration (solver.py's _Level).
struct Rows {
    int m = 0, p = 0;
    std::vector<double> J, r, fb, w, e;  // (m, nv), (m,) x4
    std::vector<double> A, b, c;         // (p, nv), (p,), (p,)
    int yielding = 0;  // the last rows of A: self-collision rows that give way to level 1
    bool capsules_near = false;  // Inequalities::no_capsules: a self-collision pair had rows
};

/// retarget.ik.solver.SolverSettings, field for field (built from it by
/// retarget.ik.native_step.native_settings); `unsupported` names what the compiled step does not do.
struct Settings {
    std::string method = "decoupled";
    std::string qp_solver = "daqp";
    double min_step_duration = 1e-3;  // ε [s]
    double max_step_duration = 10.0;  // T_max [s]
    double fixed_step_duration = 1e-2;
    double regularization = 1e-4;
    double root_regularization = 1e-4;
    double time_weight = 1.0;
    double slack_weight = 1e4;
    double level1_slack_weight = 1e8;  // α₁ of the level-1 fallback
    double position_limit_gain = 0.5;
    std::optional<double> root_velocity_limit;
    std::optional<double> root_angular_velocity_limit;  // none: root_velocity_limit
    std::optional<double> control_period;
    bool modulation = true;
    bool carry_rounding = false;
    bool corrective_solve = true;
    double corrective_headroom = 0.02;
    int corrective_iterations = 1;
    double corrective_tolerance = 1e-9;
    bool corrective_extends_time = false;
    double corrective_converged_step = 0.0;
    bool midpoint_correction = false;
    bool soft_correction = false;
    std::string feedback = "T";
    std::optional<double> max_joint_step;
    std::optional<double> level1_miss;

    /// The first setting the compiled step does not support, as "name=value" (empty: none).
    std::string unsupported() const;
};

/// What a mode's solver carries from one step to the next (retarget.ik.solver.SolverState).
struct SolverState {
    bool try_nominal = true;                  // try the closed-form nominal step first
    std::vector<bool> velocity_watch;         // joints whose velocity rows the next QP includes
    double qp_time = 0.0;                     // cumulative QP time (carry rounding) [s]
    int grid_ticks = 0;                       // control ticks given so far (carry rounding)
};

/// A frame task's targets for one (sub-)step when they are not the table's rows k and k + 1
/// (FrameTask.narrow): positions [m], rotations (row-major), the 6-D increment [Δp, Δθ].
struct Target {
    double p_now[3], R_now[9], p_next[3], R_next[9], inc[6];
};

/// Result of a step (StepResult's fields).
struct StepOut {
    std::vector<double> increment, midpoint, errors, configuration;
    double step_duration_qp = 0.0, step_duration = 0.0, solve_time = 0.0;
    double bend = 0.0;  // max |midpoint − increment / 2|
    bool fallback = false;
    int qp_count = 0;
    int ticks = 1;  // n of eq. 10 (1 without a control period)
};

/// Solved steps of Native::run: path steps k0 .. k0 + steps - 1, as `count` solved rows (a split
/// path step is several rows, each with its path step in `owner`).
struct RunOut {
    int count = 0;
    int steps = 0;
    std::vector<int> owner, mode;  // (count,) path step, mode that solved it
    std::vector<int> ticks;        // (count,) n of eq. 10
    std::vector<unsigned char> has_midpoint;  // (count,) a corrected midpoint (else Δq / 2)
    std::vector<double> epsilon;   // (count,) ε of the row [s] (NaN: the path has none)
    std::vector<double> increments, midpoints, configurations;  // (count, nv), (count, nv), (count, nq)
    std::vector<double> T, duration, solve_time;                // (count,)
    std::vector<double> errors;  // (count, error width): each step's start errors, NaN if absent
    std::vector<unsigned char> fallback;
    std::vector<int> qp_count;
};

class Native;

/// Kind 2's rows, if the capsules are within the influence distance (collide.cpp); with
/// `rows` false none are added. True: within the influence distance. Inline (below Native): the
/// broad phase, which most pairs end in; capsule_pair_near the rest.
inline bool capsule_pair_rows(Native& o, const DamperSpec& d, Rows& out, bool rows = true);
/// capsule_pair_rows past the broad phase, `wa`, `wb` the two capsules' Native::capsule_world.
bool capsule_pair_near(Native& o, const DamperSpec& d, const double* wa, const double* wb,
                       Rows& out, bool rows);
/// Closest points p0 + s (p1 − p0), q0 + t (q1 − q0) of two segments, s, t in [0, 1].
void segment_closest(const double* p0, const double* p1, const double* q0, const double* q1,
                     double& s, double& t);

/// The solver of one foot-contact mode.
class ModeSolver {
public:
    ModeSolver(Native* owner, LevelSpec level1, LevelSpec level2, std::vector<int> inequalities,
               std::vector<int> soft_inequalities);
    /// Step from q (the step index and targets: Native::step_index, narrowed targets if set).
    void step(const double* q, double epsilon, StepOut& out);
    /// Sub-steps path step k is to be split into (1: kept), for a step `res` from q bending by
    /// more than split_bend (tracking._split_count).
    int split_count(const double* q, const StepOut& res, double split_bend);
    /// Path step k from q as `count` sub-steps (tracking._split_step): their results in `subs`.
    void split_step(const double* q, int count, double epsilon, std::vector<StepOut>& subs);
    /// The stacked rows of level 1 or 2 at q (targets of Native::step_index; fraction < 0: the
    /// error to sample k, else to k + fraction): what a step's QP is built from.
    void rows(const double* q, int level, double fraction, Rows& out);

    SolverState state;

private:
    Native* o;
    LevelSpec l1spec, l2spec;
    bool heights_checkable;
    // per-step state
    Rows end_level;
    bool has_end_level = false, end_level_exact = false;
    double level1_error = 0.0;
    std::vector<double> corrected_at;
    // per task of level 1 / level 2: narrowed targets of a sub-step (used while `narrowed`)
    bool narrowed = false;
    std::vector<Target> narrow1, narrow2;
    std::vector<double> qp_velocity;  // velocity limits of the main QP, (1 − headroom) q̇± [rad/s]

public:
    /// Targets given from outside (set_frame_target) instead of the tables: then every step
    /// reads its frame targets from `given1` / `given2` (per task of level 1 / 2).
    bool given_targets = false;
    std::vector<Target> given1, given2;
    LevelSpec& level(int l) { return l == 1 ? l1spec : l2spec; }

private:

    void stack(const LevelSpec& spec, double fraction, Rows& out, std::vector<double>* errors,
               Inequalities inequalities = Inequalities::all);
    void frame_target(const TaskSpec& t, const Target* nt, double fraction, const double*& p,
                      const double*& R, double p_buf[3], double R_buf[9]) const;
    void narrow(const LevelSpec& spec, std::vector<Target>& out, double start, double stop,
                const std::vector<std::vector<double>>* origins);
    void position_bounds(const double* theta, double trust, std::vector<double>& lo,
                         std::vector<double>& hi) const;
    // returns true when level 1 fell back to its slack
    bool solve_decoupled(const Rows& l1, const Rows& l2, const double* theta, double eps,
                         std::vector<double>& dq, double& T, int& extra);
    bool solve_nominal(const std::vector<double>& H, int n, const std::vector<double>& f,
                       const Rows& l1, const std::vector<double>& lo,
                       const std::vector<double>& hi, double eps, std::vector<double>& dq);
    bool solve_screened(const std::vector<double>& H, const std::vector<double>& f, int n,
                        const Rows& l1, const Rows& l2, const std::vector<double>& xl,
                        const std::vector<double>& xu, double eps, std::vector<double>& x,
                        int& count);
public:
    /// The corrective solve from q ⊕ applied: δ removing level 1's error to k + fraction within
    /// the joint bounds (and the velocity budget over `duration`), of small Q-norm (include_soft:
    /// the soft tasks' errors in the cost too). False: nothing to correct, or no δ fits.
    bool correct(const double* q, const std::vector<double>& applied, double fraction,
                 std::optional<double> duration, std::vector<double>& delta,
                 bool include_soft = false);

private:
    bool min_norm(const double* J, int m, int ncols, const double* error, const double* Qinv,
                  double* out) const;
    bool min_norm_within_bounds(const Rows& l1, const std::vector<double>& lower,
                                const std::vector<double>& upper, std::vector<double>& delta);
    void compose(const double* q, const double* at, const double* correction, double* out);
    void midpoint(const double* q, const Rows& start, const std::vector<double>& applied,
                  std::vector<double>& out, int& qp_extra);
    bool clear_of_floor(const double* q, const double* tangent);
};

/// The robot, its target tables and one solver per mode.
class Native {
public:
    /// Throws std::invalid_argument naming a setting the compiled step does not support.
    Native(std::shared_ptr<Kinematics> kin, Settings settings, std::vector<int> q_index,
           std::vector<int> v_index, std::vector<double> lower, std::vector<double> upper,
           std::vector<double> velocity);

    std::shared_ptr<Kinematics> kin;
    Settings s;
    int nq, nv, nj;
    std::vector<int> qi, vi;
    std::vector<double> lower, upper, velocity;
    std::vector<double> Q, Qinv;      // (nv,) regularisation diagonal and its inverse
    std::vector<DamperSpec> dampers;
    std::vector<Capsule> capsules;
    /// Register a damper (a kind 2's two capsules among `capsules`, shared with its other
    /// pairs); returns its index.
    int add_damper(DamperSpec d);
    /// Capsule c's world axis at the current kinematics pass: [a0 (3), a1 (3), centre (3),
    /// half length] [m] (placed by place_capsule, collide.cpp, once per pass).
    const double* capsule_world(int c) {
        if (capsule_stamp[c] != stamp) place_capsule(c);
        return &capsule_cache[10 * static_cast<size_t>(c)];
    }
    // per body: (S+1, 3), (S+1, 3, 3), (S, 6); with body_pair 2: (S, 2, 3), (S, 2, 3, 3), (S, 6),
    // each step's own pair of targets (k, k + 1)
    std::vector<const double*> body_p, body_R, body_inc;
    std::vector<int> body_pair;
    std::vector<const double*> floors;                    // (S,)
    std::vector<std::unique_ptr<ModeSolver>> modes;
    int step_index = 0;
    /// posture task's observed configuration (q of the step's start)
    std::vector<double> observed;

    // the path (Native::run): per step its mode, ε [s], retry mode (-1: none); split_bend (<= 0:
    // none); per mode the column of each of its error groups among error_width names
    std::vector<int> path_modes, path_retry;
    std::vector<double> path_epsilon;
    double split_bend = 0.0;
    std::vector<std::vector<int>> error_columns;
    int error_width = 0;

    /// Solve path steps k0, k0 + 1, ... (at most max_steps) from q (updated): each in its mode,
    /// again in its retry mode where it falls back, split into sub-steps where it bends beyond
    /// split_bend and its output rows would leave level 1 (tracking.track_path).
    void run(int k0, int max_steps, double* q, RunOut& out);
    bool path_has_epsilon = true;

    /// A QP solve of daqp_solve's form (qp.hpp); the vendored DAQP unless qp_backend is set.
    using QPBackend = std::function<bool(const double*, const double*, const double*, int, int,
                                         const double*, const double*, const double*,
                                         const double*, double*)>;
    QPBackend qp_backend;
    bool solve_qp(const double* H, const double* f, const double* C, int n, int m,
                  const double* row_lower, const double* row_upper, const double* x_lower,
                  const double* x_upper, double* x) const;

    // frame Jacobians cached per kinematics pass
    const double* jacobian(int frame);
    void forward(const double* q);

private:
    std::vector<std::vector<double>> jac_cache;
    std::vector<int> jac_stamp;
    std::vector<double> capsule_cache;  // per capsule: capsule_world's 10 values
    std::vector<int> capsule_stamp;
    int stamp = 0;
    void place_capsule(int c);
};

inline bool capsule_pair_rows(Native& o, const DamperSpec& d, Rows& out, bool rows) {
    // d.points: the segment ends in their frames, [a0, a1] in d.frame, [b0, b1] in d.frame_end
    // (o.capsules[d.capsule_a], [d.capsule_b], placed once per kinematics pass);
    // d.radius: the two radii's sum [m]
    const double* wa = o.capsule_world(d.capsule_a);
    const double* wb = o.capsule_world(d.capsule_b);
    // broad phase: the spheres around the two segments
    double gap2 = 0.0;
    for (int i = 0; i < 3; ++i) gap2 += (wa[6 + i] - wb[6 + i]) * (wa[6 + i] - wb[6 + i]);
    const double reach = wa[9] + wb[9] + d.radius + d.influence;
    if (gap2 >= reach * reach) return false;
    return capsule_pair_near(o, d, wa, wb, out, rows);
}

}  // namespace rt
