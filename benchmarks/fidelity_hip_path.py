"""Where the robot's hip path grows beyond its pelvis target's, and what holds the pelvis off it.

    python benchmarks/fidelity_hip_path.py CLIP [--robots jvrc1,g1] [--set pelvis=25,leg_reach=1]
        [--no-dampers | --drop-dampers PELVIS_S+HIP_Y_S,pelvis+hip_roll] [--widen HIP_Y,KNEE]
        [--contacts] [--near 4]

Retargets ``CLIP`` onto each robot (default options, in memory) and compares, on every output
row, the robot's pelvis frame with its pelvis target at the row's source time (linear between
frames): the path of the robot's pelvis, of its target, and of the error vector between them
(``sum |Δ error|``: what the pelvis leaving its target adds to the path), the latter per contact
mode of the row's source frame (2, 1, 0 feet down) and within ``--near`` source frames of a
touch-down or lift-off; the joints found within 0.02 rad of a stop at a step's start, with their
share of the time-weighted pelvis error (``task_errors["pelvis.position"]``); then issue 16's
figures (``retarget.quality.pose``: pose mean / p95 / unlike, hip path ratio) and the run's hands,
feet, skate, ground penetration, violations and fallbacks (the report's ``quality``); with
``--contacts`` the share of rows whose exact shapes touch (``retarget.quality.self_collision``).

Ablations, to find what holds the pelvis off its target (none is a shipped setting):
``--set`` overrides ``[weights]`` (e.g. ``pelvis=25``: if the error does not shrink, no soft
task pulls the pelvis away); ``--no-dampers`` drops the self-collision dampers
(``[self_collision] dampers = false``), ``--drop-dampers`` those whose name holds every
``+``-joined part of one of its entries (the run's check still measures every pair);
``--widen`` opens the named joints' position limits by 1 rad each way in the IK only (the
targets are computed with the true limits first).
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

#: A joint this close to a position limit counts as at its stop [rad].
AT_STOP = 0.02
#: How far ``--widen`` opens a joint's limits each way [rad].
WIDEN = 1.0


def _path(x: np.ndarray) -> float:
    """Length of a (K, 3) polyline [m]."""
    return float(np.linalg.norm(np.diff(x, axis=0), axis=1).sum())


def switch_distance(contacts: dict[str, np.ndarray]) -> np.ndarray:
    """(N,) frames from each source frame to the nearest touch-down or lift-off of either foot
    (N where no foot ever switches)."""
    n = next(iter(contacts.values())).size
    events = np.sort(
        np.concatenate([np.flatnonzero(np.diff(c.astype(int)) != 0) + 1 for c in contacts.values()])
    )
    if events.size == 0:
        return np.full(n, n)
    frames = np.arange(n)
    after = np.clip(np.searchsorted(events, frames), 0, events.size - 1)
    before = np.clip(after - 1, 0, events.size - 1)
    return np.minimum(np.abs(frames - events[before]), np.abs(frames - events[after]))  # type: ignore[no-any-return]


def run(
    clip: Path,
    robot_name: str,
    weights: dict[str, float],
    *,
    dampers: bool = True,
    drop: tuple[str, ...] = (),
    widen: tuple[str, ...] = (),
    contacts: bool = False,
    near: int = 4,
) -> dict[str, float]:
    """Retarget ``clip`` onto ``robot_name`` (the ablations of the module docstring), print
    where its pelvis path grows; the run's figures."""
    import retarget.pipeline.solve as solve
    from retarget import body
    from retarget.mocap.motion import load_motion
    from retarget.pipeline import RunOptions
    from retarget.pipeline.run import retarget_targets
    from retarget.pipeline.targets import body_targets
    from retarget.quality.metrics import joint_columns
    from retarget.quality.pose import measure_pose
    from retarget.quality.self_collision import measure_self_collision
    from retarget.robot import load_robot
    from retarget.robot.kinematics import frame_trajectories

    robot = load_robot(robot_name)
    robot.settings.weights.update(weights)
    if not dampers:
        robot.settings = dataclasses.replace(robot.settings, self_collision_dampers=False)
    motion = load_motion(clip)
    options = RunOptions(robot=robot_name)
    targets = body_targets(motion, robot, options)
    if widen:
        limits = robot.model.limits
        opened = [i for i, n in enumerate(robot.model.joint_names) if any(w in n for w in widen)]
        lower, upper = limits.lower.copy(), limits.upper.copy()
        lower[opened] -= WIDEN
        upper[opened] += WIDEN
        robot.model.with_limits(dataclasses.replace(limits, lower=lower, upper=upper))
    every_damper = solve.self_collision_dampers

    def kept_dampers(of_robot):  # type: ignore[no-untyped-def]
        return [
            d
            for d in every_damper(of_robot)
            if not any(all(p in d.name for p in entry.split("+")) for entry in drop)
        ]

    solve.self_collision_dampers = kept_dampers  # type: ignore[assignment]
    try:
        result = retarget_targets(motion, robot, targets, options)
    finally:
        solve.self_collision_dampers = every_damper  # type: ignore[assignment]
    trajectory = result.trajectory
    pose = measure_pose(robot, motion, trajectory)
    frame = robot.frames[body.PELVIS]
    actual = frame_trajectories(
        robot.model,
        trajectory.base_positions,
        trajectory.base_quaternions,
        joint_columns(robot, trajectory),
        [frame],
    )[frame].positions
    source = trajectory.source_times() / targets.frame_period
    wanted = np.stack(
        [
            np.interp(source, np.arange(targets.frame_count), targets.positions[body.PELVIS][:, i])
            for i in range(3)
        ],
        axis=1,
    )
    error = actual - wanted
    rows = np.clip(np.round(source).astype(int), 0, targets.frame_count - 1)
    down = sum(targets.contacts[f].astype(int) for f in body.FEET)[rows]
    close = switch_distance(targets.contacts)[rows] <= near
    increments = np.linalg.norm(np.diff(error, axis=0), axis=1)
    total = max(float(increments.sum()), 1e-12)
    ablation = ", ".join(
        [f"{k}={v:g}" for k, v in weights.items()]
        + ([] if dampers else ["no dampers"])
        + ([f"dampers dropped {','.join(drop)}"] if drop else [])
        + ([f"widened {','.join(widen)}"] if widen else [])
    )
    print(
        f"\n{robot_name} <- {clip.name} [{ablation or 'as shipped'}]: {pose.summary()}\n"
        f"  pelvis path [m]: robot {_path(actual):.1f}, target {_path(wanted):.1f}, error "
        f"{total:.1f}; error {np.linalg.norm(error, axis=1).mean() * 1e3:.0f} mm mean"
    )
    for mode in (2, 1, 0):
        mask = down[1:] == mode
        if mask.any():
            print(
                f"  {mode} feet down: {mask.mean() * 100:.0f} % of rows, error path "
                f"{increments[mask].sum() / total * 100:.0f} %, error "
                f"{np.linalg.norm(error[1:][mask], axis=1).mean() * 1e3:.0f} mm mean"
            )
    mask = close[1:]
    print(
        f"  within {near} frames of a switch: {mask.mean() * 100:.0f} % of rows, error path "
        f"{increments[mask].sum() / total * 100:.0f} %"
    )
    # joints at a stop at each step's start, and their share of the pelvis error
    pelvis = trajectory.task_errors["pelvis.position"]
    durations = trajectory.step_durations
    starts = np.clip(
        np.searchsorted(trajectory.times, trajectory.step_start_times),
        0,
        trajectory.sample_count - 1,
    )
    theta = trajectory.joint_positions[starts]
    at_stop = ((theta - trajectory.joint_lower_limits) < AT_STOP) | (
        (trajectory.joint_upper_limits - theta) < AT_STOP
    )
    weighted = pelvis * durations
    share = weighted.sum()
    ranked = sorted(
        ((weighted[at_stop[:, j]].sum() / share, j) for j in range(theta.shape[1])), reverse=True
    )
    print(
        "  joints at a stop (share of steps / of the pelvis error): "
        + ", ".join(
            f"{trajectory.joint_names[j]} {at_stop[:, j].mean() * 100:.0f} / {s * 100:.0f} %"
            for s, j in ranked[:5]
            if s > 0.01
        )
    )
    q = result.report["quality"]
    errors = q["task_errors"]
    figures = {
        "pose_mean": pose.mean,
        "pose_p95": pose.p95,
        "unlike_pct": pose.unlike_share * 100,
        "hip_path": pose.path_ratio,
        "pelvis_mm": float(np.linalg.norm(error, axis=1).mean() * 1e3),
        "hands_mm": 1e3 * max(errors[n]["mean"] for n in errors if n.endswith("hand.position")),
        "feet_mm": 1e3
        * max(v["max"] for k, v in errors.items() if v["level"] == 1 and k.endswith("position")),
        "skate_mm_s": float(q["foot_skating_mean"]),
        "ground_mm": float(q["ground_penetration"]) * 1e3,
        "violations": float(q["position_violations"] + q["velocity_violations"]),
        "fallbacks": float(result.report["level1_fallback_steps"]),
    }
    if contacts:
        checked = measure_self_collision(robot, motion, trajectory)
        figures["contact_pct"] = 100.0 * float(checked.contact_share)
    print("  " + ", ".join(f"{k} {v:.3g}" for k, v in figures.items()), flush=True)
    return figures


def main() -> None:
    """Each robot on the clip."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("clip", type=Path)
    parser.add_argument("--robots", default="jvrc1,g1")
    parser.add_argument("--set", default="", help="[weights] overrides, e.g. pelvis=25")
    parser.add_argument("--no-dampers", action="store_true", help="no self-collision dampers")
    parser.add_argument("--drop-dampers", default="", help="damper name parts, e.g. PELVIS_S+HIP_Y")
    parser.add_argument("--contacts", action="store_true", help="measure exact-shape contacts")
    parser.add_argument("--widen", default="", help="joint name parts whose limits open 1 rad")
    parser.add_argument("--near", type=int, default=4, help="source frames of a switch")
    args = parser.parse_args()
    weights = {k: float(v) for k, v in (kv.split("=") for kv in args.set.split(",") if kv)}
    widen = tuple(w for w in args.widen.split(",") if w)
    for robot in args.robots.split(","):
        run(
            args.clip,
            robot,
            weights,
            dampers=not args.no_dampers,
            drop=tuple(d for d in args.drop_dampers.split(",") if d),
            widen=widen,
            contacts=args.contacts,
            near=args.near,
        )


if __name__ == "__main__":
    main()
