"""Export an occupancy grid as a PLY file that Blender and MeshLab open.

Binary little-endian PLY 1.0, written atomically: ``points`` mode writes the occupied voxel
centres as vertices; ``cubes`` mode writes one closed cube per occupied voxel (8 vertices,
6 quad faces), skipping faces shared by two occupied voxels, so only the hull's surface
remains. Coordinates are world metres (Z up; Blender's PLY importer keeps them as they are).
Hand-written: the format is a 10-line header and one ``numpy.tofile``-style block.
"""

from __future__ import annotations

import os

import numpy as np

from hullmocap.fileio import atomic_write_bytes
from hullmocap.hull.grid import VoxelGrid

# corners of a unit cube and its faces (outward, counter-clockwise), by axis and side
_CORNERS = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
_FACES = {  # (axis, side): corner indices
    (0, 0): (0, 1, 3, 2), (0, 1): (4, 6, 7, 5),
    (1, 0): (0, 4, 5, 1), (1, 1): (2, 3, 7, 6),
    (2, 0): (0, 2, 6, 4), (2, 1): (1, 5, 7, 3),
}


def write_ply(path: str | os.PathLike, grid: VoxelGrid, occupancy: np.ndarray, mode: str = "cubes") -> None:
    """Write ``occupancy`` (X, Y, Z) bool of ``grid`` to ``path`` as PLY (``"points"`` or ``"cubes"``)."""
    occ = grid.check(occupancy)
    if mode == "points":
        body = grid.points(occ).astype("<f4").tobytes()
        header = _header(int(occ.sum()), 0)
    elif mode == "cubes":
        verts, faces = _cube_mesh(grid, occ)
        face_rec = np.empty(len(faces), dtype=[("n", "u1"), ("v", "<i4", (4,))])
        face_rec["n"], face_rec["v"] = 4, faces
        body = verts.astype("<f4").tobytes() + face_rec.tobytes()
        header = _header(len(verts), len(faces))
    else:
        raise ValueError(f"mode: expected 'points' or 'cubes', got {mode!r}")
    atomic_write_bytes(path, header + body)


def _header(n_vertices: int, n_faces: int) -> bytes:
    lines = ["ply", "format binary_little_endian 1.0", "comment hullmocap visual hull, metres, Z up",
             f"element vertex {n_vertices}", "property float x", "property float y", "property float z"]
    if n_faces:
        lines += [f"element face {n_faces}", "property list uchar int vertex_indices"]
    return ("\n".join(lines + ["end_header"]) + "\n").encode("ascii")


def _cube_mesh(grid: VoxelGrid, occ: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) and quads (Q, 4) of the exposed faces of the occupied voxels."""
    ijk = np.argwhere(occ)
    padded = np.pad(occ, 1)
    verts, faces = [], []
    base = 0
    for (axis, side), corners in _FACES.items():
        step = np.zeros(3, int)
        step[axis] = 1 if side else -1
        nb = ijk + 1 + step
        exposed = ijk[~padded[nb[:, 0], nb[:, 1], nb[:, 2]]]
        if len(exposed) == 0:
            continue
        quad = (exposed[:, None, :] + _CORNERS[list(corners)][None]) * grid.voxel_size + np.array(grid.origin)
        verts.append(quad.reshape(-1, 3))
        faces.append(base + np.arange(4 * len(exposed)).reshape(-1, 4))
        base += 4 * len(exposed)
    if not verts:
        return np.zeros((0, 3)), np.zeros((0, 4), int)
    return np.concatenate(verts), np.concatenate(faces)
