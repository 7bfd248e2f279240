"""A run's outputs on a real clip and robot: what each file holds, the recording's size at its
display rate, and what a failing writer leaves (the others written, one line, exit status 1)."""

from __future__ import annotations

import json
import re
import shutil
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from test_writers_rerun import Recording

from retarget.cli import main
from retarget.errors import ConfigurationError
from retarget.pipeline import RetargetResult, RunOptions, retarget_motion
from retarget.writers.atomic import OutputSet
from retarget.writers.csv import BASE_COLUMNS, RESOLUTION, read_csv
from retarget.writers.outputs import (
    CSV_RATE,
    DISPLAY_RATE,
    PLOT_RATE,
    OutputFormat,
    OutputsIncompleteError,
    parse_formats,
    write_outputs,
)
from retarget.writers.rerun import display_indices, display_peaks, step_peaks
from tests.shared_data import SHARED_ROBOTS

ROOT = Path(__file__).resolve().parents[2]
WALK = ROOT / "data" / "bandai_namco" / "dataset-2" / "dataset-2_walk_normal_001.bvh"
FRAMES = 150  # 5 s of the walk at 30 Hz
STEM = WALK.stem


@pytest.fixture(scope="module")
def walk() -> tuple[RetargetResult, object]:
    """The first 5 s of a real walk retargeted onto JVRC-1 (result, robot)."""
    from retarget.mocap.motion import load_motion
    from retarget.robot import load_robot

    robot = load_robot("jvrc1")
    result = retarget_motion(load_motion(WALK, end=FRAMES), robot, RunOptions(robot="jvrc1"))
    return result, robot


@pytest.fixture(scope="module")
def written(walk: tuple[RetargetResult, object], tmp_path_factory: pytest.TempPathFactory) -> Path:
    result, robot = walk
    folder = tmp_path_factory.mktemp("outputs")
    paths = write_outputs(result, robot, folder, STEM, ("csv", "mcap", "rrd"))
    assert set(paths) == {"csv", "mcap", "rrd", "report"}
    return folder


def test_formats_take_a_recording_rate() -> None:
    assert parse_formats(["csv", "rrd", "mcap"]) == (
        OutputFormat("csv", CSV_RATE),
        OutputFormat("rrd", DISPLAY_RATE, PLOT_RATE),
        OutputFormat("mcap"),
    )
    assert parse_formats(["rrd:50"]) == (OutputFormat("rrd", 50.0, 50.0),)
    assert parse_formats(["RRD:all"]) == (OutputFormat("rrd", None, None),)
    assert parse_formats(["csv:100"]) == (OutputFormat("csv", 100.0),)
    assert parse_formats(["csv:all"]) == (OutputFormat("csv", None),)
    for bad in (["rrd:0"], ["rrd:fast"], ["mcap:10"], ["csv:-5"], ["json"], [], ["rrd", "rrd:10"]):
        with pytest.raises(ConfigurationError):
            parse_formats(bad)


def test_display_samples_keep_the_ends_and_the_rate() -> None:
    times = np.arange(0, 2001) * 0.005  # 10 s on a 200 Hz grid
    shown = display_indices(times, 30.0)
    assert shown[0] == 0 and shown[-1] == 2000
    assert len(shown) == 301  # ticks 0..10 s every 1/30 s (the last one is the last sample)
    gaps = np.diff(times[shown])
    assert gaps[:-1].min() >= 1 / 30 - 0.005 - 1e-12 and gaps.max() <= 1 / 30 + 0.005
    np.testing.assert_array_equal(display_indices(times, None), np.arange(2001))


def test_step_peaks_keep_every_limit_touch() -> None:
    times = np.arange(10) * 0.1
    values = np.zeros((10, 2))
    values[3, 0], values[4, 0] = 0.2, -1.0  # step 1 (samples 2-5) touches -1 on joint 0
    values[8, 1] = 0.9
    peak_times, peaks = step_peaks(times, values, np.array([0.0, 0.2, 0.6]))
    np.testing.assert_allclose(peak_times, [0.0, 0.2, 0.6])
    np.testing.assert_array_equal(peaks, [[0.0, 0.0], [-1.0, 0.0], [0.0, 0.9]])


def test_display_peaks_keep_the_largest_value_of_each_interval() -> None:
    times = np.arange(10) * 0.1  # at 4 Hz: intervals from 0, 0.25, 0.5, 0.75 s
    values = np.array([0.0, 1.0, 0.5, -2.0, 0.1, 0.0, 0.3, 0.2, 0.0, 4.0])
    peak_times, peaks = display_peaks(times, values, 4.0)
    np.testing.assert_allclose(peak_times, [0.0, 0.3, 0.5, 0.8])
    np.testing.assert_array_equal(peaks, [1.0, -2.0, 0.3, 4.0])
    same_times, same = display_peaks(times, values, None)
    np.testing.assert_array_equal(same, values)


