"""The compiled step's rows of every task and constraint kind against finite differences.

Each kind is written once, in C++ (``retarget/ik/native/rows.cpp``); its Jacobian is checked here
through the binding (``NativeStepper.rows``): along random tangent directions ``δ`` the central
difference of the error (or of the constraint's distance) is ``−J δ`` (``−A δ`` / the scaled
distance), on JVRC-1 in a crouch with its joints off their zero.
"""

from __future__ import annotations

import numpy as np
import pytest
from ik_cases import SETTINGS, crouched

from retarget.ik.constraints import FramePointHeightDamper, SegmentSphereDamper
from retarget.ik.model import KinematicModel
from retarget.ik.native_step import LevelRows, NativeStepper, native_stepper
from retarget.ik.solver import PrioritizedIK
from retarget.ik.tasks import FrameTask, PositionTask, PostureTask

#: tangent step of the central differences [rad or m]
STEP = 1e-6
#: sole corners of the left foot in its ankle frame [m]
CORNERS = np.array(
    [[0.12, 0.05, -0.1], [0.12, -0.05, -0.1], [-0.08, 0.05, -0.1], [-0.08, -0.05, -0.1]]
)


def _configuration(model: KinematicModel) -> np.ndarray:
    q = crouched(model)
    rng = np.random.default_rng(7)
    q[model.joint_q_index] += rng.uniform(-0.2, 0.2, model.joint_q_index.size)
    return q


def _stepper(model: KinematicModel, *, geometric: bool) -> tuple[NativeStepper, np.ndarray]:
    """One mode: level 1 the left ankle's position and the right ankle's orientation (targets at
    their poses at q), level 2 a posture; the left sole's corners above the floor (level 1)."""
    q = _configuration(model)
    model.update(q)
    position = PositionTask("left", model, "l_ankle")
    orientation = FrameTask("right", model, "r_ankle", mask=(False,) * 3 + (True,) * 3)
    posture = PostureTask("posture", model, np.linspace(-0.3, 0.3, len(model.joint_names)))
    floor = FramePointHeightDamper(
        "sole",
        model,
        "l_ankle",
        geometric=geometric,
        points=CORNERS,
        plane_height=-1.0,
        influence_distance=5.0,
        security_distance=0.01,
        damping=0.4,
        weight=4.0,
    )
    solver = PrioritizedIK(
        model, [position, orientation], [posture], inequalities=[floor], settings=SETTINGS
    )
    tables = []
    for task in (position, orientation):
        pose = model.frame_pose(task.frame_id)
        tables.append(
            (
                np.repeat(np.asarray(pose.translation)[None], 2, axis=0),
                np.repeat(np.asarray(pose.rotation)[None], 2, axis=0),
                np.zeros((1, 6)),
                [task],
            )
        )
    stepper = native_stepper([solver], tables, [])  # type: ignore[arg-type]
    assert stepper is not None
    return stepper, q


def _difference(
    stepper: NativeStepper, model: KinematicModel, q: np.ndarray, delta: np.ndarray, level: int
) -> tuple[LevelRows, LevelRows, LevelRows]:
    at = stepper.rows(0, level, 0, q)
    plus = stepper.rows(0, level, 0, model.integrate(q, STEP * delta))
    minus = stepper.rows(0, level, 0, model.integrate(q, -STEP * delta))
    return at, plus, minus


def _directions(model: KinematicModel) -> np.ndarray:
    return np.random.default_rng(3).normal(size=(4, model.nv))


@pytest.mark.parametrize(
    ("rows", "kind"), [(slice(0, 3), "frame position"), (slice(3, 6), "frame orientation")]
)
def test_frame_task_jacobian_matches_finite_differences(
    jvrc1: KinematicModel, rows: slice, kind: str
) -> None:
    stepper, q = _stepper(jvrc1, geometric=True)
    for delta in _directions(jvrc1):
        at, plus, minus = _difference(stepper, jvrc1, q, delta, 1)
        assert at.J.shape == (6, jvrc1.nv)
        assert np.abs(at.error[rows]).max() < 1e-12  # the target is the pose at q
        slope = (plus.error[rows] - minus.error[rows]) / (2.0 * STEP)
        np.testing.assert_allclose(slope, -at.J[rows] @ delta, atol=1e-7, err_msg=kind)
        np.testing.assert_allclose(at.feedback, 10.0 * at.error)  # K e, default gain


def test_posture_task_jacobian_matches_finite_differences(jvrc1: KinematicModel) -> None:
    stepper, q = _stepper(jvrc1, geometric=True)
    for delta in _directions(jvrc1):
        at, plus, minus = _difference(stepper, jvrc1, q, delta, 2)
        slope = (plus.error - minus.error) / (2.0 * STEP)
        np.testing.assert_allclose(slope, -at.J @ delta, atol=1e-8)
    target = np.linspace(-0.3, 0.3, len(jvrc1.joint_names))
    np.testing.assert_allclose(at.error, target - q[jvrc1.joint_q_index], atol=1e-15)


