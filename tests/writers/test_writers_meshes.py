"""Compact meshes of the recording, on the real meshes of the shipped robots."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import rerun as rr
from scipy.spatial import cKDTree
from writers_trajectories import URDFS

from retarget.writers.meshes import (
    CLUSTER_CELLS,
    HEAVY_MESH_BYTES,
    cluster_vertices,
    fold_rigid_visuals,
    read_binary_stl,
    read_collada,
    vertex_normals,
)
from retarget.writers.rerun import _urdf_geometry

G1_MESHES = URDFS["g1"].parents[1] / "meshes"
JVRC1_MESHES = URDFS["jvrc1"].parents[1] / "meshes"


def test_binary_stl_is_read_and_ascii_is_not(tmp_path: Path) -> None:
    data = (G1_MESHES / "torso_link_rev_1_0.STL").read_bytes()
    corners = read_binary_stl(data)
    assert corners is not None
    assert corners.shape == (int.from_bytes(data[80:84], "little"), 3, 3)
    assert read_binary_stl(b"solid cube\nendsolid cube\n" * 10) is None
    assert read_binary_stl(data[:-7]) is None  # truncated


def test_clustering_keeps_the_shape_within_a_cell() -> None:
    corners = read_binary_stl((G1_MESHES / "torso_link_rev_1_0.STL").read_bytes())
    assert corners is not None
    corners = corners.astype(np.float64)
    vertices, faces = cluster_vertices(corners)
    assert 0 < faces.shape[0] < corners.shape[0] / 3
    assert faces.max() < vertices.shape[0]
    assert np.all(faces[:, 0] != faces[:, 1]) and np.all(faces[:, 1] != faces[:, 2])
    assert len({tuple(sorted(f)) for f in faces.tolist()}) == faces.shape[0]
    points = corners.reshape(-1, 3)
    cell = np.linalg.norm(np.ptp(points, axis=0)) / CLUSTER_CELLS
    distance, _ = cKDTree(vertices).query(points)
    assert distance.max() <= np.sqrt(3) * cell
    normals = vertex_normals(vertices, faces)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-5)


def _mesh_kinds(urdf: Path) -> tuple[int, int, int]:
    """(simplified meshes, meshes as their files, bytes of the geometry chunks)."""
    _, _, chunks = _urdf_geometry(urdf, (), urdf.stat().st_mtime_ns)
    simplified = files = size = 0
    for chunk in chunks:
        batch = chunk.to_record_batch()
        simplified += "Mesh3D:vertex_positions" in batch.schema.names
        files += "Asset3D:blob" in batch.schema.names
        size += batch.nbytes
    return simplified, files, size


def test_heavy_meshes_of_g1_are_simplified_and_light_ones_kept() -> None:
    heavy = [p for p in G1_MESHES.glob("*.STL") if p.stat().st_size > HEAVY_MESH_BYTES]
    assert heavy
    simplified, files, size = _mesh_kinds(URDFS["g1"])
    assert simplified >= len(heavy) and files > 0
    total = sum(p.stat().st_size for p in G1_MESHES.glob("*.STL"))
    assert size < total / 4  # 14 MB of STL files
    simplified, files, size = _mesh_kinds(URDFS["jvrc1"])  # COLLADA: as triangles
    assert simplified == 35 and files == 0
    assert size < sum(p.stat().st_size for p in JVRC1_MESHES.glob("*.dae")) / 5


def test_collada_triangles_are_read_where_their_nodes_place_them() -> None:
    text = (JVRC1_MESHES / "L_KNEE_S.dae").read_text()
    corners = read_collada(text.encode())
    assert corners is not None
    counts = [int(count) for count in re.findall(r'<triangles [^>]*count="(\d+)"', text)]
    assert corners.shape == (sum(counts), 3, 3)
    # its second part is turned a quarter about z and moved 0.357 m down (its node's matrix)
    assert corners[..., 2].min() < -0.3 and corners[..., 2].max() < 0.1
    assert read_collada(text.replace("Z_UP", "Y_UP").encode()) is None
    assert read_collada(text.replace('meter="1"', 'meter="0.001"').encode()) is None
    assert (
        read_collada(text.replace("<matrix", "<skew").replace("</matrix", "</skew").encode())
        is None
    )
    assert read_collada(b"<COLLADA><not closed") is None


def test_simplified_meshes_load_back_from_a_recording(tmp_path: Path) -> None:
    _, _, chunks = _urdf_geometry(URDFS["h1"], (), URDFS["h1"].stat().st_mtime_ns)
    recording = rr.RecordingStream("test", recording_id="meshes")
    recording.save(tmp_path / "meshes.rrd")
    recording.send_chunks(chunks)
    recording.flush()
    recording.disconnect()
    meshes = 0
    for chunk in rr.chunk.RrdReader(tmp_path / "meshes.rrd").stream():
        batch = chunk.to_record_batch()
        if "Mesh3D:vertex_positions" in batch.schema.names:
            assert chunk.is_static
            assert "Mesh3D:triangle_indices" in batch.schema.names
            assert "Mesh3D:vertex_normals" in batch.schema.names
            meshes += 1
    assert meshes > 0


def _visual(entity: str, link: str, vertices: np.ndarray, pose: tuple) -> rr.chunk.Chunk:
    """A static visual chunk as rerun's URDF loader and ``compact_mesh_chunk`` leave it."""
    archetypes = (
        rr.Mesh3D(
            vertex_positions=vertices,
            vertex_normals=np.tile([0.0, 0.0, 1.0], (len(vertices), 1)),
            triangle_indices=[[0, 1, 2]],
        ),
        rr.InstancePoses3D(quaternions=[pose[0]], translations=[pose[1]]),
        rr.CoordinateFrame(link),
    )
    columns = [
        rr.ComponentColumn(b.component_descriptor(), b, lengths=[len(b.as_arrow_array())])
        for archetype in archetypes
        for b in archetype.as_component_batches()
    ]
    return rr.chunk.Chunk.from_columns(entity, [], columns)


