"""Real clips retargeted once per session (short selections keep the suite fast)."""

from __future__ import annotations

from pathlib import Path

from retarget.mocap.motion import load_motion
from retarget.pipeline import RetargetResult, RunOptions, load_run_robot, retarget_motion

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "data"
WALK = DATA / "bandai_namco" / "dataset-2" / "dataset-2_walk_normal_001.bvh"
LAFAN = DATA / "lafan1" / "lafan1_clip_3945f__bvhtools_test2.bvh"
RUN = DATA / "bandai_namco" / "dataset-2" / "dataset-2_run_normal_001.bvh"
CMU_131 = DATA / "cmu" / "bvh11_3dsmax_friendly" / "131_01.bvh"
BYE_BYE = DATA / "bandai_namco" / "dataset-1" / "dataset-1_byebye_normal_001.bvh"
TURN_RIGHT = DATA / "bandai_namco" / "dataset-2" / "dataset-2_walk-turn-right_normal_001.bvh"

_cache: dict[tuple[str, str, float, int, int | None], RetargetResult] = {}


def retargeted(
    clip: Path, robot: str, velocity_scale: float = 1.0, end: int = 150, start: int | None = None
) -> RetargetResult:
    """Retarget frames ``start:end`` of ``clip`` onto ``robot`` (cached for the session)."""
    key = (str(clip), robot, velocity_scale, end, start)
    if key not in _cache:
        motion = load_motion(clip, start=start, end=end)
        options = RunOptions(robot=robot, velocity_scale=velocity_scale)
        _cache[key] = retarget_motion(motion, load_run_robot(options), options)
    return _cache[key]
