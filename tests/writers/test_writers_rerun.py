"""The rerun recording, read back with rerun's own RRD reader (rerun-sdk 0.41: ``rerun.chunk``)."""

from __future__ import annotations

import shutil
import xml.etree.ElementTree as ElementTree
from collections import defaultdict
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
from scipy.spatial.transform import Rotation
from writers_trajectories import URDFS, make_targets, make_trajectory

from retarget.body import BodyTargets
from retarget.errors import InputFileError
from retarget.trajectory import Trajectory
from retarget.writers.rerun import (
    PERFORMER_OFFSET,
    bone_chains,
    infer_bones,
    moved_samples,
    resolve_mesh_path,
    resolve_urdf,
    source_frame_times,
    view,
    write_recording,
)
from tests.shared_data import SHARED_ROBOTS

UPSTREAM_G1 = SHARED_ROBOTS / "unitree_g1_upstream_urdf_only"


class Recording:
    """Chunks of an .rrd, grouped by entity: rows, timelines, components, the time range."""

    def __init__(self, path: Path) -> None:
        reader = rr.chunk.RrdReader(path)
        self.blueprints = reader.blueprints()
        self.rows: dict[str, int] = defaultdict(int)
        self.static: dict[str, set[str]] = defaultdict(set)
        self.components: dict[str, set[str]] = defaultdict(set)
        self.batches: dict[str, list[pa.RecordBatch]] = defaultdict(list)
        times: list[np.ndarray] = []
        for chunk in reader.stream():
            batch = chunk.to_record_batch()
            names = {n for n in batch.schema.names if ":" in n}
            self.components[chunk.entity_path] |= names
            if chunk.is_static:
                self.static[chunk.entity_path] |= names
                continue
            self.rows[chunk.entity_path] += chunk.num_rows
            self.batches[chunk.entity_path].append(batch)
            if "time" in batch.schema.names:
                times.append(batch.column("time").cast(pa.int64()).to_numpy())
        self.time_range = (
            float(min(t.min() for t in times)) * 1e-9,
            float(max(t.max() for t in times)) * 1e-9,
        )

    def column(self, entity: str, component: str) -> np.ndarray:
        values = [b.column(component).to_pylist() for b in self.batches[entity]]
        return np.array([v for batch in values for v in batch], dtype=np.float64)


@pytest.fixture(scope="module")
def jvrc1_recording(
    jvrc1_trajectory: Trajectory,
    jvrc1_targets: BodyTargets,
    tmp_path_factory: pytest.TempPathFactory,
) -> Recording:
    path = tmp_path_factory.mktemp("rrd") / "clip.rrd"
    write_recording(
        jvrc1_trajectory,
        path,
        urdf_path=URDFS["jvrc1"],
        targets=jvrc1_targets,
        extra_paths={"desired": np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 1.0]])},
        obstacles=[(np.array([0.5, 0.3, 1.0]), 0.1)],
    )
    return Recording(path)


def test_recording_has_robot_targets_plots_and_a_blueprint(
    jvrc1_recording: Recording, jvrc1_trajectory: Trajectory, jvrc1_targets: BodyTargets
) -> None:
    recording = jvrc1_recording
    trajectory = jvrc1_trajectory
    meshes = [e for e, c in recording.static.items() if "Mesh3D:vertex_positions" in c]
    # every visual mesh of JVRC-1 (COLLADA, as triangles), static; this trajectory moves the
    # fingers too (a run's does not: test_writers_outputs)
    assert len(meshes) == 35
    assert all(e.startswith("/robot/jvrc1/visual_geometries/") for e in meshes)
    for name in trajectory.joint_names:
        assert recording.rows[f"/robot_motion/joints/{name}/motion"] == trajectory.sample_count
    assert recording.rows["/robot_motion/base"] == trajectory.sample_count
    shown_frames = len(source_frame_times(trajectory)[0])
    for entity in ("/targets", "/performer/bones"):  # all bodies' targets in one entity
        assert recording.rows[entity] == shown_frames
    positions = recording.batches["/targets"][0].column("Points3D:positions")
    assert len(positions[0]) == len(jvrc1_targets.bodies)  # a point per body and frame
    assert not [e for e in recording.rows if e.startswith("/targets/")]
    assert "/performer/joints" not in recording.rows  # the joints are the bones' vertices
    assert recording.rows["/plots/joint_velocity/ratio"] == trajectory.sample_count
    assert recording.rows["/plots/step_duration/qp"] == trajectory.step_count
    groups = set()
    for task, level in trajectory.task_levels.items():
        kind = "orientation" if task.endswith("orientation") else "position"
        groups.add("posture" if task == "posture" else f"level_{level}_{kind}")
    for group in groups:  # one entity per group, one series per task
        assert recording.rows[f"/plots/task_error/{group}"] == trajectory.step_count
    assert "LineStrips3D:strips" in recording.static["/paths/desired"]
    assert "Ellipsoids3D:centers" in recording.static["/obstacles"]
    assert recording.time_range == pytest.approx((trajectory.times[0], trajectory.times[-1]))
    assert len(recording.blueprints) == 1


