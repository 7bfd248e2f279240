// Kinematics of a pinocchio model, re-implemented without Eigen for the compiled IK step.
//
// Covers the joint types of the shipped humanoids (free-flyer root, revolute about a coordinate axis
// or an arbitrary unit axis, prismatic likewise). Every formula follows pinocchio 3.8 / Eigen 3.4 in
// the same order of operations, including the order in which Eigen's SSE2 kernels sum (3x3 products:
// rows 0-1 term by term, row 2 as a0 + (a1 + a2); 3-vector norms (a0 + a1) + a2; the SIMD quaternion
// product), so on x86-64 results are bitwise those of the pinocchio wheel (elsewhere within ulps):
//   forward        = pinocchio::computeJointJacobians + updateFramePlacements
//                    (liMi = jointPlacement * M_joint(q), oMi = oMi[parent] * liMi,
//                     oMf = oMi[parent] * frame.placement, data.J = oMi.act(S))
//   frame_jacobian = pinocchio::getFrameJacobian(..., LOCAL_WORLD_ALIGNED)
//   integrate      = pinocchio::integrate (free-flyer: quaternion::exp6, quaternion product,
//                    firstOrderNormalize; other joints: q + v)
//   difference     = pinocchio::difference (free-flyer: log6(quat0^-1 quat1, quat0^-1 (p1 - p0));
//                    other joints: q1 - q0)
// All storage is allocated by the constructor; nothing allocates afterwards.
// Matrices are row-major `double` arrays; rotations are 3x3, Jacobians (6, nv) with rows
// [v_x v_y v_z w_x w_y w_z].
#pragma once

#include <cmath>
#include <cstddef>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace rt {

/// Joint types, matching pinocchio's joint models.
enum JointType : int {
  kFreeFlyer = 0,           ///< JointModelFreeFlyer: q = [x y z qx qy qz qw], v = [v (local), w (local)]
  kRevolute = 1,            ///< JointModelRX / RY / RZ (axis must be e_x, e_y or e_z)
  kRevoluteUnaligned = 2,   ///< JointModelRevoluteUnaligned (unit axis)
  kPrismatic = 3,           ///< JointModelPX / PY / PZ (axis must be e_x, e_y or e_z)
  kPrismaticUnaligned = 4,  ///< JointModelPrismaticUnaligned (unit axis)
};

