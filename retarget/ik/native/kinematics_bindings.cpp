// Python binding of rt::Kinematics (used by the tests and by retarget.ik.native_model).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <algorithm>
#include <chrono>
#include <vector>
#include <memory>
#include <string>

#include "kinematics.hpp"

namespace py = pybind11;

namespace {

using DArray = py::array_t<double, py::array::c_style | py::array::forcecast>;
using IArray = py::array_t<int, py::array::c_style | py::array::forcecast>;

void check_size(const py::array& a, py::ssize_t expected, const char* what) {
  if (a.size() != expected)
    throw py::value_error(std::string(what) + ": expected " + std::to_string(expected) +
                          " values, got " + std::to_string(a.size()));
}

std::unique_ptr<rt::Kinematics> make(const IArray& parents, const IArray& types, const DArray& axes,
                                     const DArray& joint_R, const DArray& joint_p,
                                     const IArray& idx_q, const IArray& idx_v, int nq, int nv,
                                     const IArray& frame_parents, const DArray& frame_R,
                                     const DArray& frame_p) {
  const py::ssize_t n = parents.size();
  const py::ssize_t nf = frame_parents.size();
  check_size(types, n, "types");
  check_size(axes, 3 * n, "axes");
  check_size(joint_R, 9 * n, "joint_R");
  check_size(joint_p, 3 * n, "joint_p");
  check_size(idx_q, n, "idx_q");
  check_size(idx_v, n, "idx_v");
  check_size(frame_R, 9 * nf, "frame_R");
  check_size(frame_p, 3 * nf, "frame_p");
  try {
    return std::make_unique<rt::Kinematics>(
        static_cast<int>(n), parents.data(), types.data(), axes.data(), joint_R.data(),
        joint_p.data(), idx_q.data(), idx_v.data(), nq, nv, static_cast<int>(nf),
        frame_parents.data(), frame_R.data(), frame_p.data());
  } catch (const std::invalid_argument& e) {
    throw py::value_error(e.what());
  }
}

void check_frame(const rt::Kinematics& k, int f) {
  if (f < 0 || f >= k.nframes())
    throw py::index_error("frame index " + std::to_string(f) + " out of range");
}

}  // namespace

