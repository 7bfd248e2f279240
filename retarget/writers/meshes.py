"""Compact robot meshes for the recording: heavy visual meshes simplified, light ones as they are.

rerun's URDF loader logs every visual mesh as the bytes of its file (``Asset3D``), so every
recording carries the robot's mesh files: 8-9 MB for Unitree G1 and H1 (binary STL of ~290,000
triangles), more than a minute of their motion. Here a mesh file larger than ``HEAVY_MESH_BYTES``
is replaced by a ``Mesh3D`` of its triangles simplified by vertex clustering (the vertices of
each cell of a grid ``CLUSTER_CELLS`` cells across the mesh's bounding-box diagonal merged into
their mean, the triangles that collapse dropped), with smooth vertex normals and the loader's
colour (``albedo_factor``); lighter files stay as they are. A simplified mesh keeps the link's
shape to within a cell (1/32 of the part's size: 3-10 mm on a humanoid); its textures, if any,
are dropped. Binary STL is read here with numpy; other formats through ``trimesh``.
"""

from __future__ import annotations

import io
from typing import Final

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import rerun as rr

#: Mesh files above this size [bytes] are simplified (below: logged as they are).
HEAVY_MESH_BYTES: Final = 100_000
#: Grid cells across a mesh's bounding-box diagonal when it is simplified.
CLUSTER_CELLS: Final = 32

_BLOB: Final = "Asset3D:blob"
_MEDIA_TYPE: Final = "Asset3D:media_type"
_ALBEDO: Final = "Asset3D:albedo_factor"
_STL_TRIANGLE: Final = np.dtype(
    [("normal", "<f4", 3), ("vertices", "<f4", (3, 3)), ("attribute", "<u2")]
)
#: trimesh's file type of a media type (``rr.Asset3D``'s), for the formats other than STL.
_FILE_TYPES: Final = {"model/gltf-binary": "glb", "model/gltf+json": "gltf", "model/obj": "obj"}


def read_binary_stl(data: bytes) -> npt.NDArray[np.float32] | None:
    """The (F, 3, 3) triangle corners of a binary STL file, None when ``data`` is not one."""
    if len(data) < 84:
        return None
    count = int(np.frombuffer(data, dtype="<u4", count=1, offset=80)[0])
    if len(data) != 84 + count * _STL_TRIANGLE.itemsize:
        return None  # ASCII STL (or a truncated file)
    triangles = np.frombuffer(data, dtype=_STL_TRIANGLE, count=count, offset=84)
    return np.ascontiguousarray(triangles["vertices"])


def _triangles(data: bytes, media_type: str) -> npt.NDArray[np.float64] | None:
    """The (F, 3, 3) triangle corners of a mesh file [its units], None if it cannot be read."""
    corners = read_binary_stl(data) if media_type == "model/stl" else None
    if corners is not None:
        return corners.astype(np.float64)
    file_type = "stl" if media_type == "model/stl" else _FILE_TYPES.get(media_type)
    if file_type is None:
        return None
    import trimesh  # here: only for meshes that are not binary STL (~0.3 s to import)

    try:
        loaded = trimesh.load(io.BytesIO(data), file_type=file_type, force="mesh")
    except Exception:  # any parser failure: the file is logged as it is
        return None
    faces = np.asarray(getattr(loaded, "faces", ()), dtype=np.int64)
    vertices = np.asarray(getattr(loaded, "vertices", ()), dtype=np.float64)
    if faces.size == 0 or vertices.size == 0:
        return None
    return vertices[faces]


