"""Why the robot looks unlike the performer: the unlike samples of a run, by cause (issue 16).

    python benchmarks/unlike_classes.py CLIP [--robots g1,jvrc1,h1] [--set leg_reach=1]

Retargets ``CLIP`` onto each robot (default options, in memory; ``--set`` overrides
``[weights]``), measures pose fidelity (``retarget.quality.pose``) and sorts every *unlike*
sample (some limb > 45 deg or the trunk > 30 deg off the performer) into the first class that
applies:

1. *turned*: the robot's hips face more than 30 deg away from the performer's (after the one turn
   at the start): every world direction is then off; the pelvis yaw follows the feet locks, which
   turn no further than the hip yaw joints allow;
2. *pelvis gave way*: the pelvis more than 100 mm off its target (the step's level-2 error);
3. *leg joint at its stop*: a joint between the pelvis and a foot on the ground within 0.03 rad
   of a limit;
4. *knee bend*: a knee bends more than 30 deg differently from the performer's (hip -> knee
   against knee -> ankle);
5. *arms only*, 6. *trunk only*, 7. *other* (swivel, a limb direction off for other reasons).

Prints one table per robot (samples and share of the unlike samples per class) and the pelvis: the
hip-centre path of the robot, of its pelvis target and of the performer (scaled), unsmoothed and
under a 220 ms moving average (whether the extra path is jitter or motion).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def _leg_joints(robot) -> list[int]:  # type: ignore[no-untyped-def]
    """Columns (``robot.model.joint_names``) of the joints between the root and the feet."""
    from retarget import body

    model = robot.model
    names = model.joint_names
    columns: set[int] = set()
    for foot in body.FEET:
        joint = int(model.model.frames[model.frame_id(robot.frames[foot])].parentJoint)
        while joint > 0:
            name = model.model.names[joint]
            if name in names:
                columns.add(names.index(name))
            joint = int(model.model.parents[joint])
    return sorted(columns)


def _moving_average(x: np.ndarray, width: int) -> np.ndarray:
    kernel = np.ones(width) / width
    padded = np.pad(x, ((width // 2, width // 2), (0, 0)), mode="edge")
    return np.stack([np.convolve(padded[:, i], kernel, "valid") for i in range(3)], axis=1)


def _path(x: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(x, axis=0), axis=1).sum())


def classify(clip: Path, robot_name: str, weights: dict[str, float] | None = None) -> None:
    """Retarget ``clip`` onto ``robot_name`` and print its unlike samples by class."""
    from retarget import body
    from retarget.mocap.motion import load_motion
    from retarget.pipeline import RunOptions, retarget_motion
    from retarget.quality.pose import (
        SAMPLE_PERIOD,
        UNLIKE_LIMB,
        UNLIKE_TRUNK,
        heading,
        measure_pose,
        sample_points,
    )
    from retarget.quality.segments import SEGMENTS, TRUNK
    from retarget.robot import load_robot

    robot = load_robot(robot_name)
    robot.settings.weights.update(weights or {})
    motion = load_motion(clip)
    result = retarget_motion(motion, robot, RunOptions(robot=robot_name))
    trajectory, targets = result.trajectory, result.targets
    pose = measure_pose(robot, motion, trajectory)
    sampled = sample_points(robot, motion, trajectory)
    rows, source = sampled.rows, sampled.source_times
    angles = pose.angles
    trunk = SEGMENTS.index(TRUNK)
    limbs = [i for i, n in enumerate(SEGMENTS) if n != TRUNK]
    limb_off = angles[:, limbs] > UNLIKE_LIMB
    unlike = limb_off.any(axis=1) | (angles[:, trunk] > UNLIKE_TRUNK)

    at, performer = sampled.robot, sampled.performer
    turned = heading(at) - heading(performer)
    turned = np.degrees(np.abs(np.angle(np.exp(1j * (turned - turned[0])))))

    step = np.searchsorted(trajectory.step_start_times, trajectory.times[rows], side="right") - 1
    step = np.clip(step, 0, trajectory.step_durations.size - 1)
    pelvis_off = trajectory.task_errors["pelvis.position"][step]
    frame = np.clip(np.round(source / motion.frame_period).astype(int), 0, motion.frame_count - 1)
    grounded = np.zeros(rows.size, dtype=bool)
    for foot in body.FEET:
        grounded |= targets.contacts[foot][frame]
    lower = trajectory.joint_lower_limits
    upper = trajectory.joint_upper_limits
    columns = [
        list(trajectory.joint_names).index(robot.model.joint_names[c]) for c in _leg_joints(robot)
    ]
    joints = trajectory.joint_positions[rows][:, columns]
    at_stop = (((joints - lower[columns]) < 0.03) | ((upper[columns] - joints) < 0.03)).any(
        axis=1
    ) & grounded

    def bend(p: dict[str, np.ndarray], side: str) -> np.ndarray:
        thigh = p[f"{side}_knee"] - p[f"{side}_hip"]
        shin = p[f"{side}_ankle"] - p[f"{side}_knee"]
        cos = np.einsum("ij,ij->i", thigh, shin) / (
            np.linalg.norm(thigh, axis=1) * np.linalg.norm(shin, axis=1)
        )
        return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))

    knee = np.max([np.abs(bend(at, s) - bend(performer, s)) for s in ("left", "right")], axis=0)
    arm_columns = [j for j, i in enumerate(limbs) if "arm" in SEGMENTS[i]]
    leg_columns = [j for j, i in enumerate(limbs) if "arm" not in SEGMENTS[i]]
    classes = [
        ("turned > 30 deg from the performer", turned > 30.0),
        ("pelvis gave way > 100 mm", pelvis_off > 0.1),
        ("leg joint at its stop (foot on the ground)", at_stop),
        ("knee bend > 30 deg different", knee > 30.0),
        (
            "arms only",
            limb_off[:, arm_columns].any(axis=1) & ~limb_off[:, leg_columns].any(axis=1),
        ),
        ("trunk only", (angles[:, trunk] > UNLIKE_TRUNK) & ~limb_off.any(axis=1)),
        ("other (swivel, direction)", np.ones(rows.size, dtype=bool)),
    ]
    count = int(unlike.sum())
    print(f"\n{robot_name} <- {clip.name}: {pose.summary()}")
    print(f"unlike samples: {count} of {rows.size} ({unlike.mean() * 100:.1f} %)")
    print("| class | samples | share of unlike |\n|---|---|---|")
    left = unlike.copy()
    for name, mask in classes:
        taken = left & mask
        print(f"| {name} | {int(taken.sum())} | {taken.sum() / max(count, 1) * 100:.0f} % |")
        left &= ~mask

    scale = pose.leg_scale
    robot_hips = 0.5 * (at["left_hip"] + at["right_hip"])
    performer_hips = 0.5 * (performer["left_hip"] + performer["right_hip"])
    target = np.stack(
        [
            np.interp(
                source / motion.frame_period,
                np.arange(targets.frame_count),
                targets.positions[body.PELVIS][:, i],
            )
            for i in range(3)
        ],
        axis=1,
    )
    width = max(1, int(round(0.22 / SAMPLE_PERIOD)) | 1)
    print(
        f"hip path [m]: robot {_path(robot_hips):.1f}, its pelvis target "
        f"{_path(target):.1f}, performer (scaled) {_path(performer_hips) * scale:.1f} "
        f"(ratio {pose.path_ratio:.2f}); under a 220 ms moving average: robot "
        f"{_path(_moving_average(robot_hips, width)):.1f}, performer "
        f"{_path(_moving_average(performer_hips, width)) * scale:.1f}; pelvis "
        f"{np.mean(pelvis_off) * 1e3:.0f} mm mean off its target"
    )


def main() -> None:
    """Classify one clip's unlike samples on each robot."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("clip", type=Path)
    parser.add_argument("--robots", default="g1,jvrc1,h1")
    parser.add_argument("--set", default="", help="[weights] overrides, e.g. leg_reach=1")
    args = parser.parse_args()
    weights = {k: float(v) for k, v in (kv.split("=") for kv in args.set.split(",") if kv)}
    for robot in args.robots.split(","):
        classify(args.clip, robot, weights)


if __name__ == "__main__":
    main()
