"""Why the pelvis leaves its target: the legs' direction targets against the hip and foot targets.

    python benchmarks/fidelity_pelvis.py CLIP [--robots g1,jvrc1] [--reach 0,0.5,1]

For each robot, first the targets alone: the robot's thigh and shin laid along the *performer's*
directions from the hip point under the pelvis target end ``mismatch`` mm from the ankle point of
the foot target (the proportions differ; a locked foot stays while the performer's slides), per
contact mode of the frame (both feet, one foot, none). Then one run per share of the leg direction
targets that joins the hip and ankle targets (``--reach``, ``[weights] leg_reach``: 0, the
performer's own directions as before round 6; 1, ``retarget.mapping.segments
.reachable_leg_directions`` alone; the robot's other settings as shipped): the pelvis
error after each step (the step's level-2 error, ``task_errors["pelvis.position"]``) per contact
mode, and its correlation with the mismatch of the step's frame; pose fidelity and the hip path
ratio (``retarget.quality.pose``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def _mismatch(targets, legs, motion) -> np.ndarray:  # type: ignore[no-untyped-def]
    """(N,) the larger over the legs of |hip + thigh + shin - ankle| with the performer's
    directions [m]."""
    from retarget import body
    from retarget.mapping.segments import segment_directions

    directions = segment_directions(motion)
    out = np.zeros(targets.frame_count)
    pelvis_p, pelvis_r = targets.positions[body.PELVIS], targets.rotations[body.PELVIS]
    for side, foot in zip(("left", "right"), body.FEET, strict=True):
        leg = legs[side]
        hip = pelvis_p + pelvis_r @ leg.hip
        ankle = targets.positions[foot] + targets.rotations[foot] @ leg.ankle
        reached = (
            hip + leg.thigh * directions[f"{side}_thigh"] + leg.shin * directions[f"{side}_shin"]
        )
        out = np.maximum(out, np.linalg.norm(reached - ankle, axis=1))
    return out


def _modes(targets) -> np.ndarray:  # type: ignore[no-untyped-def]
    """(N,) feet on the ground per frame (0, 1, 2)."""
    from retarget import body

    return sum(targets.contacts[f].astype(int) for f in body.FEET)  # type: ignore[no-any-return]


def run(clip: Path, robot_name: str, reach: float) -> None:
    """Retarget ``clip`` onto ``robot_name`` with ``[weights] leg_reach = reach``; print."""
    from retarget.mapping.segments import leg_geometry
    from retarget.mocap.motion import load_motion
    from retarget.pipeline import RunOptions, retarget_motion
    from retarget.quality.pose import measure_pose
    from retarget.robot import load_robot

    robot = load_robot(robot_name)
    robot.settings.weights["leg_reach"] = reach
    motion = load_motion(clip)
    result = retarget_motion(motion, robot, RunOptions(robot=robot_name))
    trajectory, targets = result.trajectory, result.targets
    mismatch = _mismatch(targets, leg_geometry(robot), motion)
    modes = _modes(targets)
    if reach == 0.0:
        print(
            f"\n{robot_name} <- {clip.name}: the performer's leg directions miss the ankle target by"
        )
        for mode in (2, 1, 0):
            m = mismatch[modes == mode]
            if m.size:
                print(
                    f"  {mode} feet down ({m.size / modes.size * 100:.0f} % of frames): "
                    f"mean {m.mean() * 1e3:.0f} mm, p95 {np.percentile(m, 95) * 1e3:.0f} mm"
                )
    pose = measure_pose(robot, motion, trajectory)
    frames = np.clip(trajectory.step_frames, 0, targets.frame_count - 1)
    pelvis = trajectory.task_errors["pelvis.position"]
    weights = trajectory.step_durations
    print(f"{robot_name}, leg_reach {reach:g}: {pose.summary()}")
    for mode in (2, 1, 0):
        mask = modes[frames] == mode
        if mask.any():
            mean = np.average(pelvis[mask], weights=weights[mask])
            print(f"  pelvis off its target, {mode} feet down: {mean * 1e3:.1f} mm (time-weighted)")
    corr = float(np.corrcoef(pelvis, mismatch[frames])[0, 1])
    print(
        f"  pelvis {np.average(pelvis, weights=weights) * 1e3:.1f} mm mean, hip path "
        f"{pose.path_ratio:.2f}x; correlation of the pelvis error with the mismatch {corr:.2f}"
    )


def main() -> None:
    """Each share of the reachable leg directions on each robot."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("clip", type=Path)
    parser.add_argument("--robots", default="g1,jvrc1")
    parser.add_argument("--reach", default="0,0.5,1")
    args = parser.parse_args()
    for robot in args.robots.split(","):
        for reach in args.reach.split(","):
            run(args.clip, robot, float(reach))


if __name__ == "__main__":
    main()
