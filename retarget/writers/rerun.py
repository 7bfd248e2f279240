"""The rerun recording (``.rrd``, rerun-sdk 0.41): the robot moving, what it followed, and why.

Layout of the recording (timeline ``time``, a duration in seconds on the output grid):

- ``/robot``: the URDF's visual meshes, logged once (static) by rerun's URDF loader, attached to
  named transform frames (one per link); mesh files heavier than
  ``retarget.writers.meshes.HEAVY_MESH_BYTES`` are simplified (``retarget.writers.meshes``).
  ``package://NAME/...`` mesh paths resolve to a folder
  ``NAME`` above the URDF (SPEC section 3) or in ``package_dirs``; collision geometry is left out.
  The joints' origins are static named transforms (``/robot_motion/joint_frames``, one row per
  joint, with ``world`` and the root link); each actuated joint moves by its angle (or slide)
  alone, on ``/robot_motion/joints/<joint>/motion`` (see ``JOINTS_ENTITY``), at the shown samples
  where it moved (``joint_tolerance``, :func:`moved_samples`); the root link by the base pose on
  ``/robot_motion/base`` (its implicit frame, below the world's origin). Missing meshes: every
  link is drawn as lines from its origin to its child joints (one line on stderr says so).
- ``/performer``: the performer's bones (unscaled, as captured; one line strip per chain of bones,
  through every joint), offset sideways by
  ``PERFORMER_OFFSET`` (a static transform on ``/performer``, editable in the viewer).
- ``/targets``: the task targets' positions, a point per body (labelled on hover; orange, a foot
  green and large while in contact). Source frame ``f`` is shown from the end of the step that
  reaches it (``Trajectory.step_frames``), so targets and robot meet where the solver met them.
- ``/paths/<name>`` (static polylines, e.g. the paper's desired path), ``/obstacles`` (spheres).
- ``/plots/step_duration/{qp,grid,source_frame_period}`` [s] (the paper's Figs. 6, 8, 10),
  ``/plots/time_dilation`` [-], ``/plots/joint_velocity/ratio`` (joint velocity / its limit, one
  series per joint; ``/plots/joint_velocity/limits`` at +-1; Fig. 5),
  ``/plots/task_error/level_<L>_<kind>`` and ``/plots/task_error/posture`` [m or rad] (one series
  per task; Fig. 3), ``/plots/pose`` [deg]
  (one series per segment), ``/plots/self_collision`` [m], ``/plots/fallback`` (1 where level 1
  needed its slack fallback). Series drawn together share one entity: one time column, one
  chunk (a chunk costs ~3 kB of the file whatever it holds: its schema and its entry in the
  file's footer, the manifest of every chunk).

What is logged at which rate (``write_recording``'s ``display_rate`` and ``plot_rate``;
``retarget run --format rrd:HZ`` or ``rrd:all``): the robot, the performer and the targets at
the display rate (``retarget.writers.outputs.DISPLAY_RATE`` by default: the output grid sample
or source frame at or after each display tick, the last one always included), enough to watch
the motion (a joint's rows only where it moved by ``joint_tolerance``: the runs'
``retarget.writers.outputs.JOINT_TOLERANCE``, 1 mrad, none for ``rrd:all``); the plots at the
plot rate (``retarget.writers.outputs.PLOT_RATE`` by default), each plot interval drawn at its
peak (the value of largest magnitude of the steps or
samples in it: ``T``, time dilation, fallbacks, task errors, pose errors, and the joint velocities
over every grid sample; the least clearance beyond contact of the rows in it), so that no slow-down,
error, limit touch or near contact is hidden. Without a display rate every step, grid sample and
pose sample is plotted. The full-rate motion is in the MCAP (every control period) and the CSV
(``csv:all``; every 20 ms by default).

Everything time-varying is sent with ``send_columns`` (one call per entity for the whole clip).
"""

from __future__ import annotations

import functools
import shutil
import subprocess
import sys
import tempfile
import uuid
import xml.etree.ElementTree as ET
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Final

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb
from rerun.encodings import Vec3DBatch

from retarget.body import BodyTargets
from retarget.errors import InputFileError, OutputError
from retarget.trajectory import FloatArray, Trajectory
from retarget.urdf_paths import resolve_mesh_path
from retarget.writers.mcap import time_dilation
from retarget.writers.meshes import (
    Pose,
    compact_mesh_chunk,
    compose,
    fold_rigid_visuals,
    merge_static_chunks,
)
from retarget.writers.quaternions import rpy_quaternion

if TYPE_CHECKING:
    from retarget.quality.capsule_check import CapsuleContacts

TIMELINE: Final = "time"
WORLD_FRAME: Final = "world"
ROOT_FRAME: Final = "tf#/"
#: Where the performer is drawn relative to the world [m] (beside the robot, to its left).
PERFORMER_OFFSET: Final = (0.0, 1.0, 0.0)
#: The base pose's entity (``world`` -> root link, through static frames: ``_FrameRows``).
BASE_ENTITY: Final = "/robot_motion/base"
#: The task targets' entity: one point per body.
TARGETS_ENTITY: Final = "/targets"

_ROBOT: Final = "robot"
_BLUE: Final = (70, 130, 230)
_ORANGE: Final = (240, 150, 40)
_GREEN: Final = (40, 200, 80)
_GREY: Final = (150, 150, 150)
_RED: Final = (220, 50, 50)


@dataclass(frozen=True)
class ResolvedUrdf:
    """A URDF with its visual mesh paths made absolute, ready for rerun's URDF loader.

    Attributes:
        text: the URDF text (collision elements and visuals with missing meshes removed).
        mesh_count: number of mesh visuals in the original URDF.
        missing: mesh file names that could not be found.
        repairs: off-spec visual details made loadable, one phrase each with a count (e.g.
            ``"28 empty <texture/> removed"``); rerun's URDF parser rejects them.
    """

    text: str
    mesh_count: int
    missing: tuple[str, ...]
    repairs: tuple[str, ...] = ()


