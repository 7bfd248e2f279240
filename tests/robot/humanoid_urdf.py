"""A small humanoid URDF, written by a test, with one off-spec or unusual feature switched on.

The body (metres, root link ``base`` at the pelvis, facing +x, left on +y): legs of hip yaw, roll,
pitch, knee (bends one way: [0, 2.2] rad), ankle pitch and roll, thigh and shank 0.4 m, a box foot
0.2 x 0.1 m whose sole is 0.05 m below the ankle; a waist yaw joint to the chest; arms of shoulder
pitch and roll, elbow, wrist, upper arm and forearm 0.25 m, a 0.08 m box hand; a neck to the head.
Each keyword of :func:`humanoid_urdf` reproduces one failure class of issue 19.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

LIMIT = 'effort="10" velocity="5"'


def _joint(
    name: str,
    parent: str,
    child: str,
    xyz: str,
    axis: str = "0 1 0",
    lower: float = -1.5,
    upper: float = 1.5,
    kind: str = "revolute",
    rpy: str = "0 0 0",
    extra: str = "",
) -> str:
    limit = f'<limit lower="{lower}" upper="{upper}" {LIMIT}/>' if kind == "revolute" else ""
    axis_tag = f'<axis xyz="{axis}"/>' if kind != "fixed" else ""
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{xyz}" rpy="{rpy}"/>{axis_tag}{limit}{extra}</joint>\n'
    )


def _link(name: str, geometry: str = "", origin: str = "0 0 0", visual: str = "") -> str:
    body = ""
    if geometry:
        body += f'<collision><origin xyz="{origin}"/><geometry>{geometry}</geometry></collision>'
    body += visual
    return f'<link name="{name}">{body}</link>\n'


def humanoid_urdf(
    path: Path,
    *,
    unnamed_material: bool = False,
    empty_texture: bool = False,
    sensor_with_parent_joint: bool = False,
    world_floating_joint: bool = False,
    continuous_wrist: bool = False,
    continuous_lidar: bool = False,
    fixed_arms: bool = False,
    sensor_frames_under_feet: bool = False,
    facing_minus_x: bool = False,
    hand_link_at_elbow: bool = False,
    free_thumb: bool = False,
    bent_elbows: bool = False,
    feet_without_geometry: bool = False,
    meshes_missing: bool = False,
    shoulders_on_midplane: bool = False,
    sole_frames_only: bool = False,
    bare_feet: bool = False,
    straight_elbow_stop: bool = False,
    twisting_upper_arm: bool = False,
    sideways_foot_frames: bool = False,
    mimic_gripper: bool = False,
    placeholder_hand_inertia: bool = False,
    linkage_branches: bool = False,
    reversed_knees: bool = False,
    y_up_meshes: bool = False,
) -> Path:
    """Write the humanoid (module docstring) to ``path`` with the features asked for; ``path``.

    ``sensor_frames_under_feet``: under each ankle a force-sensor frame with z down, the sole
    frame (z up) 0.05 m below the ankle and a frame with z horizontal 0.01 m lower still.
    ``meshes_missing``: each link's collision shape becomes a ``<mesh>`` naming a file that is not
    there, and the link gets the ``<inertial>`` of that shape, uniform, 1 kg (as a CAD export's
    links have). ``shoulders_on_midplane``: both shoulder joints at ``y = 0`` inside the chest (the
    upper arms reach out sideways from there), and two thumb-like mirror chains on the hands.
    ``sole_frames_only``: the feet without geometry, each with a massless sole frame (z up) fixed
    0.05 m below its ankle and, 0.015 m below that, a force-sensor frame with z down (as iCub's).
    ``bare_feet``: the feet without geometry and nothing fixed below them.
    ``straight_elbow_stop``: the elbows' range starts at straight (``[0, 2]`` rad, as iCub's), so
    the neutral pose holds them at a stop.
    ``twisting_upper_arm``: an upper-arm twist joint (z, [-3, 3] rad) half-way down each upper arm
    and elbows that bend up to 1.5 rad past straight (``[-0.2, 3.1]`` rad; with ``bent_elbows``
    straight at pi/2, as H1-2's): with the arm straight the twist is free.
    ``sideways_foot_frames``: each foot link's frame turned a quarter turn about y (its z
    forward, its x down, as AgiBot X1's ankle links), the same foot: no frame on it has z up.
    ``mimic_gripper``: on each hand a gripper joint and a fingertip link (``*_gripper_fingertip``)
    fixed to the hand by a joint that carries a ``<mimic>`` of it (as TALOS's reduced model).
    ``placeholder_hand_inertia`` (with ``meshes_missing``): the hands' inertia a placeholder,
    1 kg m² about every axis on 0.4 kg (Gepetto's simple humanoid: an equivalent box 3.9 m long).
    ``linkage_branches``: side branches as ToddlerBot's: beside each shoulder roll a
    drive gear (a leaf joint 0.03 m off), and on each thigh a knee linkage (a crank joint at the
    hip pitch, a rod joint 0.2 m below it).
    ``reversed_knees``: the knees' axis points to the right (``0 -1 0``), their range
    ``[-2.2, 0]`` rad: the same knees, bending towards their lower stop (as iCub's and ergoCub's).
    ``y_up_meshes``: each collision box a COLLADA mesh file (``meshes/<link>.dae`` beside the
    URDF) that declares ``Y_UP``, its vertices in those axes: the same box once turned z-up (as
    iCub's meshes).
    """
    parts = []
    visual = ""
    if unnamed_material:
        visual += (
            '<visual><geometry><box size="0.2 0.3 0.1"/></geometry>'
            '<material><color rgba="1 0 0 1"/></material></visual>'
        )
    if empty_texture:
        visual += (
            '<visual><geometry><box size="0.2 0.3 0.1"/></geometry>'
            '<material name="skin"><color rgba="1 1 1 1"/><texture/></material></visual>'
        )
    parts.append(_link("base", '<box size="0.2 0.3 0.1"/>', visual=visual))
    if world_floating_joint:
        parts.append('<link name="world"/>\n')
        parts.append(_joint("floating_base_joint", "world", "base", "0 0 1", kind="floating"))
    # A root facing -x: every joint from the root turned half a turn about z.
    turn = "0 0 3.141592653589793" if facing_minus_x else "0 0 0"

    def from_root(x: float, y: float, z: float) -> str:
        return f"{-x} {-y} {z}" if facing_minus_x else f"{x} {y} {z}"

    for side, s in (("l", 1.0), ("r", -1.0)):
        hip = from_root(0.0, 0.1 * s, -0.05)
        parts += [
            _joint(f"{side}_hip_yaw", "base", f"{side}_hip_y", hip, "0 0 1", rpy=turn),
            _link(f"{side}_hip_y"),
            _joint(f"{side}_hip_roll", f"{side}_hip_y", f"{side}_hip_r", "0 0 0", "1 0 0"),
            _link(f"{side}_hip_r"),
            _joint(f"{side}_hip_pitch", f"{side}_hip_r", f"{side}_thigh", "0 0 0", lower=-2.0),
            _link(f"{side}_thigh", '<cylinder radius="0.04" length="0.4"/>', "0 0 -0.2"),
            _joint(
                f"{side}_knee",
                f"{side}_thigh",
                f"{side}_shank",
                "0 0 -0.4",
                "0 -1 0" if reversed_knees else "0 1 0",
                lower=-2.2 if reversed_knees else 0.0,
                upper=0.0 if reversed_knees else 2.2,
            ),
            _link(f"{side}_shank", '<cylinder radius="0.04" length="0.4"/>', "0 0 -0.2"),
            _joint(
                f"{side}_ankle_pitch",
                f"{side}_shank",
                f"{side}_ankle_p",
                "0 0 -0.4",
                lower=-1.0,
                upper=1.0,
            ),
            _link(f"{side}_ankle_p"),
            _joint(
                f"{side}_ankle_roll",
                f"{side}_ankle_p",
                f"{side}_foot",
                "0 0 0",
                "0 0 1" if sideways_foot_frames else "1 0 0",
                lower=-0.5,
                upper=0.5,
                rpy=f"0 {math.pi / 2} 0" if sideways_foot_frames else "0 0 0",
            ),
            _link(
                f"{side}_foot",
                ""
                if feet_without_geometry or sole_frames_only or bare_feet
                else '<box size="0.02 0.1 0.2"/>'
                if sideways_foot_frames
                else '<box size="0.2 0.1 0.02"/>',
                "0.04 0 0.03" if sideways_foot_frames else "0.03 0 -0.04",
            ),
        ]
        if linkage_branches:
            parts += [
                _joint(f"{side}_knee_act", f"{side}_thigh", f"{side}_crank", "0.03 0 0"),
                _link(f"{side}_crank", '<box size="0.02 0.02 0.02"/>'),
                _joint(f"{side}_knee_rod", f"{side}_crank", f"{side}_rod", "0 0 -0.2"),
                _link(f"{side}_rod", '<cylinder radius="0.005" length="0.2"/>', "0 0 0.1"),
            ]
        if feet_without_geometry:
            # no geometry (meshes missing), but toe and heel contact links on the sole
            for name, x in (("toe", 0.13), ("heel", -0.07)):
                parts += [
                    _joint(
                        f"{side}_{name}_joint",
                        f"{side}_foot",
                        f"{side}_{name}",
                        f"{x} 0 -0.05",
                        kind="fixed",
                    ),
                    _link(f"{side}_{name}"),
                ]
        if sole_frames_only:
            parts += [
                _joint(
                    f"{side}_sole_joint",
                    f"{side}_foot",
                    f"{side}_sole",
                    "0.03 0 -0.05",
                    kind="fixed",
                ),
                _link(f"{side}_sole"),
                _joint(
                    f"{side}_ft_joint",
                    f"{side}_foot",
                    f"{side}_ft",
                    "0.03 0 -0.065",
                    kind="fixed",
                    rpy="3.141592653589793 0 0",
                ),
                _link(f"{side}_ft"),
            ]
        if sensor_frames_under_feet:
            # a force-sensor frame with z down at the ankle, listed first, and the sole (z up)
            parts += [
                _joint(
                    f"{side}_ft_joint",
                    f"{side}_foot",
                    f"{side}_ft",
                    "0 0 0",
                    kind="fixed",
                    rpy="3.141592653589793 0 0",
                ),
                _link(f"{side}_ft"),
                _joint(
                    f"{side}_sole_joint",
                    f"{side}_foot",
                    f"{side}_sole",
                    "0.03 0 -0.05",
                    kind="fixed",
                ),
                _link(f"{side}_sole"),
                # a frame with z horizontal (iCub's *_foot_dh_frame), lower still
                _joint(
                    f"{side}_dh_joint",
                    f"{side}_foot",
                    f"{side}_dh",
                    "0.03 0 -0.06",
                    kind="fixed",
                    rpy="0 1.5707963267948966 0",
                ),
                _link(f"{side}_dh"),
            ]
    parts += [
        _joint("waist", "base", "chest", from_root(0, 0, 0.1), "0 0 1", rpy=turn),
        _link("chest", '<box size="0.2 0.3 0.3"/>', "0 0 0.15"),
        _joint("neck", "chest", "head", "0 0 0.35", "0 0 1"),
        _link("head", '<sphere radius="0.1"/>', "0 0 0.1"),
    ]
    if continuous_lidar:
        parts += [
            '<joint name="lidar_spin" type="continuous"><parent link="head"/>'
            '<child link="lidar"/><origin xyz="0 0 0.2"/><axis xyz="0 0 1"/></joint>\n',
            _link("lidar", '<cylinder radius="0.03" length="0.05"/>'),
        ]
    arm_kind = "fixed" if fixed_arms else "revolute"
    for side, s in (("l", 1.0), ("r", -1.0)):
        # bent elbows: the forearm points forward at q = 0; straight down at elbow = pi/2
        elbow_rpy = f"0 {-math.pi / 2} 0" if bent_elbows else "0 0 0"
        forearm = "forearm" if not hand_link_at_elbow else "hand"
        parts += [
            _joint(
                f"{side}_shoulder_pitch",
                "chest",
                f"{side}_shoulder_p",
                "0 0 0.25" if shoulders_on_midplane else f"0 {0.2 * s} 0.25",
                kind=arm_kind,
                lower=-3.0,
                upper=3.0,
            ),
            _link(f"{side}_shoulder_p"),
            _joint(
                f"{side}_shoulder_roll",
                f"{side}_shoulder_p",
                f"{side}_upper_arm",
                f"0 {0.2 * s} 0" if shoulders_on_midplane else "0 0 0",
                "1 0 0",
                kind=arm_kind,
                lower=-1.5 if s > 0 else -0.3,
                upper=0.3 if s > 0 else 1.5,
            ),
            _link(f"{side}_upper_arm", '<cylinder radius="0.03" length="0.25"/>', "0 0 -0.125"),
        ]
        if linkage_branches:  # drive gears beside the shoulder roll and the elbow
            parts += [
                _joint(f"{side}_shoulder_drive", f"{side}_upper_arm", f"{side}_gear_1", "0.03 0 0"),
                _link(f"{side}_gear_1", '<cylinder radius="0.01" length="0.01"/>'),
            ]
        above_elbow = f"{side}_upper_arm"
        if twisting_upper_arm:
            # an upper-arm twist joint half-way down, and an elbow that bends 1.5 rad past
            # straight (H1-2): a straight arm leaves the twist free
            parts += [
                _joint(
                    f"{side}_shoulder_yaw",
                    above_elbow,
                    f"{side}_upper_arm_2",
                    "0 0 -0.125",
                    "0 0 1",
                    lower=-3.0,
                    upper=3.0,
                ),
                _link(f"{side}_upper_arm_2"),
            ]
            above_elbow = f"{side}_upper_arm_2"
        parts += [
            _joint(
                f"{side}_elbow",
                above_elbow,
                f"{side}_{forearm}",
                "0 0 -0.125" if twisting_upper_arm else "0 0 -0.25",
                kind=arm_kind,
                lower=0.0 if straight_elbow_stop else -0.2,
                upper=3.1 if twisting_upper_arm else 2.0,
                rpy=elbow_rpy,
            ),
        ]
        if hand_link_at_elbow:
            # the hand link is the forearm: its origin at the elbow, its geometry to the hand
            parts.append(_link(f"{side}_hand", '<box size="0.05 0.05 0.33"/>', "0 0 -0.165"))
            continue
        parts += [
            _link(f"{side}_forearm", '<cylinder radius="0.03" length="0.25"/>', "0 0 -0.125"),
            _joint(
                f"{side}_wrist",
                f"{side}_forearm",
                f"{side}_hand",
                "0 0 -0.25",
                "0 0 1",
                kind="continuous" if continuous_wrist else arm_kind,
            ),
            _link(f"{side}_hand", '<box size="0.03 0.06 0.08"/>', "0 0 -0.04"),
        ]
        if shoulders_on_midplane:
            # two free finger chains of two joints each on every hand (thumb and index): mirror
            # pairs of their own, shorter than the arms
            for finger, y in (("thumb", 0.02 * s), ("index", 0.0)):
                parts += [
                    _joint(
                        f"{side}_{finger}_1",
                        f"{side}_hand",
                        f"{side}_{finger}_a",
                        f"0.02 {y} -0.08",
                    ),
                    _link(f"{side}_{finger}_a"),
                    _joint(
                        f"{side}_{finger}_2",
                        f"{side}_{finger}_a",
                        f"{side}_{finger}_b",
                        "0 0 -0.03",
                    ),
                    _link(f"{side}_{finger}_b"),
                ]
        if mimic_gripper:
            parts += [
                _joint(
                    f"{side}_gripper_joint", f"{side}_hand", f"{side}_gripper_motor", "0 0 -0.06"
                ),
                _link(f"{side}_gripper_motor"),
                _joint(
                    f"{side}_gripper_tip_joint",
                    f"{side}_hand",
                    f"{side}_gripper_fingertip",
                    "0 0 -0.1",
                    kind="fixed",
                    extra=f'<mimic joint="{side}_gripper_joint" multiplier="-1"/>',
                ),
                _link(f"{side}_gripper_fingertip", '<box size="0.02 0.02 0.04"/>', "0 0 -0.02"),
            ]
        if free_thumb:
            # fingers: a mimic group (locked by the loader) and a thumb joint that stays free
            parts += [
                _joint(f"{side}_index_1", f"{side}_hand", f"{side}_index_a", "0 0 -0.08"),
                _link(f"{side}_index_a"),
                _joint(
                    f"{side}_index_2",
                    f"{side}_index_a",
                    f"{side}_index_b",
                    "0 0 -0.03",
                    extra=f'<mimic joint="{side}_index_1" multiplier="1"/>',
                ),
                _link(f"{side}_index_b"),
                _joint(
                    f"{side}_thumb_yaw",
                    f"{side}_hand",
                    f"{side}_thumb_base",
                    f"0.02 {0.02 * s} -0.02",
                    "0 0 1",
                ),
                _link(f"{side}_thumb_base"),
                _joint(
                    f"{side}_thumb_pitch",
                    f"{side}_thumb_base",
                    f"{side}_thumb_tip",
                    "0 0 -0.03",
                    extra=f'<mimic joint="{side}_index_1" multiplier="1"/>',
                ),
                _link(f"{side}_thumb_tip"),
            ]
    if sensor_with_parent_joint:
        parts.append(
            '<sensor name="l_leg_ft" type="force_torque"><parent joint="l_knee"/>'
            '<origin xyz="0 0 0" rpy="0 0 0"/></sensor>\n'
        )
    text = '<robot name="tiny">\n' + "".join(parts) + "</robot>\n"
    if meshes_missing:
        text = _meshes_missing(text, placeholder_hand_inertia)
    if y_up_meshes:
        text = _y_up_meshes(text, path.parent / "meshes")
    path.write_text(text, encoding="utf-8")
    return path


def _inertia(shape: ET.Element) -> tuple[float, float, float]:
    """Principal moments (xx, yy, zz) [kg m²] of a uniform 1 kg box, cylinder or sphere."""
    if shape.tag == "box":
        a, b, c = (float(v) for v in shape.get("size", "0 0 0").split())
        return (b * b + c * c) / 12, (a * a + c * c) / 12, (a * a + b * b) / 12
    r = float(shape.get("radius", "0"))
    if shape.tag == "cylinder":
        h = float(shape.get("length", "0"))
        side = (3 * r * r + h * h) / 12
        return side, side, r * r / 2
    return (0.4 * r * r,) * 3


def _meshes_missing(text: str, placeholder_hand_inertia: bool = False) -> str:
    """``text`` with every collision shape a missing mesh and its inertia given instead (the
    hands' a placeholder: 1 kg m² on 0.4 kg)."""
    root = ET.fromstring(text)
    for link in root.iter("link"):
        collision = link.find("collision")
        if collision is None:
            continue
        geometry = collision.find("geometry")
        assert geometry is not None
        shape = geometry[0]
        xx, yy, zz = _inertia(shape)
        origin = collision.find("origin")
        xyz = origin.get("xyz", "0 0 0") if origin is not None else "0 0 0"
        inertial = ET.SubElement(link, "inertial")
        ET.SubElement(inertial, "origin", {"xyz": xyz})
        placeholder = placeholder_hand_inertia and link.get("name", "").endswith("_hand")
        if placeholder:
            xx = yy = zz = 1.0
        ET.SubElement(inertial, "mass", {"value": "0.4" if placeholder else "1"})
        values = {"ixx": xx, "iyy": yy, "izz": zz, "ixy": 0.0, "ixz": 0.0, "iyz": 0.0}
        ET.SubElement(inertial, "inertia", {k: repr(v) for k, v in values.items()})
        geometry.remove(shape)
        name = link.get("name", "")
        ET.SubElement(geometry, "mesh", {"filename": f"package://tiny/meshes/{name}.stl"})
    return ET.tostring(root, encoding="unicode")


#: A box's 12 triangles over its corners numbered ``4 * (x > 0) + 2 * (y > 0) + (z > 0)``.
_BOX_TRIANGLES = (
    (0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1),
    (2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3),
)  # fmt: skip


def _y_up_meshes(text: str, folder: Path) -> str:
    """``text`` with every collision box a Y_UP COLLADA file in ``folder`` holding the same box
    (z-up ``(x, y, z)`` written as the file's ``(x, z, -y)``)."""
    folder.mkdir(parents=True, exist_ok=True)
    root = ET.fromstring(text)
    for link in root.iter("link"):
        geometry = link.find("collision/geometry")
        if geometry is None or geometry[0].tag != "box":
            continue
        size = [float(v) for v in geometry[0].get("size", "0 0 0").split()]
        corners = [
            (sx * size[0] / 2, sy * size[1] / 2, sz * size[2] / 2)
            for sx in (-1, 1)
            for sy in (-1, 1)
            for sz in (-1, 1)
        ]
        floats = " ".join(f"{x!r} {z!r} {-y!r}" for x, y, z in corners)
        triangles = " ".join(str(i) for t in _BOX_TRIANGLES for i in t)
        name = link.get("name", "")
        (folder / f"{name}.dae").write_text(
            '<?xml version="1.0" encoding="utf-8"?>\n'
            '<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">'
            '<asset><unit name="meter" meter="1"/><up_axis>Y_UP</up_axis></asset>'
            '<library_geometries><geometry id="box"><mesh><source id="p">'
            f'<float_array id="pa" count="24">{floats}</float_array><technique_common>'
            '<accessor source="#pa" count="8" stride="3"><param name="X" type="float"/>'
            '<param name="Y" type="float"/><param name="Z" type="float"/></accessor>'
            '</technique_common></source><vertices id="v"><input semantic="POSITION" '
            'source="#p"/></vertices><triangles count="12"><input semantic="VERTEX" '
            f'source="#v" offset="0"/><p>{triangles}</p></triangles></mesh></geometry>'
            '</library_geometries><library_visual_scenes><visual_scene id="s"><node id="n">'
            '<instance_geometry url="#box"/></node></visual_scene></library_visual_scenes>'
            '<scene><instance_visual_scene url="#s"/></scene></COLLADA>\n',
            encoding="utf-8",
        )
        geometry.remove(geometry[0])
        ET.SubElement(geometry, "mesh", {"filename": f"meshes/{name}.dae"})
    return ET.tostring(root, encoding="unicode")