def test_recorded_values_are_the_trajectory(
    jvrc1_recording: Recording, jvrc1_trajectory: Trajectory
) -> None:
    recording = jvrc1_recording
    trajectory = jvrc1_trajectory
    base = recording.column("/robot_motion/base", "Transform3D:translation")[:, 0]
    np.testing.assert_allclose(base, trajectory.base_positions, atol=1e-6)
    ratio = recording.column("/plots/joint_velocity/ratio", "Scalars:scalars")
    expected = trajectory.joint_velocities / trajectory.joint_velocity_limits
    np.testing.assert_allclose(ratio, expected, rtol=1e-12)
    assert 0.05 < np.abs(ratio).max() <= 1.0
    qp = recording.column("/plots/step_duration/qp", "Scalars:scalars")[:, 0]
    np.testing.assert_array_equal(qp, trajectory.step_durations_qp)


def test_performer_is_drawn_beside_with_rigid_bones(
    jvrc1_recording: Recording, jvrc1_targets: BodyTargets
) -> None:
    assert "Transform3D:translation" in jvrc1_recording.static["/performer"]
    assert PERFORMER_OFFSET[1] != 0.0
    joints = np.stack(list(jvrc1_targets.source_positions.values()), axis=1)
    bones = infer_bones(joints)
    assert len(bones) == joints.shape[1] - 1
    lengths = np.linalg.norm(
        joints[:, [a for a, _ in bones]] - joints[:, [b for _, b in bones]], axis=-1
    )
    # The 'performer' is the robot's body frames: each inferred bone is rigid over the clip.
    assert lengths.std(axis=0).max() < 1e-9


def test_bone_chains_draw_every_bone_once(
    jvrc1_recording: Recording, jvrc1_targets: BodyTargets, jvrc1_trajectory: Trajectory
) -> None:
    joints = np.stack(list(jvrc1_targets.source_positions.values()), axis=1)
    bones = infer_bones(joints)
    chains = bone_chains(bones)
    drawn = [
        tuple(sorted(pair)) for chain in chains for pair in zip(chain[:-1], chain[1:], strict=True)
    ]
    assert sorted(drawn) == sorted(bones)  # each bone once, consecutive joints share a bone
    assert sum(len(c) for c in chains) == len(bones) + len(chains) < 2 * len(bones)
    strips = jvrc1_recording.batches["/performer/bones"][0].column("LineStrips3D:strips")
    assert len(strips[0]) == len(chains)  # one frame: one strip per chain
    # the strips of a frame pass through every joint of the performer at that frame
    frames, _ = source_frame_times(jvrc1_trajectory)
    vertices = np.array([p for strip in strips[0].as_py() for p in strip], dtype=np.float32)
    first = joints[int(np.clip(frames[0], 0, joints.shape[0] - 1))].astype(np.float32)
    assert {tuple(v) for v in vertices} == {tuple(j) for j in first}
    # a branching tree and a single path
    assert sorted(map(sorted, bone_chains([(0, 1), (1, 2), (1, 3), (3, 4)]))) == [
        [0, 1],
        [1, 2],
        [1, 3, 4],
    ]
    assert bone_chains([(0, 1), (1, 2)]) == [[0, 1, 2]]


def test_g1_package_uri_resolves_above_the_urdf() -> None:
    filename = "package://example-robot-data/robots/g1_description/meshes/pelvis.STL"
    resolved = resolve_mesh_path(filename, URDFS["g1"])
    assert resolved.is_file()
    assert resolved == URDFS["g1"].parents[1] / "meshes" / "pelvis.STL"
    resolved_urdf = resolve_urdf(URDFS["g1"])
    assert resolved_urdf.missing == () and resolved_urdf.mesh_count > 20
    assert "package://" not in resolved_urdf.text and "<collision" not in resolved_urdf.text