namespace detail {

constexpr double kEps = std::numeric_limits<double>::epsilon();

/// pinocchio's TaylorSeriesExpansion<double>::precision<degree>() = eps^(1/(degree+1)).
inline double taylor_precision(int degree) {
  return std::pow(kEps, 1.0 / double(degree + 1));
}

inline void cross(const double* a, const double* b, double* out) {
  out[0] = a[1] * b[2] - a[2] * b[1];
  out[1] = a[2] * b[0] - a[0] * b[2];
  out[2] = a[0] * b[1] - a[1] * b[0];
}

/// Eigen's fixed 3x3 (column-major) products with SSE2: rows 0 and 1 of the result are one packet,
/// accumulated term by term ((a0 + a1) + a2); row 2 is a scalar reduction (a0 + (a1 + a2)).
inline double row_sum3(int row, double a0, double a1, double a2) {
  return row < 2 ? (a0 + a1) + a2 : a0 + (a1 + a2);
}

/// Eigen's squaredNorm of a contiguous 3-vector with SSE2: one packet, then the tail.
inline double squared_norm3(const double* a) { return (a[0] * a[0] + a[1] * a[1]) + a[2] * a[2]; }

/// C = A B (3x3 row-major); no aliasing of C with A or B.
inline void mat_mul(const double* A, const double* B, double* C) {
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      C[3 * i + j] =
          row_sum3(i, A[3 * i] * B[j], A[3 * i + 1] * B[3 + j], A[3 * i + 2] * B[6 + j]);
}

/// A is the 3x3 identity exactly.
inline bool is_identity(const double* A) {
  for (int i = 0; i < 9; ++i)
    if (A[i] != (i % 4 == 0 ? 1.0 : 0.0)) return false;
  return true;
}

/// y = A x (3x3 row-major).
inline void mat_vec(const double* A, const double* x, double* y) {
  for (int i = 0; i < 3; ++i)
    y[i] = row_sum3(i, A[3 * i] * x[0], A[3 * i + 1] * x[1], A[3 * i + 2] * x[2]);
}

/// Eigen's Quaternion::toRotationMatrix; quaternion stored [x y z w].
inline void quat_to_matrix(const double* q, double* R) {
  const double x = q[0], y = q[1], z = q[2], w = q[3];
  const double tx = 2.0 * x, ty = 2.0 * y, tz = 2.0 * z;
  const double twx = tx * w, twy = ty * w, twz = tz * w;
  const double txx = tx * x, txy = ty * x, txz = tz * x;
  const double tyy = ty * y, tyz = tz * y, tzz = tz * z;
  R[0] = 1.0 - (tyy + tzz);
  R[1] = txy - twz;
  R[2] = txz + twy;
  R[3] = txy + twz;
  R[4] = 1.0 - (txx + tzz);
  R[5] = tyz - twx;
  R[6] = txz - twy;
  R[7] = tyz + twx;
  R[8] = 1.0 - (txx + tyy);
}

/// Eigen's QuaternionBase::_transformVector: q * v for a unit quaternion [x y z w].
inline void quat_rotate(const double* q, const double* v, double* out) {
  double uv[3];
  cross(q, v, uv);
  uv[0] += uv[0];
  uv[1] += uv[1];
  uv[2] += uv[2];
  double c[3];
  cross(q, uv, c);
  const double w = q[3];
  out[0] = (v[0] + w * uv[0]) + c[0];
  out[1] = (v[1] + w * uv[1]) + c[1];
  out[2] = (v[2] + w * uv[2]) + c[2];
}

/// Eigen's quaternion product a * b ([x y z w]) in the operation order of its SSE2 kernel for
/// doubles (Geometry_SIMD.h); out may not alias a or b.
inline void quat_mul(const double* a, const double* b, double* out) {
  const double ax = a[0], ay = a[1], az = a[2], aw = a[3];
  const double bx = b[0], by = b[1], bz = b[2], bw = b[3];
  out[0] = (aw * bx + ay * bz) - (az * by - ax * bw);
  out[1] = (aw * by + ay * bw) + (az * bx - ax * bz);
  out[2] = (aw * bz - ay * bx) + (az * bw + ax * by);
  out[3] = (aw * bw - ay * by) - (az * bz + ax * bx);
}

/// pinocchio::toRotationMatrix(axis, cos, sin, R) (Eigen's AngleAxis::toRotationMatrix).
inline void axis_angle_matrix(const double* axis, double c, double s, double* R) {
  const double sa[3] = {s * axis[0], s * axis[1], s * axis[2]};
  const double c1 = 1.0 - c;
  const double ca[3] = {c1 * axis[0], c1 * axis[1], c1 * axis[2]};
  double tmp = ca[0] * axis[1];
  R[1] = tmp - sa[2];
  R[3] = tmp + sa[2];
  tmp = ca[0] * axis[2];
  R[2] = tmp + sa[1];
  R[6] = tmp - sa[1];
  tmp = ca[1] * axis[2];
  R[5] = tmp - sa[0];
  R[7] = tmp + sa[0];
  R[0] = ca[0] * axis[0] + c;
  R[4] = ca[1] * axis[1] + c;
  R[8] = ca[2] * axis[2] + c;
}

}  // namespace detail

