// SO(3) exponential and logarithm as pinocchio computes them (pinocchio/spatial/explog.hpp,
// log.hxx), on row-major 3x3 arrays.
#pragma once

#include <cmath>
#include <limits>

namespace rt {

/// pinocchio's TaylorSeriesExpansion<double>::precision<degree>(): eps^(1 / (degree + 1)).
inline double taylor_precision(int degree) {
    return std::pow(std::numeric_limits<double>::epsilon(), 1.0 / (degree + 1));
}

/// out = A Bᵀ for 3x3 blocks whose rows start every sa / sb entries (numpy's ``A @ B.T``; the sum
/// of each entry runs left to right, as Eigen's 3x3 product does).
inline void mul_transposed(const double* A, int sa, const double* B, int sb, double* out) {
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            out[3 * i + j] = (A[sa * i] * B[sb * j] + A[sa * i + 1] * B[sb * j + 1]) +
                             A[sa * i + 2] * B[sb * j + 2];
}

/// out = A B for row-major 3x3 matrices (sums left to right).
inline void mul(const double A[9], const double B[9], double out[9]) {
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            out[3 * i + j] =
                (A[3 * i] * B[j] + A[3 * i + 1] * B[3 + j]) + A[3 * i + 2] * B[6 + j];
}

/// R = exp([v]x) (pinocchio::exp3).
inline void exp3(const double v[3], double R[9]) {
    static const double eps = std::numeric_limits<double>::epsilon();
    static const double prec = taylor_precision(3);
    const double t2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2] + eps * eps;
    const double t = std::sqrt(t2);
    double st = std::sin(t), ct = std::cos(t);
    const double a_vxvx = t > prec ? (1 - ct) / t2 : 0.5 - t2 / 24;
    const double a_vx = t > prec ? st / t : 1 - t2 / 6;
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) R[3 * i + j] = a_vxvx * v[i] * v[j];
    R[1] -= a_vx * v[2];
    R[3] += a_vx * v[2];
    R[2] += a_vx * v[1];
    R[6] -= a_vx * v[1];
    R[5] -= a_vx * v[0];
    R[7] += a_vx * v[0];
    ct = t > prec ? ct : 1 - t2 / 2;
    R[0] += ct;
    R[4] += ct;
    R[8] += ct;
}

namespace detail {
inline void theta_axis(int i0, double val, const double R[9], double& angle, double axis[3]) {
    static const double eps = std::numeric_limits<double>::epsilon();
    const int i1 = (i0 + 1) % 3, i2 = (i0 + 2) % 3;
    auto at = [R](int i, int j) { return R[3 * i + j]; };
    const double s = std::sqrt(val + eps + eps * eps) * (at(i2, i1) >= at(i1, i2) ? 1.0 : -1.0);
    axis[i0] = s / 2;
    axis[i1] = 1 / (2 * s) * (at(i1, i0) + at(i0, i1));
    axis[i2] = 1 / (2 * s) * (at(i2, i0) + at(i0, i2));
    const double w = 1 / (2 * s) * (at(i2, i1) - at(i1, i2));
    const double n = std::sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
    angle = 2 * std::atan2(n, w);
    for (int k = 0; k < 3; ++k) axis[k] /= n;
}
}  // namespace detail

/// The rotation vector of R (pinocchio::log3, with its renormalisation and singular branch).
inline void log3(const double Rin[9], double out[3]) {
    static const double eps = std::numeric_limits<double>::epsilon();
    static const double prec = taylor_precision(2);
    static const double pi = 3.14159265358979323846;
    // renormalize_rotation_matrix: columns 0, 1 normalised, 2 = 0 x 1, 0 = 1 x 2
    double c0[3], c1[3], c2[3];
    for (int i = 0; i < 3; ++i) {
        c0[i] = Rin[3 * i];
        c1[i] = Rin[3 * i + 1];
    }
    const double n0 = std::sqrt(c0[0] * c0[0] + c0[1] * c0[1] + c0[2] * c0[2]);
    const double n1 = std::sqrt(c1[0] * c1[0] + c1[1] * c1[1] + c1[2] * c1[2]);
    for (int i = 0; i < 3; ++i) {
        c0[i] /= n0;
        c1[i] /= n1;
    }
    c2[0] = c0[1] * c1[2] - c0[2] * c1[1];
    c2[1] = c0[2] * c1[0] - c0[0] * c1[2];
    c2[2] = c0[0] * c1[1] - c0[1] * c1[0];
    c0[0] = c1[1] * c2[2] - c1[2] * c2[1];
    c0[1] = c1[2] * c2[0] - c1[0] * c2[2];
    c0[2] = c1[0] * c2[1] - c1[1] * c2[0];
    double R[9];
    for (int i = 0; i < 3; ++i) {
        R[3 * i] = c0[i];
        R[3 * i + 1] = c1[i];
        R[3 * i + 2] = c2[i];
    }
    const double tr = R[0] + R[4] + R[8];
    const double cos_value = (tr - 1) / 2;
    const double acos_expansion = std::sqrt(2 * (1 - cos_value) + eps * eps);
    const double theta = tr <= 3 - prec
                             ? (tr >= -1 + prec ? std::acos(cos_value) : pi - acos_expansion)
                             : acos_expansion;
    const double a[3] = {0.5 * (R[7] - R[5]), 0.5 * (R[2] - R[6]), 0.5 * (R[3] - R[1])};
    if (cos_value >= -1 + prec) {
        const double n2 = a[0] * a[0] + a[1] * a[1] + a[2] * a[2];
        const double t = theta >= prec ? theta / std::sin(theta)
                                       : 1.0 + n2 / 6 + n2 * n2 * 3 / 40;
        for (int k = 0; k < 3; ++k) out[k] = t * a[k];
        return;
    }
    double val[3], th[3], ax[3][3];
    for (int k = 0; k < 3; ++k) val[k] = 2 * R[4 * k] - tr + 1;
    for (int k = 0; k < 3; ++k) detail::theta_axis(k, val[k], R, th[k], ax[k]);
    const int pick = val[0] >= val[1] ? (val[0] >= val[2] ? 0 : 2) : (val[1] >= val[2] ? 1 : 2);
    for (int k = 0; k < 3; ++k) out[k] = th[pick] * ax[pick][k];
}

}  // namespace rt