@pytest.mark.skipif(not UPSTREAM_G1.is_dir(), reason="upstream G1 URDF not available")
def test_missing_meshes_draw_links_and_say_so_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    copy = tmp_path / "g1_upstream"
    shutil.copytree(UPSTREAM_G1, copy)
    urdf = copy / "g1_description" / "g1_29dof_rev_1_0.urdf"
    trajectory = make_trajectory("g1", steps=10)
    write_recording(
        trajectory, tmp_path / "g1.rrd", urdf_path=urdf, targets=make_targets("g1", trajectory)
    )
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1
    assert "meshes not found" in lines[0] and str(urdf) in lines[0]
    recording = Recording(tmp_path / "g1.rrd")
    sticks = [e for e, c in recording.static.items() if e.startswith("/robot/links/")]
    links = ElementTree.parse(urdf).getroot().findall("link")
    assert len(sticks) == len(links) == 39  # every link of the URDF, fixed ones included
    assert not any("Asset3D:blob" in c for c in recording.static.values())


def test_source_frames_are_shown_from_the_end_of_their_step(jvrc1_trajectory: Trajectory) -> None:
    frames, times = source_frame_times(jvrc1_trajectory)
    assert frames[0] == 0 and times[0] == jvrc1_trajectory.times[0]
    np.testing.assert_array_equal(frames[1:], jvrc1_trajectory.step_frames)
    ends = jvrc1_trajectory.step_start_times + jvrc1_trajectory.step_durations
    np.testing.assert_allclose(times[1:], ends)
    assert np.all(np.diff(times) > 0)


def test_view_of_a_missing_file_is_an_input_error(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match="missing.rrd"):
        view(tmp_path / "missing.rrd")


def test_recording_without_urdf_still_has_the_base(tmp_path: Path) -> None:
    trajectory = make_trajectory("h1", steps=5)
    write_recording(trajectory, tmp_path / "h1.rrd", urdf_path=None)
    recording = Recording(tmp_path / "h1.rrd")
    assert recording.rows["/robot_motion/base"] == trajectory.sample_count
    assert not any(e.startswith("/robot_motion/joints/") for e in recording.rows)


def test_performer_drawn_from_a_real_clip_has_no_bone_to_the_floor_origin() -> None:
    """Bandai's BVH root is a container left at the origin: it is not drawn (it made a 5 m bone)."""
    from retarget.mapping.targets import compute_targets
    from retarget.mocap.motion import load_motion
    from retarget.robot import body_dimensions, load_robot

    data = Path(__file__).resolve().parents[2] / "data"
    clip = data / "bandai_namco" / "dataset-2" / "dataset-2_walk_normal_001.bvh"
    targets = compute_targets(load_motion(clip, end=60), body_dimensions(load_robot("jvrc1")))
    assert "joint_Root" not in targets.source_positions and "Hips" in targets.source_positions
    joints = np.stack(list(targets.source_positions.values()), axis=1)
    bones = np.array(infer_bones(joints))
    lengths = np.linalg.norm(joints[:, bones[:, 0]] - joints[:, bones[:, 1]], axis=-1)
    assert lengths.max() < 0.6  # body segments only


def _recorded_link_poses(path: Path, time: float) -> dict[str, np.ndarray]:
    """World pose (4x4) of every link frame of a recording at ``time`` [s] (a logged one), as
    rerun documents its transform frames: a ``Transform3D`` row maps its child frame into its
    parent frame (named ``parent_frame``/``child_frame``, or an entity's implicit frame
    ``tf#<entity>`` as the child of ``tf#<parent entity>``), rotation applied before translation;
    a row of ``rotation_axis_angle`` alone has no translation."""
    parent_of: dict[str, tuple[str, np.ndarray]] = {}

    def matrix(translation: object, quaternion: object = None, axis_angle: object = None):
        pose = np.eye(4)
        if quaternion is not None:
            pose[:3, :3] = Rotation.from_quat(np.asarray(quaternion, dtype=float)).as_matrix()
        if axis_angle is not None:
            axis = np.asarray(axis_angle["axis"], dtype=float)  # type: ignore[index]
            angle = float(axis_angle["angle"])  # type: ignore[index]
            pose[:3, :3] = Rotation.from_rotvec(axis * angle).as_matrix()
        if translation is not None:
            pose[:3, 3] = np.asarray(translation, dtype=float)
        return pose

    for chunk in rr.chunk.RrdReader(path).stream():
        entity = chunk.entity_path
        if not entity.startswith("/robot_motion"):
            continue
        batch = chunk.to_record_batch()
        names = [n for n in batch.schema.names if n.startswith("Transform3D:")]
        table = batch.select(names).to_pylist()
        if not chunk.is_static:
            times = batch.column("time").cast(pa.int64()).to_numpy()
            table = [table[int(np.flatnonzero(times == round(time * 1e9))[0])]]
        for values in table:
            first = {
                name.removeprefix("Transform3D:"): value[0] if value else None
                for name, value in values.items()
            }
            pose = matrix(
                first.get("translation"), first.get("quaternion"), first.get("rotation_axis_angle")
            )
            child = first.get("child_frame") or f"tf#{entity}"
            parent = first.get("parent_frame") or f"tf#{entity.rsplit('/', 1)[0]}"
            parent_of[str(child)] = (str(parent), pose)

    def world(frame: str) -> np.ndarray:
        if frame not in parent_of:
            return np.eye(4)  # "world" is the root's identity here
        parent, pose = parent_of[frame]
        return world(parent) @ pose

    return {frame: world(frame) for frame in parent_of if not frame.startswith("tf#")}