class Kinematics {
 public:
  /// Builds the model.
  ///
  /// Joints are pinocchio's 1..njoints-1, given here as n = njoints-1 entries (entry k is joint
  /// k+1). `parent[k]` is the pinocchio index of the parent joint (0 = universe, so parent[k] <= k),
  /// `type[k]` a JointType, `axis` (n, 3) the joint axis (ignored for the free flyer), `jR` (n, 3, 3)
  /// and `jp` (n, 3) model.jointPlacements[k+1], `idx_q` / `idx_v` the joints' first q / v index.
  /// Frames: `nf` registered frames with parent joint (pinocchio index), placement rotation
  /// (nf, 3, 3) and translation (nf, 3).
  Kinematics(int n, const int* parent, const int* type, const double* axis, const double* jR,
             const double* jp, const int* idx_q, const int* idx_v, int nq, int nv, int nf,
             const int* frame_parent, const double* fR, const double* fp)
      : n_(n), nq_(nq), nv_(nv), nf_(nf) {
    if (n < 0 || nf < 0 || nq < 0 || nv < 0) throw std::invalid_argument("negative size");
    parent_.assign(parent, parent + n);
    type_.assign(type, type + n);
    axis_.assign(axis, axis + 3 * n);
    axis_index_.assign(n, -1);
    jR_.assign(jR, jR + 9 * n);
    jp_.assign(jp, jp + 3 * n);
    iq_.assign(idx_q, idx_q + n);
    iv_.assign(idx_v, idx_v + n);
    joint_nv_.assign(n, 1);
    int q_used = 0, v_used = 0;
    for (int k = 0; k < n; ++k) {
      const std::string who = "joint " + std::to_string(k + 1);
      if (parent_[k] < 0 || parent_[k] > k) throw std::invalid_argument(who + ": bad parent index");
      const int t = type_[k];
      int jnq = 1;
      if (t == kFreeFlyer) {
        jnq = 7;
        joint_nv_[k] = 6;
      } else if (t == kRevolute || t == kPrismatic) {
        const double* a = &axis_[3 * k];
        for (int c = 0; c < 3; ++c)
          if (a[c] == 1.0 && a[(c + 1) % 3] == 0.0 && a[(c + 2) % 3] == 0.0) axis_index_[k] = c;
        if (axis_index_[k] < 0)
          throw std::invalid_argument(who + ": an aligned joint needs axis e_x, e_y or e_z");
      } else if (t == kRevoluteUnaligned || t == kPrismaticUnaligned) {
        const double* a = &axis_[3 * k];
        const double norm = std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
        if (!(std::fabs(norm - 1.0) < 1e-9)) throw std::invalid_argument(who + ": axis not unit");
      } else {
        throw std::invalid_argument(who + ": unknown joint type " + std::to_string(t));
      }
      if (iq_[k] < 0 || iq_[k] + jnq > nq || iv_[k] < 0 || iv_[k] + joint_nv_[k] > nv)
        throw std::invalid_argument(who + ": idx_q / idx_v out of range");
      q_used += jnq;
      v_used += joint_nv_[k];
    }
    if (q_used != nq || v_used != nv)
      throw std::invalid_argument("the joints do not cover nq / nv exactly");

    // oMi[0] is the universe (identity)
    oR_.assign(9 * (n + 1), 0.0);
    op_.assign(3 * (n + 1), 0.0);
    oR_[0] = oR_[4] = oR_[8] = 1.0;
    Jw_.assign(6 * static_cast<std::size_t>(nv), 0.0);

    fparent_.assign(frame_parent, frame_parent + nf);
    fR_.assign(fR, fR + 9 * nf);
    fp_.assign(fp, fp + 3 * nf);
    ofR_.assign(9 * nf, 0.0);
    ofp_.assign(3 * nf, 0.0);
    support_start_.assign(nf + 1, 0);
    std::vector<char> supports(n, 0);
    for (int f = 0; f < nf; ++f) {
      if (fparent_[f] < 0 || fparent_[f] > n)
        throw std::invalid_argument("frame " + std::to_string(f) + ": bad parent joint");
      for (int j = fparent_[f]; j > 0; j = parent_[j - 1]) {
        supports[j - 1] = 1;
        for (int c = 0; c < joint_nv_[j - 1]; ++c) support_.push_back(iv_[j - 1] + c);
      }
      support_start_[f + 1] = static_cast<int>(support_.size());
    }
    // forward() places only the joints some registered frame hangs from (parents first): no
    // other joint's placement or Jacobian column is ever read
    for (int k = 0; k < n; ++k)
      if (supports[k]) active_.push_back(k);
    // placements without a rotation (most URDF joints and frames): their products are copies
    unit_joint_.assign(n, 0);
    for (int k = 0; k < n; ++k) unit_joint_[k] = detail::is_identity(&jR_[9 * k]);
    unit_frame_.assign(nf, 0);
    zero_offset_.assign(nf, 0);
    for (int f = 0; f < nf; ++f) {
      unit_frame_[f] = detail::is_identity(&fR_[9 * f]);
      zero_offset_[f] = fp_[3 * f] == 0.0 && fp_[3 * f + 1] == 0.0 && fp_[3 * f + 2] == 0.0;
    }
    prec2_ = detail::taylor_precision(2);
    prec3_ = detail::taylor_precision(3);
    // a valid configuration until the first forward(): identity everywhere
    for (int f = 0; f < nf; ++f) ofR_[9 * f] = ofR_[9 * f + 4] = ofR_[9 * f + 8] = 1.0;
  }

