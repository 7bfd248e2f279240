"""Where the files a URDF names are: ``package://`` URIs, ``file://`` URIs and relative paths.

Shared by the robot side (sole measurement from meshes) and the writers (the rerun recording).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path


def resolve_mesh_path(
    filename: str, urdf_path: Path, package_dirs: Sequence[Path] = ()
) -> Path | None:
    """The file a URDF ``<mesh filename=...>`` names, or ``None`` when it cannot be found.

    Args:
        filename: the attribute value (``package://NAME/...``, ``file://...``, or a path).
        urdf_path: the URDF file (relative paths and package search start from its folder).
        package_dirs: extra folders that contain package folders (tried first).
    """
    if filename.startswith("package://"):
        package, _, rest = filename[len("package://") :].partition("/")
        here = urdf_path.resolve().parent
        roots = [Path(d) for d in package_dirs] + [here, *here.parents]
        for root in roots:
            candidate = root / package / rest
            if candidate.is_file():
                return candidate
            if root.name == package and (root / rest).is_file():
                return root / rest
        return None
    if filename.startswith("file://"):
        path = Path(filename[len("file://") :])
    else:
        path = Path(filename)
        if not path.is_absolute():
            path = urdf_path.resolve().parent / path
    return path if path.is_file() else None