def cluster_vertices(
    corners: npt.NDArray[np.float64], cells: int = CLUSTER_CELLS
) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.uint32]]:
    """Simplify a triangle soup by vertex clustering.

    Args:
        corners: (F, 3, 3) triangle corners.
        cells: grid cells across the bounding-box diagonal.

    Returns:
        (V, 3) vertices (each the mean of the corners in its cell) and (F', 3) triangles of
        three distinct vertices, each once, oriented as the first triangle that made it.
    """
    points = corners.reshape(-1, 3)
    low, high = points.min(axis=0), points.max(axis=0)
    cell = max(float(np.linalg.norm(high - low)) / cells, 1e-12)
    grid = np.floor((points - low) / cell).astype(np.int64)
    span = grid.max(axis=0) + 1
    keys = grid[:, 0] + span[0] * (grid[:, 1] + span[1] * grid[:, 2])
    _, inverse = np.unique(keys, return_inverse=True)
    inverse = inverse.reshape(-1)
    count = int(inverse.max()) + 1
    members = np.bincount(inverse, minlength=count).astype(np.float64)
    vertices = (
        np.stack(
            [np.bincount(inverse, weights=points[:, k], minlength=count) for k in range(3)], axis=1
        )
        / members[:, None]
    )
    faces = inverse.reshape(-1, 3)
    distinct = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2])
    distinct &= faces[:, 0] != faces[:, 2]
    faces = faces[distinct]
    ordered = np.sort(faces, axis=1)
    _, once = np.unique(
        ordered[:, 0] + count * (ordered[:, 1] + count * ordered[:, 2]), return_index=True
    )
    faces = faces[np.sort(once)]
    used, compact = np.unique(faces, return_inverse=True)
    return vertices[used].astype(np.float32), compact.reshape(-1, 3).astype(np.uint32)


def vertex_normals(
    vertices: npt.NDArray[np.float32], faces: npt.NDArray[np.uint32]
) -> npt.NDArray[np.float32]:
    """(V, 3) unit normals: the area-weighted mean of the normals of each vertex's triangles."""
    corners = vertices[faces].astype(np.float64)
    face_normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    corner_of = faces.reshape(-1)
    normals = np.stack(
        [
            np.bincount(
                corner_of, weights=np.repeat(face_normals[:, k], 3), minlength=len(vertices)
            )
            for k in range(3)
        ],
        axis=1,
    )
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return (normals / np.where(length > 0, length, 1.0)).astype(np.float32)


def _static_chunk(entity: str, archetype: rr.AsComponents) -> rr.chunk.Chunk:
    columns = []
    for batch in archetype.as_component_batches():
        count = len(batch.as_arrow_array())
        columns.append(rr.ComponentColumn(batch.component_descriptor(), batch, lengths=[count]))
    return rr.chunk.Chunk.from_columns(entity, [], columns)


def compact_mesh_chunk(chunk: rr.chunk.Chunk) -> rr.chunk.Chunk:
    """``chunk`` with its heavy mesh file replaced by a simplified ``Mesh3D`` (module docstring);
    any other chunk, a light mesh or one that cannot be read is returned as it is."""
    batch = chunk.to_record_batch()
    if _BLOB not in batch.schema.names or chunk.num_rows != 1:
        return chunk
    blobs = batch.column(_BLOB)[0].values
    if len(blobs) != 1:
        return chunk
    data = pa.array(blobs[0].values).to_numpy(zero_copy_only=False).tobytes()
    if len(data) <= HEAVY_MESH_BYTES:
        return chunk
    media_type = ""
    if _MEDIA_TYPE in batch.schema.names and batch.column(_MEDIA_TYPE)[0].values is not None:
        types = batch.column(_MEDIA_TYPE)[0].values.to_pylist()
        media_type = types[0] if types else ""
    corners = _triangles(data, media_type)
    if corners is None or corners.shape[0] == 0:
        return chunk
    vertices, faces = cluster_vertices(corners)
    if faces.shape[0] == 0:
        return chunk
    albedo = None
    if _ALBEDO in batch.schema.names and batch.column(_ALBEDO)[0].values is not None:
        values = batch.column(_ALBEDO)[0].values.to_pylist()
        albedo = values[0] if values else None
    mesh = rr.Mesh3D(
        vertex_positions=vertices,
        triangle_indices=faces,
        vertex_normals=vertex_normals(vertices, faces),
        albedo_factor=albedo,
    )
    return _static_chunk(chunk.entity_path, mesh)
