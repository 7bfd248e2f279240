// The compiled stance solve (see stance.hpp); every step mirrors the line of
// retarget/robot/stance.py's StanceCheck.solve / _error / _jacobian named in its comment.
#include "stance.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "qp.hpp"
#include "so3.hpp"

namespace rt {

namespace {

/// pin.rpy.rpyToMatrix(0, 0, yaw): Eigen's AngleAxis(yaw, Z) * AngleAxis(0, Y) * AngleAxis(0, X)
/// as a quaternion (the two identity factors leave (0, 0, sin(yaw/2), cos(yaw/2)) exact), then
/// Quaternion::toRotationMatrix.
void yaw_matrix(double yaw, double* R) {
    const double half = 0.5 * yaw;
    const double q[4] = {0.0, 0.0, std::sin(half), std::cos(half)};  // [x y z w]
    detail::quat_to_matrix(q, R);
}

}  // namespace

StanceSolver::StanceSolver(std::shared_ptr<Kinematics> kin, int pelvis, std::vector<int> columns,
                           std::vector<int> q_index, std::vector<double> lower,
                           std::vector<double> upper, int root, int iterations, double max_step,
                           double damping, bool pelvis_pose)
    : kin_(std::move(kin)),
      pelvis_(pelvis),
      columns_(std::move(columns)),
      q_index_(std::move(q_index)),
      lower_(std::move(lower)),
      upper_(std::move(upper)),
      root_(root),
      iterations_(iterations),
      pelvis_pose_(pelvis_pose),
      max_step_(max_step),
      damping_(damping) {
    if (!kin_) throw std::invalid_argument("no kinematics");
    nv_ = kin_->nv();
    n_ = static_cast<int>(columns_.size());
    const int joints = n_ - root_;
    if (root_ < 0 || joints < 0 || static_cast<int>(q_index_.size()) != joints ||
        static_cast<int>(lower_.size()) != joints || static_cast<int>(upper_.size()) != joints)
        throw std::invalid_argument("columns, q_index, lower and upper do not match the root size");
    for (int c : columns_)
        if (c < 0 || c >= nv_) throw std::invalid_argument("column " + std::to_string(c) + " > nv");
    for (int i : q_index_)
        if (i < 0 || i >= kin_->nq()) throw std::invalid_argument("q index out of range");
    const int frames = pelvis_ >= 0 ? 3 : 2;
    if (pelvis_ >= 0 && pelvis_ != 2) throw std::invalid_argument("the pelvis must be frame 2");
    if (kin_->nframes() < frames) throw std::invalid_argument("too few registered frames");
    if (pelvis_pose_ && pelvis_ < 0) throw std::invalid_argument("a pelvis pose needs the pelvis");
    // rows of the solve: 6 per foot, then 2 (pelvis roll and pitch) with level_pelvis, or 6
    // (its pose) with pelvis_pose
    rows_ = 12 + (pelvis_ >= 0 ? (pelvis_pose_ ? 6 : 2) : 0);
    error_.assign(rows_, 0.0);
    full_.assign(static_cast<size_t>(rows_) * nv_, 0.0);
    J_.assign(static_cast<size_t>(rows_) * n_, 0.0);
    H_.assign(static_cast<size_t>(n_) * n_, 0.0);
    f_.assign(n_, 0.0);
    x_lower_.assign(n_, -QP_BIG);
    x_upper_.assign(n_, QP_BIG);
    x_.assign(n_, 0.0);
    step_.assign(nv_, 0.0);
    // the blocks of rows: 6 per foot, then the pelvis rows
    block_rows_ = {{0, 6}, {6, 12}};
    if (rows_ > 12) block_rows_.emplace_back(12, rows_);
    for (size_t b = 0; b < block_rows_.size(); ++b) {
        const int frame = b < 2 ? static_cast<int>(b) : pelvis_;
        std::vector<int> supported;
        for (int c = 0; c < n_; ++c)
            if (kin_->frame_supported_by(frame, columns_[c])) supported.push_back(c);
        block_columns_.push_back(std::move(supported));
    }
}

void StanceSolver::weighted_error(const double* const targets[2], const double* w,
                                  double* out) const {
    double M[9], lg[3];
    for (int foot = 0; foot < 2; ++foot) {
        const double* T = targets[foot];  // (4, 4) row-major
        const double* p = kin_->frame_translation(foot);
        const double* R = kin_->frame_rotation(foot);
        double* e = out + 6 * foot;
        // errors.append(target[:3, 3] - pose.translation)
        for (int i = 0; i < 3; ++i) e[i] = T[4 * i + 3] - p[i];
        // errors.append(pin.log3(target[:3, :3] @ pose.rotation.T))
        mul_transposed(T, 4, R, 3, M);
        log3(M, lg);
        for (int i = 0; i < 3; ++i) e[3 + i] = lg[i];
    }
    if (pelvis_pose_) {  // StanceCheck._pelvis_error: like a foot's rows
        const double* T = pelvis_target_;
        const double* p = kin_->frame_translation(pelvis_);
        const double* R = kin_->frame_rotation(pelvis_);
        for (int i = 0; i < 3; ++i) out[12 + i] = T[4 * i + 3] - p[i];
        mul_transposed(T, 4, R, 3, M);
        log3(M, lg);
        for (int i = 0; i < 3; ++i) out[15 + i] = lg[i];
    } else if (pelvis_ >= 0) {
        const double* R = kin_->frame_rotation(pelvis_);
        // heading = rotation[:2, 0]; level = rpyToMatrix(0, 0, arctan2(heading[1], heading[0]))
        double level[9];
        yaw_matrix(std::atan2(R[3], R[0]), level);
        // errors.append(pin.log3(level @ rotation.T)[:2])
        mul_transposed(level, 3, R, 3, M);
        log3(M, lg);
        out[12] = lg[0];
        out[13] = lg[1];
    }
    // error = w * self._error(targets)
    for (int r = 0; r < rows_; ++r) out[r] = w[r] * out[r];
}

void StanceSolver::weighted_jacobian(const double* w) {
    // np.vstack([getFrameJacobian(foot, LOCAL_WORLD_ALIGNED) for the feet]
    //           + [getFrameJacobian(pelvis, LOCAL_WORLD_ALIGNED)[3:5]])
    // (the supporting joints' columns only: the others stay the zeros the constructor wrote)
    kin_->frame_jacobian_support(0, full_.data());
    kin_->frame_jacobian_support(1, full_.data() + static_cast<size_t>(6) * nv_);
    if (pelvis_pose_)
        kin_->frame_jacobian_support(pelvis_, full_.data() + static_cast<size_t>(12) * nv_);
    else if (pelvis_ >= 0)
        kin_->frame_jacobian_rows(pelvis_, 3, 5, full_.data() + static_cast<size_t>(12) * nv_, nv_);
    // J = w[:, None] * (...)[:, self._columns]
    for (int r = 0; r < rows_; ++r) {
        const double* src = full_.data() + static_cast<size_t>(r) * nv_;
        double* dst = J_.data() + static_cast<size_t>(r) * n_;
        for (int c = 0; c < n_; ++c) dst[c] = w[r] * src[columns_[c]];
    }
}

double StanceSolver::solve(double* q, const double* left, const double* right, const double* w,
                           double enough, double converged) {
    const double* const targets[2] = {left, right};
    const int n = n_, m = rows_;
    last_iterations_ = 0;
    auto norm = [m](const double* v) {
        double s = 0.0;
        for (int r = 0; r < m; ++r) s += v[r] * v[r];
        return std::sqrt(s);
    };
    for (int it = 0; it < iterations_; ++it) {
        // pin.computeJointJacobians(pm, data, q); pin.updateFramePlacements(pm, data)
        kin_->forward(q);
        // error = w * self._error(targets)
        weighted_error(targets, w, error_.data());
        // if norm(error) < enough: return q, norm(error)
        const double reached = norm(error_.data());
        if (reached < enough) return reached;
        // J = w[:, None] * self._jacobian()
        weighted_jacobian(w);
        // H = J.T @ J + 1e-6 * np.eye(n); f = -J.T @ error: every entry summed over the rows in
        // their order, started at +0, without the structural zeros (a block's rows where a
        // variable's column is zero: adding a product with a zero factor to such a sum changes
        // no bit), row by row so that the entries' sums run side by side
        std::fill(H_.begin(), H_.end(), 0.0);
        std::fill(f_.begin(), f_.end(), 0.0);
        for (size_t b = 0; b < block_rows_.size(); ++b) {
            const std::vector<int>& cols = block_columns_[b];
            const int k = static_cast<int>(cols.size());
            for (int r = block_rows_[b].first; r < block_rows_[b].second; ++r) {
                const double* Jr = &J_[static_cast<size_t>(r) * n];
                for (int a = 0; a < k; ++a) {
                    const int i = cols[a];
                    const double x = Jr[i];
                    double* Hi = &H_[static_cast<size_t>(i) * n];
                    for (int c = a; c < k; ++c) Hi[cols[c]] += x * Jr[cols[c]];
                    f_[i] += x * error_[r];
                }
            }
        }
        for (int i = 0; i < n; ++i) {
            for (int j = i + 1; j < n; ++j) H_[j * n + i] = H_[i * n + j];
            H_[i * n + i] += damping_;
            f_[i] = -f_[i];
        }
        // theta = q[self._q_index]; the root free (±1e30), the leg joints inside their margins
        // and _MAX_STEP:
        // x_lower[root:] = max(min(lower - theta, 0), -_MAX_STEP)
        // x_upper[root:] = min(max(upper - theta, 0), _MAX_STEP)
        for (int j = 0; j < n - root_; ++j) {
            const double theta = q[q_index_[j]];
            x_lower_[root_ + j] = std::max(std::min(lower_[j] - theta, 0.0), -max_step_);
            x_upper_[root_ + j] = std::min(std::max(upper_[j] - theta, 0.0), max_step_);
        }
        // solution = qp.solve(problem) (daqp, no rows); stop when not found
        ++last_iterations_;
        if (!daqp_solve(H_.data(), f_.data(), nullptr, n, 0, nullptr, nullptr, x_lower_.data(),
                        x_upper_.data(), x_.data()))
            break;
        // step[self._columns] = solution.x; q = pin.integrate(pm, q, step)
        for (int c = 0; c < n; ++c) step_[columns_[c]] = x_[c];
        kin_->integrate(q, step_.data(), q);
        // if max|x| < converged: break
        if (max_abs(x_.data(), n) < converged) break;
    }
    // pin.framesForwardKinematics(pm, data, q); norm(w * self._error(targets))
    kin_->forward(q);
    weighted_error(targets, w, error_.data());
    return norm(error_.data());
}

void StanceSolver::hold_sequence(double* q, int count, const double* feet, const double* pelvis,
                                 const double* weights, double enough, double converged,
                                 double* pelvis_out, double* feet_out) {
    if (pelvis_ < 0) throw std::invalid_argument("hold_sequence needs the pelvis frame");
    for (int i = 0; i < count; ++i) {
        const double* left = feet + static_cast<size_t>(32) * i;
        // native.set_pelvis_target(pelvis[i]); native.solve(q, left, right, weights[i], ...)
        set_pelvis_target(pelvis + static_cast<size_t>(16) * i);
        solve(q, left, left + 16, weights + static_cast<size_t>(rows_) * i, enough, converged);
        // pelvis_out[i] = data.oMf[hold_id].homogeneous; feet_out[i, side] = oMf[foot].translation
        const double* R = kin_->frame_rotation(pelvis_);
        const double* p = kin_->frame_translation(pelvis_);
        double* T = pelvis_out + static_cast<size_t>(16) * i;
        for (int r = 0; r < 3; ++r) {
            for (int c = 0; c < 3; ++c) T[4 * r + c] = R[3 * r + c];
            T[4 * r + 3] = p[r];
        }
        T[12] = T[13] = T[14] = 0.0;
        T[15] = 1.0;
        for (int side = 0; side < 2; ++side)
            std::copy(kin_->frame_translation(side), kin_->frame_translation(side) + 3,
                      feet_out + static_cast<size_t>(6) * i + 3 * side);
    }
}

}  // namespace rt
