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

COLLADA files (``.dae``, JVRC-1's meshes) are text several times the size of their triangles
(coordinates, normals and texture coordinates written out as decimals; 1.55 MB for JVRC-1's 6,000
triangles): every one is read here (:func:`read_collada`: Z-up, metre files of ``<triangles>`` and
``<polylist>`` placed by node matrices, translations, rotations and scales; anything else is logged
as it is) and logged as its exact triangles, simplified only when heavier than
``HEAVY_MESH_BYTES`` as a binary STL would be (~50 bytes a triangle). Their textures cannot be
drawn from a recording either way (the image files are not in it).
"""

from __future__ import annotations

import io
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import rerun as rr

from retarget.writers.quaternions import multiply, rotate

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
_COLLADA: Final = "model/vnd.collada+xml"
#: Bytes of one triangle in a binary STL file (how heavy a COLLADA mesh is, compared).
_STL_TRIANGLE_BYTES: Final = 50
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


def _local_name(element: ET.Element) -> str:
    return element.tag.rpartition("}")[2]


def _children(element: ET.Element, name: str) -> list[ET.Element]:
    return [child for child in element if _local_name(child) == name]


def _floats(element: ET.Element | None) -> npt.NDArray[np.float64]:
    text = "" if element is None or element.text is None else element.text
    return np.array(text.split(), dtype=np.float64)


def _node_transform(node: ET.Element) -> npt.NDArray[np.float64] | None:
    """The 4x4 transform of a COLLADA ``<node>`` (its transform elements in order), None for a
    kind not handled here (``lookat``, ``skew``)."""
    transform = np.eye(4)
    for child in node:
        kind = _local_name(child)
        values = _floats(child) if kind in ("matrix", "translate", "rotate", "scale") else None
        step = np.eye(4)
        if kind == "matrix" and values is not None and values.size == 16:
            step = values.reshape(4, 4)
        elif kind == "translate" and values is not None and values.size == 3:
            step[:3, 3] = values
        elif kind == "scale" and values is not None and values.size == 3:
            step[:3, :3] = np.diag(values)
        elif kind == "rotate" and values is not None and values.size == 4:
            axis = values[:3] / max(float(np.linalg.norm(values[:3])), 1e-12)
            angle = np.radians(values[3])
            cross = np.array(
                [[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]]
            )
            step[:3, :3] = np.eye(3) + np.sin(angle) * cross + (1 - np.cos(angle)) * cross @ cross
        elif kind in ("lookat", "skew", "matrix", "translate", "scale", "rotate"):
            return None
        transform = transform @ step
    return transform


def _collada_meshes(root: ET.Element) -> dict[str, list[npt.NDArray[np.float64]]] | None:
    """Geometry id -> its (F, 3, 3) triangle corners in the geometry's frame, None when a
    primitive is not ``<triangles>`` or ``<polylist>`` of triangles."""
    meshes: dict[str, list[npt.NDArray[np.float64]]] = {}
    for geometry in root.iter():
        if _local_name(geometry) != "geometry":
            continue
        for mesh in _children(geometry, "mesh"):
            sources = {}
            for source in _children(mesh, "source"):
                values = _floats(next(iter(_children(source, "float_array")), None))
                accessor = next((e for e in source.iter() if _local_name(e) == "accessor"), None)
                stride = int(accessor.get("stride", "1")) if accessor is not None else 3
                if stride >= 3 and values.size % stride == 0:  # not texture coordinates
                    sources[source.get("id", "")] = values.reshape(-1, stride)[:, :3]
            for vertices in _children(mesh, "vertices"):
                for put in _children(vertices, "input"):
                    if put.get("semantic") == "POSITION":
                        sources[vertices.get("id", "")] = sources.get(
                            put.get("source", "").lstrip("#"), np.zeros((0, 3))
                        )
            for primitive in mesh:
                kind = _local_name(primitive)
                if kind in ("source", "vertices", "extra"):
                    continue
                if kind not in ("triangles", "polylist"):
                    return None
                if kind == "polylist" and np.any(
                    _floats(next(iter(_children(primitive, "vcount")), None)) != 3
                ):
                    return None
                inputs = _children(primitive, "input")
                stride = 1 + max((int(i.get("offset", "0")) for i in inputs), default=0)
                vertex = next((i for i in inputs if i.get("semantic") == "VERTEX"), None)
                if vertex is None:
                    return None
                positions = sources.get(vertex.get("source", "").lstrip("#"))
                indices = _floats(next(iter(_children(primitive, "p")), None)).astype(np.int64)
                corners = indices[int(vertex.get("offset", "0")) :: stride]
                if positions is None or corners.size % 3 or np.any(corners >= len(positions)):
                    return None
                meshes.setdefault(geometry.get("id", ""), []).append(
                    positions[corners].reshape(-1, 3, 3)
                )
    return meshes


def _placed(
    node: ET.Element,
    parent: npt.NDArray[np.float64],
    meshes: dict[str, list[npt.NDArray[np.float64]]],
    placed: list[npt.NDArray[np.float64]],
) -> bool:
    """Append the triangles of ``node`` and its children in the file's frame; False when a
    transform or an instance is of a kind not handled here."""
    local = _node_transform(node)
    if local is None:
        return False
    transform = parent @ local
    for child in node:
        kind = _local_name(child)
        if kind == "instance_geometry":
            for corners in meshes.get(child.get("url", "").lstrip("#"), []):
                placed.append(corners @ transform[:3, :3].T + transform[:3, 3])
        elif kind in ("instance_node", "instance_controller") or (
            kind == "node" and not _placed(child, transform, meshes, placed)
        ):
            return False
    return True


def read_collada(data: bytes) -> npt.NDArray[np.float64] | None:
    """The (F, 3, 3) triangle corners [m] of a COLLADA file's visual scene, None when the file is
    not one read here: not Z-up metres, or primitives, transforms or instances of other kinds."""
    try:
        root = ET.fromstring(data)
    except ET.ParseError:
        return None
    asset = next(iter(_children(root, "asset")), None)
    unit = next(iter(_children(asset, "unit")), None) if asset is not None else None
    up = next(iter(_children(asset, "up_axis")), None) if asset is not None else None
    if up is None or (up.text or "").strip() != "Z_UP":
        return None  # the COLLADA default is Y up
    if unit is not None and float(unit.get("meter", "1")) != 1.0:
        return None
    meshes = _collada_meshes(root)
    if not meshes:
        return None
    placed: list[npt.NDArray[np.float64]] = []
    scenes = [e for e in root.iter() if _local_name(e) == "visual_scene"]
    if len(scenes) != 1:
        return None
    for node in _children(scenes[0], "node"):
        if not _placed(node, np.eye(4), meshes, placed):
            return None
    return np.concatenate(placed) if placed else None


def unique_vertices(
    corners: npt.NDArray[np.float64],
) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.uint32]]:
    """A triangle soup as (V, 3) distinct vertices and (F, 3) triangles over them (exact)."""
    vertices, inverse = np.unique(corners.reshape(-1, 3), axis=0, return_inverse=True)
    return vertices.astype(np.float32), inverse.reshape(-1, 3).astype(np.uint32)


def _triangles(data: bytes, media_type: str) -> npt.NDArray[np.float64] | None:
    """The (F, 3, 3) triangle corners of a mesh file [its units], None if it cannot be read."""
    if media_type == _COLLADA:
        return read_collada(data)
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


def _static_chunk(entity: str, *archetypes: rr.AsComponents) -> rr.chunk.Chunk:
    """One static chunk of ``archetypes`` at ``entity``."""
    columns = []
    for archetype in archetypes:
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
    media_type = ""
    if _MEDIA_TYPE in batch.schema.names and batch.column(_MEDIA_TYPE)[0].values is not None:
        types = batch.column(_MEDIA_TYPE)[0].values.to_pylist()
        media_type = types[0] if types else ""
    if len(data) <= HEAVY_MESH_BYTES and media_type != _COLLADA:
        return chunk
    corners = _triangles(data, media_type)
    if corners is None or corners.shape[0] == 0:
        return chunk
    if media_type == _COLLADA and corners.shape[0] * _STL_TRIANGLE_BYTES <= HEAVY_MESH_BYTES:
        vertices, faces = unique_vertices(corners)  # text of light triangles: kept exact
    else:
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


def merge_static_chunks(chunks: list[rr.chunk.Chunk]) -> list[rr.chunk.Chunk]:
    """``chunks`` with the single-row static chunks of each entity merged into one chunk.

    rerun's URDF loader logs a visual as three static chunks (its mesh, its pose in the link,
    its frame); a chunk carries its Arrow schema and metadata, ~2 kB in the file whatever its
    size, so JVRC-1's 35 visuals cost ~0.2 MB in every recording as 105 chunks. One row per
    entity stays one row: a component logged twice keeps its last value, as rerun's static data
    would. Temporal and multi-row chunks are left as they are, in their order.
    """
    merged: list[rr.chunk.Chunk] = []
    pending: dict[str, list[pa.RecordBatch]] = {}
    order: list[str | rr.chunk.Chunk] = []
    for chunk in chunks:
        if not chunk.is_static or chunk.num_rows != 1:
            order.append(chunk)
            continue
        if chunk.entity_path not in pending:
            pending[chunk.entity_path] = []
            order.append(chunk.entity_path)
        pending[chunk.entity_path].append(chunk.to_record_batch())
    for item in order:
        if not isinstance(item, str):
            merged.append(item)
            continue
        batches = pending[item]
        if len(batches) == 1:
            merged.extend(rr.chunk.Chunk.from_record_batch(batches[0]))
            continue
        fields: dict[str, tuple[pa.Field, pa.Array]] = {}
        for batch in batches:
            for field, column in zip(batch.schema, batch.columns, strict=True):
                if field.name not in fields or ":" in field.name:  # the first row id, last values
                    fields[field.name] = (field, column)
        schema = pa.schema([field for field, _ in fields.values()], batches[0].schema.metadata)
        record = pa.RecordBatch.from_arrays(
            [column for _, column in fields.values()], schema=schema
        )
        merged.extend(rr.chunk.Chunk.from_record_batch(record))
    return merged


#: A rigid pose: ((4,) unit quaternion x, y, z, w; (3,) translation [m]), child in parent.
Pose = tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]
#: The components of a visual that :func:`fold_rigid_visuals` merges (an uncoloured ``Mesh3D``
#: placed on its link's frame by one instance pose, as ``compact_mesh_chunk`` leaves it).
_FOLDABLE: Final = frozenset(
    {
        "CoordinateFrame:frame",
        "InstancePoses3D:quaternions",
        "InstancePoses3D:translations",
        "Mesh3D:triangle_indices",
        "Mesh3D:vertex_normals",
        "Mesh3D:vertex_positions",
    }
)


def compose(outer: Pose, inner: Pose) -> Pose:
    """The pose ``inner`` (in the frame of ``outer``'s child) in ``outer``'s parent frame."""
    rotation, translation = outer
    return (
        multiply(rotation, inner[0]),
        translation + rotate(rotation, np.asarray(inner[1], dtype=np.float64)[None, :])[0],
    )


def _values(batch: pa.RecordBatch, name: str) -> npt.NDArray[np.generic]:
    """The flat values of component ``name`` of a one-row chunk's record batch."""
    values = batch.column(name)[0].values
    while isinstance(values, (pa.FixedSizeListArray, pa.ListArray)):
        values = values.flatten()
    return np.asarray(values.to_numpy(zero_copy_only=False))


def fold_rigid_visuals(
    chunks: list[rr.chunk.Chunk], anchors: dict[str, tuple[str, Pose]]
) -> list[rr.chunk.Chunk]:
    """``chunks`` with the meshes of the links that move with an ancestor merged into one mesh
    of that ancestor.

    A visual costs ~3 kB of every recording whatever its size (its chunk's schema and its entry
    in the file's footer); a link that no logged joint moves relative to its parent (a fixed
    joint, or a joint the trajectory leaves at zero: JVRC-1's 12 finger links) is drawn the same
    as part of the nearest ancestor that moves. The merged mesh holds every vertex in the
    ancestor's frame (exact up to float32 rounding); visuals of another kind (an ``Asset3D``
    file, a coloured mesh, several instances) are left as they are.

    Args:
        chunks: the static geometry chunks of the robot.
        anchors: link -> (the ancestor it moves with, its pose in that ancestor); a link that
            is not a key moves on its own.

    Returns:
        The chunks, each merged mesh where its group's first visual was.
    """
    groups: dict[str, list[tuple[rr.chunk.Chunk, str, _Triangles]]] = {}
    order: list[str | rr.chunk.Chunk] = []
    for chunk in chunks:
        visual = _placed_visual(chunk, anchors)
        if visual is None:
            order.append(chunk)
            continue
        link, anchor, triangles = visual
        if anchor not in groups:
            groups[anchor] = []
            order.append(anchor)
        groups[anchor].append((chunk, link, triangles))
    folded: list[rr.chunk.Chunk] = []
    for item in order:
        if not isinstance(item, str):
            folded.append(item)
            continue
        visuals = groups[item]
        if len(visuals) == 1 and visuals[0][1] == item:
            folded.append(visuals[0][0])  # nothing folded into it: as it was
            continue
        counts = np.cumsum([0] + [len(triangles.positions) for _, _, triangles in visuals])
        mesh = rr.Mesh3D(
            vertex_positions=np.concatenate([t.positions for _, _, t in visuals]),
            vertex_normals=np.concatenate([t.normals for _, _, t in visuals]),
            triangle_indices=np.concatenate(
                [t.faces + np.uint32(n) for (_, _, t), n in zip(visuals, counts, strict=False)]
            ),
        )
        folded.append(_static_chunk(visuals[0][0].entity_path, mesh, rr.CoordinateFrame(item)))
    return folded


@dataclass(frozen=True)
class _Triangles:
    """A mesh in some frame: (V, 3) vertices [m], (V, 3) unit normals, (F, 3) triangles."""

    positions: npt.NDArray[np.float32]
    normals: npt.NDArray[np.float32]
    faces: npt.NDArray[np.uint32]


def _placed_visual(
    chunk: rr.chunk.Chunk, anchors: dict[str, tuple[str, Pose]]
) -> tuple[str, str, _Triangles] | None:
    """(its link, the link it moves with, its mesh in that link's frame) of a foldable visual
    chunk (see :func:`fold_rigid_visuals`), None for any other chunk."""
    batch = chunk.to_record_batch()
    if not chunk.is_static or chunk.num_rows != 1:
        return None
    if {name for name in batch.schema.names if ":" in name} != _FOLDABLE:
        return None
    quaternions = _values(batch, "InstancePoses3D:quaternions").reshape(-1, 4)
    translations = _values(batch, "InstancePoses3D:translations").reshape(-1, 3)
    if quaternions.shape[0] != 1 or translations.shape[0] != 1:
        return None
    link = str(batch.column("CoordinateFrame:frame")[0].values[0].as_py())
    identity: Pose = (np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(3))
    anchor, link_pose = anchors.get(link, (link, identity))
    rotation, translation = compose(
        link_pose, (quaternions[0].astype(np.float64), translations[0].astype(np.float64))
    )
    positions = _values(batch, "Mesh3D:vertex_positions").reshape(-1, 3).astype(np.float64)
    normals = _values(batch, "Mesh3D:vertex_normals").reshape(-1, 3).astype(np.float64)
    return (
        link,
        anchor,
        _Triangles(
            (rotate(rotation, positions) + translation).astype(np.float32),
            rotate(rotation, normals).astype(np.float32),
            _values(batch, "Mesh3D:triangle_indices").reshape(-1, 3).astype(np.uint32),
        ),
    )