  int nq() const { return nq_; }
  int nv() const { return nv_; }
  int njoints() const { return n_ + 1; }
  int nframes() const { return nf_; }

  /// Placements of the registered frames and of the joints they hang from, and those joints'
  /// world Jacobian columns (the other joints are not placed: nothing reads them).
  void forward(const double* q) { forward(q, true); }

  /// forward(q), with the joints' Jacobian columns only if `jacobians` (placements alone for a
  /// trajectory's frame poses, frame_poses_rows).
  void forward(const double* q, bool jacobians) {
    double lR[9], lp[3], M[9], tmp[3];
    for (const int k : active_) {
      bool placed = false;  // oMi's rotation written by the joint's case below
      const double* R0 = &jR_[9 * k];
      const double* p0 = &jp_[3 * k];
      const double* a = &axis_[3 * k];
      const int t = type_[k];
      // liMi = jointPlacement * M_joint(q)
      switch (t) {
        case kFreeFlyer: {
          const double* qj = q + iq_[k];
          detail::quat_to_matrix(qj + 3, M);
          detail::mat_mul(R0, M, lR);
          detail::mat_vec(R0, qj, tmp);
          for (int i = 0; i < 3; ++i) lp[i] = p0[i] + tmp[i];
          break;
        }
        case kRevolute: {
          const double th = q[iq_[k]];
          const double s = std::sin(th), c = std::cos(th);
          // columns: axis column kept, the other two rotated (product with the exact 0/1 entries)
          const int ax = axis_index_[k], i1 = (ax + 1) % 3, i2 = (ax + 2) % 3;
          if (unit_joint_[k]) {
            // no placement rotation: oR = oR[parent] Rot(axis, th) directly, each entry the two
            // terms of mat_mul's sum with a nonzero factor (the third adds a zero: the same sum)
            const double* Rp = &oR_[9 * parent_[k]];  // the universe's: identity
            double* R = &oR_[9 * (k + 1)];
            for (int r = 0; r < 3; ++r) {
              const double c1 = Rp[3 * r + i1], c2 = Rp[3 * r + i2];
              R[3 * r + ax] = Rp[3 * r + ax];
              R[3 * r + i1] = c1 * c + c2 * s;
              R[3 * r + i2] = c1 * -s + c2 * c;
            }
            for (int i = 0; i < 3; ++i) lp[i] = p0[i];
            placed = true;
            break;
          }
          for (int r = 0; r < 3; ++r) {
            const double c1 = R0[3 * r + i1], c2 = R0[3 * r + i2];
            lR[3 * r + ax] = R0[3 * r + ax];
            lR[3 * r + i1] = c1 * c + c2 * s;
            lR[3 * r + i2] = c1 * -s + c2 * c;
          }
          for (int i = 0; i < 3; ++i) lp[i] = p0[i];
          break;
        }
        case kRevoluteUnaligned: {
          const double th = q[iq_[k]];
          detail::axis_angle_matrix(a, std::cos(th), std::sin(th), M);
          detail::mat_mul(R0, M, lR);
          for (int i = 0; i < 3; ++i) lp[i] = p0[i];
          break;
        }
        case kPrismatic: {
          const double d = q[iq_[k]];
          const int ax = axis_index_[k];
          for (int i = 0; i < 9; ++i) lR[i] = R0[i];
          for (int i = 0; i < 3; ++i) lp[i] = p0[i] + R0[3 * i + ax] * d;
          break;
        }
        default: {  // kPrismaticUnaligned
          const double d = q[iq_[k]];
          const double t3[3] = {a[0] * d, a[1] * d, a[2] * d};
          for (int i = 0; i < 9; ++i) lR[i] = R0[i];
          detail::mat_vec(R0, t3, tmp);
          for (int i = 0; i < 3; ++i) lp[i] = p0[i] + tmp[i];
          break;
        }
      }
      // oMi = oMi[parent] * liMi (its rotation already placed if `placed`)
      double* R = &oR_[9 * (k + 1)];
      double* p = &op_[3 * (k + 1)];
      const int par = parent_[k];
      if (par > 0) {
        const double* Rp = &oR_[9 * par];
        const double* pp = &op_[3 * par];
        if (!placed) detail::mat_mul(Rp, lR, R);
        detail::mat_vec(Rp, lp, tmp);
        for (int i = 0; i < 3; ++i) p[i] = pp[i] + tmp[i];
      } else {
        if (!placed)
          for (int i = 0; i < 9; ++i) R[i] = lR[i];
        for (int i = 0; i < 3; ++i) p[i] = lp[i];
      }
      if (!jacobians) continue;
      // world Jacobian columns oMi.act(S) (pinocchio's data.J), stored column-major
      double* J = &Jw_[6 * static_cast<std::size_t>(iv_[k])];
      switch (t) {
        case kFreeFlyer: {
          for (int c = 0; c < 3; ++c) {
            double* lin = J + 6 * c;
            double* ang = J + 6 * (3 + c);
            const double col[3] = {R[c], R[3 + c], R[6 + c]};
            for (int i = 0; i < 3; ++i) {
              lin[i] = col[i];
              lin[3 + i] = 0.0;
              ang[3 + i] = col[i];
            }
            detail::cross(p, col, ang);
          }
          break;
        }
        case kRevolute:
        case kRevoluteUnaligned: {
          double w[3];
          if (t == kRevolute) {
            const int ax = axis_index_[k];
            w[0] = R[ax];
            w[1] = R[3 + ax];
            w[2] = R[6 + ax];
          } else {
            detail::mat_vec(R, a, w);
          }
          detail::cross(p, w, J);
          for (int i = 0; i < 3; ++i) J[3 + i] = w[i];
          break;
        }
        case kPrismatic: {
          const int ax = axis_index_[k];
          for (int i = 0; i < 3; ++i) {
            J[i] = R[3 * i + ax];
            J[3 + i] = 0.0;
          }
          break;
        }
        default: {  // kPrismaticUnaligned
          detail::mat_vec(R, a, J);
          for (int i = 0; i < 3; ++i) J[3 + i] = 0.0;
          break;
        }
      }
    }
    // oMf = oMi[parent] * placement
    for (int f = 0; f < nf_; ++f) {
      const int par = fparent_[f];
      const double* Rp = &oR_[9 * par];
      const double* pp = &op_[3 * par];
      // (a product with the identity or with a zero offset: a copy, the same values)
      if (unit_frame_[f])
        for (int i = 0; i < 9; ++i) ofR_[9 * f + i] = Rp[i];
      else
        detail::mat_mul(Rp, &fR_[9 * f], &ofR_[9 * f]);
      if (zero_offset_[f]) {
        for (int i = 0; i < 3; ++i) ofp_[3 * f + i] = pp[i];
      } else {
        detail::mat_vec(Rp, &fp_[3 * f], tmp);
        for (int i = 0; i < 3; ++i) ofp_[3 * f + i] = pp[i] + tmp[i];
      }
    }
  }

