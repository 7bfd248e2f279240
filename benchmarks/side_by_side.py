"""The robot beside the performer at a few instants, rendered from a run's output (a PNG).

    python benchmarks/side_by_side.py CLIP --robot g1 [--times 10,20.5,40] [-o out.png]

Retargets ``CLIP`` onto ``--robot`` (default options, in memory), then draws, for each source time
(default: five instants spread over the clip, plus the worst instant of the pose-fidelity measure),
the performer's skeleton (grey, scaled by the robot's leg length and turned to face the way the robot
faces at the start, as the measure does) and the robot's kinematic skeleton (the joint origins joined
parent to child, coloured; the segments the measure compares drawn thick), side by side, seen from the
front-left. The title of each panel gives the source time and the pose error of that sample [deg].
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def _heading(left_hip: np.ndarray, right_hip: np.ndarray) -> float:
    """Facing angle about +Z [rad]: the hips' right-to-left line turned -90 deg."""
    left = left_hip - right_hip
    return float(np.arctan2(-left[0], left[1]))


def _heading_offset(robot, motion, trajectory, points) -> float:  # type: ignore[no-untyped-def]
    """The turn about +Z [rad] that makes the performer face the way the robot faces at row 0."""
    from retarget.quality.segments import performer_points
    from retarget.robot.kinematics import frame_trajectories

    frames = [points["left_hip"].frame, points["right_hip"].frame]
    columns = {n: i for i, n in enumerate(trajectory.joint_names)}
    theta = np.array([[trajectory.joint_positions[0, columns[n]] for n in robot.model.joint_names]])
    poses = frame_trajectories(
        robot.model, trajectory.base_positions[:1], trajectory.base_quaternions[:1], theta, frames
    )
    robot_heading = _heading(poses[frames[0]].positions[0], poses[frames[1]].positions[0])
    index = performer_points(motion)
    start = motion.world_positions[0]
    performer_heading = _heading(start[index["left_hip"]], start[index["right_hip"]])
    return robot_heading - performer_heading


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("clip", type=Path)
    parser.add_argument("--robot", default="jvrc1")
    parser.add_argument("--times", default=None, help="source times [s], comma separated")
    parser.add_argument("-o", "--output", type=Path, default=None)
    args = parser.parse_args()

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pinocchio as pin

    from retarget.mocap.motion import load_motion
    from retarget.pipeline import RunOptions, retarget_motion
    from retarget.quality.pose import measure_pose
    from retarget.quality.segments import SEGMENTS, robot_points
    from retarget.robot import load_robot

    robot = load_robot(args.robot)
    motion = load_motion(args.clip)
    trajectory = retarget_motion(motion, robot, RunOptions(robot=args.robot)).trajectory
    pose = measure_pose(robot, motion, trajectory)
    source_all = trajectory.source_times()
    if args.times:
        wanted = [float(t) for t in args.times.split(",")]
    else:
        wanted = list(np.linspace(0.1, 0.9, 4) * float(source_all[-1]))
        wanted.append(float(pose.source_times[int(np.argmax(pose.angles.mean(axis=1)))]))
    rows = [int(np.argmin(np.abs(source_all - t))) for t in wanted]

    model = robot.model.model  # pinocchio model
    data = model.createData()
    columns = {n: i for i, n in enumerate(trajectory.joint_names)}
    points = robot_points(robot)
    leg_scale = pose.leg_scale
    heading_offset = _heading_offset(robot, motion, trajectory, points)

    fig = plt.figure(figsize=(3.2 * len(rows), 4.6))
    for panel, row in enumerate(rows):
        q = pin.neutral(model)
        q[:3] = trajectory.base_positions[row]
        q[3:7] = trajectory.base_quaternions[row]
        for j in range(1, model.njoints):
            name = model.names[j]
            if name in columns and model.joints[j].nq == 1:
                q[model.joints[j].idx_q] = trajectory.joint_positions[row, columns[name]]
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        ax = fig.add_subplot(1, len(rows), panel + 1, projection="3d")
        origin = np.array(trajectory.base_positions[row])
        at = {n: data.oMf[model.getFrameId(p.frame)].translation for n, p in points.items()}
        # turn the scene so that the robot faces the viewer (+x), the performer at its left (+y)
        face = _heading(at["left_hip"], at["right_hip"])
        c, s = np.cos(-face), np.sin(-face)
        view = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

        def shown_robot(
            x: np.ndarray, origin: np.ndarray = origin, view: np.ndarray = view
        ) -> np.ndarray:
            out: np.ndarray = (x - origin) @ view.T
            out[2] += origin[2]
            return out

        for j in range(2, model.njoints):
            a = shown_robot(data.oMi[model.parents[j]].translation)
            b = shown_robot(data.oMi[j].translation)
            ax.plot(*zip(a, b, strict=True), color="tab:blue", lw=1.2)
        for side in ("left", "right"):
            for a, b in (
                ("hip", "knee"),
                ("knee", "ankle"),
                ("shoulder", "elbow"),
                ("elbow", "wrist"),
            ):
                pa, pb = shown_robot(at[f"{side}_{a}"]), shown_robot(at[f"{side}_{b}"])
                ax.plot(*zip(pa, pb, strict=True), color="tab:blue", lw=3)
        # the performer, at the same source time, scaled, turned as the measure turns it
        t = float(source_all[row])
        f = min(int(round(t / motion.frame_period)), motion.frame_count - 1)
        joints = motion.world_positions[f] * leg_scale
        c0, s0 = np.cos(heading_offset), np.sin(heading_offset)
        yaw = np.array([[c0, -s0, 0.0], [s0, c0, 0.0], [0.0, 0.0, 1.0]])
        hips = joints[0]
        shown = (joints - hips) @ yaw.T @ view.T
        shown[:, 2] += hips[2]
        shown[:, 1] += 0.8
        for j, parent in enumerate(motion.parents):
            if parent >= 0:
                ax.plot(*zip(shown[parent], shown[j], strict=True), color="0.4", lw=2)
        ax.set_box_aspect((1.0, 1.6, 1.6))
        ax.set_xlim(-0.5, 0.5)
        ax.set_ylim(-0.5, 1.3)
        ax.set_zlim(0.0, 1.8 * max(1.0, float(origin[2]) / 0.9))
        ax.view_init(elev=8, azim=15)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_zticks([])
        sample = int(np.argmin(np.abs(pose.source_times - t)))
        furthest = int(np.argmax(pose.angles[sample]))
        ax.set_title(
            f"source {t:.2f} s\npose error {pose.angles[sample].mean():.1f} deg"
            f"\n(worst {SEGMENTS[furthest]} {pose.angles[sample, furthest]:.0f} deg)",
            fontsize=9,
        )
    fig.suptitle(
        f"{args.clip.name} -> {robot.name}: robot (blue; thick: the segments compared)\n"
        "beside the performer (grey); "
        f"pose error mean {pose.mean:.1f} deg, unlike {100 * pose.unlike_share:.0f} %",
        fontsize=10,
    )
    out = args.output or Path(f"side_by_side_{args.clip.stem}_{robot.name}.png")
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    print(out)


if __name__ == "__main__":
    main()
