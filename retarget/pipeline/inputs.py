"""Stage 0: the run's inputs loaded as its options say (the robot derated, the clip cut).

The options' ``velocity_scale`` is applied here, once: :func:`load_run_robot` loads the robot with
its velocity limits derated, and the solve checks the robot it is given was loaded so.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from retarget.errors import ConfigurationError
from retarget.mocap.motion import Motion, load_motion
from retarget.pipeline.options import RunOptions
from retarget.robot import Robot, load_robot


def load_run_robot(options: RunOptions, report: Callable[[str], None] | None = None) -> Robot:
    """The options' robot, every velocity limit times ``options.velocity_scale``.

    Args:
        options: run options (``robot``, ``velocity_scale``).
        report: receives what robot detection chose (one note a call).
    """
    return load_robot(options.robot, velocity_scale=options.velocity_scale, report=report)


def load_run_motion(clip: Path, options: RunOptions) -> Motion:
    """The clip's motion with the options' BVH overrides and bounds (``--start``/``--end``)."""
    return load_motion(
        clip,
        units=options.units,
        up_axis=options.up_axis,
        start=options.start,
        end=options.end,
        mapping_file=options.mapping_file,
    )


def check_robot_derating(robot: Robot, options: RunOptions) -> None:
    """Raise unless ``robot``'s velocity limits were derated by ``options.velocity_scale``.

    Raises:
        ConfigurationError: the robot was loaded with another velocity scale.
    """
    if robot.velocity_scale != options.velocity_scale:
        raise ConfigurationError(
            f"robot '{robot.name}' was loaded with velocity scale {robot.velocity_scale:g} but the "
            f"run options ask for {options.velocity_scale:g}; load it with "
            "retarget.pipeline.load_run_robot(options)"
        )