  /// World rotation (3x3 row-major) of registered frame f after forward().
  const double* frame_rotation(int f) const { return &ofR_[9 * f]; }
  /// World position (3) of registered frame f after forward().
  const double* frame_translation(int f) const { return &ofp_[3 * f]; }
  /// World rotation / position of joint j (pinocchio index, 0 = universe) after forward(), for a
  /// joint that supports a registered frame (the others are not placed).
  const double* joint_rotation(int j) const { return &oR_[9 * j]; }
  const double* joint_translation(int j) const { return &op_[3 * j]; }

  /// Whether tangent index c is a column of a joint registered frame f hangs from (the other
  /// columns of f's Jacobian are zero).
  bool frame_supported_by(int f, int c) const {
    for (int s = support_start_[f]; s < support_start_[f + 1]; ++s)
      if (support_[s] == c) return true;
    return false;
  }

  /// (6, nv) row-major LOCAL_WORLD_ALIGNED Jacobian of registered frame f (after forward()).
  void frame_jacobian(int f, double* J) const { frame_jacobian_rows(f, 0, 6, J, nv_); }

  /// Rows r0..r1-1 (0 <= r0 <= r1 <= 6) of the LOCAL_WORLD_ALIGNED Jacobian of frame f, written to
  /// out[(r - r0) * ld + c] for c in 0..nv-1 (columns of joints not supporting the frame zeroed).
  void frame_jacobian_rows(int f, int r0, int r1, double* out, int ld) const {
    for (int r = r0; r < r1; ++r) {
      double* row = out + static_cast<std::ptrdiff_t>(r - r0) * ld;
      for (int c = 0; c < nv_; ++c) row[c] = 0.0;
    }
    const double* pf = &ofp_[3 * f];
    for (int s = support_start_[f]; s < support_start_[f + 1]; ++s) {
      const int c = support_[s];
      const double* Jc = &Jw_[6 * static_cast<std::size_t>(c)];
      double col[6];
      double pxw[3];
      detail::cross(pf, Jc + 3, pxw);  // v_out.linear() -= p_f x w
      col[0] = Jc[0] - pxw[0];
      col[1] = Jc[1] - pxw[1];
      col[2] = Jc[2] - pxw[2];
      col[3] = Jc[3];
      col[4] = Jc[4];
      col[5] = Jc[5];
      for (int r = r0; r < r1; ++r) out[static_cast<std::ptrdiff_t>(r - r0) * ld + c] = col[r];
    }
  }