def test_a_rigidly_attached_link_is_folded_into_the_link_it_moves_with() -> None:
    """The child's triangle lands where the frames put it (child at x + 1 m in the parent,
    turned a quarter about z; its visual 0.1 m up in it), in one mesh with the parent's."""
    triangle = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], dtype=np.float32)
    identity = (np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(3))
    quarter = np.array([0.0, 0.0, np.sqrt(0.5), np.sqrt(0.5)])
    chunks = [
        _visual("/robot/parent", "parent", triangle, identity),
        _visual("/robot/child", "child", triangle, (np.array([0, 0, 0, 1.0]), [0, 0, 0.1])),
        _visual("/robot/free", "free", triangle, identity),
    ]
    folded = fold_rigid_visuals(chunks, {"child": ("parent", (quarter, np.array([1.0, 0, 0])))})
    assert [c.entity_path for c in folded] == ["/robot/parent", "/robot/free"]
    assert folded[1] is chunks[2]  # a link moving on its own: its chunk as it was
    batch = folded[0].to_record_batch()
    assert batch.column("CoordinateFrame:frame").to_pylist() == [["parent"]]
    assert "InstancePoses3D:translations" not in batch.schema.names
    vertices = np.array(batch.column("Mesh3D:vertex_positions").to_pylist()[0])
    child = [[1.0, 0.0, 0.1], [1.0, 1.0, 0.1], [0.0, 0.0, 0.1]]  # x -> y, y -> -x, then + (1, 0)
    np.testing.assert_allclose(vertices, np.vstack([triangle, child]), atol=1e-6)
    faces = batch.column("Mesh3D:triangle_indices").to_pylist()[0]
    assert faces == [[0, 1, 2], [3, 4, 5]]
