"""Upper-body orientation targets kept to what the joints between the pelvis and them can turn.

A torso target carries the performer's spine: its yaw, and its lean and twist relative to the
pelvis. A robot whose joints from the pelvis frame up to the torso frame all turn about one axis
(Unitree H1: a single torso yaw joint) turns its torso relative to its pelvis about that axis
only: the rest of the target's relative rotation is one the soft torso task can meet only by
tipping the pelvis, against the pelvis target, and with both feet held (level 1) that moves the
pelvis off its target. Measured on H1, LAFAN1 (the performer's spine 15-35° off the pelvis during
its high kicks): the pelvis drifted 0.5 m off its target and flipped 1.1-1.6 rad in one step,
which left a standing foot 3.5 mm under the floor.

``within_single_axis`` keeps of the relative rotation only its twist about the axis (the
swing-twist decomposition); robots with two or more independent axes keep the whole target.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import numpy.typing as npt

from retarget.body import BodyTargets
from retarget.mapping.rotations import exp_rotations, log_rotations, transposed

FloatArray = npt.NDArray[np.float64]


def twist_about(rotations: FloatArray, axis: FloatArray) -> FloatArray:
    """(N, 3, 3) twist parts of (N, 3, 3) ``rotations`` about the unit (3,) ``axis``.

    The swing-twist decomposition ``R = swing · twist``: with ``R``'s quaternion ``(w, v)`` the
    twist is ``(w, (v · axis) axis)`` normalised, a rotation by ``2 atan2(v · axis, w)`` [rad].
    """
    vectors = log_rotations(rotations)
    angle = np.linalg.norm(vectors, axis=-1)
    along = vectors @ axis / np.maximum(angle, 1e-12)
    twist = 2.0 * np.arctan2(np.sin(0.5 * angle) * along, np.cos(0.5 * angle))
    return exp_rotations(twist[:, None] * axis[None, :])


def within_single_axis(
    targets: BodyTargets,
    body: str,
    axis: FloatArray,
    rest_relative: FloatArray,
    carrier: str = "pelvis",
) -> BodyTargets:
    """``targets`` with ``body``'s orientation target turned relative to ``carrier``'s only about
    ``axis`` (docstring of the module).

    Args:
        targets: the mapped targets.
        body: the body whose orientation target is kept within the joints (e.g. ``torso``).
        axis: (3,) unit axis of the joints between ``carrier``'s and ``body``'s frames, in
            ``carrier``'s frame.
        rest_relative: (3, 3) ``carrier``'s frame -> ``body``'s frame in the reference pose.
        carrier: the body whose frame the joints turn ``body`` from.

    Returns:
        The targets with ``body``'s rotations replaced (positions unchanged); ``targets`` when
        either body has no target.
    """
    if body not in targets.rotations or carrier not in targets.rotations:
        return targets
    base = targets.rotations[carrier]
    turned = transposed(base) @ targets.rotations[body] @ rest_relative.T
    kept = base @ twist_about(turned, np.asarray(axis, dtype=float)) @ rest_relative
    return dataclasses.replace(targets, rotations={**targets.rotations, body: kept})
