"""Inequality constraints ``A Δq ≤ b T`` (SPEC §1), each evaluated at the current configuration.

Joint position and velocity limits are not here: the solver builds them from ``model.limits`` (the
paper's generalized bounds). This module holds the geometric constraints in velocity-damper form
(Kanehiro et al. 2008): for a distance ``d`` between two bodies, while ``d < d_i``,

    ḋ ≥ -ξ (d - d_s) / (d_i - d_s)   ⇔   -J_d Δq ≤ ξ (d - d_s) / (d_i - d_s) · T

so the bodies slow down as they approach and never come closer than ``d_s``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from retarget.errors import ConfigurationError
from retarget.ik.model import KinematicModel

FloatArray = npt.NDArray[np.float64]


class Inequality(NamedTuple):
    """Rows ``A Δq ≤ b T + c``: ``A`` is (m, nv), ``b`` (m,) [per second], ``c`` (m,) or None (0).

    ``b T`` is the velocity-damper form (scaled with the step duration); ``c`` a geometric bound that
    is not (like the position limits).
    """

    A: FloatArray
    b: FloatArray
    c: FloatArray | None = None


class InequalityConstraint(ABC):
    """A constraint that contributes rows ``A Δq ≤ b T`` to a level."""

    def __init__(self, name: str) -> None:
        self.name = name

    @abstractmethod
    def compute(self, model: KinematicModel) -> Inequality:
        """Rows at the configuration of the last ``model.update`` (may be empty: shape (0, nv))."""


class LinearInequality(InequalityConstraint):
    """Constant rows ``A Δq ≤ b T``.

    Args:
        name: constraint name.
        A: (m, nv) matrix.
        b: (m,) bound per unit of step duration [unit of ``A Δq`` per second].
    """

    def __init__(self, name: str, A: FloatArray, b: FloatArray) -> None:
        super().__init__(name)
        A = np.atleast_2d(np.asarray(A, dtype=float))
        b = np.atleast_1d(np.asarray(b, dtype=float))
        if A.shape[0] != b.shape[0]:
            raise ConfigurationError(
                f"constraint '{name}': A has {A.shape[0]} rows, b {b.shape[0]}"
            )
        self._rows = Inequality(A, b)

    def compute(self, model: KinematicModel) -> Inequality:
        if self._rows.A.shape[1] != model.nv:
            raise ConfigurationError(
                f"constraint '{self.name}': A has {self._rows.A.shape[1]} columns, model nv={model.nv}"
            )
        return self._rows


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
        if not 0.0 <= security_distance < influence_distance:
            raise ConfigurationError(
                f"damper '{name}': need 0 <= d_s < d_i, got d_s={security_distance}, "
                f"d_i={influence_distance}"
            )
        if damping <= 0.0:
            raise ConfigurationError(f"damper '{name}': damping ξ must be > 0, got {damping}")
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

    def compute(self, model: KinematicModel) -> Inequality:
        t, point, centre_distance = self._closest(model)
        d = centre_distance - self.radius
        if d >= self.influence_distance:
            return Inequality(np.zeros((0, model.nv)), np.zeros(0))
        normal = (point - self.centre) / max(centre_distance, 1e-12)
        J0 = model.frame_jacobian(self.start_id)[:3]
        J1 = model.frame_jacobian(self.end_id)[:3]
        J_point = (1.0 - t) * J0 + t * J1
        J_d = normal @ J_point
        bound = (
            self.damping
            * (d - self.security_distance)
            / (self.influence_distance - self.security_distance)
        )
        return Inequality(-J_d[None, :], np.array([bound]))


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
        #: ``model.data`` whose placement views are cached (see compute)
        self._bound_data: object | None = None
        self._bound_pose: object | None = None
        self._bound_translation = np.zeros(3)
        self._bound_rotation_t = np.eye(3)
        self._empty: Inequality | None = None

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

    def compute(self, model: KinematicModel) -> Inequality:
        data = model.data
        if data is not self._bound_data:
            # live views of the frame placement: valid across updates of this data
            pose = data.oMf[self.frame_id]
            self._bound_data = data
            self._bound_pose = pose
            self._bound_translation = pose.translation
            self._bound_rotation_t = pose.rotation.T
            self._empty = Inequality(np.zeros((0, model.nv)), np.zeros(0))
        arms = np.dot(self.points, self._bound_rotation_t)  # (P, 3) world offsets R p
        d = arms[:, 2] + (float(self._bound_translation[2]) - self.plane_height)
        active = d < self.influence_distance
        count = int(np.count_nonzero(active))
        if not count:
            assert self._empty is not None
            return self._empty  # zero-size arrays: sharing them is safe
        if count < d.size:
            arms, d = arms[active], d[active]
        J = model.frame_jacobian(self.frame_id)
        # minus the z row of J_v - [a]^ J_ω, i.e. -(J_z + a_y J_ωx - a_x J_ωy), as one product
        W = np.empty((count, 3))
        W[:, 0] = -1.0
        W[:, 1] = -arms[:, 1]
        W[:, 2] = arms[:, 0]
        A = W @ J[2:5]
        if self._scale != 1.0:
            A *= self._scale
        if self.geometric:
            return Inequality(A, np.zeros(count), self._scale * (d - self.security_distance))
        bound = (
            self._scale
            * self.damping
            * (d - self.security_distance)
            / (self.influence_distance - self.security_distance)
        )
        return Inequality(A, bound)