void bind_kinematics(py::module_& m) {
  py::class_<rt::Kinematics, std::shared_ptr<rt::Kinematics>>(m, "Kinematics",
                             "Forward kinematics, LOCAL_WORLD_ALIGNED frame Jacobians, integrate "
                             "and difference of a pinocchio model (see kinematics.hpp).")
      .def(py::init(&make), py::arg("parents"), py::arg("types"), py::arg("axes"),
           py::arg("joint_R"), py::arg("joint_p"), py::arg("idx_q"), py::arg("idx_v"),
           py::arg("nq"), py::arg("nv"), py::arg("frame_parents"), py::arg("frame_R"),
           py::arg("frame_p"))
      .def_property_readonly("nq", &rt::Kinematics::nq)
      .def_property_readonly("nv", &rt::Kinematics::nv)
      .def_property_readonly("njoints", &rt::Kinematics::njoints)
      .def_property_readonly("nframes", &rt::Kinematics::nframes)
      .def(
          "forward",
          [](rt::Kinematics& k, const DArray& q) {
            check_size(q, k.nq(), "q");
            k.forward(q.data());
          },
          py::arg("q"), "Placements and joint Jacobian columns at q.")
      .def(
          "frame_pose",
          [](const rt::Kinematics& k, int f) {
            check_frame(k, f);
            DArray R({3, 3});
            DArray p(3);
            const double* r = k.frame_rotation(f);
            const double* t = k.frame_translation(f);
            std::copy(r, r + 9, R.mutable_data());
            std::copy(t, t + 3, p.mutable_data());
            return py::make_tuple(R, p);
          },
          py::arg("f"), "(R (3, 3), p (3,)) of registered frame f after forward().")
      .def(
          "frame_jacobian",
          [](const rt::Kinematics& k, int f) {
            check_frame(k, f);
            DArray J({6, k.nv()});
            k.frame_jacobian(f, J.mutable_data());
            return J;
          },
          py::arg("f"), "(6, nv) LOCAL_WORLD_ALIGNED Jacobian of registered frame f.")
      .def(
          "frame_jacobian_rows",
          [](const rt::Kinematics& k, int f, int r0, int r1) {
            check_frame(k, f);
            if (r0 < 0 || r1 > 6 || r0 > r1) throw py::value_error("need 0 <= r0 <= r1 <= 6");
            DArray J({r1 - r0, k.nv()});
            k.frame_jacobian_rows(f, r0, r1, J.mutable_data(), k.nv());
            return J;
          },
          py::arg("f"), py::arg("r0"), py::arg("r1"), "Rows r0..r1-1 of frame_jacobian(f).")
      .def(
          "frame_poses_rows",
          [](rt::Kinematics& k, const DArray& q) {
            if (q.ndim() != 2 || q.shape(1) != k.nq())
              throw py::value_error("q: expected (K, " + std::to_string(k.nq()) + ") rows");
            const py::ssize_t rows = q.shape(0), nf = k.nframes();
            DArray R({nf, rows, py::ssize_t(3), py::ssize_t(3)});
            DArray p({nf, rows, py::ssize_t(3)});
            double* Ro = R.mutable_data();
            double* po = p.mutable_data();
            const double* qd = q.data();
            {
              py::gil_scoped_release release;
              for (py::ssize_t r = 0; r < rows; ++r) {
                k.forward(qd + r * k.nq(), false);
                for (py::ssize_t f = 0; f < nf; ++f) {
                  const double* fr = k.frame_rotation(static_cast<int>(f));
                  const double* ft = k.frame_translation(static_cast<int>(f));
                  std::copy(fr, fr + 9, Ro + (f * rows + r) * 9);
                  std::copy(ft, ft + 3, po + (f * rows + r) * 3);
                }
              }
            }
            return py::make_tuple(R, p);
          },
          py::arg("q"),
          "(R (F, K, 3, 3), p (F, K, 3)): the registered frames' world poses at each row of q "
          "(K, nq), placements only (no Jacobians; the last row's left in the object).")
      .def(
          "integrate",
          [](const rt::Kinematics& k, const DArray& q, const DArray& v) {
            check_size(q, k.nq(), "q");
            check_size(v, k.nv(), "v");
            DArray out(k.nq());
            k.integrate(q.data(), v.data(), out.mutable_data());
            return out;
          },
          py::arg("q"), py::arg("v"), "pinocchio.integrate(model, q, v).")
      .def(
          "difference",
          [](const rt::Kinematics& k, const DArray& q0, const DArray& q1) {
            check_size(q0, k.nq(), "q0");
            check_size(q1, k.nq(), "q1");
            DArray out(k.nv());
            k.difference(q0.data(), q1.data(), out.mutable_data());
            return out;
          },
          py::arg("q0"), py::arg("q1"), "pinocchio.difference(model, q0, q1).")
      .def(
          "benchmark",
          [](rt::Kinematics& k, const DArray& q, const IArray& frames, int repeats) {
            check_size(q, k.nq(), "q");
            const int* f = frames.data();
            for (py::ssize_t i = 0; i < frames.size(); ++i) check_frame(k, f[i]);
            std::vector<double> J(6 * static_cast<std::size_t>(k.nv()));
            double sink = 0.0;
            const auto t0 = std::chrono::steady_clock::now();
            for (int r = 0; r < repeats; ++r) {
              k.forward(q.data());
              for (py::ssize_t i = 0; i < frames.size(); ++i) {
                k.frame_jacobian(f[i], J.data());
                sink += J[r % J.size()];
              }
            }
            const auto t1 = std::chrono::steady_clock::now();
            if (sink == 0.123456789) py::print("");  // keep the loop from being optimised away
            return std::chrono::duration<double>(t1 - t0).count() / std::max(repeats, 1);
          },
          py::arg("q"), py::arg("frames"), py::arg("repeats"),
          "Seconds per forward(q) + frame_jacobian(f) for each f in frames, timed in C++.");
}
