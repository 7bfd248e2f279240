// Python bindings of the compiled step (retarget/ik/native_step.py builds and drives them).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <cstdint>
#include <stdexcept>

#include "qp.hpp"
#include "step.hpp"

namespace py = pybind11;
using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

namespace {

std::vector<double> to_vector(const Array& a) {
    return std::vector<double>(a.data(), a.data() + a.size());
}

py::array_t<double> to_array(const std::vector<double>& v) {
    py::array_t<double> out(static_cast<py::ssize_t>(v.size()));
    std::copy(v.begin(), v.end(), out.mutable_data());
    return out;
}

}  // namespace

void bind_step(py::module_& m) {
    using namespace rt;
    py::class_<TaskSpec>(m, "TaskSpec")
        .def(py::init<>())
        .def_readwrite("kind", &TaskSpec::kind)
        .def_readwrite("frame", &TaskSpec::frame)
        .def_readwrite("frame_end", &TaskSpec::frame_end)
        .def_readwrite("body", &TaskSpec::body)
        .def_readwrite("position", &TaskSpec::position)
        .def_readwrite("orientation", &TaskSpec::orientation)
        .def_readwrite("rows", &TaskSpec::rows)
        .def_readwrite("offset", &TaskSpec::offset)
        .def_readwrite("dim", &TaskSpec::dim)
        .def_readwrite("posture_target", &TaskSpec::posture_target)
        .def_readwrite("posture_increment", &TaskSpec::posture_increment);
    py::class_<DamperSpec>(m, "DamperSpec")
        .def(py::init<>())
        .def_readwrite("kind", &DamperSpec::kind)
        .def_readwrite("frame", &DamperSpec::frame)
        .def_readwrite("frame_end", &DamperSpec::frame_end)
        .def_readwrite("centre", &DamperSpec::centre)
        .def_readwrite("radius", &DamperSpec::radius)
        .def_readwrite("points", &DamperSpec::points)
        .def_readwrite("plane", &DamperSpec::plane)
        .def_readwrite("influence", &DamperSpec::influence)
        .def_readwrite("security", &DamperSpec::security)
        .def_readwrite("damping", &DamperSpec::damping)
        .def_readwrite("scale", &DamperSpec::scale)
        .def_readwrite("geometric", &DamperSpec::geometric)
        .def_readwrite("floor", &DamperSpec::floor)
        .def_readwrite("band", &DamperSpec::band);
    py::class_<LevelSpec>(m, "LevelSpec")
        .def(py::init<>())
        .def_readwrite("tasks", &LevelSpec::tasks)
        .def_readwrite("size", &LevelSpec::size)
        .def_readwrite("weights", &LevelSpec::weights)
        .def_readwrite("gains", &LevelSpec::gains)
        .def_readwrite("group_starts", &LevelSpec::group_starts);
    py::class_<Settings>(m, "Settings", "retarget.ik.solver.SolverSettings, field for field.")
        .def(py::init<>())
        .def_readwrite("method", &Settings::method)
        .def_readwrite("qp_solver", &Settings::qp_solver)
        .def_readwrite("min_step_duration", &Settings::min_step_duration)
        .def_readwrite("max_step_duration", &Settings::max_step_duration)
        .def_readwrite("fixed_step_duration", &Settings::fixed_step_duration)
        .def_readwrite("regularization", &Settings::regularization)
        .def_readwrite("root_regularization", &Settings::root_regularization)
        .def_readwrite("time_weight", &Settings::time_weight)
        .def_readwrite("slack_weight", &Settings::slack_weight)
        .def_readwrite("level1_slack_weight", &Settings::level1_slack_weight)
        .def_readwrite("position_limit_gain", &Settings::position_limit_gain)
        .def_readwrite("root_velocity_limit", &Settings::root_velocity_limit)
        .def_readwrite("root_angular_velocity_limit", &Settings::root_angular_velocity_limit)
        .def_readwrite("control_period", &Settings::control_period)
        .def_readwrite("modulation", &Settings::modulation)
        .def_readwrite("carry_rounding", &Settings::carry_rounding)
        .def_readwrite("corrective_solve", &Settings::corrective_solve)
        .def_readwrite("corrective_headroom", &Settings::corrective_headroom)
        .def_readwrite("corrective_iterations", &Settings::corrective_iterations)
        .def_readwrite("corrective_tolerance", &Settings::corrective_tolerance)
        .def_readwrite("corrective_extends_time", &Settings::corrective_extends_time)
        .def_readwrite("corrective_converged_step", &Settings::corrective_converged_step)
        .def_readwrite("midpoint_correction", &Settings::midpoint_correction)
        .def_readwrite("soft_correction", &Settings::soft_correction)
        .def_readwrite("feedback", &Settings::feedback)
        .def_readwrite("max_joint_step", &Settings::max_joint_step)
        .def_readwrite("level1_miss", &Settings::level1_miss)
        .def("unsupported", &Settings::unsupported,
             "The first setting the compiled step does not support, as name=value ('': none).");
    py::class_<SolverState>(m, "SolverState",
                            "What a mode's solver carries from one step to the next.")
        .def(py::init<>())
        .def_readwrite("try_nominal", &SolverState::try_nominal)
        .def_readwrite("velocity_watch", &SolverState::velocity_watch)
        .def_readwrite("qp_time", &SolverState::qp_time)
        .def_readwrite("grid_ticks", &SolverState::grid_ticks);
    py::class_<Native, std::shared_ptr<Native>>(m, "Native")
        .def(py::init([](std::shared_ptr<Kinematics> kin, Settings settings,
                         std::vector<int> q_index, std::vector<int> v_index, const Array& lower,
                         const Array& upper, const Array& velocity) {
                 return std::make_shared<Native>(std::move(kin), std::move(settings),
                                                 std::move(q_index), std::move(v_index),
                                                 to_vector(lower), to_vector(upper),
                                                 to_vector(velocity));
             }),
             "The compiled step over a kinematics model (see retarget/ik/native_step.py).")
        .def(
            "add_damper",
            [](Native& n, DamperSpec d) { return n.add_damper(std::move(d)); },
            "Register a damper; returns its index.")
        .def(
            "add_body",
            [](Native& n, const Array& p, const Array& R, const Array& inc, bool paired) {
                // the caller keeps these (C-contiguous float64) arrays alive
                n.body_p.push_back(p.data());
                n.body_R.push_back(R.data());
                n.body_inc.push_back(inc.data());
                n.body_pair.push_back(paired ? 2 : 1);
                return static_cast<int>(n.body_p.size()) - 1;
            },
            "Register a body's target table: (S+1, 3) positions, (S+1, 3, 3) rotations, (S, 6) "
            "increments (paired: (S, 2, 3), (S, 2, 3, 3), each step's targets at k and k + 1); "
            "returns its index. The arrays must stay alive and unchanged.")
        .def(
            "add_floor",
            [](Native& n, const Array& floor) {
                n.floors.push_back(floor.data());
                return static_cast<int>(n.floors.size()) - 1;
            },
            "Register a per-step security distance table (S,); returns its index.")
        .def(
            "add_mode",
            [](Native& n, LevelSpec l1, LevelSpec l2, std::vector<int> ineq,
               std::vector<int> soft) {
                n.modes.push_back(std::make_unique<ModeSolver>(
                    &n, std::move(l1), std::move(l2), std::move(ineq), std::move(soft)));
                return static_cast<int>(n.modes.size()) - 1;
            },
            "Add the solver of one mode; returns its index.")
        .def(
            "step",
            [](Native& n, int mode, int k, const Array& q, double epsilon) {
                StepOut out;
                n.step_index = k;
                n.modes.at(mode)->step(q.data(), epsilon, out);
                py::object midpoint = py::none();
                if (!out.midpoint.empty()) midpoint = to_array(out.midpoint);
                return py::make_tuple(to_array(out.increment), out.step_duration_qp,
                                      out.step_duration, out.fallback, to_array(out.errors),
                                      out.solve_time, out.qp_count, midpoint,
                                      to_array(out.configuration), out.bend, out.ticks);
            },
            "Step k of mode `mode` from q: (increment, T, duration, fallback, errors, solve_time, "
            "qp_count, midpoint (None: not corrected), configuration after the step, bend, ticks).")
        .def(
            "set_path",
            [](Native& n, std::vector<int> modes, std::vector<double> epsilon,
               std::vector<int> retry, double split_bend, std::vector<std::vector<int>> columns,
               int width, bool has_epsilon) {
                n.path_has_epsilon = has_epsilon;
                n.path_modes = std::move(modes);
                n.path_epsilon = std::move(epsilon);
                n.path_retry = std::move(retry);
                n.split_bend = split_bend;
                n.error_columns = std::move(columns);
                n.error_width = width;
            },
            "The path for run(): per step its mode, ε [s] and retry mode (-1: none), the split "
            "bend (<= 0: none), per mode the column of each error group among `width` names, "
            "whether ε is the path's own (else the settings': not divided among sub-steps).")
        .def(
            "run",
            [](Native& n, int k0, int max_steps, py::array_t<double, py::array::c_style> q) {
                RunOut out;
                n.run(k0, max_steps, q.mutable_data(), out);
                const py::ssize_t c = out.count;
                auto block = [c](const std::vector<double>& v, py::ssize_t width) {
                    py::array_t<double> a({c, width});
                    std::copy(v.begin(), v.end(), a.mutable_data());
                    return a;
                };
                auto flags = [c](const std::vector<unsigned char>& v) {
                    py::array_t<bool> a(c);
                    std::copy(v.begin(), v.end(), a.mutable_data());
                    return a;
                };
                py::array_t<bool> fallback = flags(out.fallback);
                auto ints = [c](const std::vector<int>& v) {
                    py::array_t<std::int64_t> a(c);
                    std::copy(v.begin(), v.end(), a.mutable_data());
                    return a;
                };
                return py::make_tuple(
                    out.steps, c, block(out.increments, n.nv), block(out.midpoints, n.nv),
                    block(out.configurations, n.nq), to_array(out.T), to_array(out.duration),
                    to_array(out.solve_time), fallback, ints(out.qp_count),
                    block(out.errors, n.error_width), ints(out.owner), ints(out.mode),
                    to_array(out.epsilon), ints(out.ticks), flags(out.has_midpoint));
            },
            "Solve the path's steps from k0 on (at most max_steps), q (float64, C order) updated "
            "in place: (path steps done, solved rows, increments, midpoints, configurations after "
            "each, T, durations, solve times, fallback, QP counts, start errors, path step of "
            "each row, its mode, its ε, its ticks, whether it has a corrected midpoint).")
        .def(
            "set_qp_backend",
            [](Native& n, py::object solve) {
                if (solve.is_none()) {
                    n.qp_backend = nullptr;
                    return;
                }
                n.qp_backend = [solve](const double* H, const double* f, const double* C, int nx,
                                       int m, const double* rl, const double* ru,
                                       const double* xl, const double* xu, double* x) {
                    auto vec = [](const double* v, int k) {
                        py::array_t<double> a(k);
                        std::copy(v, v + k, a.mutable_data());
                        return a;
                    };
                    py::array_t<double> Hm({nx, nx});
                    std::copy(H, H + static_cast<size_t>(nx) * nx, Hm.mutable_data());
                    py::array_t<double> Cm({m, nx});
                    if (m) std::copy(C, C + static_cast<size_t>(m) * nx, Cm.mutable_data());
                    py::object out = solve(Hm, vec(f, nx), Cm, vec(rl, m), vec(ru, m),
                                           vec(xl, nx), vec(xu, nx));
                    if (out.is_none()) return false;
                    Array sol = out.cast<Array>();
                    if (sol.size() != nx) return false;
                    std::copy(sol.data(), sol.data() + nx, x);
                    for (int i = 0; i < nx; ++i)
                        if (!std::isfinite(x[i])) return false;
                    return true;
                };
            },
            "Solve the step's QPs with solve(H, f, C, row_lower, row_upper, x_lower, x_upper) -> x "
            "or None (min 1/2 x'Hx + f'x, row_lower <= C x <= row_upper, x_lower <= x <= x_upper) "
            "instead of the vendored DAQP; None: back to DAQP.")
        .def(
            "set_frame_target",
            [](Native& n, int mode, int level, int task, const Array& p_now, const Array& R_now,
               const Array& p_next, const Array& R_next, const Array& inc) {
                ModeSolver& solver = *n.modes.at(mode);
                std::vector<Target>& given = level == 1 ? solver.given1 : solver.given2;
                given.resize(solver.level(level).tasks.size());
                Target& t = given.at(task);
                if (p_now.size() != 3 || R_now.size() != 9 || p_next.size() != 3 ||
                    R_next.size() != 9 || inc.size() != 6)
                    throw std::invalid_argument("a frame target is (3,), (3, 3), (3,), (3, 3), (6,)");
                std::copy(p_now.data(), p_now.data() + 3, t.p_now);
                std::copy(R_now.data(), R_now.data() + 9, t.R_now);
                std::copy(p_next.data(), p_next.data() + 3, t.p_next);
                std::copy(R_next.data(), R_next.data() + 9, t.R_next);
                std::copy(inc.data(), inc.data() + 6, t.inc);
                solver.given_targets = true;
            },
            "Targets of frame task `task` of a mode's level for its next steps (instead of the "
            "tables): position and rotation at k and k + 1, the 6-D increment [dp, dtheta].")
        .def(
            "set_posture_target",
            [](Native& n, int mode, int level, int task, std::vector<double> target,
               std::vector<double> increment) {
                TaskSpec& t = n.modes.at(mode)->level(level).tasks.at(task);
                if (t.kind != 1 || target.size() != t.posture_target.size() ||
                    increment.size() != t.posture_target.size())
                    throw std::invalid_argument("not a posture task, or not one angle per joint");
                t.posture_target = std::move(target);
                t.posture_increment = std::move(increment);
            },
            "Reference angles of posture task `task` at k and their increment to k + 1 [rad].")
        .def(
            "set_damper_distances",
            [](Native& n, int damper, double security, double influence) {
                DamperSpec& d = n.dampers.at(damper);
                d.security = security;
                d.influence = influence;
            },
            "Security and influence distances of a registered damper [m].")
        .def(
            "correct",
            [](Native& n, int mode, int k, const Array& q, const Array& applied,
               std::optional<double> duration, bool include_soft, double fraction) -> py::object {
                if (q.size() != n.nq || applied.size() != n.nv)
                    throw std::invalid_argument("q must have nq entries, applied nv");
                n.step_index = k;
                std::vector<double> a(applied.data(), applied.data() + n.nv), delta;
                if (!n.modes.at(mode)->correct(q.data(), a, fraction, duration, delta,
                                               include_soft))
                    return py::none();
                return to_array(delta);
            },
            "The corrective solve of a mode from q + applied (duration [s]: the velocity budget "
            "of the whole step, None: none): delta at q + applied, or None.")
        .def(
            "rows",
            [](Native& n, int mode, int level, int k, const Array& q, double fraction) {
                if (level != 1 && level != 2) throw std::invalid_argument("level must be 1 or 2");
                if (q.size() != n.nq) throw std::invalid_argument("q must have nq entries");
                Rows r;
                n.step_index = k;
                n.modes.at(mode)->rows(q.data(), level, fraction, r);
                auto matrix = [&n](const std::vector<double>& v, py::ssize_t rows) {
                    py::array_t<double> a({rows, static_cast<py::ssize_t>(n.nv)});
                    std::copy(v.begin(), v.end(), a.mutable_data());
                    return a;
                };
                return py::make_tuple(matrix(r.J, r.m), to_array(r.e), to_array(r.r),
                                      to_array(r.fb), to_array(r.w), matrix(r.A, r.p),
                                      to_array(r.b), to_array(r.c));
            },
            "Stacked rows of level 1 or 2 of a mode at q, path step k (fraction < 0: errors to "
            "sample k, else to k + fraction): (J, e, dr, K e, weights, A, b, c) with the "
            "inequalities A dq <= b T + c.")
        .def(
            "state", [](const Native& n, int mode) { return n.modes.at(mode)->state; },
            "The carried state of a mode's solver (a copy).")
        .def(
            "set_state",
            [](Native& n, int mode, const SolverState& state) {
                ModeSolver& solver = *n.modes.at(mode);
                if (state.velocity_watch.size() != solver.state.velocity_watch.size())
                    throw std::invalid_argument("velocity_watch must have one entry per joint");
                solver.state = state;
            },
            "Set the carried state of a mode's solver.");
    m.def(
        "daqp_solve",
        [](const Array& H, const Array& f, const Array& C, const Array& lower, const Array& upper,
           const Array& x_lower, const Array& x_upper) -> py::object {
            const py::ssize_t n = f.size(), m = lower.size();
            if (H.size() != n * n || C.size() != m * n || upper.size() != m ||
                x_lower.size() != n || x_upper.size() != n)
                throw std::invalid_argument(
                    "daqp_solve: H (n, n), f (n,), C (m, n), lower/upper (m,), x_lower/x_upper (n,)");
            std::vector<double> x(static_cast<size_t>(n), 0.0);
            if (!daqp_solve(H.data(), f.data(), C.data(), static_cast<int>(n),
                            static_cast<int>(m), lower.data(), upper.data(), x_lower.data(),
                            x_upper.data(), x.data()))
                return py::none();
            return to_array(x);
        },
        "The compiled step's QP (qp.hpp, the vendored DAQP): min x'Hx/2 + f'x, lower <= C x <= "
        "upper, x_lower <= x <= x_upper; x, or None where DAQP finds no solution.");
}