def test_csv_contract_unchanged(written: Path, walk: tuple[RetargetResult, object]) -> None:
    """Rows on the grid k T_out, T_out = 4 T_s = 20 ms by default: every 4th solved sample."""
    trajectory = walk[0].trajectory
    header, table = read_csv(written / f"{STEM}.csv")
    every = round(1 / (CSV_RATE * trajectory.control_period))
    assert every == 4 and trajectory.control_period == 0.005
    assert header == [*BASE_COLUMNS, *trajectory.joint_names]
    assert table.shape == (len(range(0, trajectory.sample_count, every)), len(header))
    np.testing.assert_allclose(table[:, 0], np.arange(len(table)) * 0.02, atol=1e-9)
    # every value to the nearest 1e-7 (RESOLUTION): SPEC's limit checks hold at 1e-6 rad
    np.testing.assert_allclose(
        table[:, 8:],
        trajectory.joint_positions[::every],
        rtol=0,
        atol=0.5 * RESOLUTION * (1 + 1e-6),
    )
    report = json.loads((written / f"{STEM}.report.json").read_text())
    assert report["csv_period"] == pytest.approx(0.02)


def test_csv_all_keeps_every_control_period(
    walk: tuple[RetargetResult, object], tmp_path: Path
) -> None:
    result, robot = walk
    trajectory = result.trajectory
    write_outputs(result, robot, tmp_path, STEM, ("csv:all",))
    _, table = read_csv(tmp_path / f"{STEM}.csv")
    assert table.shape[0] == trajectory.sample_count
    np.testing.assert_allclose(table[:, 0], trajectory.times, atol=1e-9)
    np.testing.assert_allclose(table[:, 8:], trajectory.joint_positions, atol=1e-7)
    write_outputs(result, robot, tmp_path / "100", STEM, ("csv:100",))
    _, every_10_ms = read_csv(tmp_path / "100" / f"{STEM}.csv")
    np.testing.assert_allclose(np.diff(every_10_ms[:, 0]), 0.01, atol=1e-9)
    np.testing.assert_allclose(every_10_ms, table[::2], atol=1e-12)
    assert np.all(table[:, 8:] >= trajectory.joint_lower_limits - 1e-6)
    assert np.all(table[:, 8:] <= trajectory.joint_upper_limits + 1e-6)


def test_mcap_reads_back_with_the_source_time(
    written: Path, walk: tuple[RetargetResult, object]
) -> None:
    trajectory = walk[0].trajectory
    counts: dict[str, int] = {}
    source: list[float] = []
    with (written / f"{STEM}.mcap").open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, _, message in reader.iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == "/retarget/source_time":
                source.append(message.data)
    assert counts["/joint_states"] == counts["/tf"] == trajectory.sample_count  # full rate
    assert counts["/retarget/source_time"] == trajectory.sample_count
    assert source[0] == pytest.approx(0.0, abs=0.04)
    assert source[-1] == pytest.approx((FRAMES - 1) * trajectory.source_frame_period, abs=1e-9)
    assert np.all(np.diff(source) >= 0)


