"""3D views of a frame: the visual hull's voxels and the fitted skeleton (matplotlib 3D, Z up,
equal aspect on all three axes), drawn off screen.

The hull is drawn as its surface voxels (those with an empty 6-neighbour), a dot per voxel
centre shaded by height: the inside cannot be seen anyway, and a 64^3 hull has a few thousand
surface voxels against tens of thousands in all. Bones by side as in the overlays; the true
skeleton, where given, thin and red.
"""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from hullmocap.skeleton.joints import JOINT_NAMES
from hullmocap.validate import as_array

from .draw import BONE_INDEX, BONES

_SIDE = {"l": "tab:cyan", "r": "tab:orange"}


def surface_voxels(occupancy: np.ndarray) -> np.ndarray:
    """(X, Y, Z) bool: the occupied voxels with at least one empty (or outside) 6-neighbour."""
    occ = np.asarray(occupancy, bool)
    if occ.ndim != 3:
        raise ValueError(f"occupancy: expected an (X, Y, Z) bool array, got shape {occ.shape}")
    p = np.pad(occ, 1)
    inner = (p[:-2, 1:-1, 1:-1] & p[2:, 1:-1, 1:-1] & p[1:-1, :-2, 1:-1] & p[1:-1, 2:, 1:-1]
             & p[1:-1, 1:-1, :-2] & p[1:-1, 1:-1, 2:])
    return occ & ~inner


def _bone_colour(end: str) -> str:
    return _SIDE.get(end[:1], "0.25") if end[1:2] == "_" else "0.25"


def _draw_skeleton(ax, joints: np.ndarray, colour=None, lw: float = 2.5, dots: bool = True) -> None:
    for (a, b), (_, end) in zip(BONE_INDEX, BONES):
        seg = joints[[a, b]]
        if np.all(np.isfinite(seg)):
            ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], color=colour or _bone_colour(end), lw=lw)
    if dots:
        ok = np.all(np.isfinite(joints), axis=1)
        ax.scatter(*joints[ok].T, color=colour or "k", s=12, depthshade=False)


def plot_view3d(grid=None, occupancy: np.ndarray | None = None, joints=None, *, truth=None,
                title: str = "", views=((15.0, 70.0), (10.0, 0.0)), max_points: int = 20000
                ) -> Figure:
    """A figure of one frame seen from each of ``views``.

    Parameters
    ----------
    grid : hullmocap.hull.grid.VoxelGrid or None, with ``occupancy``
    occupancy : (X, Y, Z) bool or None, the hull
    joints : (15, 3) float metres or None, fitted standard joints (JOINT_NAMES order)
    truth : (15, 3) float metres or None, true joints
    title : figure title
    views : (elevation, azimuth) pairs in degrees, one panel each, matplotlib's convention (the
        eye lies at azimuth degrees from +X about Z): the default 70 looks at a person facing
        +Y from the front, a little from their right; 0 from their right side
    max_points : surface voxels drawn at most (an even subsample beyond)

    Returns
    -------
    Figure; the three axes have equal scale, Z up, metres
    """
    pts = np.empty((0, 3))
    if occupancy is not None:
        if grid is None:
            raise ValueError("occupancy: given without its grid")
        occ = grid.check(occupancy)
        surf = np.argwhere(surface_voxels(occ))
        if len(surf) > max_points:
            surf = surf[np.linspace(0, len(surf) - 1, max_points).astype(int)]
        pts = grid.index_to_point(surf) if len(surf) else pts
    J = len(JOINT_NAMES)
    jnt = None if joints is None else as_array(joints, "joints", (J, 3), finite=False)
    tru = None if truth is None else as_array(truth, "truth", (J, 3), finite=False)
    everything = [pts] + [a[np.all(np.isfinite(a), axis=1)] for a in (jnt, tru) if a is not None]
    allp = np.concatenate(everything) if any(len(a) for a in everything) else np.zeros((1, 3))
    centre = (allp.min(axis=0) + allp.max(axis=0)) / 2
    half = max(float((allp.max(axis=0) - allp.min(axis=0)).max()) / 2 * 1.1, 0.3)
    fig = Figure(figsize=(4.2 * len(views), 4.6), layout="constrained")
    for i, (elev, azim) in enumerate(views):
        ax = fig.add_subplot(1, len(views), i + 1, projection="3d")
        if len(pts):
            ax.scatter(pts[:, 0], pts[:, 1], pts[:, 2], c=pts[:, 2], cmap="Greys", vmin=-0.5,
                       vmax=pts[:, 2].max() + 0.2, s=3, alpha=0.25, linewidths=0, depthshade=False)
        if tru is not None:
            _draw_skeleton(ax, tru, colour="tab:red", lw=1.0, dots=False)
        if jnt is not None:
            _draw_skeleton(ax, jnt)
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_zlim(centre[2] - half, centre[2] + half)
        ax.set_box_aspect((1.0, 1.0, 1.0))                 # a cube of equal sides: equal scale
        ax.view_init(elev=elev, azim=azim)
        ax.set_xlabel("x (m)", fontsize=8)
        ax.set_ylabel("y (m)", fontsize=8)
        ax.set_zlabel("z (m)", fontsize=8)
        ax.tick_params(labelsize=7)
    if title:
        fig.suptitle(title)
    FigureCanvasAgg(fig)
    return fig
