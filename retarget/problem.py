"""The retargeting IK problem: prioritized tasks per semantic body, fed from per-frame targets.

The paper's Scenario 5 set-up (SPEC §2.7): level 1 = both feet (6-D pose); level 2 = pelvis (6-D),
hands (position, plus orientation where the robot has a real hand), torso and head orientation where
mapped, and a posture term that keeps the rest of the body near the robot's reference pose.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from retarget.body import FEET, HANDS, HEAD, PELVIS, TORSO, BodyTargets
from retarget.ik.constraints import FramePointHeightDamper, InequalityConstraint
from retarget.ik.model import KinematicModel
from retarget.ik.native_step import native_stepper
from retarget.ik.path import PathSolution
from retarget.ik.settings import SolverSettings
from retarget.ik.solver import PrioritizedIK
from retarget.ik.tasks import (
    FrameTask,
    OrientationTask,
    PostureTask,
    SegmentDirectionTask,
    Task,
)
from retarget.ik.tracking import track_path
from retarget.mapping.feet import lowest_corner_heights
from retarget.mapping.segments import segment_weight

FloatArray = npt.NDArray[np.float64]

#: Scale from the settings' posture weight to the slack weight of one posture row: with the default
#: settings weight 0.01 a posture row weighs 1e-5 of a hand row, so 1 rad of posture error costs as
#: much as 3 mm of hand error (the posture only fills the null space of the other tasks).
POSTURE_WEIGHT_SCALE = 1e-3
#: Metres of hand error that one radian of hand orientation error weighs like; 0 (the default):
#: hands are position tasks. Measured on LAFAN1's first 1200 frames on JVRC-1: with 0.02 the run
#: takes 1.95x the clip's duration, with 0.005 1.52x, with 0 1.27x — the performer's forearm twist is
#: fast and JVRC-1's forearm-twist joints are slow (3.6 rad/s), so following hand orientation mostly
#: slows the motion down. A robot's settings may enable it (``[weights] hand_orientation``).
DEFAULT_HAND_ORIENTATION = 0.0
#: Gain of the level-2 tasks' error feedback K [1/s]: K ε ≈ 1 at 30 fps removes the previous
#: step's remainder in one step (measured: halves hand and pelvis errors against K = 10).
SOFT_GAIN = 30.0
#: Weight of a foot in contact against a swinging foot's position (1) [-]. Level-1 weights only act
#: when level 1 is infeasible (its slack fallback): the standing foot then stays where it is locked
#: and the swing foot gives way. With equal weights H1 on LAFAN1 slid its standing foot 1.13 m in a
#: kick it cannot reach (frame 2014); with 100: 0.37 m on the swing foot, 20 -> 13 fallback steps,
#: penetration 338 -> 155 mm (benchmarks/quality.py --robots h1). No other run has a fallback.
CONTACT_FALLBACK_WEIGHT = 100.0
#: Gain of the level-1 tasks' error feedback K [1/s] (the corrective solve removes the rest).
HARD_GAIN = 10.0
#: Gain of the posture's pull towards the reference [1/s].
POSTURE_GAIN = 1.0


def rotation_log_batch(R: FloatArray) -> FloatArray:
    """(N, 3, 3) rotations -> (N, 3) rotation vectors [rad] (batch SO(3) log)."""
    R = np.asarray(R, dtype=float)
    cos = np.clip((np.trace(R, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cos)
    vee = np.stack(
        [R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=1
    )
    sin = np.sin(angle)
    small = angle < 1e-6
    factor = np.where(small, 0.5 + angle**2 / 12.0, angle / (2.0 * np.where(small, 1.0, sin)))
    out = factor[:, None] * vee
    # near π the vee part vanishes: use the diagonal (rare for per-frame increments)
    near_pi = angle > np.pi - 1e-4
    if near_pi.any():
        for i in np.flatnonzero(near_pi):
            w, v = np.linalg.eigh((R[i] + R[i].T) / 2.0)
            axis = v[:, int(np.argmax(w))]
            out[i] = axis * angle[i]
    return out


#: Largest path increment of one IK step, relative to the pelvis: a source frame whose targets move
#: further is split into sub-steps along the same path, so the linearisation stays accurate (fast swing
#: feet at 30 fps move up to 18 cm and 1 rad per frame). A translation of the whole body is exact in
#: one step, so the pelvis's own translation does not count [m]. The output rows between two step
#: ends follow a quadratic through the corrected midpoint, which leaves a standing foot a few µm-mm
#: off its lock inside long steps: with 0.08 m, SPEC §5 skating of the locked feet alone was 1.3-1.7
#: mm/s on LAFAN1 and 2.1 mm/s on the Bandai run (G1), and a standing foot sagged up to 1.4 mm while
#: the other one landed; 0.04 m brings them to 1.2 / 0.7 mm/s overall and 0.4 mm (measured with
#: benchmarks/quality.py, jvrc1 and g1). The feet's own motion decides it; the other targets (hands,
#: head) split a step beyond ``MAX_STEP_TRANSLATION_OTHERS``: on LAFAN1/jvrc1 that is 7,083 steps
#: instead of 8,610 with the same bars met, and CMU 01_01 keeps its pace (dilation 1.05, not 1.19).
MAX_STEP_TRANSLATION = 0.04
#: Same for the targets other than the feet [m].
MAX_STEP_TRANSLATION_OTHERS = 0.08
#: Same for rotations (world) [rad].
MAX_STEP_ROTATION = 0.3


@dataclass
class TaskSet:
    """The tasks and hard inequalities of one foot-contact state."""

    level1: list[Task]
    level2: list[Task]
    inequalities: list[InequalityConstraint]
    soft_inequalities: list[InequalityConstraint] = field(default_factory=list)


@dataclass
class RetargetingProblem:
    """Tasks of a robot and the function that loads step ``s``'s targets into them.

    Each source frame interval ``k → k + 1`` is one IK step, or several sub-steps along the same
    path when its targets move further than ``MAX_STEP_TRANSLATION`` / ``MAX_STEP_ROTATION``.

    A foot's pose is hard (level 1, 6-D) on every step that touches a contact frame; during a swing
    its position stays hard and its orientation becomes soft (the ``<foot>_swing`` task), so a swing
    foot pitched beyond the robot's ankle range cannot make level 1 infeasible (with
    ``SOFT_FEET_IN_FLIGHT`` the feet positions are soft too while both feet are off the ground). A
    swinging foot's sole corners are kept above the ground by hard geometric constraints. On the
    steps that end within ``LANDING_TIME`` of its next contact a swing foot's orientation weighs
    ``LANDING_ORIENTATION_WEIGHT`` instead, so it lands with the orientation it is locked in.
    ``modes`` holds one task set per state pair of ``MODE_STATES``: the first four are the contact
    states ``(left in contact, right in contact)``, indexed ``2·left + right``, then the ones with
    a landing foot.

    Attributes:
        level1: hard tasks of the all-contact mode (both feet 6-D).
        level2: soft tasks of the all-contact mode (pelvis, hands, torso, head, posture).
        set_targets: ``set_targets(s)`` loads the targets at the start and end of step ``s``.
        frame_count: number of source frames N.
        step_frames: (S,) source frame each step moves towards (``k + 1``).
        step_min_durations: (S,) ``ε`` of each step: the frame period divided among its sub-steps [s].
        modes: the task sets, one per ``MODE_STATES`` entry.
        step_modes: (S,) index into ``modes`` per step.
        step_peel_modes: (S,) the mode to solve a step in again when level 1 is out of reach in
            its own, or -1: on a step at whose end a foot leaves the ground (its lift-off), that
            foot's orientation soft (``SWING``), so it may peel off the floor about its ankle
            instead of staying flat on its lock (``LIFT_OFF_PEEL``).
    """

    level1: list[Task]
    level2: list[Task]
    set_targets: Callable[[int], None]
    frame_count: int
    step_frames: npt.NDArray[np.int64]
    step_min_durations: FloatArray
    modes: list[TaskSet]
    step_modes: npt.NDArray[np.int64]
    step_peel_modes: npt.NDArray[np.int64] | None = None
    #: per body: (positions (S+1, 3), rotations (S+1, 3, 3), increments (S, 6), its frame tasks),
    #: what ``set_targets`` loads (for the compiled step, ``retarget.ik.native_step``)
    target_tables: list[tuple[FloatArray, FloatArray, FloatArray, list[FrameTask]]] = field(
        default_factory=list
    )
    #: per swing-clearance damper: (damper, (S,) security distances [m], band [m]) as
    #: ``set_targets`` sets them
    clearance_floors: list[tuple[FramePointHeightDamper, FloatArray, float]] = field(
        default_factory=list
    )

    @property
    def step_count(self) -> int:
        """Number of IK steps S (>= N - 1)."""
        return int(self.step_frames.shape[0])


#: Sole constraints on a swinging foot (geometric, not T-scaled: a landing is not slowed down):
#: active below d_i [m]; the corners stay above d_s [m] (0.1 mm below the ground, so a sole leaving
#: the ground flat is not forced up at once); ξ [m/s] is unused in the geometric form. A foot in
#: contact is locked flat on the ground by its level-1 task instead.
SOLE_INFLUENCE = 0.15
SOLE_SECURITY = -0.0001
SOLE_DAMPING = 0.5
#: Soft clearance of a swinging foot's sole corners on every step of a swing but its lift-off (the
#: landing steps too: its floor follows the target down to the touch-down): a velocity damper
#: (level 2) keeps the corners above d_s [m], active below d_i = d_s + ``SWING_CLEARANCE_BAND``
#: [m], ξ [m/s], its slack weighing
#: ``SWING_CLEARANCE_WEIGHT`` [-]. Where the swing target itself passes lower (a foot skimming the
#: floor), d_s follows it: the target's lowest corner at the step's end less
#: ``SWING_CLEARANCE_MARGIN`` [m]. Without it, a robot whose ankle stops before the performer's (H1:
#: −0.87 rad) dragged its toe along the floor at up to 3.9 m/s while the soft foot orientation gave
#: way (SPEC §5 skating counts any sole corner within 5 mm of the ground: 27.7 mm/s on the Bandai
#: walk-turn-right).
SWING_CLEARANCE = 0.008
SWING_CLEARANCE_MARGIN = 0.005
SWING_CLEARANCE_BAND = 0.022
SWING_CLEARANCE_DAMPING = 0.5
SWING_CLEARANCE_WEIGHT = 1e4
#: Weight of a swing foot's orientation (soft) [-].
SWING_ORIENTATION_WEIGHT = 1.0
#: Weight of a swing foot's orientation on its landing steps (soft) [-]. A landing step is one that
#: ends at most ``LANDING_TIME`` before the foot's contact begins. The touch-down step (hard 6-D) must
#: catch up whatever orientation error the swing arrives with, in one step and within 10 mm of the
#: floor: measured on LAFAN1 (JVRC-1), swings arriving 7-29° off made the landing sole slide through
#: SPEC §5's 5 mm band at up to 0.9 m/s and go 2 mm below the ground, and the standing foot sag
#: 1.4-2.5 mm and slide while the body swung round to land. Weighting the orientation 100x for the
#: last ``LANDING_TIME`` brings the swing foot to its landing orientation while it is still clear
#: (JVRC-1 LAFAN1 penetration 2.5 -> 1.4 mm, G1 1.2 -> 0.7 mm; skating 2.8 -> 2.4, 2.3 -> 1.8 mm/s).
LANDING_ORIENTATION_WEIGHT = 100.0
#: How long before a contact a swing foot's orientation weighs ``LANDING_ORIENTATION_WEIGHT`` [s].
LANDING_TIME = 0.1
#: A foot's state on a step: swinging, in contact (hard 6-D), or landing (``LANDING_TIME``).
SWING, CONTACT, LANDING = 0, 1, 2
#: ``(left, right)`` foot states of each mode, in ``RetargetingProblem.modes`` order: the first four
#: are the contact states ``2·left + right``, then the ones with a landing foot.
MODE_STATES = (
    (SWING, SWING),
    (SWING, CONTACT),
    (CONTACT, SWING),
    (CONTACT, CONTACT),
    (SWING, LANDING),
    (CONTACT, LANDING),
    (LANDING, SWING),
    (LANDING, CONTACT),
    (LANDING, LANDING),
)
#: A lift-off step whose level 1 is out of reach is solved again with the lifting foot's
#: orientation soft (``RetargetingProblem.step_peel_modes``): it peels off about its ankle, as a
#: heel or toe lifts first. Measured on H1 LAFAN1 (a lunge, the feet 1.35 m apart as the front
#: foot lifts): the lifting foot flat on its lock left the rear swing foot's target 0.76 mm out
#: of the legs' reach (level 1 fell back). Always soft at lift-off instead (every step): skating
#: 3.6 -> 6.2 mm/s (the lifting feet turning on the floor); so only where level 1 needs it.
LIFT_OFF_PEEL = True
#: Weight of a foot's position while both feet are off the ground (soft) [-].
FLIGHT_POSITION_WEIGHT = 100.0
#: Whether the feet positions are soft in flight (both feet off the ground).
SOFT_FEET_IN_FLIGHT = False


def build_problem(
    model: KinematicModel,
    frames: dict[str, str],
    targets: BodyTargets,
    reference_joint_positions: FloatArray,
    weights: dict[str, float],
    sole_corners: dict[str, FloatArray] | None = None,
    segments: dict[str, tuple[str, str]] | None = None,
    self_collision: Sequence[InequalityConstraint] = (),
    soft_self_collision: Sequence[InequalityConstraint] = (),
) -> RetargetingProblem:
    """Tasks for every body that both the robot and the targets have.

    Args:
        model: the robot model.
        frames: semantic body -> robot frame name.
        targets: per-frame world poses of the robot frames.
        reference_joint_positions: (J,) posture reference [rad].
        weights: settings weights (``pelvis``, ``hands``, ``torso``, ``head``, ``posture``,
            optionally ``hand_orientation``: metres of hand error one radian weighs; 0 = position only).
        sole_corners: foot body -> (4, 3) sole corners in the foot frame [m]; None: no sole dampers.
        segments: segment name -> (start frame, end frame) of the robot's segment whose direction
            follows ``targets.directions[name]`` (level 2, weight ``segments``); None: none.
        self_collision: dampers keeping links apart (``retarget.capsules``), hard (level 1, with
            the feet) in every mode; ``soft_self_collision``: the same at level 2 (between leg
            links, which the feet place).
    """
    level2: list[Task] = []
    frame_tasks: list[FrameTask] = []
    feet_full: dict[str, FrameTask] = {}
    feet_position: dict[str, FrameTask] = {}
    feet_swing: dict[str, OrientationTask] = {}
    feet_landing: dict[str, OrientationTask] = {}
    feet_flight: dict[str, FrameTask] = {}
    dampers: dict[str, InequalityConstraint] = {}
    clearances: dict[str, FramePointHeightDamper] = {}
    for foot in FEET:
        feet_full[foot] = FrameTask(
            foot, model, frames[foot], gain=HARD_GAIN, weight=CONTACT_FALLBACK_WEIGHT
        )
        feet_position[foot] = FrameTask(
            foot, model, frames[foot], mask=(True,) * 3 + (False,) * 3, gain=HARD_GAIN
        )
        feet_swing[foot] = OrientationTask(
            f"{foot}_swing", model, frames[foot], gain=SOFT_GAIN, weight=SWING_ORIENTATION_WEIGHT
        )
        feet_landing[foot] = OrientationTask(
            f"{foot}_swing", model, frames[foot], gain=SOFT_GAIN, weight=LANDING_ORIENTATION_WEIGHT
        )
        feet_flight[foot] = FrameTask(
            f"{foot}_swing",
            model,
            frames[foot],
            mask=(True,) * 3 + (False,) * 3,
            gain=SOFT_GAIN,
            weight=FLIGHT_POSITION_WEIGHT,
        )
        frame_tasks += [
            feet_full[foot],
            feet_position[foot],
            feet_swing[foot],
            feet_landing[foot],
            feet_flight[foot],
        ]
        if sole_corners and foot in sole_corners:
            dampers[foot] = FramePointHeightDamper(
                f"{foot}_sole",
                model,
                frames[foot],
                points=sole_corners[foot],
                influence_distance=SOLE_INFLUENCE,
                security_distance=SOLE_SECURITY,
                damping=SOLE_DAMPING,
                geometric=True,
            )
            clearances[foot] = FramePointHeightDamper(
                f"{foot}_clearance",
                model,
                frames[foot],
                points=sole_corners[foot],
                influence_distance=SWING_CLEARANCE + SWING_CLEARANCE_BAND,
                security_distance=SWING_CLEARANCE,
                damping=SWING_CLEARANCE_DAMPING,
                weight=SWING_CLEARANCE_WEIGHT,
            )
    if PELVIS in targets.positions and PELVIS in frames:
        task = FrameTask(
            PELVIS, model, frames[PELVIS], gain=SOFT_GAIN, weight=weights.get("pelvis", 1.0)
        )
        level2.append(task)
        frame_tasks.append(task)
    hand_orientation = float(weights.get("hand_orientation", DEFAULT_HAND_ORIENTATION))
    for hand in HANDS:
        if hand not in targets.positions or hand not in frames:
            continue
        mask = (True,) * 3 + ((True,) * 3 if hand_orientation > 0.0 else (False,) * 3)
        task = FrameTask(
            hand,
            model,
            frames[hand],
            mask=mask,
            gain=SOFT_GAIN,
            weight=weights.get("hands", 1.0),
            orientation_weight=max(hand_orientation, 1e-12) ** 2,
        )
        level2.append(task)
        frame_tasks.append(task)
    for body in (TORSO, HEAD):
        if body in targets.rotations and body in frames and weights.get(body, 0.0) > 0.0:
            task = OrientationTask(body, model, frames[body], gain=SOFT_GAIN, weight=weights[body])
            level2.append(task)
            frame_tasks.append(task)
    direction_tasks: dict[str, SegmentDirectionTask] = {}
    for name, (top, bottom) in (segments or {}).items():
        weight = segment_weight(weights, name)
        if name in targets.directions and weight > 0.0:
            direction_tasks[name] = SegmentDirectionTask(
                name, model, top, bottom, gain=SOFT_GAIN, weight=weight
            )
    level2 += direction_tasks.values()
    posture_weight = weights.get("posture", 0.01) * POSTURE_WEIGHT_SCALE
    if posture_weight > 0.0:
        level2.append(
            PostureTask(
                "posture",
                model,
                reference_joint_positions,
                gain=POSTURE_GAIN,
                weight=posture_weight,
            )
        )

    N = targets.frame_count
    body_of = {id(t): t.name.removesuffix("_swing") for t in frame_tasks}
    bodies = list(dict.fromkeys(body_of.values()))
    positions = {b: np.asarray(targets.positions[b], dtype=float) for b in bodies}
    rotations = {b: np.asarray(targets.rotations[b], dtype=float) for b in bodies}
    increments = {name: _frame_increments(positions[name], rotations[name]) for name in positions}
    oriented = {body_of[id(t)] for t in frame_tasks if t.has_orientation}
    substeps = _substep_counts(increments, N, oriented)
    step_frame_start = np.repeat(np.arange(N - 1), substeps)
    first_step = np.concatenate([[0], np.cumsum(substeps)])[:-1]
    fraction = (np.arange(step_frame_start.size) - first_step[step_frame_start]) / substeps[
        step_frame_start
    ]
    refined = {
        name: _refine(
            positions[name], rotations[name], increments[name], step_frame_start, fraction
        )
        for name in positions
    }
    step_increments = {
        name: increments[name][step_frame_start] / substeps[step_frame_start][:, None]
        for name in positions
    }
    # per body: its target arrays and the set_target_increment of every task that follows it
    # (several tasks follow one body: a step indexes each body's arrays once)
    tables = [
        (
            *refined[body],
            step_increments[body],
            [t for t in frame_tasks if body_of[id(t)] == body],
        )
        for body in bodies
    ]
    for name, task in direction_tasks.items():
        direction = np.asarray(targets.directions[name], dtype=float)
        flat = np.broadcast_to(np.eye(3), (N, 3, 3))
        per_frame = np.zeros((N - 1, 6))
        per_frame[:, :3] = np.diff(direction, axis=0)
        p_steps, R_steps = _refine(direction, flat, per_frame, step_frame_start, fraction)
        tables.append(
            (
                p_steps,
                R_steps,
                per_frame[step_frame_start] / substeps[step_frame_start][:, None],
                [task],
            )
        )
    bound = [(p, R, inc, [t.set_target_increment for t in tasks]) for p, R, inc, tasks in tables]
    # the swing clearance of each step: below the target's own lowest sole corner at its end
    clearance_floor = {
        foot: np.minimum(
            SWING_CLEARANCE,
            lowest_corner_heights(*refined[foot], sole_corners[foot])[1:] - SWING_CLEARANCE_MARGIN,
        ).tolist()
        for foot in clearances
        if sole_corners is not None and foot in refined
    }
    clearance_bound = [(clearances[foot], floor) for foot, floor in clearance_floor.items()]

    def set_targets(step: int) -> None:
        following = step + 1
        for p, R, inc, setters in bound:
            p_now, R_now, p_next, R_next, increment = (
                p[step],
                R[step],
                p[following],
                R[following],
                inc[step],
            )
            for set_target in setters:
                set_target(p_now, R_now, p_next, R_next, increment)
        for damper, floor in clearance_bound:
            damper.security_distance = floor[step]
            damper.influence_distance = floor[step] + SWING_CLEARANCE_BAND

    modes = []
    for left_state, right_state in MODE_STATES:
        hard: list[Task] = []
        soft: list[Task] = []
        ground: list[InequalityConstraint] = []
        clear: list[InequalityConstraint] = []
        flight = SOFT_FEET_IN_FLIGHT and CONTACT not in (left_state, right_state)
        for foot, state in ((FEET[0], left_state), (FEET[1], right_state)):
            if state == CONTACT:
                hard.append(feet_full[foot])
                continue
            # a swinging foot: position hard while the other foot stands, soft in flight
            # (nothing anchors the robot then: the body shape is what can be followed)
            (soft if flight else hard).append(feet_flight[foot] if flight else feet_position[foot])
            soft.append(feet_landing[foot] if state == LANDING else feet_swing[foot])
            if foot in dampers:
                ground.append(dampers[foot])
            if state in (SWING, LANDING) and foot in clearances:
                clear.append(clearances[foot])
        modes.append(
            TaskSet(
                hard,
                soft + level2,
                ground + list(self_collision),
                clear + list(soft_self_collision),
            )
        )
    contacts = [
        np.asarray(targets.contacts.get(foot, np.ones(N, dtype=bool)), dtype=bool) for foot in FEET
    ]
    start, end = step_frame_start, step_frame_start + 1
    landing_frames = int(round(LANDING_TIME / targets.frame_period))
    states = []
    for contact in contacts:
        # a swing step that ends at most landing_frames before a contact begins: landing
        ahead = np.zeros(start.size, dtype=bool)
        for j in range(1, landing_frames + 1):
            ahead |= contact[np.minimum(end + j, N - 1)]
        on = contact[start] | contact[end]
        states.append(np.where(on, CONTACT, np.where(ahead, LANDING, SWING)))
    lookup = np.zeros((3, 3), dtype=np.int64)
    for i, (left_state, right_state) in enumerate(MODE_STATES):
        lookup[left_state, right_state] = i
    step_modes = lookup[states[0], states[1]]
    # a lift-off step (in contact at its start, not at its end) may peel the foot off
    peel = [
        np.where(contact[start] & ~contact[end], SWING, state)
        for contact, state in zip(contacts, states, strict=True)
    ]
    peel_modes = lookup[peel[0], peel[1]]
    step_peel_modes = np.where(peel_modes != step_modes, peel_modes, -1)
    return RetargetingProblem(
        modes[3].level1,
        modes[3].level2,
        set_targets,
        N,
        step_frames=step_frame_start + 1,
        step_min_durations=targets.frame_period / substeps[step_frame_start],
        modes=modes,
        step_modes=step_modes,
        step_peel_modes=step_peel_modes,
        target_tables=tables,
        clearance_floors=[
            (clearances[foot], np.asarray(floor, dtype=float), SWING_CLEARANCE_BAND)
            for foot, floor in clearance_floor.items()
        ],
    )


def mode_solvers(
    problem: RetargetingProblem, model: KinematicModel, settings: SolverSettings
) -> list[PrioritizedIK]:
    """One solver per task set of ``problem.modes`` (index = mode)."""
    return [
        PrioritizedIK(
            model,
            m.level1,
            m.level2,
            inequalities=m.inequalities,
            soft_inequalities=m.soft_inequalities,
            settings=settings,
        )
        for m in problem.modes
    ]


def solve_path(
    problem: RetargetingProblem,
    solvers: list[PrioritizedIK],
    q_start: FloatArray,
    *,
    split_bend: float | None,
    peel: bool,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[PathSolution, int]:
    """Every step of ``problem`` from ``q_start`` in the compiled loop (its targets read from
    the problem's tables): each in its mode, solved again in its peel mode where level 1 falls
    back (``peel``), split into sub-steps where it bends beyond ``split_bend`` [rad or m].

    Returns:
        The path solution, and how many solved steps the compiled loop solved (all of them
        unless the solvers are of a form it does not take from tables: then ``track_path``
        steps them one by one).
    """
    steps = problem.step_count
    stepper = native_stepper(solvers, problem.target_tables, problem.clearance_floors)
    solution = track_path(
        solvers,
        q_start,
        steps,
        problem.set_targets,
        min_step_durations=problem.step_min_durations,
        step_modes=problem.step_modes,
        retry_modes=problem.step_peel_modes if peel else None,
        progress=(lambda done: progress(done, steps)) if progress else None,
        split_bend=split_bend,
        native=stepper,
    )
    return solution, stepper.native_steps if stepper is not None else 0


def _frame_increments(positions: FloatArray, rotations: FloatArray) -> FloatArray:
    """(N-1, 6) world-aligned increments ``[Δp, log(R_{k+1} R_kᵀ)]`` between source frames."""
    inc = np.zeros((max(positions.shape[0] - 1, 0), 6))
    if inc.shape[0]:
        inc[:, :3] = np.diff(positions, axis=0)
        inc[:, 3:] = rotation_log_batch(rotations[1:] @ np.transpose(rotations[:-1], (0, 2, 1)))
    return inc


def _substep_counts(
    increments: dict[str, FloatArray], N: int, oriented: set[str]
) -> npt.NDArray[np.int64]:
    """Sub-steps per frame interval so that no step moves a target further than the maxima.

    Rotations count only for the bodies whose tasks follow an orientation (``oriented``).
    """
    need = np.ones(max(N - 1, 0))
    body_motion = increments[PELVIS][:, :3] if PELVIS in increments else 0.0
    for name, inc in increments.items():
        relative = inc[:, :3] - body_motion
        limit = MAX_STEP_TRANSLATION if name in FEET else MAX_STEP_TRANSLATION_OTHERS
        need = np.maximum(need, np.linalg.norm(relative, axis=1) / limit)
        if name in oriented:
            need = np.maximum(need, np.linalg.norm(inc[:, 3:], axis=1) / MAX_STEP_ROTATION)
    return np.ceil(need - 1e-9).astype(np.int64)


def _refine(
    positions: FloatArray,
    rotations: FloatArray,
    increments: FloatArray,
    frame_of_step: npt.NDArray[np.int64],
    fraction: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """Targets at every step boundary (S + 1 of them), interpolated along each frame's increment."""
    from retarget.ik.integration import so3_exp_times

    inc = increments[frame_of_step]
    p = positions[frame_of_step] + fraction[:, None] * inc[:, :3]
    R = so3_exp_times(fraction[:, None] * inc[:, 3:], rotations[frame_of_step])
    return np.vstack([p, positions[-1:]]), np.concatenate([R, rotations[-1:]], axis=0)
