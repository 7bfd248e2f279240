// The solved path sampled on the output grid k T_s (retarget.ik.timing.resample_to_grid): one pass
// over the rows instead of numpy's gathers of (K, J) temporaries. Each row is computed as the
// numpy version computes it (same operations, same order; the 3x3 products summed left to right).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

namespace py = pybind11;

namespace {

using DArray = py::array_t<double, py::array::c_style | py::array::forcecast>;
using LArray = py::array_t<long long, py::array::c_style | py::array::forcecast>;

/// (3, 3) row-major rotation of a unit quaternion (x, y, z, w) (integration.quaternion_to_matrix).
void quaternion_to_matrix(const double* q, double* R) {
    const double x = q[0], y = q[1], z = q[2], w = q[3];
    R[0] = 1 - 2 * (y * y + z * z);
    R[1] = 2 * (x * y - z * w);
    R[2] = 2 * (x * z + y * w);
    R[3] = 2 * (x * y + z * w);
    R[4] = 1 - 2 * (x * x + z * z);
    R[5] = 2 * (y * z - x * w);
    R[6] = 2 * (x * z - y * w);
    R[7] = 2 * (y * z + x * w);
    R[8] = 1 - 2 * (x * x + y * y);
}

/// Quaternion (x, y, z, w), w >= 0, of a rotation (integration.matrix_to_quaternion).
void matrix_to_quaternion(const double* m, double* q) {
    const double tr = (m[0] + m[4]) + m[8];
    const double cand[4] = {1 + 2 * m[0] - tr, 1 + 2 * m[4] - tr, 1 + 2 * m[8] - tr, 1 + tr};
    int k = 0;  // numpy's argmax: the first of equal maxima
    for (int i = 1; i < 4; ++i)
        if (cand[i] > cand[k]) k = i;
    const double s = std::sqrt(std::max(cand[k], 1e-300)) * 2.0;
    if (k == 3) {
        q[0] = (m[7] - m[5]) / s;
        q[1] = (m[2] - m[6]) / s;
        q[2] = (m[3] - m[1]) / s;
        q[3] = s / 4;
    } else if (k == 0) {
        q[0] = s / 4;
        q[1] = (m[1] + m[3]) / s;
        q[2] = (m[2] + m[6]) / s;
        q[3] = (m[7] - m[5]) / s;
    } else if (k == 1) {
        q[0] = (m[1] + m[3]) / s;
        q[1] = s / 4;
        q[2] = (m[5] + m[7]) / s;
        q[3] = (m[2] - m[6]) / s;
    } else {
        q[0] = (m[2] + m[6]) / s;
        q[1] = (m[5] + m[7]) / s;
        q[2] = s / 4;
        q[3] = (m[3] - m[1]) / s;
    }
    if (q[3] < 0)
        for (int i = 0; i < 4; ++i) q[i] *= -1.0;
    const double norm = std::sqrt(((q[0] * q[0] + q[1] * q[1]) + q[2] * q[2]) + q[3] * q[3]);
    for (int i = 0; i < 4; ++i) q[i] /= norm;
}

/// M exp6([ν, ω]) of a pose (p, R) (integration.integrate_base_batch over se3_exp and so3_exp).
void integrate_base(const double* p, const double* R, const double* twist, double* p_out,
                    double* R_out) {
    const double* nu = twist;
    const double x = twist[3], y = twist[4], z = twist[5];
    const double sq = x * x + y * y + z * z;
    const double theta = std::sqrt(sq);
    const bool small = theta < 1e-8;
    const double safe = small ? 1.0 : theta;
    const double sine = std::sin(safe), cosine = std::cos(safe);
    const double a = small ? 1.0 - sq / 6.0 : sine / safe;
    const double b = small ? 0.5 - sq / 24.0 : (1.0 - cosine) / (safe * safe);
    const double c = small ? 1.0 / 6.0 - sq / 120.0 : (safe - sine) / (safe * safe * safe);
    double E[9];
    const double bxy = b * x * y, bxz = b * x * z, byz = b * y * z;
    E[0] = 1.0 - b * (y * y + z * z);
    E[4] = 1.0 - b * (x * x + z * z);
    E[8] = 1.0 - b * (x * x + y * y);
    E[1] = bxy - a * z;
    E[3] = bxy + a * z;
    E[2] = bxz + a * y;
    E[6] = bxz - a * y;
    E[5] = byz - a * x;
    E[7] = byz + a * x;
    // dp = ν + b ω×ν + c ω×(ω×ν)
    const double once[3] = {y * nu[2] - z * nu[1], z * nu[0] - x * nu[2], x * nu[1] - y * nu[0]};
    const double twice[3] = {y * once[2] - z * once[1], z * once[0] - x * once[2],
                             x * once[1] - y * once[0]};
    double dp[3];
    for (int i = 0; i < 3; ++i) dp[i] = nu[i] + b * once[i] + c * twice[i];
    for (int i = 0; i < 3; ++i)
        p_out[i] = p[i] + ((R[3 * i] * dp[0] + R[3 * i + 1] * dp[1]) + R[3 * i + 2] * dp[2]);
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            R_out[3 * i + j] =
                (R[3 * i] * E[j] + R[3 * i + 1] * E[3 + j]) + R[3 * i + 2] * E[6 + j];
}

void require(bool ok, const std::string& what) {
    if (!ok) throw py::value_error("resample_grid: " + what);
}

/// See retarget.ik.timing.resample_to_grid (the docstring there); returns (times, base
/// positions, base quaternions, joints, velocities).
py::tuple resample_grid(const DArray& configurations, const DArray& durations, double period,
                        const DArray& midpoints, const DArray& increments, const LArray& q_index,
                        const LArray& v_index, const DArray& lower, const DArray& upper,
                        bool floating_base) {
    require(configurations.ndim() == 2, "configurations must be (S + 1, nq)");
    const py::ssize_t S = durations.size();
    const py::ssize_t nq = configurations.shape(1);
    require(configurations.shape(0) == S + 1, "configurations must have one row more than steps");
    const py::ssize_t J = q_index.size();
    require(v_index.size() == J && lower.size() == J && upper.size() == J, "joint sizes differ");
    const bool curved = midpoints.size() > 0;
    const py::ssize_t nv = curved ? midpoints.shape(1) : 0;                  // midpoint row width
    const py::ssize_t ni = increments.size() ? increments.shape(1) : 0;     // increment row width
    require(!curved || (midpoints.ndim() == 2 && midpoints.shape(0) == S),
            "midpoints must be (S, nv)");
    require(!curved || nv >= 6 || !floating_base, "midpoints must be (S, nv)");
    require(!floating_base || S == 0 || (increments.ndim() == 2 && increments.shape(0) == S &&
                                         increments.shape(1) >= 6),
            "a floating base needs increments (S, nv)");
    const double* cfg = configurations.data();
    const double* dur = durations.data();
    const long long* qi = q_index.data();
    const long long* vi = v_index.data();
    for (py::ssize_t j = 0; j < J; ++j)
        require(qi[j] >= 0 && qi[j] < nq && (!curved || (vi[j] >= 0 && vi[j] < nv)),
                "joint index out of range");
    std::vector<double> knots(S + 1, 0.0);
    for (py::ssize_t s = 0; s < S; ++s) knots[s + 1] = knots[s] + dur[s];
    const double total = knots[S];
    const py::ssize_t K = static_cast<py::ssize_t>(std::ceil(total / period - 1e-9)) + 1;
    DArray times(K), joints({K, J}), velocities({K, J}), base_p({K, py::ssize_t(3)}),
        base_q({K, py::ssize_t(4)});
    double* t = times.mutable_data();
    double* th = joints.mutable_data();
    double* vel = velocities.mutable_data();
    double* bp = base_p.mutable_data();
    double* bq = base_q.mutable_data();
    const double* mid = curved ? midpoints.data() : nullptr;
    const double* inc = increments.size() ? increments.data() : nullptr;
    const double* lo = lower.data();
    const double* hi = upper.data();
    const bool base = floating_base && S > 0;
    py::ssize_t step = 0;  // knots[step] <= t < knots[step + 1] (searchsorted right, clipped)
    for (py::ssize_t k = 0; k < K; ++k) {
        const double tk = static_cast<double>(k) * period;
        t[k] = tk;
        while (step + 1 <= S && knots[step + 1] <= tk) ++step;
        const py::ssize_t s = std::min(step, std::max<py::ssize_t>(S - 1, 0));
        double frac = 0.0, full = 0.0, bulge = 0.0;
        if (S > 0) {
            frac = (tk - knots[s]) / std::max(dur[s], 1e-300);
            frac = std::min(std::max(frac, 0.0), 1.0);
            full = curved ? frac * (2.0 * frac - 1.0) : frac;
            bulge = curved ? 4.0 * frac * (1.0 - frac) : 0.0;
        }
        double* row = th + k * J;
        if (k == K - 1 || S == 0) {
            for (py::ssize_t j = 0; j < J; ++j) row[j] = cfg[S * nq + qi[j]];
        } else {
            const double* c0 = cfg + s * nq;
            const double* c1 = c0 + nq;
            for (py::ssize_t j = 0; j < J; ++j) {
                double v = c0[qi[j]] + full * (c1[qi[j]] - c0[qi[j]]);
                if (curved) {
                    v += bulge * mid[s * nv + vi[j]];
                    v = std::min(std::max(v, lo[j]), hi[j]);  // np.clip
                }
                row[j] = v;
            }
        }
        if (base) {
            if (k == K - 1) {
                const double* c = cfg + S * nq;
                std::copy(c, c + 3, bp + 3 * k);
                double R[9];
                quaternion_to_matrix(c + 3, R);
                matrix_to_quaternion(R, bq + 4 * k);
            } else {
                const double* c = cfg + s * nq;
                double R[9], R_new[9], twist[6];
                quaternion_to_matrix(c + 3, R);
                for (int i = 0; i < 6; ++i) {
                    twist[i] = full * inc[s * ni + i];
                    if (curved) twist[i] = twist[i] + bulge * mid[s * nv + i];
                }
                integrate_base(c, R, twist, bp + 3 * k, R_new);
                matrix_to_quaternion(R_new, bq + 4 * k);
            }
        } else {
            std::fill(bp + 3 * k, bp + 3 * k + 3, 0.0);
            const double identity[4] = {0.0, 0.0, 0.0, 1.0};
            std::copy(identity, identity + 4, bq + 4 * k);
        }
    }
    std::fill(vel, vel + K * J, 0.0);
    if (K > 1) {
        for (py::ssize_t k = 0; k + 1 < K; ++k)
            for (py::ssize_t j = 0; j < J; ++j)
                vel[k * J + j] = (th[(k + 1) * J + j] - th[k * J + j]) / period;
        std::copy(vel + (K - 2) * J, vel + (K - 1) * J, vel + (K - 1) * J);
    }
    return py::make_tuple(times, base_p, base_q, joints, velocities);
}

}  // namespace

void bind_grid(py::module_& m) {
    m.def("resample_grid", &resample_grid, py::arg("configurations"), py::arg("durations"),
          py::arg("period"), py::arg("midpoints"), py::arg("increments"), py::arg("q_index"),
          py::arg("v_index"), py::arg("lower"), py::arg("upper"), py::arg("floating_base"),
          "retarget.ik.timing.resample_to_grid in one pass over the rows (midpoints, increments: "
          "empty arrays for none).");
}