@pytest.mark.parametrize("geometric", [True, False])
def test_sole_height_damper_rows_match_finite_differences(
    jvrc1: KinematicModel, geometric: bool
) -> None:
    stepper, q = _stepper(jvrc1, geometric=geometric)
    scale, security, influence, damping = 2.0, 0.01, 5.0, 0.4
    for delta in _directions(jvrc1):
        at, plus, minus = _difference(stepper, jvrc1, q, delta, 1)
        assert at.A.shape == (4, jvrc1.nv)  # every corner within the influence distance
        # the corners' heights above the plane, from pinocchio (the Python constraint)
        heights = []
        for config in (q, jvrc1.integrate(q, STEP * delta), jvrc1.integrate(q, -STEP * delta)):
            jvrc1.update(config)
            damper = FramePointHeightDamper(
                "check", jvrc1, "l_ankle", points=CORNERS, plane_height=-1.0, influence_distance=5.0
            )
            heights.append(damper.heights(jvrc1))
        h, h_plus, h_minus = heights
        if geometric:  # A Δq <= c: the scaled gap
            np.testing.assert_allclose(at.c, scale * (h - security), atol=1e-12)
            np.testing.assert_allclose(at.b, 0.0)
        else:  # A Δq <= b T: the damped approach speed
            np.testing.assert_allclose(
                at.b, scale * damping * (h - security) / (influence - security), atol=1e-12
            )
            np.testing.assert_allclose(at.c, 0.0)
        slope = scale * (h_plus - h_minus) / (2.0 * STEP)
        np.testing.assert_allclose(at.A @ delta, -slope, atol=1e-7)


def test_segment_sphere_damper_rows_match_finite_differences() -> None:
    """The paper's obstacle damper (Scenario 4's planar arm): ``A δ`` is minus the rate of the
    link-sphere clearance, ``b`` the damped approach speed, for every link within ``d_i``."""
    from retarget import paper

    setup = paper.PaperSetup()
    model = paper.load_arm(setup, np.asarray(setup.velocity_limits, dtype=float))
    q = paper.start_configuration(model, setup) + np.array([0.3, -0.2, 0.25, 0.1])
    model.update(q)
    tip = model.frame_pose(model.frame_id(paper.END_EFFECTOR_FRAME)).translation.copy()
    task = PositionTask("tip", model, paper.END_EFFECTOR_FRAME, mask=(True, True, False))
    task.set_target(tip, tip)
    far = 10.0  # every link within the influence distance
    dampers = [
        SegmentSphereDamper(
            f"link{i}", model, start, end, np.asarray(setup.obstacle_centre), 0.08, far, 0.03, 0.5
        )
        for i, (start, end) in enumerate(paper.LINK_SEGMENTS)
    ]
    solver = PrioritizedIK(model, [task], inequalities=dampers, settings=SETTINGS)
    at = solver.compiled.rows(q, 1)
    assert at.A.shape == (len(dampers), model.nv)
    for delta in np.random.default_rng(5).normal(size=(4, model.nv)):
        distances = []
        for config in (q, q + STEP * delta, q - STEP * delta):
            model.update(config)
            distances.append(np.array([d.distance(model) for d in dampers]))
        d, d_plus, d_minus = distances
        np.testing.assert_allclose(at.b, 0.5 * (d - 0.03) / (far - 0.03), atol=1e-12)
        np.testing.assert_allclose(at.A @ delta, -(d_plus - d_minus) / (2 * STEP), atol=1e-7)