def resolve_urdf(urdf_path: Path, package_dirs: Sequence[Path] = ()) -> ResolvedUrdf:
    """Read ``urdf_path`` and make its visual meshes loadable (see ``ResolvedUrdf``).

    Off-spec visual details that pinocchio accepts but rerun's URDF parser does not are repaired:
    a ``<texture>`` without ``filename`` is removed, a ``<material>`` without ``name`` gets one
    (``retarget_material_<n>``).

    Raises:
        InputFileError: the URDF cannot be read or parsed.
    """
    try:
        root = ET.parse(urdf_path).getroot()
    except OSError as error:
        raise InputFileError(urdf_path, f"cannot read the URDF ({error.strerror})") from error
    except ET.ParseError as error:
        raise InputFileError(
            urdf_path, f"not valid XML ({error})", line=error.position[0]
        ) from error
    mesh_count = 0
    missing: list[str] = []
    for link in root.iter("link"):
        for collision in link.findall("collision"):
            link.remove(collision)
        for visual in link.findall("visual"):
            mesh = visual.find("geometry/mesh")
            if mesh is None:
                continue
            mesh_count += 1
            filename = mesh.get("filename", "")
            resolved = resolve_mesh_path(filename, urdf_path, package_dirs)
            if resolved is not None:
                mesh.set("filename", str(resolved.resolve()))
            else:
                missing.append(filename)
                link.remove(visual)
    repairs = _repair_visuals(root)
    return ResolvedUrdf(ET.tostring(root, encoding="unicode"), mesh_count, tuple(missing), repairs)


@functools.lru_cache(maxsize=8)
def _urdf_geometry(
    urdf_path: Path, package_dirs: tuple[Path, ...], stamp: int
) -> tuple[ResolvedUrdf, rr.urdf.UrdfTree, list[rr.chunk.Chunk]]:
    """The resolved URDF, rerun's tree of it and the static chunks of its visual geometry.

    Kept per process for a URDF file as it was at ``stamp`` (its mtime): a batch worker writes one
    recording per clip of the same robot, and the meshes are read and encoded once.

    Raises:
        InputFileError: the URDF cannot be read, or rerun's parser rejects it.
    """
    resolved = resolve_urdf(urdf_path, package_dirs)
    with tempfile.TemporaryDirectory(prefix="retarget-urdf-") as folder:
        resolved_path = Path(folder) / urdf_path.name
        resolved_path.write_text(resolved.text, encoding="utf-8")
        try:
            tree = rr.urdf.UrdfTree.from_file_path(resolved_path, _ROBOT)
        except RuntimeError as error:  # rerun's parser: what the repairs did not cover
            raise InputFileError(
                urdf_path, f"rerun cannot read this URDF for the recording ({error})"
            ) from error
        # Geometry only: every joint's transform is logged by _log_robot, on its own entity.
        geometry = tree.stream(include_joint_transforms=False).to_chunks()
    return resolved, tree, merge_static_chunks([compact_mesh_chunk(chunk) for chunk in geometry])


def _repair_visuals(root: ET.Element) -> tuple[str, ...]:
    """Remove empty textures and name unnamed materials in place; returns what was done."""
    # here, not at the top: importing retarget.robot loads pinocchio, which `retarget view` (this
    # module's viewer) does not need
    from retarget.robot.urdf_text import remove_empty_textures

    empty_textures = remove_empty_textures(root)
    unnamed = 0
    for material in root.iter("material"):
        if material.get("name") is None:  # name="" is accepted
            material.set("name", f"retarget_material_{unnamed}")
            unnamed += 1
    repairs = []
    if empty_textures:
        repairs.append(f"{empty_textures} empty <texture/> removed")
    if unnamed:
        repairs.append(f"{unnamed} unnamed <material> named")
    return tuple(repairs)


def source_frame_times(trajectory: Trajectory) -> tuple[npt.NDArray[np.int64], FloatArray]:
    """Source frames shown over the output timeline, and from when [s].

    Frame ``step_frames[s]`` is reached at the end of step ``s``; the frame before the first step is
    shown from the first sample. Frames reached twice keep their first time.

    Returns:
        (F,) source frame indices and (F,) strictly increasing times.
    """
    frames = np.asarray(trajectory.step_frames, dtype=np.int64)
    ends = np.asarray(trajectory.step_start_times) + np.asarray(trajectory.step_durations)
    first_frame = max(int(frames[0]) - 1, 0) if frames.size else 0
    all_frames = np.concatenate(([first_frame], frames))
    all_times = np.concatenate(([float(trajectory.times[0])], ends))
    keep = np.concatenate(([True], np.diff(all_times) > 0))
    return all_frames[keep], all_times[keep]


def display_indices(times: FloatArray, rate: float | None) -> npt.NDArray[np.int64]:
    """Indices of the samples of ``times`` shown at ``rate``: the first sample at or after each
    display tick ``times[0] + k / rate``, and the last sample.

    Args:
        times: (K,) non-decreasing sample times [s].
        rate: display rate [Hz]; None (or not positive) keeps every sample.

    Returns:
        Strictly increasing sample indices (all of ``range(K)`` when ``rate`` is None).
    """
    count = int(np.asarray(times).shape[0])
    if rate is None or rate <= 0 or count <= 2:
        return np.arange(count, dtype=np.int64)
    times = np.asarray(times, dtype=np.float64)
    ticks = times[0] + np.arange(int(np.floor((times[-1] - times[0]) * rate)) + 1) / rate
    # a tick within 1 ns of a sample is that sample (the grid k T_s against k / rate)
    picked = np.searchsorted(times, ticks - 1e-9, side="left")
    picked = np.unique(np.concatenate((np.clip(picked, 0, count - 1), [count - 1])))
    return picked.astype(np.int64)


