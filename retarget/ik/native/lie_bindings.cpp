// Batched SO(3) exponential of retarget/ik/integration.py (so3_exp, so3_exp_times): the same
// arithmetic as its numpy formula, row by row, without numpy's temporaries and one BLAS call per
// 3x3 product (a target table's refinement exponentiates every step of every body).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cmath>
#include <string>

namespace py = pybind11;

namespace {

using DArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

/// out = A B for row-major 3x3 matrices, each entry summed as numpy's matmul (OpenBLAS dgemm)
/// sums it: fused multiply-adds over k = 0, 1, 2 from +0.
inline void mul_fused(const double* A, const double* B, double* out) {
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            out[3 * i + j] =
                std::fma(A[3 * i + 2], B[6 + j],
                         std::fma(A[3 * i + 1], B[3 + j], std::fma(A[3 * i], B[j], 0.0)));
}

/// R = exp([w]x) as integration.so3_exp forms it: θ = ‖w‖ (its squares summed left to right),
/// a = sin θ / θ, b = (1 − cos θ) / θ² (their series below 1e-8), R = (I + a K) + b (K K).
inline void so3_exp_row(const double* w, double* R) {
    const double theta = std::sqrt((w[0] * w[0] + w[1] * w[1]) + w[2] * w[2]);
    const bool small = theta < 1e-8;
    const double safe = small ? 1.0 : theta;
    const double square = theta * theta;
    const double a = small ? 1.0 - square / 6.0 : std::sin(safe) / safe;
    const double b = small ? 0.5 - square / 24.0 : (1.0 - std::cos(safe)) / (safe * safe);
    // skew(w): its diagonal +0, the others as integration.skew writes them
    const double K[9] = {0.0, -w[2], w[1], w[2], 0.0, -w[0], -w[1], w[0], 0.0};
    double KK[9];
    mul_fused(K, K, KK);
    for (int i = 0; i < 9; ++i) R[i] = ((i % 4 == 0 ? 1.0 : 0.0) + a * K[i]) + b * KK[i];
}

DArray so3_exp_rows(const DArray& omega) {
    if (omega.ndim() != 2 || omega.shape(1) != 3)
        throw py::value_error("omega: expected (N, 3) rotation vectors");
    const py::ssize_t rows = omega.shape(0);
    DArray out({rows, py::ssize_t(3), py::ssize_t(3)});
    const double* w = omega.data();
    double* R = out.mutable_data();
    for (py::ssize_t r = 0; r < rows; ++r) so3_exp_row(w + 3 * r, R + 9 * r);
    return out;
}

DArray so3_exp_times_rows(const DArray& omega, const DArray& rotations) {
    if (omega.ndim() != 2 || omega.shape(1) != 3)
        throw py::value_error("omega: expected (N, 3) rotation vectors");
    const py::ssize_t rows = omega.shape(0);
    if (rotations.ndim() != 3 || rotations.shape(0) != rows || rotations.shape(1) != 3 ||
        rotations.shape(2) != 3)
        throw py::value_error("rotations: expected (" + std::to_string(rows) + ", 3, 3)");
    DArray out({rows, py::ssize_t(3), py::ssize_t(3)});
    const double* w = omega.data();
    const double* B = rotations.data();
    double* R = out.mutable_data();
    double E[9];
    for (py::ssize_t r = 0; r < rows; ++r) {
        so3_exp_row(w + 3 * r, E);
        mul_fused(E, B + 9 * r, R + 9 * r);
    }
    return out;
}

}  // namespace

void bind_lie(py::module_& m) {
    m.def("so3_exp_rows", &so3_exp_rows, py::arg("omega"),
          "(N, 3, 3) exp([w]x) of (N, 3) rotation vectors [rad] (integration.so3_exp's "
          "arithmetic).");
    m.def("so3_exp_times_rows", &so3_exp_times_rows, py::arg("omega"), py::arg("rotations"),
          "(N, 3, 3) exp([w]x) R of (N, 3) rotation vectors [rad] and (N, 3, 3) rotations "
          "(integration.so3_exp_times's arithmetic).");
}
