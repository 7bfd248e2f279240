// Python binding of rt::StanceSolver (retarget/robot/stance.py builds and calls it).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <string>

#include "stance.hpp"

namespace py = pybind11;

namespace {

using DArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

void check_size(const DArray& a, py::ssize_t expected, const char* what) {
    if (a.size() != expected)
        throw py::value_error(std::string(what) + ": expected " + std::to_string(expected) +
                              " values, got " + std::to_string(a.size()));
}

}  // namespace

void bind_stance(py::module_& m) {
    using rt::StanceSolver;
    py::class_<StanceSolver>(m, "StanceSolver",
                             "StanceCheck.solve of retarget/robot/stance.py (see stance.hpp).")
        .def(py::init([](std::shared_ptr<rt::Kinematics> kin, int pelvis, std::vector<int> columns,
                         std::vector<int> q_index, std::vector<double> lower,
                         std::vector<double> upper, int root, int iterations, double max_step,
                         double damping, bool pelvis_pose) {
                 try {
                     return std::make_unique<StanceSolver>(
                         std::move(kin), pelvis, std::move(columns), std::move(q_index),
                         std::move(lower), std::move(upper), root, iterations, max_step, damping,
                         pelvis_pose);
                 } catch (const std::invalid_argument& e) {
                     throw py::value_error(e.what());
                 }
             }),
             py::arg("kinematics"), py::arg("pelvis"), py::arg("columns"), py::arg("q_index"),
             py::arg("lower"), py::arg("upper"), py::arg("root"), py::arg("iterations"),
             py::arg("max_step"), py::arg("damping"), py::arg("pelvis_pose") = false)
        .def_property_readonly("rows", &StanceSolver::rows)
        .def_property_readonly("last_iterations", &StanceSolver::last_iterations)
        .def(
            "set_pelvis_target",
            [](StanceSolver& s, const DArray& pose) {
                check_size(pose, 16, "pose");
                s.set_pelvis_target(pose.data());
            },
            py::arg("pose"), "The (4, 4) pelvis pose the pelvis_pose rows pull towards.")
        .def(
            "solve",
            [](StanceSolver& s, const DArray& start, const DArray& left, const DArray& right,
               const DArray& weights, double enough, double converged) {
                check_size(start, s.nq(), "start");
                check_size(left, 16, "left");
                check_size(right, 16, "right");
                check_size(weights, s.rows(), "weights");
                py::array_t<double> q(s.nq());
                std::copy(start.data(), start.data() + s.nq(), q.mutable_data());
                const double error = s.solve(q.mutable_data(), left.data(), right.data(),
                                             weights.data(), enough, converged);
                return py::make_tuple(q, error);
            },
            py::arg("start"), py::arg("left"), py::arg("right"), py::arg("weights"),
            py::arg("enough"), py::arg("converged"),
            "(q, error): StanceCheck.solve from `start` towards the (4, 4) foot poses.")
        .def(
            "hold_sequence",
            [](StanceSolver& s, const DArray& start, const DArray& feet, const DArray& pelvis,
               const DArray& weights, double enough, double converged) {
                check_size(start, s.nq(), "start");
                const py::ssize_t count = pelvis.ndim() == 3 ? pelvis.shape(0) : -1;
                if (count < 0 || pelvis.shape(1) != 4 || pelvis.shape(2) != 4)
                    throw py::value_error("pelvis: expected (N, 4, 4) poses");
                check_size(feet, count * 32, "feet");
                check_size(weights, count * s.rows(), "weights");
                py::array_t<double> q(s.nq());
                std::copy(start.data(), start.data() + s.nq(), q.mutable_data());
                py::array_t<double> pelvis_out({count, py::ssize_t(4), py::ssize_t(4)});
                py::array_t<double> feet_out({count, py::ssize_t(2), py::ssize_t(3)});
                try {
                    s.hold_sequence(q.mutable_data(), static_cast<int>(count), feet.data(),
                                    pelvis.data(), weights.data(), enough, converged,
                                    pelvis_out.mutable_data(), feet_out.mutable_data());
                } catch (const std::invalid_argument& e) {
                    throw py::value_error(e.what());
                }
                return py::make_tuple(q, pelvis_out, feet_out);
            },
            py::arg("start"), py::arg("feet"), py::arg("pelvis"), py::arg("weights"),
            py::arg("enough"), py::arg("converged"),
            "(q, pelvis (N, 4, 4), feet (N, 2, 3)): StanceCheck.hold_pelvis's frames, each solved "
            "from the previous one's configuration (the first from `start`); q: the last one's.");
}
