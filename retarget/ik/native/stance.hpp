// The compiled stance solve: retarget.robot.stance.StanceCheck.solve (the legs' inverse kinematics
// towards two foot poses, bounded Gauss-Newton steps, one small QP each). The start configuration
// (StanceCheck._start) is computed in Python and passed in.
#pragma once

#include <algorithm>
#include <memory>
#include <utility>
#include <vector>

#include "kinematics.hpp"

namespace rt {

class StanceSolver {
public:
    /// `kin`'s registered frames 0 and 1 are the left and right foot frames, `pelvis` (2, or -1:
    /// none) the pelvis frame whose roll and pitch are rows too (StanceCheck's level_pelvis).
    /// `columns`: the solve's variables, tangent indices, the `root` root ones first
    /// (StanceCheck._columns); `q_index`, `lower`, `upper`: per leg joint variable
    /// (columns[root:]), its q index and its range shrunk by the margin [rad]
    /// (StanceCheck._q_index, _lower, _upper). `iterations` (STANCE_ITERATIONS), `max_step` (_MAX_STEP [rad]) and `damping` (the
    /// Hessian's regularisation, _DAMPING) are stance.py's constants.
    /// With `pelvis_pose` the pelvis rows are its whole pose (6: position, then orientation)
    /// towards the target of `set_pelvis_target` instead of its roll and pitch
    /// (StanceCheck.hold_pelvis).
    StanceSolver(std::shared_ptr<Kinematics> kin, int pelvis, std::vector<int> columns,
                 std::vector<int> q_index, std::vector<double> lower, std::vector<double> upper,
                 int root, int iterations, double max_step, double damping,
                 bool pelvis_pose = false);

    /// The (4, 4) row-major pelvis pose the `pelvis_pose` rows pull towards.
    void set_pelvis_target(const double* pose) { std::copy(pose, pose + 16, pelvis_target_); }

    /// StanceCheck.solve from q (its _start, overwritten with the configuration reached) towards
    /// the (4, 4) row-major foot poses; `weights` (rows()). Returns the weighted error reached
    /// [m and rad, Euclidean]. Afterwards the kinematics are at the returned q.
    double solve(double* q, const double* left, const double* right, const double* weights,
                 double enough, double converged);

    /// StanceCheck.hold_pelvis over `count` frames in one call: frame i solves (`solve`) from the
    /// configuration frame i-1 reached (frame 0 from q) towards feet[i] ((2, 4, 4) row-major:
    /// left, right), the pelvis target pelvis[i] ((4, 4)) and weights[i] (rows()); writes the
    /// pose of registered frame 2 reached to pelvis_out[i] ((4, 4)) and the feet frames'
    /// positions to feet_out[i] ((2, 3) [m]). q is left at the last frame's configuration.
    void hold_sequence(double* q, int count, const double* feet, const double* pelvis,
                       const double* weights, double enough, double converged,
                       double* pelvis_out, double* feet_out);

    int rows() const { return rows_; }
    int nq() const { return kin_->nq(); }
    /// Gauss-Newton iterations of the last solve (QPs solved).
    int last_iterations() const { return last_iterations_; }

private:
    /// StanceCheck._error at the kinematics' current placements, weighted (rows_ values).
    void weighted_error(const double* const targets[2], const double* w, double* out) const;
    /// StanceCheck._jacobian, weighted: J_ (rows_, n_) row-major.
    void weighted_jacobian(const double* w);

    std::shared_ptr<Kinematics> kin_;
    int pelvis_;
    std::vector<int> columns_, q_index_;
    std::vector<double> lower_, upper_;
    int root_, iterations_;
    bool pelvis_pose_ = false;
    double pelvis_target_[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
    double max_step_, damping_;
    int rows_, n_, nv_;
    int last_iterations_ = 0;
    /// the rows' blocks (a foot's 6, the pelvis's): [first, last) rows and the solve variables
    /// whose columns of J can be non-zero there (the frame hangs from their joints), increasing;
    /// J.T @ J and J.T @ e skip the structural zeros
    std::vector<std::pair<int, int>> block_rows_;
    std::vector<std::vector<int>> block_columns_;
    // workspaces (sized by the constructor; the iterations do not allocate)
    std::vector<double> error_, full_, J_, H_, f_, x_lower_, x_upper_, x_, step_;
};

}  // namespace rt
