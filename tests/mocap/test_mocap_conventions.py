"""Skeleton conventions from joint names, Mixamo-style prefixes, user mapping files."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from retarget.errors import MappingFileError, SkeletonConventionError
from retarget.mocap.conventions import SEMANTIC_JOINTS, common_prefix
from retarget.mocap.motion import load_motion

DATA = Path(__file__).resolve().parents[2] / "data"
LAFAN1 = DATA / "lafan1" / "lafan1_clip_3945f__bvhtools_test2.bvh"

EXPECTED = {
    "lafan1_clip_3945f__bvhtools_test2.bvh": "lafan1",
    "131_01.bvh": "cmu_3dsmax",
    "scaled_131_01.bvh": "cmu_3dsmax",
    "01_01.bvh": "cmu_motionbuilder",
    "Geno_bind.bvh": "geno",
    "Geno_stance.bvh": "geno",
    "dataset-1_walk_normal_001.bvh": "bandai_namco",
    "dataset-2_walk_normal_001.bvh": "bandai_namco",
    "dataset-2_run_normal_001.bvh": "bandai_namco",
    "dataset-2_wave-right-hand_normal_001.bvh": "bandai_namco",
}

# LAFAN1 names -> Mixamo names (Mixamo calls the toe joint LeftToeBase)
MIXAMO_NAMES = {"LeftToe": "LeftToeBase", "RightToe": "RightToeBase"}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_shipped_conventions(name: str) -> None:
    path = next(DATA.rglob(name))
    motion = load_motion(path, end=30)
    assert motion.convention == EXPECTED[name]
    assert set(motion.body_joints) == set(SEMANTIC_JOINTS)
    assert all(joint in motion.joint_names for joint in motion.body_joints.values())


def _renamed_lafan1(tmp_path: Path, prefix: str, frames: int = 120) -> Path:
    """A derived Mixamo-style file: LAFAN1 with every joint renamed, first ``frames`` frames."""
    text = LAFAN1.read_text().replace("\r\n", "\n")
    hierarchy, motion = text.split("MOTION\n")

    def rename(match: re.Match[str]) -> str:
        name = match.group(2)
        return f"{match.group(1)}{prefix}{MIXAMO_NAMES.get(name, name)}"

    hierarchy = re.sub(r"^(\s*(?:ROOT|JOINT)\s+)(\S+)", rename, hierarchy, flags=re.MULTILINE)
    lines = motion.split("\n")
    path = tmp_path / f"mixamo_{prefix.strip(':_')}.bvh"
    path.write_text(
        hierarchy
        + f"MOTION\nFrames: {frames}\n{lines[1]}\n"
        + "\n".join(lines[2 : 2 + frames])
        + "\n"
    )
    return path


@pytest.mark.parametrize(
    ("prefix", "convention"), [("mixamorig:", "mixamo"), ("Character1_", "mixamo"), ("", "mixamo")]
)
def test_mixamo_style_prefixes(tmp_path: Path, prefix: str, convention: str) -> None:
    path = _renamed_lafan1(tmp_path, prefix)
    motion = load_motion(path)
    original = load_motion(LAFAN1, end=120)
    assert motion.convention == convention
    assert motion.body_joints["pelvis"] == f"{prefix}Hips"
    assert motion.body_joints["left_toe"] == f"{prefix}LeftToeBase"
    np.testing.assert_allclose(motion.world_positions, original.world_positions)


def test_common_prefix() -> None:
    assert common_prefix(["mixamorig:Hips", "mixamorig:Spine"]) == "mixamorig:"
    assert common_prefix(["Character1_Hips", "Character1_LeftLeg"]) == "Character1_"
    assert common_prefix(["Hips", "Head"]) == ""


def _unknown_skeleton(tmp_path: Path) -> Path:
    text = LAFAN1.read_text().replace("\r\n", "\n")
    hierarchy, motion = text.split("MOTION\n")
    hierarchy = re.sub(r"^(\s*(?:ROOT|JOINT)\s+)(\S+)", r"\1bone_\2", hierarchy, flags=re.MULTILINE)
    hierarchy = hierarchy.replace("bone_Left", "bone_L_").replace("bone_Right", "bone_R_")
    lines = motion.split("\n")
    path = tmp_path / "unknown.bvh"
    path.write_text(
        hierarchy + "MOTION\nFrames: 60\n" + lines[1] + "\n" + "\n".join(lines[2:62]) + "\n"
    )
    return path


def test_unrecognised_skeleton_lists_joints_and_the_file_to_write(tmp_path: Path) -> None:
    path = _unknown_skeleton(tmp_path)
    with pytest.raises(SkeletonConventionError) as info:
        load_motion(path)
    message = str(info.value)
    assert "\n" not in message and str(path) in message
    assert "bone_Hips" in message and "bone_L_UpLeg" in message
    assert "--mapping" in message and "[joints]" in message and 'pelvis = "<joint>"' in message


def _mapping_text() -> str:
    names = {
        "pelvis": "bone_Hips",
        "left_hip": "bone_L_UpLeg",
        "right_hip": "bone_R_UpLeg",
        "left_foot": "bone_L_Foot",
        "right_foot": "bone_R_Foot",
        "left_toe": "bone_L_Toe",
        "right_toe": "bone_R_Toe",
        "torso": "bone_Spine2",
        "head": "bone_Head",
        "left_shoulder": "bone_L_Arm",
        "right_shoulder": "bone_R_Arm",
        "left_elbow": "bone_L_ForeArm",
        "right_elbow": "bone_R_ForeArm",
        "left_hand": "bone_L_Hand",
        "right_hand": "bone_R_Hand",
    }
    return "# test mapping\n[joints]\n" + "".join(f'{k} = "{v}"\n' for k, v in names.items())


def test_user_mapping_file(tmp_path: Path) -> None:
    path = _unknown_skeleton(tmp_path)
    mapping = tmp_path / "mapping.toml"
    mapping.write_text(_mapping_text())
    motion = load_motion(path, mapping_file=mapping)
    assert motion.convention == "user"
    assert motion.body_joints["left_hand"] == "bone_L_Hand"
    np.testing.assert_allclose(motion.world_positions, load_motion(LAFAN1, end=60).world_positions)


def test_user_mapping_overrides_a_known_convention(tmp_path: Path) -> None:
    mapping = tmp_path / "override.toml"
    mapping.write_text('[joints]\ntorso = "Spine1"\n')
    motion = load_motion(LAFAN1, end=30, mapping_file=mapping)
    assert motion.convention == "user"
    assert motion.body_joints["torso"] == "Spine1" and motion.body_joints["pelvis"] == "Hips"


@pytest.mark.parametrize(
    ("text", "line", "words"),
    [
        ('[joints]\npelvis = "Hips"\ntorso = "NoSuchJoint"\n', 3, "NoSuchJoint"),
        ('[joints]\npelvis = "Hips"\nbelly = "Spine"\n', 3, "unknown semantic name 'belly'"),
        ("[joints]\npelvis = 3\n", 2, "joint name string"),
        ('[joints\npelvis = "Hips"\n', 1, "not valid TOML"),
        ('pelvis = "Hips"\n', 1, "[joints]"),
    ],
)
def test_bad_mapping_file(tmp_path: Path, text: str, line: int, words: str) -> None:
    mapping = tmp_path / "bad.toml"
    mapping.write_text(text)
    with pytest.raises(MappingFileError) as info:
        load_motion(LAFAN1, end=30, mapping_file=mapping)
    assert info.value.line == line
    assert f"bad.toml:{line}:" in str(info.value) and words in str(info.value)


def test_incomplete_mapping_for_unknown_skeleton(tmp_path: Path) -> None:
    path = _unknown_skeleton(tmp_path)
    mapping = tmp_path / "partial.toml"
    mapping.write_text('[joints]\npelvis = "bone_Hips"\n')
    with pytest.raises(MappingFileError, match="missing: left_hip"):
        load_motion(path, mapping_file=mapping)