  /// The supporting joints' columns of frame f's (6, nv) row-major LOCAL_WORLD_ALIGNED Jacobian
  /// (frame_jacobian's values); the other columns of J are left as they are (zeros, in a Jacobian
  /// of the same frame written before).
  void frame_jacobian_support(int f, double* J) const {
    const double* pf = &ofp_[3 * f];
    for (int s = support_start_[f]; s < support_start_[f + 1]; ++s) {
      const int c = support_[s];
      const double* Jc = &Jw_[6 * static_cast<std::size_t>(c)];
      double pxw[3];
      detail::cross(pf, Jc + 3, pxw);  // v_out.linear() -= p_f x w
      J[c] = Jc[0] - pxw[0];
      J[nv_ + c] = Jc[1] - pxw[1];
      J[2 * nv_ + c] = Jc[2] - pxw[2];
      J[3 * nv_ + c] = Jc[3];
      J[4 * nv_ + c] = Jc[4];
      J[5 * nv_ + c] = Jc[5];
    }
  }

  /// out = pinocchio::integrate(model, q, v) (out may alias q).
  void integrate(const double* q, const double* v, double* out) const {
    for (int k = 0; k < n_; ++k) {
      const int iq = iq_[k], iv = iv_[k];
      if (type_[k] == kFreeFlyer)
        integrate_free_flyer(q + iq, v + iv, out + iq);
      else
        out[iq] = q[iq] + v[iv];
    }
  }

  /// out = pinocchio::difference(model, q0, q1), the tangent vector with integrate(q0, out) = q1.
  void difference(const double* q0, const double* q1, double* out) const {
    for (int k = 0; k < n_; ++k) {
      const int iq = iq_[k], iv = iv_[k];
      if (type_[k] == kFreeFlyer)
        difference_free_flyer(q0 + iq, q1 + iq, out + iv);
      else
        out[iv] = q1[iq] - q0[iq];
    }
  }

 private:
  /// SpecialEuclideanOperationTpl<3>::integrate_impl (q, out: [x y z qx qy qz qw]; v: [v w]).
  void integrate_free_flyer(const double* q, const double* v, double* out) const {
    using detail::kEps;
    const double* lin = v;
    const double* w = v + 3;
    // quaternion::exp6: translation part
    const double t2 = detail::squared_norm3(w) + kEps * kEps;
    const double t = std::sqrt(t2);
    const double st = std::sin(t), ct = std::cos(t);
    const double inv_t2 = 1.0 / t2;
    const double alpha_wxv = t < prec3_ ? 0.5 - t2 / 24.0 : (1.0 - ct) * inv_t2;
    const double alpha_w2 = t < prec3_ ? 1.0 / 6.0 - t2 / 120.0 : (t - st) * inv_t2 / t;
    double wxv[3], wxwxv[3], trans[3];
    detail::cross(w, lin, wxv);
    detail::cross(w, wxv, wxwxv);
    for (int i = 0; i < 3; ++i) trans[i] = (lin[i] + alpha_wxv * wxv[i]) + alpha_w2 * wxwxv[i];
    // quaternion::exp3
    double qe[4];
    const double n2 = detail::squared_norm3(w);
    if (n2 > prec3_) {
      const double n = std::sqrt(n2 + kEps * kEps);
      const double ha = 0.5 * n;
      const double sh = std::sin(ha);
      for (int i = 0; i < 3; ++i) qe[i] = sh * (w[i] / n);
      qe[3] = std::cos(ha);
    } else {
      const double t2_2 = n2 / 4.0;
      const double f = 0.5 * ((1.0 - t2_2 / 6.0) + t2_2 * t2_2 / 120.0);
      for (int i = 0; i < 3; ++i) qe[i] = f * w[i];
      qe[3] = (1.0 - t2_2 / 2.0) + t2_2 * t2_2 / 24.0;
    }
    const double quat[4] = {q[3], q[4], q[5], q[6]};
    double rt3[3];
    detail::quat_rotate(quat, trans, rt3);
    double res[4];
    detail::quat_mul(quat, qe, res);
    for (int i = 0; i < 3; ++i) out[i] = rt3[i] + q[i];
    const double dot = (res[0] * quat[0] + res[2] * quat[2]) + (res[1] * quat[1] + res[3] * quat[3]);
    if (dot < 0.0)
      for (double& c : res) c = -c;
    // quaternion::firstOrderNormalize
    const double N2 = (res[0] * res[0] + res[2] * res[2]) + (res[1] * res[1] + res[3] * res[3]);
    const double alpha = (3.0 - N2) / 2.0;
    for (int i = 0; i < 4; ++i) out[3 + i] = res[i] * alpha;
  }

