"""Units and axes: from a BVH file's units and up-axis to metres, Z up, right-handed.

Units are detected from the skeleton: the performer's leg (the bone chain hip -> ankle, which does
not depend on the pose) is about 0.8 m for an adult, so the unit that brings it closest to
``TYPICAL_LEG_LENGTH`` wins. The up-axis is the file axis along which the head is, on average over
the clip, furthest above the feet.

The axis change is a proper rotation (right-handedness is kept) that sends the file's up-axis to
``+Z`` and permutes the other two cyclically, so that a Y-up file's ``+Z`` (the usual BVH forward)
becomes ``+X`` (our forward) and its ``+X`` (the performer's left in BVH files) becomes ``+Y`` (our
left). The performer's heading in the clip is kept as it is: nothing is yawed.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
import numpy.typing as npt

from retarget.errors import ConfigurationError

FloatArray = npt.NDArray[np.float64]

#: Known length units: name -> metres per file unit. "cmu" is the CMU mocap database's unit.
UNIT_SCALES: Final = {
    "m": 1.0,
    "cm": 0.01,
    "mm": 0.001,
    "inch": 0.0254,
    "cmu": 0.056444,
}
#: Hip-to-ankle bone chain length of a typical adult [m], the yardstick of unit detection.
TYPICAL_LEG_LENGTH: Final = 0.85

UP_AXES: Final = ("x", "y", "z", "-x", "-y", "-z")


def detect_units(leg_length_file_units: float) -> tuple[str, float]:
    """Pick the length unit that makes the leg closest to ``TYPICAL_LEG_LENGTH``.

    Args:
        leg_length_file_units: hip-to-ankle bone chain length in file units.

    Returns:
        (unit name, metres per file unit).
    """
    if not leg_length_file_units > 0.0:
        return "m", 1.0
    name = min(
        UNIT_SCALES,
        key=lambda u: abs(math.log(leg_length_file_units * UNIT_SCALES[u] / TYPICAL_LEG_LENGTH)),
    )
    return name, UNIT_SCALES[name]


def parse_units(units: str) -> tuple[str, float]:
    """Interpret a ``--units`` value: a unit name or a number of metres per file unit.

    Args:
        units: "m", "cm", "mm", "inch", "cmu" or a positive number such as "0.0254".

    Returns:
        (unit name, metres per file unit).

    Raises:
        ConfigurationError: an unknown unit.
    """
    key = units.strip().lower()
    if key in UNIT_SCALES:
        return key, UNIT_SCALES[key]
    try:
        scale = float(key)
    except ValueError:
        scale = float("nan")
    if not (math.isfinite(scale) and scale > 0.0):
        raise ConfigurationError(
            f"unknown units '{units}'; use one of {', '.join(UNIT_SCALES)} "
            "or a number of metres per file unit"
        )
    return key, scale


def parse_up_axis(up_axis: str) -> str:
    """Validate a ``--up-axis`` value.

    Args:
        up_axis: one of "x", "y", "z", "-x", "-y", "-z" (case-insensitive, "+y" accepted).

    Returns:
        The canonical lower-case name.

    Raises:
        ConfigurationError: an unknown axis.
    """
    key = up_axis.strip().lower().lstrip("+")
    if key not in UP_AXES:
        raise ConfigurationError(f"unknown up-axis '{up_axis}'; use one of {', '.join(UP_AXES)}")
    return key


def detect_up_axis(head_minus_feet: FloatArray) -> str:
    """The file axis along which the head is above the feet.

    Args:
        head_minus_feet: (N, 3) head position minus the mean of the two feet, per frame.

    Returns:
        The up-axis name ("y", "-z", ...).
    """
    mean = np.mean(head_minus_feet, axis=0)
    index = int(np.argmax(np.abs(mean)))
    name = "xyz"[index]
    return name if mean[index] >= 0.0 else "-" + name


def axis_change(up_axis: str) -> FloatArray:
    """Rotation from file axes to ours (Z up), a cyclic permutation (and a half turn for "-").

    Args:
        up_axis: the file's up-axis ("y", "-z", ...).

    Returns:
        (3, 3) rotation ``A`` with ``p_ours = A @ p_file``.
    """
    key = parse_up_axis(up_axis)
    index = "xyz".index(key[-1])
    # ours z = file[index], ours x = file[index + 1], ours y = file[index + 2]
    rotation = np.zeros((3, 3))
    rotation[2, index] = 1.0
    rotation[0, (index + 1) % 3] = 1.0
    rotation[1, (index + 2) % 3] = 1.0
    if key.startswith("-"):
        rotation = np.diag([1.0, -1.0, -1.0]) @ rotation
    return rotation


def normalise_poses(
    positions: FloatArray, rotations: FloatArray, unit_scale: float, up_axis: str
) -> tuple[FloatArray, FloatArray]:
    """Convert world joint poses from file units and axes to metres, Z up.

    Joint-local axes are left as they are: ``R_ours = A @ R_file``.

    Args:
        positions: (N, J, 3) positions [file units].
        rotations: (N, J, 3, 3) world-from-joint rotations, file axes.
        unit_scale: metres per file unit.
        up_axis: the file's up-axis.

    Returns:
        (N, J, 3) positions [m] and (N, J, 3, 3) rotations in our world axes.
    """
    change = axis_change(up_axis)
    new_positions = (positions @ change.T) * unit_scale
    new_rotations = np.matmul(change, rotations)
    return new_positions, new_rotations
