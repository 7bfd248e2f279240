// The self-collision damper (DamperSpec kind 2): two capsules, each a segment fixed on a link
// plus a radius, kept apart by the velocity damper of Kanehiro et al. (SPEC §1): while their
// clearance d = |p_b − p_a| − r is below d_i,
//     −n·(J_pb − J_pa) Δq ≤ ξ (d − d_s) / (d_i − d_s) · T   and   ≤ d − d_s,
// each row scaled by d.scale (√weight: a soft damper's slack costs `weight` times more),
// p_a, p_b the closest points of the two segments (closed form), n = (p_b − p_a)/|p_b − p_a|.
// A bounding-sphere test comes first (the broad phase, on each capsule's axis placed once per
// kinematics pass; inline in step.hpp, where the rows of every pair are asked for): a far pair
// costs no call, no Jacobian and no row.
#include <algorithm>
#include <cmath>

#include "step.hpp"
#include "step_common.hpp"

namespace rt {

namespace {

/// The fastest a pair closer than its security distance is asked to part [m/s].
constexpr double RECOVERY_SPEED = 0.3;

inline double dot3(const double* a, const double* b) {
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

/// The world position of local point `p` of a frame at (R, t).
inline void place(const double* R, const double* t, const double* p, double* out) {
    for (int i = 0; i < 3; ++i)
        out[i] = t[i] + R[3 * i] * p[0] + R[3 * i + 1] * p[1] + R[3 * i + 2] * p[2];
}

}  // namespace

void segment_closest(const double* p0, const double* p1, const double* q0, const double* q1,
                     double& s, double& t) {
    // Ericson, Real-Time Collision Detection, 5.1.9: min over s, t in [0, 1] of
    // |p0 + s (p1 − p0) − q0 − t (q1 − q0)|
    double d1[3], d2[3], r[3];
    for (int i = 0; i < 3; ++i) {
        d1[i] = p1[i] - p0[i];
        d2[i] = q1[i] - q0[i];
        r[i] = p0[i] - q0[i];
    }
    const double a = dot3(d1, d1), e = dot3(d2, d2), f = dot3(d2, r);
    constexpr double tiny = 1e-18;
    if (a <= tiny && e <= tiny) {
        s = t = 0.0;
        return;
    }
    if (a <= tiny) {
        s = 0.0;
        t = std::clamp(f / e, 0.0, 1.0);
        return;
    }
    const double c = dot3(d1, r);
    if (e <= tiny) {
        t = 0.0;
        s = std::clamp(-c / a, 0.0, 1.0);
        return;
    }
    const double b = dot3(d1, d2);
    const double denom = a * e - b * b;
    s = denom > tiny * a * e ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
    t = (b * s + f) / e;
    if (t < 0.0) {
        t = 0.0;
        s = std::clamp(-c / a, 0.0, 1.0);
    } else if (t > 1.0) {
        t = 1.0;
        s = std::clamp((b - c) / a, 0.0, 1.0);
    }
}

void Native::place_capsule(int c) {
    double* w = &capsule_cache[10 * static_cast<size_t>(c)];
    const Capsule& k = capsules[c];
    const double* R = kin->frame_rotation(k.frame);
    const double* t = kin->frame_translation(k.frame);
    place(R, t, &k.ends[0], w);
    place(R, t, &k.ends[3], w + 3);
    double length2 = 0.0;
    for (int i = 0; i < 3; ++i) {
        w[6 + i] = 0.5 * (w[i] + w[3 + i]);
        length2 += (w[3 + i] - w[i]) * (w[3 + i] - w[i]);
    }
    w[9] = 0.5 * std::sqrt(length2);
    capsule_stamp[c] = stamp;
}

bool capsule_pair_near(Native& o, const DamperSpec& d, const double* wa, const double* wb,
                       Rows& out, bool rows) {
    // past the broad phase (capsule_pair_rows, step.hpp): the closest points of the two axes
    const double* a0 = wa;
    const double* a1 = wa + 3;
    const double* b0 = wb;
    const double* b1 = wb + 3;
    const double* ta = o.kin->frame_translation(d.frame);
    const double* tb = o.kin->frame_translation(d.frame_end);
    double s, t;
    segment_closest(a0, a1, b0, b1, s, t);
    double pa[3], pb[3], n[3];
    for (int i = 0; i < 3; ++i) {
        pa[i] = a0[i] + s * (a1[i] - a0[i]);
        pb[i] = b0[i] + t * (b1[i] - b0[i]);
        n[i] = pb[i] - pa[i];
    }
    const double centre_distance = std::sqrt(dot3(n, n));
    const double dist = centre_distance - d.radius;
    if (!(dist < d.influence)) return false;
    if (centre_distance > 1e-12) {
        for (double& v : n) v /= centre_distance;
    } else {  // the axes cross: push along the line between the segments' midpoints
        for (int i = 0; i < 3; ++i) n[i] = 0.5 * (b0[i] + b1[i] - a0[i] - a1[i]);
        const double norm = std::sqrt(dot3(n, n));
        if (norm < 1e-12) return false;
        for (double& v : n) v /= norm;
    }
    if (!rows) return true;
    // v_p = J_v + ω × (p − o): n·v_p = n·J_v + ((p − o) × n)·J_ω
    double ra[3], rb[3], ma[3], mb[3];
    for (int i = 0; i < 3; ++i) {
        ra[i] = pa[i] - ta[i];
        rb[i] = pb[i] - tb[i];
    }
    detail::cross(ra, n, ma);
    detail::cross(rb, n, mb);
    const int nv = o.nv;
    const double* Ja = o.jacobian(d.frame);
    const double* Jb = o.jacobian(d.frame_end);
    const size_t base = out.A.size();
    out.A.resize(base + nv);
    for (int c = 0; c < nv; ++c) {
        double vb = 0.0, va = 0.0;
        for (int i = 0; i < 3; ++i) {
            vb += n[i] * Jb[i * nv + c] + mb[i] * Jb[(3 + i) * nv + c];
            va += n[i] * Ja[i * nv + c] + ma[i] * Ja[(3 + i) * nv + c];
        }
        out.A[base + c] = -d.scale * (vb - va);
    }
    // closer than d_s (a step that gave way): part at the damper's pace, no faster than
    // RECOVERY_SPEED (the gap row below still asks the gap back within the step)
    const double gap = dist - d.security;
    out.b.push_back(d.scale *
                    std::max(d.damping * gap / (d.influence - d.security), -RECOVERY_SPEED));
    out.c.push_back(0.0);
    ++out.p;
    // the same row bounded by the gap itself, −J_d Δq ≤ d − d_s: a long step (large T) may not
    // close more than the gap however much time it is given (ξ T / (d_i − d_s) > 1)
    out.A.resize(base + 2 * static_cast<size_t>(nv));
    std::copy(out.A.begin() + base, out.A.begin() + base + nv, out.A.begin() + base + nv);
    out.b.push_back(0.0);
    out.c.push_back(d.scale * gap);
    ++out.p;
    return true;
}

}  // namespace rt