def test_recording_holds_the_entities_at_display_and_step_rates(
    written: Path, walk: tuple[RetargetResult, object]
) -> None:
    result, _ = walk
    trajectory = result.trajectory
    recording = Recording(written / f"{STEM}.rrd")
    assert recording.time_range == pytest.approx(
        (trajectory.times[0], trajectory.times[-1]), abs=1e-9
    )
    shown = len(display_indices(trajectory.times, DISPLAY_RATE))
    assert trajectory.sample_count > 4 * shown  # 200 Hz grid, 25 Hz display
    assert recording.rows["/robot_motion/base"] == shown
    joints = [e for e in recording.rows if e.startswith("/robot_motion/joints/")]
    assert sorted(joints) == sorted(
        f"/robot_motion/joints/{n}/motion" for n in trajectory.joint_names
    )
    # a joint's rows where it moved by its tolerance (all of them for the moving ones)
    assert all(0 < recording.rows[e] <= shown for e in joints)
    assert max(recording.rows[e] for e in joints) == shown
    meshes = [e for e, c in recording.static.items() if "Mesh3D:vertex_positions" in c]
    # JVRC-1's 35 visuals; the 12 finger links, moved by no joint of the run, drawn with their
    # wrists (meshes.fold_rigid_visuals)
    assert len(meshes) == 35 - 12 and all(e.startswith("/robot/jvrc1/") for e in meshes)
    assert not [e for e in meshes if re.search("(INDEX|LITTLE|THUMB)", e)]
    assert not set(trajectory.joint_names) & {"L_UINDEX", "R_LTHUMB"}
    assert recording.rows["/performer/bones"] > 0  # its joints are the strips' vertices
    assert "/performer/joints" not in recording.rows
    assert recording.rows["/targets"] > 0
    # the plots at the plot rate, each interval at its peak: none hidden
    steps = len(trajectory.step_durations)
    span = trajectory.step_start_times[-1] - trajectory.step_start_times[0]
    ticks = int(np.floor(span * PLOT_RATE))
    assert recording.rows["/plots/step_duration/qp"] <= ticks + 1 < steps
    qp = recording.column("/plots/step_duration/qp", "Scalars:scalars")
    assert qp.max() == trajectory.step_durations_qp.max()
    assert recording.rows["/plots/joint_velocity/ratio"] <= shown * PLOT_RATE / DISPLAY_RATE + 1
    level_1 = [e for e in recording.rows if e.startswith("/plots/task_error/level_1")]
    assert level_1 and all(recording.rows[e] <= ticks + 1 for e in level_1)
    least = recording.column("/plots/self_collision/min_distance", "Scalars:scalars")
    assert recording.rows["/plots/self_collision/min_distance"] <= ticks + 2
    # the report's measure (beyond each pair's contact threshold), its least value kept
    assert least.min() == result.self_collision.margins.min()
    report = json.loads((written / f"{STEM}.report.json").read_text())
    assert least.min() * 1e3 == pytest.approx(report["self_collision"]["min_distance_mm"])
    ratio = recording.column("/plots/joint_velocity/ratio", "Scalars:scalars")
    full = trajectory.joint_velocities / trajectory.joint_velocity_limits
    assert np.abs(ratio).max() == pytest.approx(np.abs(full).max())  # the peak is kept
    np.testing.assert_allclose(np.abs(ratio).max(axis=0), np.abs(full).max(axis=0))


def test_recording_plots_the_pose_errors_against_the_performer(
    written: Path, walk: tuple[RetargetResult, object]
) -> None:
    result, _ = walk
    pose = result.pose
    assert pose is not None and not isinstance(pose, str)
    recording = Recording(written / f"{STEM}.rrd")
    # one entity, one series per segment, at the plot rate: each interval at its largest angle
    times, peaks = display_peaks(pose.robot_times, pose.angles, PLOT_RATE)
    assert recording.rows["/plots/pose"] == len(times) < pose.sample_count
    values = recording.column("/plots/pose", "Scalars:scalars")
    np.testing.assert_allclose(values, peaks)
    np.testing.assert_array_equal(values.max(axis=0), pose.angles.max(axis=0))


def test_recording_grows_by_less_than_10_mb_per_minute_of_motion(
    written: Path, walk: tuple[RetargetResult, object], tmp_path: Path
) -> None:
    """The size per minute of the part that grows with the clip (the meshes are logged once)."""
    from retarget.mocap.motion import load_motion

    result, robot = walk
    short_frames = 40
    short = retarget_motion(load_motion(WALK, end=short_frames), robot, RunOptions(robot="jvrc1"))
    write_outputs(short, robot, tmp_path, STEM, ("rrd",))
    grown = (written / f"{STEM}.rrd").stat().st_size - (tmp_path / f"{STEM}.rrd").stat().st_size
    minutes = (FRAMES - short_frames) * result.trajectory.source_frame_period / 60.0
    assert 0 < grown / minutes <= 10e6


def test_report_names_every_output(written: Path) -> None:
    report = json.loads((written / f"{STEM}.report.json").read_text())
    assert report["outputs"] == {"csv": "ok", "mcap": "ok", "rrd": "ok"}
    timings = report["timings_s"]
    assert {"write", "write_csv", "write_mcap", "write_rrd"} <= set(timings)


class _UnwritableMcap(OutputSet):
    """An output set whose MCAP goes to a folder that does not exist (a real write failure)."""

    def path(self, final_name: str) -> Path:
        temporary = super().path(final_name)
        if final_name.endswith(".mcap"):
            self._temporary[final_name] = self.directory / "missing-folder" / final_name
            return self._temporary[final_name]
        return temporary


