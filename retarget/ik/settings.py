"""Settings of the prioritized IK and the state a solver carries from one step to the next."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
import numpy.typing as npt

from retarget.defaults import DEFAULT_DEVIATION_COST
from retarget.errors import ConfigurationError
from retarget.ik import qp

Method = Literal["decoupled", "conventional", "pseudoinverse"]
METHODS: tuple[str, ...] = ("decoupled", "conventional", "pseudoinverse")


@dataclass(frozen=True)
class SolverSettings:
    """Parameters of the prioritized IK.

    Attributes:
        method: ``"decoupled"`` (eq. 7), ``"conventional"`` (eq. 6) or ``"pseudoinverse"`` (eq. 3).
        qp_solver: QP backend name (any installed qpsolvers backend; ``daqp`` is the measured fastest).
        min_step_duration: ``ε`` [s], lower bound of ``T`` (decoupled).
        max_step_duration: ``T_max`` [s], safety upper bound of ``T`` (decoupled).
        fixed_step_duration: ``T`` [s] of the fixed-time methods.
        regularization: diagonal of ``Q`` on the joints [1/rad²].
        root_regularization: diagonal of ``Q`` on the 6 free-flyer coordinates.
        time_weight: ``β`` [1/s²].
        slack_weight: ``α`` of the level-2 slack (and ``α₂`` of the conventional method).
        level1_slack_weight: ``α₁`` of the conventional method and of the level-1 fallback.
        position_limit_gain: ``γ`` in ``γ(θ⁻ − θ) ≤ Δθ ≤ γ(θ⁺ − θ)``, ``0 < γ ≤ 1``.
        root_velocity_limit: bound on the free-flyer tangent per second [m/s, rad/s]; None: unbounded.
        root_angular_velocity_limit: bound on its angular part [rad/s] where it differs (None:
            ``root_velocity_limit`` for both parts).
        control_period: ``T_s`` [s]; None: no discretisation (``T`` is used as it is).
        modulation: scale ``Δq`` by ``n T_s / T`` (eq. 11).
        carry_rounding: round the *cumulative* QP time to the grid (the remainder carried to the next
            step) instead of each step alone, so the average time dilation of an unconstrained motion is
            exactly 1 (eq. 10 applied to cumulative time). Off for the paper's Scenario 3.
        corrective_solve: run the corrective level-1 solve after each decoupled step.
        corrective_iterations: corrective solves per step (Newton iterations; one leaves the
            third-order remainder, ~1e-6 m on a 0.3 rad step, two reach solver precision).
        corrective_extends_time: without a control period, let the corrective solve use the velocity
            it needs and lengthen the step accordingly (instead of the fixed headroom), so level 1 is
            met even where one linearised step falls far short.
        corrective_converged_step: stop the corrective iterations after a correction whose largest
            entry is below this [rad or m] (0: always check the remaining error).
        soft_correction: (not supported: an error) end the corrective solves with one that also
            has the soft tasks in its
            cost (their linearisation remainder removed too, as far as level 1 and the bounds allow).
        midpoint_correction: (with ``corrective_extends_time``) also correct level 1 at every step's
            midpoint, so the output grid can follow a quadratic through it (``StepResult.midpoint``).
        corrective_tolerance: level-1 error [m or rad] below which no (further) corrective solve runs.
        max_joint_step: trust region: no joint moves more than this in one step [rad] (None: no
            bound). Keeps every step inside the region where the linearisation holds, so an arm near
            a singularity cannot flip by several radians in one (slowed) step.
        feedback: ``"T"``: error feedback ``K e T`` as in eq. 7; ``"epsilon"``: ``K e ε``, fixed per
            step, so a persistent error (an unreachable hand, the posture, an unreachable foot)
            cannot buy a longer step: ``T`` then grows only where the limits and dampers demand, and
            an unreachable level-1 target is reported as a fallback instead of stalling the motion.
        corrective_headroom: fraction of every velocity limit kept free by the main step for the
            corrective solve (the main QP uses ``(1 − h) q̇±``; the whole step stays within ``q̇±``).
        level1_miss: a step whose corrective solves end without converging while level 1 is still
            further than this from its targets [m or rad] is flagged ``fallback`` too (None: only
            steps whose main QP fell back).
    """

    method: Method = "decoupled"
    qp_solver: str = qp.DEFAULT_QP_SOLVER
    min_step_duration: float = 1e-3
    max_step_duration: float = 10.0
    fixed_step_duration: float = 1e-2
    regularization: float = 1e-4
    root_regularization: float = 1e-4
    time_weight: float = 1.0
    slack_weight: float = DEFAULT_DEVIATION_COST  # α/β with β = time_weight = 1
    level1_slack_weight: float = 1e8
    position_limit_gain: float = 0.5
    root_velocity_limit: float | None = None
    root_angular_velocity_limit: float | None = None
    control_period: float | None = None
    modulation: bool = True
    carry_rounding: bool = False
    corrective_solve: bool = True
    corrective_headroom: float = 0.02
    corrective_iterations: int = 1
    corrective_tolerance: float = 1e-9
    corrective_extends_time: bool = False
    corrective_converged_step: float = 0.0
    midpoint_correction: bool = False
    soft_correction: bool = False
    feedback: Literal["T", "epsilon"] = "T"
    max_joint_step: float | None = None
    level1_miss: float | None = None

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ConfigurationError(
                f"unknown method '{self.method}'; choose one of {', '.join(METHODS)}"
            )
        if self.control_period is not None and not self.control_period > 0.0:
            raise ConfigurationError(f"control period T_s must be > 0 s, got {self.control_period}")
        if not self.min_step_duration > 0.0:
            raise ConfigurationError(
                f"ε (min step duration) must be > 0 s, got {self.min_step_duration}"
            )
        if not self.max_step_duration >= self.min_step_duration:
            raise ConfigurationError("max step duration must be >= min step duration")
        if not self.fixed_step_duration > 0.0:
            raise ConfigurationError("fixed step duration must be > 0 s")
        if self.feedback not in ("T", "epsilon"):
            raise ConfigurationError("feedback must be 'T' or 'epsilon'")
        if self.soft_correction:
            raise ConfigurationError(
                "soft_correction is not supported by the IK step; a soft correction is "
                "PrioritizedIK.correct(..., include_soft=True)"
            )
        if self.corrective_iterations < 1:
            raise ConfigurationError("corrective iterations must be >= 1")
        if not 0.0 <= self.corrective_headroom < 0.5:
            raise ConfigurationError("corrective headroom must be in [0, 0.5)")
        if not 0.0 < self.position_limit_gain <= 1.0:
            raise ConfigurationError("position limit gain γ must be in (0, 1]")
        for label, value in (
            ("regularization", self.regularization),
            ("time weight β", self.time_weight),
            ("slack weight α", self.slack_weight),
            ("level-1 slack weight", self.level1_slack_weight),
        ):
            if not value > 0.0:
                raise ConfigurationError(f"{label} must be > 0, got {value}")

    @classmethod
    def paper(cls, regularization: float = 1.0, **overrides: object) -> SolverSettings:
        """The paper's weights: ``Q = q I``, ``α = β = 10³ ‖Q‖``, ``α₁ = 10³ α₂``."""
        alpha = 1e3 * regularization
        base = cls(
            regularization=regularization,
            root_regularization=regularization,
            time_weight=alpha,
            slack_weight=alpha,
            level1_slack_weight=1e3 * alpha,
        )
        return replace(base, **overrides)  # type: ignore[arg-type]


@dataclass
class SolverState:
    """What a solver carries from one step to the next (the compiled step's ``SolverState``).

    Attributes:
        try_nominal: try the closed-form nominal-pace step first (a step slowed by a limit is
            mostly followed by another: the closed form is tried again once a QP step is at the
            nominal pace).
        velocity_watch: (J,) joints whose velocity rows the next QP includes (those moving above a
            quarter of their limit in the last step, the compiled step's velocity-row screening).
        qp_time: cumulative QP step time since the path's start (``carry_rounding``) [s].
        grid_ticks: control ticks given to the path's steps so far (``carry_rounding``).
    """

    try_nominal: bool = True
    velocity_watch: npt.NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    qp_time: float = 0.0
    grid_ticks: int = 0
