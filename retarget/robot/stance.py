"""Can the robot stand with its feet at two given poses? Where nearest can it? (the legs' IK)

Both feet on the ground are level-1 (hard) targets of the retargeting IK; a stance the legs cannot
reach makes level 1 infeasible. :class:`StanceCheck` answers the question for one pair of foot poses
by solving the legs' inverse kinematics with the free-flyer root free and every leg joint kept
``margin`` inside its range (a stance reachable only with joints at their stops is not taken as
reachable: the step-wise IK has no room to move there): bounded Gauss-Newton steps (one small QP
each), from the reference pose placed between the two feet.

With ``level_pelvis`` the pelvis must stand level too (its roll and pitch are rows of the solve):
for legs without an ankle roll (Unitree H1) a flat foot's roll is the pelvis roll plus the hip roll,
and a stance the legs reach only with the pelvis rolled by 20° and the hips and ankles at their
margins (the performer's toe-out walking stances, measured) is one the retargeting IK, which keeps
the pelvis near the performer's, upright one, does not find: level 1 fell back at the touch-downs.

:meth:`StanceCheck.project` answers the second question: the same solve with the landing foot's
horizontal position and yaw made soft (pulled towards the wanted pose with a small weight), its
height, roll and pitch and the standing foot's whole pose kept hard. The landing pose the legs
reach is reachable by construction and, of those near the solve's path, the nearest to the wanted
one: a *projection* on the thin set of stances such legs have, which a blend towards the reference
stance meets only at its far end.

The Gauss-Newton iterations of :meth:`StanceCheck.solve` run compiled
(``retarget/ik/native/stance.cpp``: the same formulas and stopping rules, the same DAQP solve) when
the extension is built (``retarget.ik.native_step.native_available``) and the model's joints are
ones the compiled kinematics cover; otherwise, or with ``RETARGET_NATIVE=0``, in Python (about 10x
slower: H1 on LAFAN1 spends 1.6 s in these solves in Python, 0.15 s compiled). The two differ by
roundings only (numpy's BLAS sums its products in another order), which the steps' small damping
magnifies along the redundant (root and legs) directions: configurations agree to ~2e-10 on a
stance reached, ~1e-8 on one out of reach (``tests/robot/test_stance_native.py``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from retarget.body import FEET, PELVIS
from retarget.ik import qp
from retarget.ik.model import KinematicModel

FloatArray = npt.NDArray[np.float64]

#: Leg joints are kept this far inside their ranges [rad].
STANCE_MARGIN = 0.05
#: Gauss-Newton iterations.
STANCE_ITERATIONS = 40
#: A projection's hard rows count as met when their remaining error is below this (position [m]
#: and orientation [rad] together, Euclidean).
STANCE_TOLERANCE = 1e-3
#: A stance passes the check (``StanceCheck.__call__``) when the remaining foot error is below this
#: [m and rad, Euclidean]: the precision level 1 is held to (SPEC §5: feet error ≤ 0.1 mm). A
#: stance the legs reach only approximately is one the retargeting IK cannot hold either. Measured
#: on H1, LAFAN1 (a kick landing 0.41 m beside the standing foot, both feet turned -20°): with
#: 1e-3 the check passed a stance its solve reached only to 0.8 mm, in a deep squat (hips at -1.6
#: rad, pelvis 0.23 m below its target) with the ankles at their margins; level 1 fell back on the
#: 6 steps of that stance, the feet 67 mm off. With 1e-4 the landing is projected (21 mm) and met.
CHECK_TOLERANCE = 1e-4
#: Extra margin [rad] of ``StanceCheck.roomy``: a stance the legs reach only nearer their stops
#: than this is one the retargeting IK, arriving from elsewhere, may not find (``mapping.stance``,
#: ``PIVOT_YAW_TOLERANCE``).
ROOMY_MARGIN = 0.2
#: Largest joint change of one iteration [rad].
_MAX_STEP = 0.5
#: Regularisation of the iterations' QP Hessian ``JᵀJ + _DAMPING I`` [-].
_DAMPING = 1e-6
#: Weight of the landing foot's horizontal position rows in a projection, relative to the hard
#: rows' 1 [-]: small, so that the hard rows' residual at the optimum (≈ weight² x the pull's
#: distance) stays far below ``STANCE_TOLERANCE``.
PROJECTION_PULL = 0.01
#: Metres of landing position one radian of landing yaw weighs like in a projection [m/rad].
PROJECTION_YAW_LENGTH = 0.2
#: Gauss-Newton iterations per frame of ``StanceCheck.hold_pelvis``: each frame starts from the
#: previous frame's configuration, a small step away (LAFAN1 on JVRC-1, the two solves of
#: ``mapping.stance.swing_feet_within_reach``: 0.45 s more for the targets with 3 iterations and
#: ``HOLD_CONVERGED`` 1e-3, 1.5-2.2 s with 5 and 1e-4, measured with the machine loaded).
HOLD_ITERATIONS = 3
#: Largest joint change of one ``hold_pelvis`` iteration [rad]: where the pelvis target is out
#: of reach the soft rows' Gauss-Newton step overshoots into the straight-leg singularity (JVRC-1,
#: the pelvis 5 cm above the reference: one 0.5 rad step straightened the knees and lifted the
#: feet 2.3 cm off their hard rows); small steps from the previous frame's solution do not.
HOLD_MAX_STEP = 0.1
#: ``hold_pelvis`` stops a frame's solve when no variable moves more than this [m and rad].
HOLD_CONVERGED = 1e-3
#: A projection stops when no joint moves more than this in one iteration [rad].
_CONVERGED_STEP = 1e-5


class StanceCheck:
    """Whether a floating-base robot's legs reach two foot poses, and where nearest (docstring).

    Args:
        model: the robot model (floating base).
        reference: its reference configuration (the start of every solve).
        frames: semantic body -> frame; needs ``left_foot`` and ``right_foot`` (and ``pelvis``
            with ``level_pelvis``).
        margin: leg joints stay this far inside their ranges [rad].
        level_pelvis: a stance is reachable only with the pelvis level (no roll, no pitch).
    """

    def __init__(
        self,
        model: KinematicModel,
        reference: FloatArray,
        frames: Mapping[str, str],
        *,
        margin: float = STANCE_MARGIN,
        level_pelvis: bool = False,
    ) -> None:
        self.model = model
        self._frames = dict(frames)
        self._margin = margin
        self._level_pelvis = level_pelvis
        #: the check with ``ROOMY_MARGIN`` more margin (``roomy``), built on first use
        self._roomy: StanceCheck | None = None
        self._data = model.model.createData()  # its own: the IK's model data is left alone
        self.reference = np.array(reference, dtype=float)
        self.foot_ids = [model.frame_id(frames[foot]) for foot in FEET]
        self.pelvis_id = model.frame_id(frames[PELVIS]) if level_pelvis else None
        #: the stances the legs reach form a thin set (``level_pelvis``: no ankle roll): a solve
        #: from the reference start misses projections the retargeting IK holds (H1, LAFAN1: with
        #: those re-checked and blended instead, level 1 fell back on 808 steps), so
        #: ``mapping.stance`` keeps a projection of such legs without re-checking it
        self.thin_stances = level_pelvis
        #: the pelvis frame the ``hold_pelvis`` rows pull (None: the frames name no pelvis)
        self.hold_id = model.frame_id(frames[PELVIS]) if PELVIS in frames else None
        names = model.joint_names
        columns = list(range(model.root_nv))
        q_index, lower, upper = [], [], []
        for fid in self.foot_ids:
            joint = int(model.model.frames[fid].parentJoint)
            while joint > 0:
                name = model.model.names[joint]
                if name in names:
                    i = names.index(name)
                    columns.append(int(model.joint_v_index[i]))
                    q_index.append(int(model.joint_q_index[i]))
                    low, high = float(model.limits.lower[i]), float(model.limits.upper[i])
                    shrink = min(margin, 0.25 * (high - low))
                    lower.append(low + shrink)
                    upper.append(high - shrink)
                joint = int(model.model.parents[joint])
        self._columns = np.array(columns, dtype=np.int64)
        self._q_index = np.array(q_index, dtype=np.int64)
        self._lower = np.array(lower)
        self._upper = np.array(upper)
        self._root = model.root_nv
        pin.framesForwardKinematics(model.model, self._data, self.reference)
        self._rest = [self._data.oMf[fid].homogeneous.copy() for fid in self.foot_ids]
        #: rows of the solve: 6 per foot, then 2 (pelvis roll and pitch) with ``level_pelvis``
        self.rows = 12 + (2 if level_pelvis else 0)
        #: the compiled solve (``_native.StanceSolver``), built on the first solve that may use it
        self._native: Any = None
        #: the compiled kinematics do not cover this model (the Python loop runs)
        self._native_unsupported = False
        #: the compiled solve of ``hold_pelvis`` (the pelvis pose rows), built on first use
        self._native_hold: Any = None

    def __getstate__(self) -> dict[str, Any]:
        """Pickled without the compiled solver (rebuilt on the next solve)."""
        state = self.__dict__.copy()
        state["_native"] = None
        state["_native_hold"] = None
        state["_roomy"] = None
        return state

    def _native_solver(self) -> Any:
        """The compiled solve, or None where the Python loop runs (module docstring)."""
        # imported here: retarget.ik.native_step imports the IK solver (and scipy), which
        # ``import retarget.robot`` does not need otherwise (0.16 s)
        from retarget.ik.native_step import native_available

        if not native_available() or self._native_unsupported:
            return None
        if self._native is None:
            from retarget.ik import _native  # type: ignore[attr-defined]  # compiled (setup.py)
            from retarget.ik.native_model import native_kinematics

            frames = self.foot_ids + ([] if self.pelvis_id is None else [self.pelvis_id])
            try:
                kinematics = native_kinematics(self.model, frames)
            except NotImplementedError:
                self._native_unsupported = True
                return None
            self._native = _native.StanceSolver(
                kinematics,
                -1 if self.pelvis_id is None else 2,
                self._columns.tolist(),
                self._q_index.tolist(),
                self._lower.tolist(),
                self._upper.tolist(),
                self._root,
                STANCE_ITERATIONS,
                _MAX_STEP,
                _DAMPING,
            )
        return self._native

    def _native_hold_solver(self) -> Any:
        """The compiled ``hold_pelvis`` solve (feet and the pelvis pose), or None."""
        if self._native_solver() is None or self.hold_id is None:
            return None
        if self._native_hold is None:
            from retarget.ik import _native  # type: ignore[attr-defined]  # compiled (setup.py)
            from retarget.ik.native_model import native_kinematics

            try:
                kinematics = native_kinematics(self.model, [*self.foot_ids, self.hold_id])
            except NotImplementedError:
                return None
            self._native_hold = _native.StanceSolver(
                kinematics,
                2,
                self._columns.tolist(),
                self._q_index.tolist(),
                self._lower.tolist(),
                self._upper.tolist(),
                self._root,
                HOLD_ITERATIONS,
                HOLD_MAX_STEP,
                _DAMPING,
                pelvis_pose=True,
            )
        return self._native_hold

    def _start(self, targets: list[FloatArray]) -> FloatArray:
        """The reference configuration moved so that its feet sit on the targets on average."""
        q = self.reference.copy()
        if not self.model.floating_base:
            return q
        turns = [
            np.arctan2(*((t[:3, :3] @ r[:3, :3].T)[[1, 0], 0]))
            for t, r in zip(targets, self._rest, strict=True)
        ]
        yaw = float(np.angle(np.sum(np.exp(1j * np.asarray(turns)))))
        turn = pin.rpy.rpyToMatrix(0.0, 0.0, yaw)
        middle = 0.5 * (targets[0][:3, 3] + targets[1][:3, 3])
        rest_middle = 0.5 * (self._rest[0][:3, 3] + self._rest[1][:3, 3])
        move = pin.SE3(turn, middle - turn @ rest_middle)
        q[:7] = pin.SE3ToXYZQUAT(move * pin.XYZQUATToSE3(q[:7]))
        return q

    def _error(self, targets: list[FloatArray]) -> FloatArray:
        """The solve's error rows at the current frame placements (``rows``)."""
        errors = []
        for fid, target in zip(self.foot_ids, targets, strict=True):
            pose = self._data.oMf[fid]
            errors.append(target[:3, 3] - pose.translation)
            errors.append(pin.log3(target[:3, :3] @ pose.rotation.T))
        if self.pelvis_id is not None:
            rotation = self._data.oMf[self.pelvis_id].rotation
            heading = rotation[:2, 0]
            level = pin.rpy.rpyToMatrix(0.0, 0.0, float(np.arctan2(heading[1], heading[0])))
            errors.append(pin.log3(level @ rotation.T)[:2])
        return np.concatenate(errors)

    def _jacobian(self) -> FloatArray:
        """(rows, columns) Jacobian of the rows' frames (after ``computeJointJacobians``)."""
        pm, data = self.model.model, self._data
        frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        blocks = [pin.getFrameJacobian(pm, data, fid, frame) for fid in self.foot_ids]
        if self.pelvis_id is not None:
            blocks.append(pin.getFrameJacobian(pm, data, self.pelvis_id, frame)[3:5])
        return np.vstack(blocks)[:, self._columns]

    def solve(
        self,
        left: FloatArray,
        right: FloatArray,
        *,
        weights: FloatArray | None = None,
        enough: float = 1e-6,
        converged: float = 0.0,
    ) -> tuple[FloatArray, float]:
        """The legs' inverse kinematics towards two foot poses, joints inside their ranges.

        The iterations run compiled where they can, else in Python (module docstring); either way
        the model data (``_data``) is left at the returned configuration (``project`` reads it).

        Args:
            left: (4, 4) left foot frame pose in the world.
            right: (4, 4) right foot frame pose in the world.
            weights: (rows,) weight of each error row (left position, left orientation, right
                position, right orientation, in world axes; then the pelvis roll and pitch);
                None: all 1.
            enough: stop as soon as the weighted error is below this.
            converged: stop as soon as no variable moves more than this in one iteration
                [m and rad] (0: run every iteration).

        Returns:
            ``(q, error)``: the configuration reached and its weighted error [m and rad,
            Euclidean].
        """
        pm, data = self.model.model, self._data
        targets = [np.asarray(left, dtype=float), np.asarray(right, dtype=float)]
        w = np.ones(self.rows) if weights is None else np.asarray(weights, dtype=float)
        q = self._start(targets)
        native = self._native_solver()
        if native is not None:
            q, error = native.solve(q, targets[0], targets[1], w, float(enough), float(converged))
            pin.framesForwardKinematics(pm, data, q)  # the placements the Python loop leaves
            return q, float(error)
        return self._iterate(q, lambda: self._error(targets), self._jacobian, w, enough, converged)

    def _iterate(
        self,
        q: FloatArray,
        error: Callable[[], FloatArray],
        jacobian: Callable[[], FloatArray],
        w: FloatArray,
        enough: float,
        converged: float,
        iterations: int = STANCE_ITERATIONS,
        max_step: float = _MAX_STEP,
    ) -> tuple[FloatArray, float]:
        """The Python Gauss-Newton loop of ``solve`` (and ``hold_pelvis``): rows ``error()``
        and their Jacobian ``jacobian()`` at the model data's placements, weighted by ``w``."""
        pm, data = self.model.model, self._data
        n = self._columns.size
        root = self._root
        for _ in range(iterations):
            pin.computeJointJacobians(pm, data, q)
            pin.updateFramePlacements(pm, data)
            weighted = w * error()
            if float(np.linalg.norm(weighted)) < enough:
                return q, float(np.linalg.norm(weighted))
            J = w[:, None] * jacobian()
            theta = q[self._q_index]
            x_lower = np.full(n, -1e30)
            x_upper = np.full(n, 1e30)
            x_lower[root:] = np.maximum(np.minimum(self._lower - theta, 0.0), -max_step)
            x_upper[root:] = np.minimum(np.maximum(self._upper - theta, 0.0), max_step)
            problem = qp.QPProblem(
                J.T @ J + _DAMPING * np.eye(n),
                -J.T @ weighted,
                np.zeros((0, n)),
                np.zeros(0),
                np.zeros(0),
                x_lower,
                x_upper,
            )
            solution = qp.solve(problem)
            if not solution.found or solution.x is None:
                break
            step = np.zeros(pm.nv)
            step[self._columns] = solution.x
            q = pin.integrate(pm, q, step)
            if float(np.max(np.abs(solution.x))) < converged:
                break
        pin.framesForwardKinematics(pm, data, q)
        return q, float(np.linalg.norm(w * error()))

    def hold_pelvis(
        self, feet: FloatArray, pelvis: FloatArray, weights: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Per frame, the pelvis pose and foot positions the legs reach nearest the targets.

        The legs' inverse kinematics of ``solve`` with 6 more rows, the pelvis frame's pose
        (position, then orientation, world axes) towards ``pelvis``; each frame's solve starts
        from the previous frame's configuration (the first from the reference pose between its
        feet), so a sequence of nearby targets gives nearby poses.

        Args:
            feet: (N, 2, 4, 4) left and right foot frame targets in the world.
            pelvis: (N, 4, 4) pelvis frame targets.
            weights: (N, 18) row weights: left foot (position, orientation), right foot, pelvis
                (position, orientation) [-].

        Returns:
            ``(pelvis_reached, feet_reached)``: (N, 4, 4) pelvis poses and (N, 2, 3) foot frame
            positions [m] of the configurations reached.

        Raises:
            ValueError: the frames name no pelvis.
        """
        if self.hold_id is None:
            raise ValueError("hold_pelvis: the stance check was given no pelvis frame")
        feet = np.asarray(feet, dtype=float)
        pelvis = np.asarray(pelvis, dtype=float)
        weights = np.asarray(weights, dtype=float)
        count = pelvis.shape[0]
        pelvis_out = np.empty((count, 4, 4))
        feet_out = np.empty((count, 2, 3))
        native = self._native_hold_solver()
        pm, data = self.model.model, self._data
        if native is not None and count:  # every frame in one compiled call
            last, pelvis_out, feet_out = native.hold_sequence(
                self._start([feet[0, 0], feet[0, 1]]), feet, pelvis, weights, 1e-9, HOLD_CONVERGED
            )
            pin.framesForwardKinematics(pm, data, last)  # the placements the per-frame loop leaves
            return pelvis_out, feet_out
        q: FloatArray | None = None
        for i in range(count):
            targets = [feet[i, 0], feet[i, 1]]
            if q is None:
                q = self._start(targets)
            target = pelvis[i]

            def rows(
                targets: list[FloatArray] = targets, target: FloatArray = target
            ) -> FloatArray:
                pose = self._data.oMf[self.hold_id]
                return np.concatenate(
                    [
                        self._error(targets)[:12],
                        target[:3, 3] - pose.translation,
                        pin.log3(target[:3, :3] @ pose.rotation.T),
                    ]
                )

            def jacobian() -> FloatArray:
                frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
                ids = [*self.foot_ids, self.hold_id]
                return np.vstack([pin.getFrameJacobian(pm, data, f, frame) for f in ids])[
                    :, self._columns
                ]

            q, _ = self._iterate(
                q,
                rows,
                jacobian,
                weights[i],
                1e-9,
                HOLD_CONVERGED,
                HOLD_ITERATIONS,
                HOLD_MAX_STEP,
            )
            pelvis_out[i] = data.oMf[self.hold_id].homogeneous
            for side, fid in enumerate(self.foot_ids):
                feet_out[i, side] = data.oMf[fid].translation
        return pelvis_out, feet_out

    def residual(self, left: FloatArray, right: FloatArray, *, enough: float = 1e-6) -> float:
        """Smallest foot error found [m and rad, Euclidean] with the legs inside their ranges.

        Args:
            left: (4, 4) left foot frame pose in the world.
            right: (4, 4) right foot frame pose in the world.
            enough: stop as soon as the error is below this.
        """
        return self.solve(left, right, enough=enough)[1]

    def __call__(self, left: FloatArray, right: FloatArray) -> bool:
        """Whether the legs reach both poses (``residual`` under ``CHECK_TOLERANCE``)."""
        # a yes needs no more precision than the tolerance (Gauss-Newton's last digits are slow)
        return self.residual(left, right, enough=0.5 * CHECK_TOLERANCE) < CHECK_TOLERANCE

    def roomy(self, left: FloatArray, right: FloatArray) -> bool:
        """Whether the legs reach both poses with every leg joint ``ROOMY_MARGIN`` further inside
        its range than this check keeps it (a stance with room to move, not one at the stops)."""
        if self._roomy is None:
            self._roomy = StanceCheck(
                self.model,
                self.reference,
                self._frames,
                margin=self._margin + ROOMY_MARGIN,
                level_pelvis=self._level_pelvis,
            )
        return self._roomy(left, right)

    def project(
        self,
        standing: FloatArray,
        landing: FloatArray,
        landing_side: int,
        *,
        pull: float = PROJECTION_PULL,
    ) -> FloatArray | None:
        """The flat landing foot pose nearest to ``landing`` that the legs reach with ``standing``.

        The standing foot's pose and the landing foot's height, roll and pitch are hard rows of
        the solve (weight 1); the landing foot's horizontal position and its yaw are pulled
        towards ``landing`` with the weight ``pull`` (yaw rows ``pull · PROJECTION_YAW_LENGTH``).

        Args:
            standing: (4, 4) the standing foot frame's pose in the world (not moved).
            landing: (4, 4) the wanted pose of the landing foot frame (flat on the ground).
            landing_side: 0 when the left foot lands, 1 for the right.
            pull: weight of the landing position rows [-] (module docstring).

        Returns:
            (4, 4) the landing pose reached: its horizontal position and yaw, the height and the
            flat orientation of ``landing`` (``landing``'s rest tilt kept); None when the hard rows
            stay above ``STANCE_TOLERANCE`` (no stance found near the solve's path).
        """
        weights = np.ones(self.rows)
        soft = 6 * landing_side + np.array([0, 1, 5])  # x, y, and the yaw row of the landing foot
        weights[soft] = pull * np.array([1.0, 1.0, PROJECTION_YAW_LENGTH])
        poses = [standing, landing] if landing_side == 1 else [landing, standing]
        q, _ = self.solve(*poses, weights=weights, converged=_CONVERGED_STEP)
        hard = np.ones(self.rows, dtype=bool)
        hard[soft] = False
        if float(np.linalg.norm(self._error(poses)[hard])) >= STANCE_TOLERANCE:
            return None
        reached = self._data.oMf[self.foot_ids[landing_side]]
        wanted = np.asarray(landing, dtype=float)
        turn = reached.rotation @ wanted[:3, :3].T  # a turn about +Z, up to the hard residual
        yaw = float(np.arctan2(turn[1, 0] - turn[0, 1], turn[0, 0] + turn[1, 1]))
        out = wanted.copy()
        out[:3, :3] = pin.rpy.rpyToMatrix(0.0, 0.0, yaw) @ wanted[:3, :3]
        out[:2, 3] = reached.translation[:2]
        return out