@pytest.mark.parametrize("concurrent", [True, False])
def test_a_failing_writer_leaves_the_others_written(
    walk: tuple[RetargetResult, object], tmp_path: Path, concurrent: bool
) -> None:
    result, robot = walk
    with pytest.raises(OutputsIncompleteError) as caught:
        write_outputs(
            result,
            robot,
            tmp_path,
            STEM,
            ("csv", "mcap", "rrd"),
            outputs=_UnwritableMcap(tmp_path),
            concurrent=concurrent,
        )
    message = str(caught.value)
    assert "\n" not in message
    assert f"{STEM}.mcap not written" in message and "No such file or directory" in message
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        f"{STEM}.csv",
        f"{STEM}.report.json",
        f"{STEM}.rrd",
    ]
    assert read_csv(tmp_path / f"{STEM}.csv")[1].shape[0] == len(result.trajectory.times[::4])
    assert Recording(tmp_path / f"{STEM}.rrd").rows["/robot_motion/base"] > 0
    report = json.loads((tmp_path / f"{STEM}.report.json").read_text())
    assert report["outputs"]["csv"] == "ok" and report["outputs"]["mcap"].startswith("failed:")


def test_cli_run_with_a_urdf_rerun_cannot_read_keeps_csv_and_mcap(tmp_path: Path) -> None:
    """A material colour without rgba: pinocchio loads the robot, rerun's URDF parser does not."""
    robot = tmp_path / "jvrc1"
    shutil.copytree(ROOT / "robots" / "jvrc1", robot)
    urdf = robot / "jvrc_description" / "urdf" / "jvrc1.urdf"
    tree = ElementTree.parse(urdf)
    visual = tree.getroot().find("link/visual")
    assert visual is not None
    ElementTree.SubElement(ElementTree.SubElement(visual, "material", name="grey"), "color")
    tree.write(urdf)
    out = tmp_path / "out"
    run = CliRunner().invoke(
        main,
        ["run", str(WALK), "--robot", str(urdf), "-o", str(out), "--end", "40", "--quiet"],
    )
    assert run.exit_code == 1, run.output
    lines = [line for line in run.output.splitlines() if line.startswith("error:")]
    assert len(lines) == 1 and f"{STEM}.rrd not written" in lines[0] and "rgba" in lines[0]
    assert sorted(p.name for p in out.iterdir()) == [
        f"{STEM}.csv",
        f"{STEM}.mcap",
        f"{STEM}.report.json",
    ]
    header, table = read_csv(out / f"{STEM}.csv")
    assert table.shape[0] > 0 and header[:8] == list(BASE_COLUMNS)
    with (out / f"{STEM}.mcap").open("rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count > table.shape[0]


ICUB = SHARED_ROBOTS / "icub/example-robot-data/robots/icub_description/robots"
H1_2 = SHARED_ROBOTS / "unitree_h1_2/h1_2_description"


@pytest.mark.parametrize(
    ("urdf", "repair"),
    [(ICUB / "icub.urdf", "empty <texture/>"), (H1_2 / "h1_2.urdf", "unnamed <material>")],
)
def test_off_spec_visuals_are_drawn_with_one_warning(
    urdf: Path, repair: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    if not urdf.is_file():
        pytest.skip(f"{urdf} not available")
    from retarget.trajectory import Trajectory

    moving = [
        j.get("name", "")
        for j in ElementTree.parse(urdf).getroot().iter("joint")
        if j.get("type") in ("revolute", "continuous", "prismatic")
    ]
    count = 20
    trajectory = Trajectory(
        times=np.arange(count) * 0.01,
        base_positions=np.tile([0.0, 0.0, 1.0], (count, 1)),
        base_quaternions=np.tile([0.0, 0.0, 0.0, 1.0], (count, 1)),
        joint_positions=np.linspace(0.0, 0.1, count)[:, None] * np.ones(len(moving)),
        joint_velocities=np.full((count, len(moving)), 1.0),
        joint_names=tuple(moving),
        joint_velocity_limits=np.full(len(moving), 2.0),
        control_period=0.01,
        source_frame_period=0.01,
        step_start_times=np.arange(count - 1) * 0.01,
        step_durations=np.full(count - 1, 0.01),
        step_durations_qp=np.full(count - 1, 0.01),
        step_frames=np.arange(1, count),
        fallback_steps=np.zeros(count - 1, dtype=bool),
        task_errors={},
        task_levels={},
        solve_times=np.zeros(count - 1),
        joint_lower_limits=np.full(len(moving), -3.0),
        joint_upper_limits=np.full(len(moving), 3.0),
        robot_name=urdf.stem,
        method="decoupled",
    )
    from retarget.writers.rerun import write_recording

    write_recording(trajectory, tmp_path / "robot.rrd", urdf_path=urdf)
    warnings = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(warnings) == 1 and repair in warnings[0] and str(urdf) in warnings[0]
    recording = Recording(tmp_path / "robot.rrd")
    assert any(
        any(m in c for m in ("Asset3D:blob", "Mesh3D:vertex_positions"))
        for e, c in recording.static.items()
        if e.startswith("/robot")
    )
    assert recording.rows["/robot_motion/base"] == count