  /// SpecialEuclideanOperationTpl<3>::difference_impl (log6 of quaternion and vector).
  void difference_free_flyer(const double* q0, const double* q1, double* out) const {
    using detail::kEps;
    const double dv_pre[3] = {q1[0] - q0[0], q1[1] - q0[1], q1[2] - q0[2]};
    const double conj0[4] = {-q0[3], -q0[4], -q0[5], q0[6]};
    double dv[3];
    detail::quat_rotate(conj0, dv_pre, dv);
    double qd[4];
    detail::quat_mul(conj0, q1 + 3, qd);
    // log6_impl::run(quat, vec): first quaternion::log3
    const double pos_neg = qd[3] >= 0.0 ? 1.0 : -1.0;
    const double norm_squared = detail::squared_norm3(qd);
    const double norm = std::sqrt(norm_squared + kEps * kEps);
    const double pw = pos_neg * qd[3];
    const double pv[3] = {pos_neg * qd[0], pos_neg * qd[1], pos_neg * qd[2]};
    const double theta_2 = std::atan2(norm, pw);
    const double y_x = norm / pw;
    const double y_x_sq = norm_squared / (pw * pw);
    const bool small = norm_squared < prec2_;
    const double theta = small ? 2.0 * (1.0 - y_x_sq / 3.0) * y_x : 2.0 * theta_2;
    const double th2_2 = theta * theta / 4.0;
    const double inv_sinc = small ? 2.0 * ((1.0 + th2_2 / 6.0) + 7.0 / 360.0 * th2_2 * th2_2)
                                  : theta / std::sin(theta_2);
    double w[3];
    for (int i = 0; i < 3; ++i) w[i] = inv_sinc * pv[i];
    // then the linear part
    const double t2 = detail::squared_norm3(w);
    const double ct_2 = pos_neg * qd[3];
    const double st_2 = std::sqrt(detail::squared_norm3(qd) + kEps * kEps);
    const double cot_th_2 = ct_2 / st_2;
    const double th_2_squared = t2 / 4.0;
    const double beta = theta <= prec3_ ? (1.0 / 3.0 - th_2_squared / 45.0) / 4.0
                                        : 1.0 / t2 - cot_th_2 * 0.5 / theta;
    double wxv[3], wxwxv[3];
    detail::cross(w, dv, wxv);
    detail::cross(w, wxv, wxwxv);
    for (int i = 0; i < 3; ++i) {
      out[i] = (dv[i] - 0.5 * wxv[i]) + beta * wxwxv[i];
      out[3 + i] = w[i];
    }
  }

  int n_, nq_, nv_, nf_;
  std::vector<int> parent_, type_, axis_index_, iq_, iv_, joint_nv_;
  std::vector<double> axis_, jR_, jp_;
  std::vector<double> oR_, op_, Jw_;
  std::vector<int> fparent_, support_, support_start_;
  /// joints (0-based entries) supporting a registered frame, in increasing order (parents first)
  std::vector<int> active_;
  std::vector<char> unit_joint_, unit_frame_, zero_offset_;  // identity / zero placements
  std::vector<double> fR_, fp_, ofR_, ofp_;
  double prec2_ = 0.0, prec3_ = 0.0;
};

}  // namespace rt