@pytest.mark.parametrize("robot", ["jvrc1", "g1", "h1"])
def test_recorded_joint_frames_chain_to_the_links_forward_kinematics(
    robot: str, tmp_path: Path
) -> None:
    """Every link of the recording where pinocchio puts it (its motion logged as angles between
    static frames, see ``retarget.writers.rerun.JOINTS_ENTITY``)."""
    import pinocchio
    from writers_trajectories import configuration_at, load_model

    trajectory = make_trajectory(robot, steps=12)
    path = tmp_path / "chain.rrd"
    write_recording(trajectory, path, urdf_path=URDFS[robot])
    model = load_model(URDFS[robot])
    data = model.createData()
    for row in (0, trajectory.sample_count // 2, trajectory.sample_count - 1):
        links = _recorded_link_poses(path, float(trajectory.times[row]))
        pinocchio.framesForwardKinematics(model, data, configuration_at(model, trajectory, row))
        checked = 0
        for frame in model.frames:
            if frame.type != pinocchio.FrameType.BODY or frame.name not in links:
                continue
            expected = data.oMf[model.getFrameId(frame.name)]
            np.testing.assert_allclose(links[frame.name][:3, 3], expected.translation, atol=2e-5)
            np.testing.assert_allclose(links[frame.name][:3, :3], expected.rotation, atol=2e-5)
            checked += 1
        bodies = {f.name for f in model.frames if f.type == pinocchio.FrameType.BODY}
        assert checked == len(bodies & set(links)) and checked >= len(model.names) - 1


def test_self_collision_plots_the_reports_clearance_and_every_contact_in_one_entity(
    jvrc1_trajectory: Trajectory, tmp_path: Path
) -> None:
    from retarget.quality.capsule_check import CapsuleContacts, CapsulePairContact

    times = np.asarray(jvrc1_trajectory.times)
    margins = np.linspace(0.004, -0.002, times.size)  # in contact from 2/3 of the way
    spans = {
        ("a", "b"): np.array([[times[2], times[5]], [times[9], times[12]]]),
        ("c", "d"): np.array([[times[5], times[7]]]),
    }
    pairs = {
        links: CapsulePairContact(links, -0.002, float(span[0, 0]), 3, float(span[0, 0]), span)
        for links, span in spans.items()
    }
    contacts = CapsuleContacts(
        times, len(pairs), margins - 0.001, margins < 0, pairs, margins=margins
    )
    path = tmp_path / "contacts.rrd"
    write_recording(jvrc1_trajectory, path, urdf_path=None, self_collision=contacts)
    recording = Recording(path)
    least = recording.column("/plots/self_collision/min_distance", "Scalars:scalars")
    np.testing.assert_allclose(least[:, 0], margins)  # the report's measure, not the raw one
    contact = recording.column("/plots/self_collision/contact", "Scalars:scalars")
    transitions = recording.batches["/plots/self_collision/contact"][0].column("time")
    seconds = transitions.cast(pa.int64()).to_numpy() * 1e-9
    np.testing.assert_allclose(seconds, times[[2, 5, 7, 9, 12]], atol=1e-9)
    np.testing.assert_array_equal(contact, [[1, 0], [0, 1], [0, 0], [1, 0], [0, 0]])
    assert not [e for e in recording.rows if e.startswith("/plots/self_collision/contact/")]


def test_a_joint_is_shown_within_its_tolerance_of_where_it_is() -> None:
    """Rows left out while a joint stays in its grid cell: the viewer's latest row is less than
    the tolerance away from every left-out sample; without a tolerance every row is kept."""
    times = np.linspace(0.0, 4.0, 101)
    angles = np.concatenate((np.full(40, 0.3), 0.3 + 0.5 * np.sin(times[40:] - times[40])))
    kept = moved_samples(angles, 1e-3)
    assert kept[0] == 0 and np.all(np.diff(kept) > 0)
    assert len(kept) < len(angles) - 39  # the still part is one row
    latest = kept[np.searchsorted(kept, np.arange(len(angles)), side="right") - 1]
    assert np.abs(angles - angles[latest]).max() < 1e-3
    np.testing.assert_array_equal(moved_samples(angles, None), np.arange(len(angles)))
