"""Obstacles read from mesh files (STL, OBJ, or any format coal's loader reads)."""

from __future__ import annotations

import os

import coal
import numpy as np
from numpy.typing import ArrayLike

from .._validate import positive
from ..errors import InvalidArgumentError
from .shapes import Mesh

#: Largest mesh file read [bytes] (checked before the file is opened).
MAX_FILE_BYTES = 64 * 2**20


def mesh_file(
    path: str | os.PathLike[str],
    scale: float = 1e-3,
    center: ArrayLike = (0.0, 0.0, 0.0),
    rpy: ArrayLike = (0.0, 0.0, 0.0),
    name: str | None = None,
) -> Mesh:
    """The convex hull of the mesh in the file ``path`` as an obstacle.

    Args:
        path: an STL or OBJ file (at most :data:`MAX_FILE_BYTES`).
        scale: metres per file unit (default 1e-3: the file is in millimetres).
        center, rpy: where the mesh's own frame is placed in R_r [m] and turned [rad].
        name: default the file's stem.

    Raises:
        InvalidArgumentError: a file that does not exist, is too large or cannot be read as a mesh.
    """
    file = os.fspath(path)
    try:
        size = os.path.getsize(file)
    except OSError as e:
        raise InvalidArgumentError("path", "a readable mesh file (STL, OBJ)", f"{file} ({e.strerror})") from None
    if size > MAX_FILE_BYTES:
        expected = f"a mesh file of at most {MAX_FILE_BYTES // 2**20} MiB"
        raise InvalidArgumentError("path", expected, f"{file} ({size} bytes)")
    factor = positive("scale", scale)
    try:
        model = coal.MeshLoader().load(file, np.full(3, factor))
    except (ValueError, RuntimeError) as e:
        reason = str(e).splitlines()[-2] if len(str(e).splitlines()) > 1 else str(e)
        raise InvalidArgumentError("path", "a readable mesh file (STL, OBJ)", f"{file} ({reason.strip()})") from None
    vertices = np.array(model.vertices(), dtype=float).reshape(-1, 3)
    stem = os.path.splitext(os.path.basename(file))[0] or "mesh"
    return Mesh(vertices, center, rpy, name or stem)
