// Segment-direction task rows (TaskSpec kind 2): the unit vector from one frame origin to another
// follows a target direction (rows.cpp calls it; segment.cpp writes it).
#pragma once

namespace rt {

/// Rows of one segment-direction task: d = (p_b - p_a) / L, L = |p_b - p_a| [m], world axes.
/// J = (I - d dᵀ) (J_b - J_a) / L (3, nv) from the position rows of the two frames' (6, nv)
/// LOCAL_WORLD_ALIGNED Jacobians; e = θ u, the tangential rotation-vector-like error to `target`
/// (θ the angle from d to the normalised target [rad], u the unit tangential part of the target);
/// r = (I - d dᵀ) `increment` (the target's path increment, tangential) [rad].
void segment_direction_rows(const double* p_a, const double* p_b, const double* J_a,
                            const double* J_b, int nv, const double* target,
                            const double* increment, double* J, double* r, double* e);

}  // namespace rt