def test_segment_direction_rows_match_finite_differences(jvrc1: KinematicModel) -> None:
    """Kind 2: the unit vector shoulder -> wrist; its error is the tangential rotation-vector
    error to a target direction (the angle between them), and along ``δ`` its rate is ``−J δ``
    (the target held still), ``J`` orthogonal to the segment."""
    from retarget.ik.tasks import SegmentDirectionTask

    q = _configuration(jvrc1)
    jvrc1.update(q)
    start, end = "L_SHOULDER_P", "L_WRIST_R"
    task = SegmentDirectionTask("left_arm", jvrc1, start, end)
    posture = PostureTask("posture", jvrc1, np.zeros(len(jvrc1.joint_names)))
    foot = PositionTask("left", jvrc1, "l_ankle")
    solver = PrioritizedIK(jvrc1, [foot], [task, posture], settings=SETTINGS)

    def direction(config: np.ndarray) -> np.ndarray:
        jvrc1.update(config)
        a = jvrc1.frame_pose(jvrc1.frame_id(start)).translation
        b = jvrc1.frame_pose(jvrc1.frame_id(end)).translation
        return np.asarray((b - a) / np.linalg.norm(b - a))

    d = direction(q)
    turn = np.cross(d, [0.0, 0.0, 1.0])
    target = d + 0.4 * turn / np.linalg.norm(turn)
    target /= np.linalg.norm(target)
    jvrc1.update(q)
    foot_pose = jvrc1.frame_pose(foot.frame_id)
    tables = [
        (
            np.repeat(np.asarray(foot_pose.translation)[None], 2, 0),
            np.repeat(np.eye(3)[None], 2, 0),
            np.zeros((1, 6)),
            [foot],
        ),
        (np.repeat(target[None], 2, 0), np.repeat(np.eye(3)[None], 2, 0), np.zeros((1, 6)), [task]),
    ]
    stepper = native_stepper([solver], tables, [])  # type: ignore[arg-type]
    assert stepper is not None
    at = stepper.rows(0, 2, 0, q)
    rows = slice(0, 3)
    # the error: angle from d to the target, along the target's part orthogonal to d
    angle = np.arccos(np.clip(d @ target, -1.0, 1.0))
    tangent = target - (d @ target) * d
    np.testing.assert_allclose(
        at.error[rows], angle * tangent / np.linalg.norm(tangent), atol=1e-12
    )
    np.testing.assert_allclose(d @ at.J[rows], 0.0, atol=1e-12)
    for delta in _directions(jvrc1):
        rate = (
            direction(jvrc1.integrate(q, STEP * delta))
            - direction(jvrc1.integrate(q, -STEP * delta))
        ) / (2.0 * STEP)
        np.testing.assert_allclose(at.J[rows] @ delta, rate, atol=1e-7)
        plus = stepper.rows(0, 2, 0, jvrc1.integrate(q, STEP * delta))
        minus = stepper.rows(0, 2, 0, jvrc1.integrate(q, -STEP * delta))
        slope = (np.linalg.norm(plus.error[rows]) - np.linalg.norm(minus.error[rows])) / (2 * STEP)
        # the angle's rate is the error's direction times -J δ
        unit = tangent / np.linalg.norm(tangent)
        np.testing.assert_allclose(slope, -unit @ at.J[rows] @ delta, atol=1e-6)


def test_capsule_pair_damper_rows_match_finite_differences(jvrc1: KinematicModel) -> None:
    """The self-collision damper (kind 2): for two capsules on JVRC-1's wrists, ``A δ`` is minus
    the rate of their clearance (the Python closed form on pinocchio's poses), ``b`` the damped
    approach speed, its twin row bounded by the gap ``d − d_s``; a pair beyond ``d_i`` costs no
    row (the broad phase)."""
    from retarget.ik.constraints import CapsulePairDamper

    q = _configuration(jvrc1)
    jvrc1.update(q)
    security, influence, damping = 0.01, 10.0, 0.5
    segment_a = np.array([[0.0, 0.02, -0.05], [0.03, 0.0, -0.2]])
    segment_b = np.array([[0.01, -0.03, 0.0], [-0.02, 0.01, -0.15]])
    damper = CapsulePairDamper(
        "wrists",
        jvrc1,
        "l_wrist",
        "r_wrist",
        segment_a,
        segment_b,
        0.03,
        0.02,
        influence_distance=influence,
        security_distance=security,
        damping=damping,
    )
    far = CapsulePairDamper(
        "far",
        jvrc1,
        "l_wrist",
        "r_ankle",
        segment_a,
        segment_b,
        0.03,
        0.02,
        influence_distance=0.02,
        security_distance=0.0,
        damping=damping,
    )
    assert far.distance(jvrc1) > 0.1
    task = PositionTask("left", jvrc1, "l_ankle")
    solver = PrioritizedIK(jvrc1, [task], inequalities=[damper, far], settings=SETTINGS)
    pose = jvrc1.frame_pose(task.frame_id)
    stepper = native_stepper(
        [solver],  # type: ignore[list-item]
        [
            (
                np.repeat(np.asarray(pose.translation)[None], 2, axis=0),
                np.repeat(np.asarray(pose.rotation)[None], 2, axis=0),
                np.zeros((1, 6)),
                [task],
            )
        ],
        [],
    )
    assert stepper is not None
    for delta in _directions(jvrc1):
        at, _, _ = _difference(stepper, jvrc1, q, delta, 1)
        assert at.A.shape == (2, jvrc1.nv)  # the far pair has no row
        distances = []
        for config in (q, jvrc1.integrate(q, STEP * delta), jvrc1.integrate(q, -STEP * delta)):
            jvrc1.update(config)
            distances.append(damper.distance(jvrc1))
        d, d_plus, d_minus = distances
        assert 0.05 < d < influence
        # the damper -J_d Δq <= ξ (d - d_s) / (d_i - d_s) T, and the same row <= d - d_s
        np.testing.assert_allclose(
            at.b, [damping * (d - security) / (influence - security), 0.0], atol=1e-12
        )
        np.testing.assert_allclose(at.c, [0.0, d - security], atol=1e-12)
        slope = (d_plus - d_minus) / (2 * STEP)
        np.testing.assert_allclose(at.A @ delta, [-slope, -slope], atol=1e-7)