def step_peaks(
    sample_times: FloatArray, values: FloatArray, step_starts: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Per step, the sample of each column with the largest magnitude, at the step's start time.

    Args:
        sample_times: (K,) sample times [s].
        values: (K, J) values at the samples.
        step_starts: (S,) start times of the steps [s], increasing.

    Returns:
        (S',) times [s] and (S', J) peak values (signed), one row per step holding samples.
    """
    values = np.asarray(values, dtype=np.float64)
    if values.shape[0] == 0 or len(step_starts) == 0:
        return np.asarray(sample_times, dtype=np.float64), values
    first = np.searchsorted(sample_times, np.asarray(step_starts) - 1e-9, side="left")
    first = np.unique(np.clip(first, 0, values.shape[0] - 1))
    first[0] = 0
    highest = np.maximum.reduceat(values, first, axis=0)
    lowest = np.minimum.reduceat(values, first, axis=0)
    peaks = np.where(np.abs(highest) >= np.abs(lowest), highest, lowest)
    return np.asarray(sample_times, dtype=np.float64)[first], peaks


def display_peaks(
    times: FloatArray, values: FloatArray, rate: float | None
) -> tuple[FloatArray, FloatArray]:
    """``values`` at ``rate``: per display interval ``[t0 + k / rate, t0 + (k + 1) / rate)``, the
    value of largest magnitude of each column, at the interval's first time.

    Args:
        times: (N,) non-decreasing times [s].
        values: (N,) or (N, J) values at ``times``.
        rate: display rate [Hz]; None (or not positive) returns every value.

    Returns:
        (N',) times [s] and (N',) or (N', J) peak values (signed).
    """
    times = np.asarray(times, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    if rate is None or rate <= 0 or times.shape[0] <= 2:
        return times, values
    ticks = times[0] + np.arange(int(np.floor((times[-1] - times[0]) * rate)) + 1) / rate
    flat = values.ndim == 1
    peak_times, peaks = step_peaks(times, values[:, None] if flat else values, ticks)
    return peak_times, peaks[:, 0] if flat else peaks


def display_least(
    times: FloatArray, values: FloatArray, rate: float | None
) -> tuple[FloatArray, FloatArray]:
    """``values`` (N,) at ``rate``: per interval (as :func:`display_peaks`) its least value, at the
    interval's first time (None or not positive: every value)."""
    times = np.asarray(times, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    if rate is None or rate <= 0 or times.shape[0] <= 2:
        return times, values
    ticks = times[0] + np.arange(int(np.floor((times[-1] - times[0]) * rate)) + 1) / rate
    first = np.unique(np.clip(np.searchsorted(times, ticks - 1e-9), 0, times.shape[0] - 1))
    first[0] = 0
    return times[first], np.minimum.reduceat(values, first)


def infer_bones(joint_positions: FloatArray) -> list[tuple[int, int]]:
    """Bones of a skeleton from its joints' motion: the joint pairs at constant distance.

    ``BodyTargets.source_positions`` has no hierarchy, so the bones are the minimum spanning tree
    of the pairwise distances' spread over time (rigid bones keep their length), with the mean
    distance as a small tie-breaker (a still clip falls back to the nearest joints).

    Args:
        joint_positions: (F, J, 3) joint positions over frames [m].

    Returns:
        J - 1 bones as (joint index, joint index) pairs.
    """
    count = joint_positions.shape[1]
    if count < 2:
        return []
    sample = joint_positions[:: max(1, joint_positions.shape[0] // 200)]
    distances = np.linalg.norm(sample[:, :, None, :] - sample[:, None, :, :], axis=-1)
    spread = distances.std(axis=0) + 1e-2 * distances.mean(axis=0) + 1e-9
    return minimum_spanning_tree(spread)


def minimum_spanning_tree(weights: FloatArray) -> list[tuple[int, int]]:
    """The edges of the minimum spanning tree of a complete graph (Prim's algorithm, O(J^2)).

    Args:
        weights: (J, J) symmetric edge weights (the diagonal is ignored).

    Returns:
        J - 1 edges as sorted (i, j) pairs with i < j.
    """
    count = weights.shape[0]
    inside = np.zeros(count, dtype=bool)
    inside[0] = True
    best = np.asarray(weights[0], dtype=np.float64).copy()  # cheapest link of each joint so far
    nearest = np.zeros(count, dtype=np.int64)
    edges = []
    for _ in range(count - 1):
        joint = int(np.argmin(np.where(inside, np.inf, best)))
        edges.append((min(joint, int(nearest[joint])), max(joint, int(nearest[joint]))))
        inside[joint] = True
        closer = weights[joint] < best
        best = np.where(closer, weights[joint], best)
        nearest = np.where(closer, joint, nearest)
    return sorted(edges)


def bone_chains(bones: Sequence[tuple[int, int]]) -> list[list[int]]:
    """The bones of a skeleton (a tree) as chains of joints: paths between the joints that are not
    on a single line (ends and branchings), each bone in exactly one chain.

    A chain of ``k`` bones is ``k + 1`` points of one line strip instead of ``2 k`` points of ``k``
    segments (a 22-joint skeleton: 26 points instead of 42).

    Returns:
        Joint index lists, each of at least two joints, consecutive joints sharing a bone.
    """
    neighbours: dict[int, list[int]] = {}
    for a, b in bones:
        neighbours.setdefault(a, []).append(b)
        neighbours.setdefault(b, []).append(a)
    used: set[tuple[int, int]] = set()
    chains: list[list[int]] = []
    starts = [j for j in sorted(neighbours) if len(neighbours[j]) != 2] or sorted(neighbours)[:1]
    for start in starts:
        for step in neighbours[start]:
            if (min(start, step), max(start, step)) in used:
                continue
            chain = [start, step]
            used.add((min(start, step), max(start, step)))
            while len(neighbours[chain[-1]]) == 2:
                ahead = [n for n in neighbours[chain[-1]] if n != chain[-2]][0]
                if (min(chain[-1], ahead), max(chain[-1], ahead)) in used:
                    break
                used.add((min(chain[-1], ahead), max(chain[-1], ahead)))
                chain.append(ahead)
            chains.append(chain)
    return chains


def write_recording(
    trajectory: Trajectory,
    path: Path,
    *,
    urdf_path: Path | None,
    targets: BodyTargets | None = None,
    extra_paths: dict[str, FloatArray] | None = None,
    obstacles: list[tuple[FloatArray, float]] | None = None,
    application_id: str = "retarget",
    package_dirs: Sequence[Path] = (),
    display_rate: float | None = None,
    pose_errors: tuple[FloatArray, dict[str, FloatArray]] | None = None,
    self_collision: CapsuleContacts | None = None,
    plot_rate: float | None = None,
    joint_tolerance: float | None = None,
) -> None:
    """Write the rerun recording of a retargeted motion (layout in the module docstring).

    Args:
        trajectory: the motion.
        path: the ``.rrd`` file to write (overwritten).
        urdf_path: the robot's URDF (meshes drawn from it); None draws the base frame only.
        targets: task targets and performer joints per source frame (optional).
        extra_paths: name -> (M, 3) polyline drawn static [m] (e.g. a desired path).
        obstacles: (centre (3,) [m], radius [m]) spheres drawn static.
        application_id: rerun application id (groups recordings in the viewer).
        package_dirs: extra folders holding ``package://`` packages.
        display_rate: rate of the robot, performer and targets [Hz] (the runs' default is
            ``retarget.writers.outputs.DISPLAY_RATE``); None logs every grid sample and source
            frame.
        pose_errors: ``(times (N,) [s], segment -> (N,) angle [deg])``: the pose-fidelity angle
            of each segment against the performer (``retarget.quality.pose``), plotted under
            ``/plots/pose`` (one series per segment); None: not plotted.
        self_collision: the capsule check of every output row
            (``retarget.quality.capsule_check``): the least clearance beyond the pairs' contact
            thresholds per row under ``/plots/self_collision/min_distance`` (the report's
            ``min_distance_mm``), each pair in contact as a 0/1 step series ``<link>__<link>``
            of ``/plots/self_collision/contact``; None: not plotted.
        plot_rate: rate of the plots [Hz], each interval at its peak (None: ``display_rate``).
        joint_tolerance: a joint's shown sample is left out while the joint stays within this
            grid cell [rad or m] (:func:`moved_samples`; the runs' default is
            ``retarget.writers.outputs.JOINT_TOLERANCE``); None logs every shown sample.

    Raises:
        InputFileError: the URDF cannot be read.
    """
    recording = rr.RecordingStream(application_id, recording_id=uuid.uuid4())
    recording.save(
        path,
        default_blueprint=_blueprint(
            trajectory, pose=pose_errors is not None, self_collision=self_collision is not None
        ),
    )
    _log_static(recording, "/", ("z-up",), lambda: rr.ViewCoordinates.RIGHT_HAND_Z_UP)
    shown = display_indices(trajectory.times, display_rate)
    shown_times = np.asarray(trajectory.times, dtype=np.float64)[shown]
    if urdf_path is not None:
        _log_robot(recording, trajectory, Path(urdf_path), shown, package_dirs, joint_tolerance)
    else:
        root_link = WORLD_FRAME + "_base"
        recording.send_chunks(_frames_chunk(_FrameRows.fixed_frames(root_link)))
        recording.log("/robot_motion/base_axes", rr.CoordinateFrame(root_link), static=True)
        recording.log("/robot_motion/base_axes", rr.TransformAxes3D(0.2), static=True)
    recording.send_columns(  # implicit frames: BASE_ENTITY's own, below the world's origin
        BASE_ENTITY,
        indexes=[rr.TimeColumn(TIMELINE, duration=shown_times)],
        columns=rr.Transform3D.columns(
            translation=np.asarray(trajectory.base_positions)[shown],
            quaternion=np.asarray(trajectory.base_quaternions)[shown],
        ),
    )
    if targets is not None:
        _log_targets(recording, trajectory, targets, display_rate)
    for name, polyline in (extra_paths or {}).items():
        recording.log(
            f"/paths/{name}",
            rr.LineStrips3D([np.asarray(polyline, dtype=np.float64)], colors=[_ORANGE]),
            static=True,
        )
    if obstacles:
        recording.log(
            "/obstacles",
            rr.Ellipsoids3D(
                centers=[np.asarray(c, dtype=np.float64) for c, _ in obstacles],
                half_sizes=[[r, r, r] for _, r in obstacles],
                colors=[_RED],
                fill_mode="solid",
            ),
            static=True,
        )
    plots = display_rate if plot_rate is None else plot_rate
    _log_plots(recording, trajectory, plots)
    if pose_errors is not None:
        pose_times, angles = pose_errors
        _send_series_group(recording, "/plots/pose", pose_times, angles, rate=plots)
    if self_collision is not None:
        _log_self_collision(recording, self_collision, plots)
    recording.flush()
    recording.disconnect()


def _log_self_collision(
    recording: rr.RecordingStream, contacts: CapsuleContacts, rate: float | None
) -> None:
    """The least clearance beyond the pairs' contact thresholds [m] (the report's
    ``self_collision.min_distance_mm``: negative exactly on the rows in contact; per interval of
    ``rate`` [Hz], None: per row), and each pair in contact as a 0/1 step series. Without
    margins (an older check), the capsules' own least clearance."""
    margins = np.asarray(contacts.margins, dtype=np.float64)
    measured = margins.shape == np.shape(contacts.times)
    values = margins if measured else np.asarray(contacts.min_distance, dtype=np.float64)
    times, least = display_least(contacts.times, values, rate)
    _send_series(
        recording,
        "/plots/self_collision/min_distance",
        times,
        least,
        "least clearance beyond contact [m]" if measured else "least capsule clearance [m]",
        color=_RED,
    )
    pairs = contacts.in_contact
    if not pairs:
        return
    # every pair one series of one entity (one time column, one chunk: a chunk costs ~2 kB in the
    # file): 1 from each contact's start, 0 from its end, at every pair's transitions
    spans = [np.asarray(pair.intervals, dtype=np.float64).reshape(-1, 2) for pair in pairs]
    times = np.unique(np.concatenate([span.ravel() for span in spans]))
    values = np.zeros((times.size, len(pairs)))
    for column, span in enumerate(spans):
        inside = np.searchsorted(span.ravel(), times, side="right") % 2 == 1
        values[:, column] = inside
    names = ["__".join(pair.links) for pair in pairs]
    entity = "/plots/self_collision/contact"
    _log_static(
        recording,
        entity,
        ("contact", *names),
        lambda: rr.SeriesLines(names=names, interpolation_mode="StepAfter"),
    )
    recording.send_columns(
        entity,
        indexes=[rr.TimeColumn(TIMELINE, duration=times)],
        columns=rr.Scalars.columns(scalars=values),
    )


def _log_robot(
    recording: rr.RecordingStream,
    trajectory: Trajectory,
    urdf_path: Path,
    shown: npt.NDArray[np.int64],
    package_dirs: Sequence[Path],
    joint_tolerance: float | None,
) -> None:
    """Log the URDF (static), its frames, and one transform column per moving joint at the
    samples ``shown`` where the joint moved (see :func:`moved_samples`)."""
    try:
        stamp = urdf_path.stat().st_mtime_ns
    except OSError:
        stamp = -1  # resolve_urdf says what is wrong
    resolved, tree, geometry = _urdf_geometry(
        urdf_path, tuple(Path(p) for p in package_dirs), stamp
    )
    known = {joint.name for joint in tree.joints()}
    unknown = [name for name in trajectory.joint_names if name not in known]
    if unknown:
        raise InputFileError(urdf_path, f"has no joint '{unknown[0]}' of the trajectory")
    moving = _moving_joints(tree, tuple(trajectory.joint_names))
    moved = tuple(joint.name for joint, _ in moving)
    recording.send_chunks(_folded_geometry(tree, geometry, moved))
    if resolved.repairs:
        print(
            f"{urdf_path}: off-spec visual details ignored in the recording "
            f"({'; '.join(resolved.repairs)})",
            file=sys.stderr,
        )
    if resolved.missing:
        print(
            f"{urdf_path}: {len(resolved.missing)} of {resolved.mesh_count} meshes not found "
            f"(e.g. {resolved.missing[0]}); the recording draws the robot's links as lines",
            file=sys.stderr,
        )
        _log_link_sticks(recording, tree)
    recording.send_chunks(_joint_frames_chunk(tree, moved))
    joint_positions = np.asarray(trajectory.joint_positions)[shown]
    shown_times = np.asarray(trajectory.times, dtype=np.float64)[shown]
    for joint, column in moving:
        kept = moved_samples(joint_positions[:, column], joint_tolerance)
        values = joint_positions[kept, column]
        norm = float(np.linalg.norm(joint.axis))
        axis = np.asarray(joint.axis, dtype=np.float32) / norm if norm > 0 else _X_AXIS
        if joint.joint_type == "prismatic":
            columns = rr.Transform3D.columns(translation=np.outer(values, axis).astype(np.float32))
        else:
            columns = rr.Transform3D.columns(rotation_axis_angle=_axis_angles(axis, values))
        index = rr.TimeColumn(TIMELINE, duration=shown_times[kept])
        recording.send_columns(motion_entity(joint.name), indexes=[index], columns=columns)


def moved_samples(values: FloatArray, tolerance: float | None) -> npt.NDArray[np.int64]:
    """The samples of a joint's positions ``values`` (K,) that a recording shows: the first, and
    each one that lies in another cell of a grid of ``tolerance`` than the one before.

    The viewer shows a component's latest value, so between two kept samples the joint is drawn
    at the first one, less than ``tolerance`` away from where it is [rad or m]. None (or not
    positive) keeps every sample.

    Returns:
        Strictly increasing indices into ``values``.
    """
    values = np.asarray(values, dtype=np.float64)
    if tolerance is None or tolerance <= 0 or values.size == 0:
        return np.arange(values.size, dtype=np.int64)
    cells = np.floor(values / tolerance)
    return np.flatnonzero(np.r_[True, cells[1:] != cells[:-1]]).astype(np.int64)


#: The joints' transforms. Each moving joint ``j`` is three transform frames: its parent link
#: -> ``tf#/robot_motion/joints/<j>`` (the joint origin) and ``tf#/robot_motion/joints/<j>/motion``
#: -> its child link (identity), both static in ``JOINT_FRAMES_ENTITY`` with the fixed joints'
#: origins (as rerun's URDF loader logs ``/tf_static``: one row per child frame); and between
#: them, on the entity ``/robot_motion/joints/<j>/motion`` (frames implicit), the joint's motion
#: per shown sample: its angle about its axis (``rotation_axis_angle``) or its slide along it
#: (``translation``), ~15 bytes a row in the file against ~40 for a whole transform with both
#: frames named on every row.
JOINTS_ENTITY: Final = "/robot_motion/joints"
JOINT_FRAMES_ENTITY: Final = "/robot_motion/joint_frames"
_X_AXIS: Final = np.array([1.0, 0.0, 0.0], dtype=np.float32)


def motion_entity(joint_name: str) -> str:
    """The entity of a moving joint's motion (see ``JOINTS_ENTITY``)."""
    return f"{JOINTS_ENTITY}/{rr.escape_entity_path_part(joint_name)}/motion"


def _moving_joints(
    tree: rr.urdf.UrdfTree, names: tuple[str, ...]
) -> list[tuple[rr.urdf.UrdfJoint, int]]:
    """The URDF joints that ``names`` (the trajectory's joint columns) move, with their column."""
    columns = {name: index for index, name in enumerate(names)}
    return [
        (joint, columns[joint.name])
        for joint in tree.joints()
        if joint.name in columns and joint.joint_type in ("revolute", "continuous", "prismatic")
    ]


def _axis_angles(axis: npt.NDArray[np.float32], angles: FloatArray) -> pa.Array:
    """Rotations by ``angles`` [rad] about one unit ``axis`` as rerun's RotationAxisAngle array."""
    datatype = rr.components.RotationAxisAngleBatch._ARROW_DATATYPE
    axes = pa.FixedSizeListArray.from_arrays(
        pa.array(np.tile(axis, len(angles)), pa.float32()), type=datatype.field("axis").type
    )
    return pa.StructArray.from_arrays(
        [axes, pa.array(np.asarray(angles, dtype=np.float32), pa.float32())],
        fields=list(datatype),
    )


#: Static chunks of the joints' frames, by (URDF tree, moving joints): a batch worker writes one
#: recording per clip of the same robot. The tree is kept with its chunk: its id stays its own.
_JOINT_FRAMES: dict[tuple[int, tuple[str, ...]], tuple[rr.urdf.UrdfTree, rr.chunk.Chunk]] = {}


#: The robot's geometry with the visuals of rigidly attached links folded into the link they move
#: with, by (URDF tree, moving joints); the tree is kept with its chunks: its id stays its own.
_FOLDED: dict[tuple[int, tuple[str, ...]], tuple[rr.urdf.UrdfTree, list[rr.chunk.Chunk]]] = {}


def _folded_geometry(
    tree: rr.urdf.UrdfTree, geometry: list[rr.chunk.Chunk], moving: tuple[str, ...]
) -> list[rr.chunk.Chunk]:
    """``geometry`` with each link that no joint of ``moving`` moves relative to its parent
    drawn as part of the nearest ancestor that moves (``meshes.fold_rigid_visuals``); kept per
    process."""
    key = (id(tree), moving)
    if key not in _FOLDED:
        folded = fold_rigid_visuals(geometry, _rigid_anchors(tree, set(moving)))
        if len(_FOLDED) >= _STATIC_CHUNKS_MAX:
            return folded
        _FOLDED[key] = (tree, folded)
    return _FOLDED[key][1]


def _rigid_anchors(tree: rr.urdf.UrdfTree, moving: set[str]) -> dict[str, tuple[str, Pose]]:
    """Link -> (the nearest ancestor link that a joint of ``moving`` moves, or the root; the
    link's pose in it through the origins of the joints between, at zero as the recording's
    frames hold them), for the links that do not move on their own."""
    parent_joint = {joint.child_link: joint for joint in tree.joints()}
    anchors: dict[str, tuple[str, Pose]] = {}
    for link in parent_joint:
        chain = []
        top = link
        while top in parent_joint and parent_joint[top].name not in moving:
            chain.append(parent_joint[top])
            top = parent_joint[top].parent_link
        if not chain:
            continue
        pose: Pose = (np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(3))
        for joint in reversed(chain):  # from the anchor down to the link
            origin = (_origin_rotation(tuple(joint.origin_rpy)), np.asarray(joint.origin_xyz))
            pose = compose(pose, origin)
        anchors[link] = (top, pose)
    return anchors


@dataclass
class _FrameRows:
    """Rows of a static chunk of transform frames: each maps its child frame into its parent
    frame at a fixed pose (translation [m], quaternion x, y, z, w)."""

    parents: list[str]
    children: list[str]
    translations: list[tuple[float, ...]]
    rotations: list[FloatArray]

    @classmethod
    def fixed_frames(cls, root_link: str) -> _FrameRows:
        """The world at the recording's origin, and the robot's root link on ``BASE_ENTITY``
        (whose implicit frame the base pose moves): the base's rows then name no frame."""
        identity = np.array([0.0, 0.0, 0.0, 1.0])
        return cls(
            [ROOT_FRAME, "tf#" + BASE_ENTITY],
            [WORLD_FRAME, root_link],
            [(0.0, 0.0, 0.0)] * 2,
            [identity, identity],
        )

    def add(
        self, parent: str, child: str, translation: tuple[float, ...], rotation: FloatArray
    ) -> None:
        """One more row: ``child`` at ``translation`` and ``rotation`` in ``parent``."""
        self.parents.append(parent)
        self.children.append(child)
        self.translations.append(translation)
        self.rotations.append(rotation)


def _frames_chunk(rows: _FrameRows) -> rr.chunk.Chunk:
    """The static chunk of ``rows`` on ``JOINT_FRAMES_ENTITY`` (one chunk: a chunk costs ~3 kB
    of the file, its schema and its entry in the file's footer)."""
    columns = rr.Transform3D.columns(
        translation=np.array(rows.translations, dtype=np.float32).reshape(-1, 3),
        quaternion=np.array(rows.rotations, dtype=np.float32).reshape(-1, 4),
        parent_frame=rows.parents,
        child_frame=rows.children,
    )
    return rr.chunk.Chunk.from_columns(JOINT_FRAMES_ENTITY, [], columns)


def _joint_frames_chunk(tree: rr.urdf.UrdfTree, moving: tuple[str, ...]) -> rr.chunk.Chunk:
    """The static chunk of the frames (see ``JOINTS_ENTITY``): the world and the root link
    (:meth:`_FrameRows.fixed_frames`), a row per fixed (or not moved) joint, parent link -> child
    link at its origin, and two rows per moving joint."""
    key = (id(tree), moving)
    if key in _JOINT_FRAMES:
        return _JOINT_FRAMES[key][1]
    moves = set(moving)
    rows = _FrameRows.fixed_frames(tree.root_link().name)
    identity = np.array([0.0, 0.0, 0.0, 1.0])
    for joint in tree.joints():
        origin = _origin_rotation(tuple(joint.origin_rpy))
        if joint.name not in moves:
            rows.add(joint.parent_link, joint.child_link, tuple(joint.origin_xyz), origin)
            continue
        frame = "tf#" + motion_entity(joint.name).removesuffix("/motion")
        rows.add(joint.parent_link, frame, tuple(joint.origin_xyz), origin)
        rows.add(frame + "/motion", joint.child_link, (0.0, 0.0, 0.0), identity)
    chunk = _frames_chunk(rows)
    if len(_JOINT_FRAMES) < _STATIC_CHUNKS_MAX:
        _JOINT_FRAMES[key] = (tree, chunk)
    return chunk


@functools.lru_cache(maxsize=4096)
def _origin_rotation(rpy: tuple[float, ...]) -> FloatArray:
    """A URDF origin's rotation (fixed-axis roll, pitch, yaw [rad]) as a quaternion (x, y, z, w);
    kept per process."""
    return rpy_quaternion(rpy)


def _log_link_sticks(recording: rr.RecordingStream, tree: rr.urdf.UrdfTree) -> None:
    """Draw every link as lines from its origin to its child joints, in the link frame (static)."""
    children: dict[str, list[tuple[float, float, float]]] = {}
    for joint in tree.joints():
        children.setdefault(joint.parent_link, []).append(joint.origin_xyz)
        children.setdefault(joint.child_link, [])
    for link, offsets in children.items():
        entity = f"/{_ROBOT}/links/{link}"
        recording.log(entity, rr.CoordinateFrame(link), static=True)
        strips = [np.array([(0.0, 0.0, 0.0), xyz]) for xyz in offsets if np.linalg.norm(xyz) > 0]
        if strips:
            recording.log(entity, rr.LineStrips3D(strips, radii=0.006, colors=[_BLUE]), static=True)
        recording.log(
            entity, rr.Points3D([(0.0, 0.0, 0.0)], radii=0.012, colors=[_BLUE]), static=True
        )


def _log_targets(
    recording: rr.RecordingStream,
    trajectory: Trajectory,
    targets: BodyTargets,
    display_rate: float | None,
) -> None:
    """Log the performer and the task targets per shown source frame: every body's target
    position as one point of ``TARGETS_ENTITY`` (orange; a foot in contact green and large).

    One entity, one row per frame for all bodies: as an entity per body with its orientation
    axes (a transform row per body and frame, ~44 bytes each) and one for the contacts, the
    targets were 3.1 of the 24.1 MB of the shipped clips' recordings onto JVRC-1. The orientation
    errors are plotted (``/plots/task_error``).
    """
    frames, frame_times = source_frame_times(trajectory)
    kept = display_indices(frame_times, display_rate)
    frames, frame_times = frames[kept], frame_times[kept]
    frames = np.clip(frames, 0, targets.frame_count - 1)
    index = [rr.TimeColumn(TIMELINE, duration=frame_times)]
    bodies = list(targets.bodies)
    if bodies:
        positions = np.stack([targets.positions[body][frames] for body in bodies], axis=1)
        touching = np.zeros(positions.shape[:2], dtype=bool)
        for column, body in enumerate(bodies):
            if body in targets.contacts:
                touching[:, column] = targets.contacts[body][frames]
        colors = np.where(touching[..., None], np.array(_GREEN), np.array(_ORANGE))
        radii = np.where(touching, 0.04, 0.015).astype(np.float32)
        recording.send_columns(
            TARGETS_ENTITY,
            indexes=index,
            columns=rr.Points3D.columns(
                positions=positions.reshape(-1, 3),
                colors=colors.astype(np.uint8).reshape(-1, 3),
                radii=radii.reshape(-1),
            ).partition([len(bodies)] * len(frames)),
        )
        _log_static(  # the bodies' names, shown on hover
            recording,
            TARGETS_ENTITY,
            ("labels", *bodies),
            lambda: rr.Points3D.from_fields(labels=bodies, show_labels=False),
        )
    if targets.source_positions:
        _log_performer(recording, targets, frames, index)


def _log_performer(
    recording: rr.RecordingStream,
    targets: BodyTargets,
    frames: npt.NDArray[np.int64],
    index: list[rr.TimeColumn],
) -> None:
    """Log the performer's inferred bones per shown source frame: one line strip per chain of
    bones, through every joint (without bones, e.g. a single joint: the joints as points).

    The joints are the strips' vertices, so they are not logged a second time as points (as
    both, the performer was ~4.7 of the 27.7 MB of the shipped clips' recordings onto JVRC-1).
    """
    names = list(targets.source_positions)
    joints = np.stack([targets.source_positions[n] for n in names], axis=1)  # (N, J, 3)
    bones = infer_bones(joints)
    _log_static(
        recording, "/performer", ("offset",), lambda: rr.Transform3D(translation=PERFORMER_OFFSET)
    )
    shown = joints[frames]
    if not bones:
        recording.send_columns(
            "/performer/joints",
            indexes=index,
            columns=rr.Points3D.columns(positions=shown.reshape(-1, 3)).partition(
                [len(names)] * len(frames)
            ),
        )
        _log_static(
            recording,
            "/performer/joints",
            ("style",),
            lambda: rr.Points3D.from_fields(radii=0.015, colors=_GREY),
        )
        return
    chains = bone_chains(bones)
    points = shown[:, np.concatenate(chains)]  # (F, P, 3): every chain's joints, in order
    lengths = np.tile([len(chain) for chain in chains], len(frames))
    recording.send_columns(
        "/performer/bones",
        indexes=index,
        columns=rr.LineStrips3D.columns(
            strips=_strips_array(points.reshape(-1, 3), lengths)
        ).partition([len(chains)] * len(frames)),
    )
    _log_static(
        recording,
        "/performer/bones",
        ("style",),
        lambda: rr.LineStrips3D.from_fields(radii=0.008, colors=_GREY),
    )


#: Static chunks built once per process, by (entity, what was logged): a batch worker writes one
#: recording per clip, and most static data (styles, fixed joints, frames) is the same in each.
_STATIC_CHUNKS: dict[tuple[str, Hashable], rr.chunk.Chunk] = {}
_STATIC_CHUNKS_MAX: Final = 4096


def _log_static(
    recording: rr.RecordingStream,
    entity: str,
    key: Hashable,
    make: Callable[[], rr.AsComponents | tuple[rr.AsComponents, ...]],
) -> None:
    """Log ``make()`` (one archetype or several) at ``entity`` as static data, in one chunk;
    ``key`` names what ``make`` builds (its arguments), so the chunk is built once per process
    and sent as is afterwards."""
    chunk = _STATIC_CHUNKS.get((entity, key))
    if chunk is None:
        made = make()
        archetypes = made if isinstance(made, tuple) else (made,)
        columns = []
        for archetype in archetypes:
            for batch in archetype.as_component_batches():
                count = len(batch.as_arrow_array())
                columns.append(
                    rr.ComponentColumn(batch.component_descriptor(), batch, lengths=[count])
                )
        chunk = rr.chunk.Chunk.from_columns(entity, [], columns)
        if len(_STATIC_CHUNKS) < _STATIC_CHUNKS_MAX:
            _STATIC_CHUNKS[(entity, key)] = chunk
    recording.send_chunks(chunk)


def _strips_array(points: FloatArray, lengths: npt.NDArray[np.int64]) -> pa.Array:
    """Line strips of ``lengths`` consecutive ``points`` (P, 3) as rerun's LineStrip3D arrow array,
    without a Python loop per strip."""
    offsets = np.concatenate(([0], np.cumsum(lengths))).astype(np.int32)
    points = Vec3DBatch(np.asarray(points, dtype=np.float32)).as_arrow_array()
    return pa.ListArray.from_arrays(
        pa.array(offsets), points, type=rr.components.LineStrip3DBatch._ARROW_DATATYPE
    )


def _send_series(
    recording: rr.RecordingStream,
    entity: str,
    times: FloatArray,
    values: FloatArray,
    name: str,
    *,
    color: tuple[int, int, int] | None = None,
    step: bool = False,
    rate: float | None = None,
) -> None:
    """One scalar time series (static style + one column), at its peaks per display interval of
    ``rate`` [Hz] (None: every value)."""
    _log_static(
        recording,
        entity,
        (name, color, step),
        lambda: rr.SeriesLines(
            names=name,
            colors=color,
            interpolation_mode="StepAfter" if step else None,
        ),
    )
    times, values = display_peaks(times, values, rate)
    recording.send_columns(
        entity,
        indexes=[rr.TimeColumn(TIMELINE, duration=times)],
        columns=rr.Scalars.columns(scalars=values),
    )


def _send_series_group(
    recording: rr.RecordingStream,
    entity: str,
    times: FloatArray,
    series: dict[str, FloatArray],
    *,
    rate: float | None = None,
) -> None:
    """Series sampled at the same ``times`` as one entity (one time column, one chunk): name ->
    (N,) values, at their peaks per interval of ``rate`` [Hz] (None: every value)."""
    if not series:
        return
    names = list(series)
    _log_static(recording, entity, tuple(names), lambda: rr.SeriesLines(names=names))
    values = np.stack([np.asarray(series[name], dtype=np.float64) for name in names], axis=1)
    peak_times, peaks = display_peaks(times, values, rate)
    recording.send_columns(
        entity,
        indexes=[rr.TimeColumn(TIMELINE, duration=peak_times)],
        columns=rr.Scalars.columns(scalars=peaks),
    )


def _log_plots(recording: rr.RecordingStream, trajectory: Trajectory, rate: float | None) -> None:
    """Log the time series: step durations, time dilation, joint velocities, task errors, at their
    peaks per display interval of ``rate`` [Hz] (None: every step and grid sample)."""
    starts = np.asarray(trajectory.step_start_times, dtype=np.float64)
    ends = starts + np.asarray(trajectory.step_durations, dtype=np.float64)
    _send_series(
        recording,
        "/plots/step_duration/qp",
        starts,
        trajectory.step_durations_qp,
        "T (QP) [s]",
        color=_BLUE,
        step=True,
        rate=rate,
    )
    _send_series(
        recording,
        "/plots/step_duration/grid",
        starts,
        trajectory.step_durations,
        "n T_s (grid) [s]",
        color=_ORANGE,
        step=True,
        rate=rate,
    )
    span = np.array([trajectory.times[0], trajectory.times[-1]], dtype=np.float64)
    _send_series(
        recording,
        "/plots/step_duration/source_frame_period",
        span,
        np.full(2, trajectory.source_frame_period),
        "source frame period [s]",
        color=_GREY,
    )
    _send_series(
        recording,
        "/plots/time_dilation",
        starts,
        time_dilation(trajectory),
        "time dilation [-]",
        color=_BLUE,
        step=True,
        rate=rate,
    )
    _send_series(
        recording,
        "/plots/fallback",
        starts,
        np.asarray(trajectory.fallback_steps, dtype=np.float64),
        "level-1 fallback",
        color=_RED,
        step=True,
        rate=rate,
    )
    limits = np.asarray(trajectory.joint_velocity_limits, dtype=np.float64)
    safe_limits = np.where(limits > 0, limits, np.inf)
    ratio_times = np.asarray(trajectory.times, dtype=np.float64)
    ratio = np.asarray(trajectory.joint_velocities, dtype=np.float64) / safe_limits
    ratio_times, ratio = display_peaks(ratio_times, ratio, rate)
    _log_static(
        recording,
        "/plots/joint_velocity/ratio",
        tuple(trajectory.joint_names),
        lambda: rr.SeriesLines(names=list(trajectory.joint_names), interpolation_mode="StepAfter"),
    )
    recording.send_columns(
        "/plots/joint_velocity/ratio",
        indexes=[rr.TimeColumn(TIMELINE, duration=ratio_times)],
        columns=rr.Scalars.columns(scalars=ratio),
    )
    _log_static(
        recording,
        "/plots/joint_velocity/limits",
        ("limits",),
        lambda: rr.SeriesLines(names=["upper limit", "lower limit"], colors=[_RED, _RED]),
    )
    recording.send_columns(  # both limits in one entity: one chunk
        "/plots/joint_velocity/limits",
        indexes=[rr.TimeColumn(TIMELINE, duration=span)],
        columns=rr.Scalars.columns(scalars=np.array([[1.0, -1.0], [1.0, -1.0]])),
    )
    groups: dict[str, dict[str, FloatArray]] = {}
    for task, errors in trajectory.task_errors.items():
        unit = "rad" if task.endswith("orientation") or task == "posture" else "m"
        groups.setdefault(_error_group(trajectory, task), {})[f"{task} [{unit}]"] = errors
    for group, series in groups.items():
        _send_series_group(recording, f"/plots/task_error/{group}", ends, series, rate=rate)


def _error_group(trajectory: Trajectory, task: str) -> str:
    """Plot group of a task error: level and unit (posture apart: its scale is radians of joints)."""
    if task == "posture":
        return "posture"
    level = trajectory.task_levels.get(task, 0)
    return f"level_{level}_{'orientation' if task.endswith('orientation') else 'position'}"


_GROUP_TITLES = {
    "level_1_position": "level 1 (hard) position errors [m]",
    "level_1_orientation": "level 1 (hard) orientation errors [rad]",
    "level_2_position": "level 2 (soft) position errors [m]",
    "level_2_orientation": "level 2 (soft) orientation errors [rad]",
    "posture": "posture error [rad]",
}


def _blueprint(
    trajectory: Trajectory, *, pose: bool = False, self_collision: bool = False
) -> rrb.Blueprint:
    """3-D view on the left, the plots stacked on the right (``pose``: with the pose errors;
    ``self_collision``: with the self-collision check)."""
    groups = sorted({_error_group(trajectory, t) for t in trajectory.task_errors})
    # the legends where rerun puts them: a legend's placement is a blueprint chunk of each view
    # (~3 kB of every recording with its entry in the footer)
    legend = None
    plots: list[rrb.View] = [
        rrb.TimeSeriesView(
            origin="/plots/step_duration", name="step duration T [s]", plot_legend=legend
        ),
        rrb.TimeSeriesView(origin="/plots/time_dilation", name="time dilation", plot_legend=legend),
        rrb.TimeSeriesView(
            origin="/plots/joint_velocity",
            name="joint velocity / limit",
            axis_y=rrb.ScalarAxis(range=(-1.1, 1.1)),
            plot_legend=rrb.PlotLegend(visible=False),
        ),
    ]
    plots += [
        rrb.TimeSeriesView(
            origin=f"/plots/task_error/{group}",
            name=_GROUP_TITLES.get(group, group),
            plot_legend=legend,
        )
        for group in groups
    ]
    if pose:
        plots.append(
            rrb.TimeSeriesView(
                origin="/plots/pose", name="pose error vs performer [deg]", plot_legend=legend
            )
        )
    if self_collision:
        plots.append(
            rrb.TimeSeriesView(
                origin="/plots/self_collision",
                name="self-collision [m] / in contact",
                plot_legend=legend,
            )
        )
    if np.any(trajectory.fallback_steps):
        plots.append(
            rrb.TimeSeriesView(
                origin="/plots/fallback", name="level-1 fallback", plot_legend=legend
            )
        )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(
                name="robot",
                origin="/",
                contents=["+ /**", "- /plots/**"],
                spatial_information=rrb.SpatialInformation(
                    target_frame=WORLD_FRAME, show_axes=True
                ),
                # the camera follows the robot (a clip may start metres from the origin)
                eye_controls=rrb.EyeControls3D(
                    position=(3.0, -3.0, 1.8),
                    look_target=(0.0, 0.0, 0.8),
                    tracking_entity=BASE_ENTITY,
                ),
            ),
            rrb.Vertical(*plots),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def view(path: Path) -> None:
    """Open ``path`` in the rerun viewer (``rerun`` executable of rerun-sdk); waits until it closes.

    Raises:
        InputFileError: ``path`` does not exist.
        OutputError: the viewer cannot be started.
    """
    path = Path(path)
    if not path.is_file():
        raise InputFileError(path, "no such recording; write one with `retarget run --format rrd`")
    executable = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    command = (
        [executable, str(path)]
        if Path(executable).is_file()
        else [sys.executable, "-m", "rerun", str(path)]
    )
    try:
        subprocess.run(command, check=False)
    except OSError as error:
        raise OutputError(f"{path}: cannot start the rerun viewer ({error.strerror})") from error
