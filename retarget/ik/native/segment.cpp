// Segment-direction task rows (TaskSpec kind 2; see segment.hpp).
#include "segment.hpp"

#include <algorithm>
#include <cmath>

namespace rt {

void segment_direction_rows(const double* p_a, const double* p_b, const double* J_a,
                            const double* J_b, int nv, const double* target,
                            const double* increment, double* J, double* r, double* e) {
    double d[3];
    double L2 = 0.0;
    for (int i = 0; i < 3; ++i) {
        d[i] = p_b[i] - p_a[i];
        L2 += d[i] * d[i];
    }
    const double L = std::max(std::sqrt(L2), 1e-9);
    for (double& v : d) v /= L;
    double P[9];  // I - d dᵀ
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) P[3 * i + j] = (i == j ? 1.0 : 0.0) - d[i] * d[j];
    for (int i = 0; i < 3; ++i)
        for (int c = 0; c < nv; ++c) {
            double v = 0.0;
            for (int j = 0; j < 3; ++j) v += P[3 * i + j] * (J_b[j * nv + c] - J_a[j * nv + c]);
            J[static_cast<size_t>(i) * nv + c] = v / L;
        }
    double t[3];
    double tn = 0.0;
    for (int i = 0; i < 3; ++i) tn += target[i] * target[i];
    tn = std::sqrt(tn);
    for (int i = 0; i < 3; ++i) t[i] = tn > 1e-12 ? target[i] / tn : d[i];
    const double c = std::min(std::max(d[0] * t[0] + d[1] * t[1] + d[2] * t[2], -1.0), 1.0);
    double tangent[3];
    double sn = 0.0;
    for (int i = 0; i < 3; ++i) {
        tangent[i] = t[i] - c * d[i];
        sn += tangent[i] * tangent[i];
    }
    sn = std::sqrt(sn);
    const double angle = std::acos(c);
    for (int i = 0; i < 3; ++i) e[i] = sn > 1e-12 ? angle * tangent[i] / sn : 0.0;
    for (int i = 0; i < 3; ++i) {
        double v = 0.0;
        for (int j = 0; j < 3; ++j) v += P[3 * i + j] * increment[j];
        r[i] = v;
    }
}

}  // namespace rt
