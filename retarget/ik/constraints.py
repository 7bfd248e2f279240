"""Inequality constraints ``A Δq ≤ b T`` (SPEC §1): their parameters, and their distances measured.

Joint position and velocity limits are not here: the compiled step builds them from
``model.limits`` (the paper's generalized bounds). The rows of these constraints are written once,
in the compiled step (``retarget/ik/native/rows.cpp``), in velocity-damper form (Kanehiro et al.
2008): for a distance ``d`` between two bodies, while ``d < d_i``,

    ḋ ≥ -ξ (d - d_s) / (d_i - d_s)   ⇔   -J_d Δq ≤ ξ (d - d_s) / (d_i - d_s) · T

so the bodies slow down as they approach and never come closer than ``d_s``.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from retarget.errors import ConfigurationError
from retarget.ik.model import KinematicModel

FloatArray = npt.NDArray[np.float64]


class InequalityConstraint:
    """A constraint that contributes rows ``A Δq ≤ b T (+ c)`` to a level; its rows are written
    once, in the compiled step (``retarget/ik/native/rows.cpp``)."""

    def __init__(self, name: str) -> None:
        self.name = name


def check_damper(name: str, influence: float, security: float, damping: float) -> None:
    """A velocity damper's parameters: ``0 <= d_s < d_i`` [m] and ``ξ > 0`` [m/s].

    Raises:
        ConfigurationError: naming the damper and the values.
    """
    if not 0.0 <= security < influence:
        raise ConfigurationError(
            f"damper '{name}': need 0 <= d_s < d_i, got d_s={security}, d_i={influence}"
        )
    if damping <= 0.0:
        raise ConfigurationError(f"damper '{name}': damping ξ must be > 0, got {damping}")


class SegmentSphereDamper(InequalityConstraint):
    """Velocity damper between a robot link segment and a fixed sphere (a circle in the plane).

    The link is the segment from the origin of ``frame_start`` to the origin of ``frame_end`` (both on
    the same rigid body, or consecutive joint frames of one link); the closest point of the segment to
    the sphere centre is constrained. Its Jacobian interpolates the two end points' linear Jacobians,
    which is exact for a rigid link.

    Args:
        name: constraint name.
        model: robot model.
        frame_start, frame_end: frames at the segment ends (``frame_end`` may equal ``frame_start`` for
            a point).
        centre: (3,) sphere centre in the world [m].
        radius: sphere radius [m] (plus the link's own half-width, if any).
        influence_distance: ``d_i`` [m], the damper acts while ``d < d_i``.
        security_distance: ``d_s`` [m], the distance never crossed, ``0 <= d_s < d_i``.
        damping: ``ξ`` [m/s], the approach speed allowed at ``d = d_i``.
    """

    def __init__(
        self,
        name: str,
        model: KinematicModel,
        frame_start: str,
        frame_end: str,
        centre: FloatArray,
        radius: float,
        influence_distance: float,
        security_distance: float,
        damping: float,
    ) -> None:
        super().__init__(name)
        check_damper(name, influence_distance, security_distance, damping)
        self.start_id = model.frame_id(frame_start)
        self.end_id = model.frame_id(frame_end)
        self.centre = np.asarray(centre, dtype=float).reshape(3)
        self.radius = float(radius)
        self.influence_distance = float(influence_distance)
        self.security_distance = float(security_distance)
        self.damping = float(damping)

    def _closest(self, model: KinematicModel) -> tuple[float, FloatArray, float]:
        p0 = model.frame_pose(self.start_id).translation
        p1 = model.frame_pose(self.end_id).translation
        seg = p1 - p0
        length2 = float(seg @ seg)
        t = 0.0 if length2 < 1e-18 else float(np.clip((self.centre - p0) @ seg / length2, 0.0, 1.0))
        point = p0 + t * seg
        return t, point, float(np.linalg.norm(point - self.centre))

    def distance(self, model: KinematicModel) -> float:
        """Clearance ``d`` between segment and sphere surface [m] (after ``model.update``)."""
        _, _, centre_distance = self._closest(model)
        return centre_distance - self.radius


class FramePointHeightDamper(InequalityConstraint):
    """Keeps points fixed on a frame above a horizontal plane (e.g. sole corners above ``z = 0``).

    One row per point whose height ``d`` is below ``d_i``: ``-J_z Δq ≤ ξ (d − d_s)/(d_i − d_s) T``,
    with ``J_z`` the vertical row of the point's Jacobian ``J_v − [R p]^ J_ω`` (a velocity damper);
    with ``geometric=True`` instead ``-J_z Δq ≤ d − d_s``: the point may reach the plane in one step
    but not cross it, and no step is slowed down for it.

    Args:
        name: constraint name.
        model: robot model.
        frame: the frame.
        points: (P, 3) points in frame coordinates [m] (default: the frame origin).
        plane_height: plane height [m].
        influence_distance: ``d_i`` [m].
        security_distance: ``d_s`` [m]; may be slightly negative (a tolerance) so that a point resting
            exactly on the plane leaves the constraint slack.
        damping: ``ξ`` [m/s].
        geometric: use the geometric (not T-scaled) bound.
        weight: rows scaled by ``√weight``: as a soft (level-2) constraint its slack then costs
            ``weight`` times more [-].
    """

    def __init__(
        self,
        name: str,
        model: KinematicModel,
        frame: str,
        *,
        geometric: bool = False,
        points: FloatArray | None = None,
        plane_height: float = 0.0,
        influence_distance: float = 0.02,
        security_distance: float = 0.0,
        damping: float = 0.5,
        weight: float = 1.0,
    ) -> None:
        super().__init__(name)
        if not security_distance < influence_distance:
            raise ConfigurationError(f"damper '{name}': need d_s < d_i")
        if damping <= 0.0:
            raise ConfigurationError(f"damper '{name}': damping ξ must be > 0, got {damping}")
        self.frame_id = model.frame_id(frame)
        self.geometric = geometric
        self.points = (
            np.zeros((1, 3)) if points is None else np.atleast_2d(np.asarray(points, float))
        )
        self.plane_height = float(plane_height)
        self.influence_distance = float(influence_distance)
        self.security_distance = float(security_distance)
        self.damping = float(damping)
        self._scale = float(np.sqrt(weight))

    @property
    def scale(self) -> float:
        """``√weight``, the factor of every row [-]."""
        return self._scale

    def heights(self, model: KinematicModel) -> FloatArray:
        """Height of every point above the plane [m] (after ``model.update``)."""
        pose = model.frame_pose(self.frame_id)
        world = pose.translation + self.points @ pose.rotation.T
        return np.asarray(world[:, 2] - self.plane_height)

    def distance(self, model: KinematicModel) -> float:
        """Height of the lowest point above the plane [m]."""
        return float(self.heights(model).min())


class CapsulePairDamper(InequalityConstraint):
    """Keeps two link capsules apart (self-collision, issue 17): a velocity damper on their
    clearance ``d = |p_b − p_a| − (r_a + r_b)``, ``p_a``, ``p_b`` the closest points of the two
    capsule axes, with ``J_d = nᵀ (J_pb − J_pa)``, ``n`` the unit vector from ``p_a`` to ``p_b``.
    Its row exists only while ``d < d_i`` (a bounding-sphere test first: far pairs cost nothing).

    Args:
        name: constraint name.
        model: robot model.
        frame_a, frame_b: the two links' frames.
        segment_a, segment_b: (2, 3) axis ends of each capsule in its link's frame [m].
        radius_a, radius_b: the capsules' radii [m].
        influence_distance: ``d_i`` [m].
        security_distance: ``d_s`` [m], ``0 <= d_s < d_i``.
        damping: ``ξ`` [m/s].
        weight: rows scaled by ``√weight`` (:attr:`scale`): as a soft (level-2) constraint its
            slack then costs ``weight`` times more [-].
    """

    def __init__(
        self,
        name: str,
        model: KinematicModel,
        frame_a: str,
        frame_b: str,
        segment_a: FloatArray,
        segment_b: FloatArray,
        radius_a: float,
        radius_b: float,
        *,
        influence_distance: float,
        security_distance: float,
        damping: float,
        weight: float = 1.0,
    ) -> None:
        super().__init__(name)
        check_damper(name, influence_distance, security_distance, damping)
        if not weight > 0.0:
            raise ConfigurationError(f"damper '{name}': weight must be > 0, got {weight}")
        self.scale = float(np.sqrt(weight))
        self.frame_id = model.frame_id(frame_a)
        self.frame_b_id = model.frame_id(frame_b)
        self.segment_a = np.asarray(segment_a, dtype=float).reshape(2, 3)
        self.segment_b = np.asarray(segment_b, dtype=float).reshape(2, 3)
        self.radius = float(radius_a) + float(radius_b)
        self.influence_distance = float(influence_distance)
        self.security_distance = float(security_distance)
        self.damping = float(damping)

    def segments(self, model: KinematicModel) -> tuple[FloatArray, FloatArray]:
        """The two capsule axes in the world, (2, 3) each [m] (after ``model.update``)."""
        a = model.frame_pose(self.frame_id)
        b = model.frame_pose(self.frame_b_id)
        return (
            np.asarray(a.translation + self.segment_a @ a.rotation.T),
            np.asarray(b.translation + self.segment_b @ b.rotation.T),
        )

    def distance(self, model: KinematicModel) -> float:
        """Clearance ``d`` between the two capsules [m] (negative: overlapping)."""
        a, b = self.segments(model)
        return segment_distance(a, b) - self.radius


def segment_distance(a: FloatArray, b: FloatArray) -> float:
    """Distance between segments ``a`` and ``b``, (2, 3) each [m] (Ericson's closed form; scalar
    clamps and ``sqrt(v·v)``, the values numpy's clip and norm give, without their overhead)."""
    d1, d2, r = a[1] - a[0], b[1] - b[0], a[0] - b[0]
    aa, ee, f = float(d1 @ d1), float(d2 @ d2), float(d2 @ r)
    tiny = 1e-18
    if aa <= tiny and ee <= tiny:
        return math.sqrt(float(r @ r))
    if aa <= tiny:
        s, t = 0.0, _unit_clamp(f / ee)
    else:
        c = float(d1 @ r)
        if ee <= tiny:
            s, t = _unit_clamp(-c / aa), 0.0
        else:
            bb = float(d1 @ d2)
            denom = aa * ee - bb * bb
            s = _unit_clamp((bb * f - c * ee) / denom) if denom > tiny * aa * ee else 0.0
            t = (bb * s + f) / ee
            if t < 0.0:
                s, t = _unit_clamp(-c / aa), 0.0
            elif t > 1.0:
                s, t = _unit_clamp((bb - c) / aa), 1.0
    gap = a[0] + s * d1 - b[0] - t * d2
    return math.sqrt(float(gap @ gap))


def _unit_clamp(x: float) -> float:
    """``x`` clamped to [0, 1] (NaN stays NaN, as with ``np.clip``)."""
    return min(max(x, 0.0), 1.0)
