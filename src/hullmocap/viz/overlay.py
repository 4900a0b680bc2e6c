"""Overlay pictures and videos: each camera's image with what the pipeline made of it.

Per camera and frame (:func:`overlay_panel`): the image, the outline of the silhouette that
the background model found (``volumes/masks``), the outline of the visual hull projected back
into the camera (``volumes/hull``, :func:`hullmocap.hull.carve.hull_silhouette`), the tracked
features (dots with names), the fitted skeleton (the 15 joints projected, bones drawn) and,
for synthetic captures, the true skeleton (thin, red). The cameras of a frame are tiled into
one grid image (:func:`tile`); :func:`write_overlay_video` writes them as an H.264 MP4.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Iterable, Iterator, Sequence

import cv2
import numpy as np

from hullmocap.hull.carve import hull_silhouette

from .draw import (
    HULL_BGR,
    SILHOUETTE_BGR,
    TRUTH_BGR,
    draw_features,
    draw_label,
    draw_outline,
    draw_skeleton,
)
from .results_folder import Results
from .video import VideoWriter


def auto_scale(width: int) -> int:
    """The enlargement that makes a panel at least 480 pixels wide (1 for wide cameras), so
    that labels and lines stay readable on small camera images."""
    return max(1, math.ceil(480 / max(int(width), 1))) if width < 480 else 1


def overlay_panel(image: np.ndarray, camera, *, mask: np.ndarray | None = None, grid=None,
                  hull: np.ndarray | None = None, features_uv: np.ndarray | None = None,
                  joints: np.ndarray | None = None, truth: np.ndarray | None = None,
                  scale: int = 1, label: str | None = None) -> np.ndarray:
    """One camera's overlay image.

    Parameters
    ----------
    image : (H, W, 3) uint8 BGR, the camera's frame (not modified)
    camera : hullmocap.camera.model.Camera, of size (W, H)
    mask : (H, W) bool or None, the silhouette (outlined white)
    grid, hull : VoxelGrid and (X, Y, Z) bool, or None: the visual hull (outlined yellow)
    features_uv : (5, 2) float or None, tracked feature pixels in FEATURE_NAMES order, NaN
        where not tracked (magenta dots)
    joints : (15, 3) float or None, fitted standard joints, metres (skeleton by side)
    truth : (15, 3) float or None, true joints, metres (thin red skeleton)
    scale : int >= 1, enlargement of the image before drawing
    label : text in the top-left corner, or None

    Returns
    -------
    (scale * H, scale * W, 3) uint8 BGR
    """
    img = np.asarray(image)
    w, h = camera.size
    if img.dtype != np.uint8 or img.shape != (h, w, 3):
        raise ValueError(f"image: expected ({h}, {w}, 3) uint8 for camera {camera.name}, got "
                         f"{img.dtype} {img.shape}")
    if isinstance(scale, bool) or int(scale) != scale or scale < 1:
        raise ValueError(f"scale: expected an integer >= 1, got {scale!r}")
    s = int(scale)
    out = cv2.resize(img, (w * s, h * s), interpolation=cv2.INTER_LINEAR) if s > 1 else img.copy()
    if mask is not None:
        draw_outline(out, np.asarray(mask), SILHOUETTE_BGR, 1, s)
    if hull is not None:
        if grid is None:
            raise ValueError("hull: given without its grid")
        draw_outline(out, hull_silhouette(camera, grid, hull), HULL_BGR, 1, s)
    if truth is not None:
        draw_skeleton(out, camera.project(np.asarray(truth, float)), s, 1, TRUTH_BGR)
    if joints is not None:
        draw_skeleton(out, camera.project(np.asarray(joints, float)), s, 2)
    if features_uv is not None:
        draw_features(out, features_uv, scale=s)
    if label:
        draw_label(out, label, size=0.4 * max(1.0, s * 0.75))
    return out


def tile(panels: Sequence[np.ndarray], columns: int | None = None) -> np.ndarray:
    """Tile equally sized images ``(H, W, 3)`` uint8 into a grid, row by row, ``columns`` wide
    (default: ceil(sqrt(N))); empty cells are black."""
    if not panels:
        raise ValueError("panels: expected at least one image, got none")
    h, w = panels[0].shape[:2]
    for i, p in enumerate(panels):
        if p.shape != panels[0].shape or p.dtype != np.uint8:
            raise ValueError(f"panels[{i}]: expected {panels[0].shape} uint8 like panels[0], got "
                             f"{p.dtype} {p.shape}")
    n = len(panels)
    cols = columns or math.ceil(math.sqrt(n))
    if isinstance(cols, bool) or int(cols) != cols or cols < 1:
        raise ValueError(f"columns: expected an integer >= 1, got {columns!r}")
    rows = math.ceil(n / cols)
    out = np.zeros((rows * h, cols * w, 3), np.uint8)
    for i, p in enumerate(panels):
        r, c = divmod(i, cols)
        out[r * h:(r + 1) * h, c * w:(c + 1) * w] = p
    return out


def _camera_indices(capture, cameras: Iterable[str] | None) -> list[int]:
    rig = capture.rig
    if cameras is None:
        return list(range(len(rig)))
    names = list(cameras)
    unknown = [c for c in names if c not in rig.names]
    if unknown or not names:
        raise ValueError(f"cameras: {', '.join(unknown) or 'none given'}: not a camera of "
                         f"{capture.path} (its cameras: {', '.join(rig.names)})")
    return [rig.index(c) for c in names]


def _check_pair(results: Results, capture) -> None:
    feats = results.features
    if feats is not None and tuple(feats.cameras) != tuple(capture.rig.names):
        raise ValueError(f"{results.path}/features.npz: cameras {', '.join(feats.cameras)} differ "
                         f"from {capture.path}'s {', '.join(capture.rig.names)}: the results were "
                         f"made from another capture")
    first, stop = capture.frame_range
    if results.n_frames and not (first <= results.frames.min() and results.frames.max() < stop):
        raise ValueError(f"{results.path}: frames {int(results.frames.min())}.."
                         f"{int(results.frames.max())} lie outside {capture.path}'s frames "
                         f"[{first}, {stop})")


def truth_positions(capture) -> np.ndarray | None:
    """True joints (K, 15, 3) metres of a synthetic capture, indexed by capture frame, or None."""
    if capture.truth_path is None or not (capture.truth_path / "joints.npz").is_file():
        return None
    with np.load(capture.truth_path / "joints.npz", allow_pickle=False) as npz:
        pos = npz["positions"]
    if pos.ndim != 3 or pos.shape[1:] != (15, 3):
        raise ValueError(f"{capture.truth_path / 'joints.npz'}: positions: expected (F, 15, 3), "
                         f"got {pos.shape}")
    return pos.astype(float)


def overlay_frames(results: Results, capture, frames: Iterable[int] | None = None,
                   cameras: Iterable[str] | None = None, *, scale: int | None = None,
                   columns: int | None = None, show_truth: bool = True
                   ) -> Iterator[tuple[int, np.ndarray]]:
    """Generator of ``(k, image)``: capture frame k's overlay, the chosen cameras tiled.

    Parameters
    ----------
    results : Results of the run
    capture : hullmocap.capture.folder.Capture the run was made from (open)
    frames : capture frame indices, each fitted (default: every fitted frame, in order)
    cameras : camera names (default: all, in rig order)
    scale : enlargement per panel (default :func:`auto_scale` of the first camera's width)
    columns : grid columns (default ceil(sqrt(cameras)))
    show_truth : draw the true skeleton where the capture has one
    """
    _check_pair(results, capture)
    idx = _camera_indices(capture, cameras)
    rig = capture.rig
    s = auto_scale(rig[idx[0]].size[0]) if scale is None else scale
    ks = [int(k) for k in results.frames] if frames is None else [int(k) for k in frames]
    rows = [results.row(k) for k in ks]              # ValueError for a frame not fitted
    truth = truth_positions(capture) if show_truth else None
    contiguous = ks == list(range(ks[0], ks[0] + len(ks))) if ks else True
    if not ks:
        return
    source = (capture.frames(ks[0], ks[-1] + 1) if contiguous
              else ((k, capture.frame(k)) for k in ks))
    for (k, images), row in zip(source, rows):
        hull = results.hull(k) if results.has_volumes else None
        panels = []
        for c in idx:
            cam = rig[c]
            panels.append(overlay_panel(
                images[c], cam,
                mask=results.mask(cam.name, k, cam.size) if results.has_volumes else None,
                grid=results.grid, hull=hull,
                features_uv=None if results.features is None else results.features.uv[c, row],
                joints=results.joints.positions[row],
                truth=truth[k] if truth is not None and k < len(truth) else None,
                scale=s, label=f"{cam.name}  frame {k}"))
        yield k, tile(panels, columns)


def write_overlay_video(path: str | os.PathLike, results: Results, capture,
                        frames: Iterable[int] | None = None, cameras: Iterable[str] | None = None,
                        *, scale: int | None = None, columns: int | None = None,
                        show_truth: bool = True, crf: int = 23) -> Path:
    """Write :func:`overlay_frames` as an H.264 MP4 (yuv420p) at the run's fps; returns ``path``.

    The file appears only once complete (:class:`~hullmocap.viz.video.VideoWriter`)."""
    path = Path(path)
    with VideoWriter(path, results.fps, crf=crf) as writer:
        for _, image in overlay_frames(results, capture, frames, cameras, scale=scale,
                                       columns=columns, show_truth=show_truth):
            writer.write(image)
    return path
