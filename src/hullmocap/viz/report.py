"""``OUT/report.html``: one self-contained page about a run (docs/report.md).

:func:`write_report` is the one entry point (``hullmocap report`` and ``hullmocap run`` call
it). It writes the pictures as files in the results folder and the page with every picture
embedded as a base64 ``data:`` URI, so the page needs nothing beside it and loads nothing from
anywhere (its only script, inline, says whether the browser can play the embedded video)::

    OUT/report.html                      the page
    OUT/overlay.mp4                      all cameras tiled, every fitted frame (with a capture)
    OUT/overlays/<cam>.mp4               one per camera (per_camera=True)
    OUT/pictures/limb_angles.png         rho and phi over time per limb (figures 10, 11)
    OUT/pictures/joint_errors.png        per-joint error over time (synthetic captures)
    OUT/pictures/stage_times.png         time per stage (from run.json)
    OUT/pictures/view3d_NNNNNN.png       hull and skeleton of capture frame NNNNNN
    OUT/pictures/overlay_NNNNNN.jpg      the frame strip (with a capture)

Every file is written atomically; pictures of an earlier report that this one did not make
again (other frames) are removed.
"""

from __future__ import annotations

import base64
import html
import importlib.util
import logging
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Sequence

import cv2
import numpy as np

from hullmocap.capture.folder import Capture
from hullmocap.fileio import atomic_write_bytes, atomic_write_text

from . import page
from .metrics import joint_errors, summarize_errors, true_flexion
from .overlay import overlay_frames, truth_positions, write_overlay_video
from .plots import figure_png, plot_joint_errors, plot_limb_angles, plot_stage_times
from .results_folder import Results
from .view3d import plot_view3d

log = logging.getLogger(__name__)

#: an overlay video up to this size (bytes) is embedded in the page; a larger one is linked
EMBED_VIDEO_MAX = 12 * 2**20
_STALE = ("view3d_", "overlay_")


@dataclass
class Report:
    """What :func:`write_report` wrote: ``path`` of report.html, ``pictures`` and ``videos``
    (paths), ``metrics`` (the truth comparison as a dict, None without truth), ``notes``
    (what was left out and why, as shown on the page)."""

    path: Path
    pictures: list[Path] = field(default_factory=list)
    videos: list[Path] = field(default_factory=list)
    metrics: dict | None = None
    notes: list[str] = field(default_factory=list)


def _even_frames(frames: np.ndarray, n: int) -> list[int]:
    if n <= 0 or len(frames) == 0:
        return []
    idx = np.unique(np.linspace(0, len(frames) - 1, min(n, len(frames))).round().astype(int))
    return [int(frames[i]) for i in idx]


def _count(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"{name}: expected an integer >= 0, got {value!r}")
    return int(value)


def write_report(out: str | os.PathLike, capture: str | os.PathLike | Capture | None = None, *,
                 video: bool = True, cameras: Sequence[str] | None = None,
                 per_camera: bool = False, strip: int = 6, views: int = 3,
                 view_frames: Iterable[int] | None = None) -> Report:
    """Write ``out/report.html`` and its pictures for the results folder ``out``.

    Parameters
    ----------
    out : the results folder of ``hullmocap run`` (joints.npz required)
    capture : the capture folder (path or open :class:`~hullmocap.capture.folder.Capture`) the run was
        made from, or None. Overlays need its images and cameras, the truth comparison its
        ``truth/``; without it the page has the plots, 3D views and timings only.
    video : write ``overlay.mp4`` (H.264) of every fitted frame
    cameras : camera names for the overlays (default: all)
    per_camera : also one video per camera in ``overlays/``
    strip : overlay frames in the frame strip, evenly spread over the fitted frames
    views : 3D views, evenly spread (ignored when ``view_frames`` is given)
    view_frames : capture frames of the 3D views

    Returns
    -------
    Report

    Raises
    ------
    FileNotFoundError, ValueError
        Naming the file: no results folder or joints.npz, malformed files, a capture whose
        cameras or frames do not match the results, an unknown camera or frame.
    """
    strip, views = _count(strip, "strip"), _count(views, "views")
    results = Results.open(out)
    if cameras is not None:
        cameras = [str(c) for c in cameras]
    if capture is None or isinstance(capture, Capture):
        return _write(results, capture, video, cameras, per_camera, strip, views, view_frames)
    with Capture.open(capture) as cap:
        return _write(results, cap, video, cameras, per_camera, strip, views, view_frames)


def _write(results: Results, capture: Capture | None, video: bool, cameras, per_camera: bool,
           strip: int, views: int, view_frames) -> Report:
    out = results.path
    pictures_dir = out / "pictures"
    report = Report(out / "report.html")
    sections: list[str] = []
    truth = truth_positions(capture) if capture is not None else None
    if capture is None:
        report.notes.append("no capture folder given (--capture): no overlays, no comparison "
                            "with the truth")
    elif truth is None:
        report.notes.append(f"{capture.path} has no truth/joints.npz: no error figures")
    if not results.has_volumes:
        report.notes.append("the run saved no volumes/ (--no-volumes): no silhouette and hull "
                            "outlines, no hull in the 3D views")
    if view_frames is not None:
        view_frames = [int(k) for k in view_frames]
        for k in view_frames:
            results.row(k)                                  # ValueError for a frame not fitted
    else:
        view_frames = _even_frames(results.frames, views)
    if truth is not None and results.n_frames and results.frames.max() >= len(truth):
        raise ValueError(f"{capture.path}/truth/joints.npz: {len(truth)} frames, but the results "
                         f"have frame {int(results.frames.max())}: another capture's results?")

    def picture(name: str, data: bytes) -> Path:
        path = pictures_dir / name
        atomic_write_bytes(path, data)
        report.pictures.append(path)
        return path

    # 1. the run and, with truth, the errors (the numbers of ``hullmocap eval``)
    sections.append(page.summary_section(results, capture))
    errors = true_phi = None
    if truth is not None:
        from hullmocap.evaluation.evaluate import evaluate_results

        errors = joint_errors(results.joints.positions, results.frames, truth)
        true_phi = true_flexion(capture.truth_path, results.frames)
        try:
            report.metrics = evaluate_results(results.path, capture.path)
        except (FileNotFoundError, ValueError, KeyError) as exc:
            report.notes.append(f"hullmocap eval failed ({exc}); MPJPE from joints.npz only")
        sections.append(page.metrics_section(summarize_errors(errors), report.metrics))

    # 2. plots
    j = results.joints
    plots = []
    fig = plot_limb_angles(results.frames, j.phi, j.rho, flags=j.flags, fps=results.fps,
                           true_phi=true_phi)
    plots.append(("limb_angles.png", figure_png(fig),
                  "rho and phi of the four limbs over time (the paper's figures 10 and 11); "
                  "dashed: the true flexion; below: the frames' flags"))
    if errors is not None:
        plots.append(("joint_errors.png", figure_png(plot_joint_errors(results.frames, errors)),
                      "joint position error against the truth: per frame, and per joint"))
    timing = page.timing_section(results.run)
    if results.run is not None and isinstance(results.run.get("seconds"), dict) and results.run.get("frames"):
        plots.append(("stage_times.png", figure_png(plot_stage_times(results.run)),
                      "time per frame of each stage"))
    for name, data, _ in plots:
        picture(name, data)
    sections.append(page.section("Plots", "".join(page.figure(data, "image/png", caption)
                                               for _, data, caption in plots)))

    # 3. overlays: the video and the frame strip
    if capture is not None:
        sections.append(_overlay_section(results, capture, cameras, video, per_camera, strip,
                                         report, picture))

    # 4. 3D views
    figs = []
    for k in view_frames:
        row = results.row(k)
        hull = results.hull(k) if results.has_volumes else None
        fig = plot_view3d(results.grid, hull, j.positions[row],
                          truth=truth[k] if truth is not None else None, title=f"frame {k}")
        data = figure_png(fig)
        picture(f"view3d_{k:06d}.png", data)
        figs.append(page.figure(data, "image/png", f"frame {k}: hull surface voxels (grey), fitted "
                            f"skeleton (left blue-green, right orange)"
                            + (", true skeleton (red)" if truth is not None else "")))
    if figs:
        sections.append(page.section("3D views", "".join(figs)))
    if timing:
        sections.append(timing)

    _remove_stale(pictures_dir, report.pictures)
    atomic_write_text(report.path, page.page(results, report.notes, sections))
    return report


def _overlay_section(results, capture, cameras, video, per_camera, strip, report, picture) -> str:
    parts = []
    if video:
        if importlib.util.find_spec("av") is None:
            video = False
            report.notes.append("PyAV is not installed (pip install av): no overlay video")
    if video:
        path = write_overlay_video(results.path / "overlay.mp4", results, capture, cameras=cameras)
        report.videos.append(path)
        data = path.read_bytes()
        if len(data) <= EMBED_VIDEO_MAX:
            src = "data:video/mp4;base64," + base64.b64encode(data).decode("ascii")
            parts.append(
                f'<figure><video id="overlay-video" controls muted loop playsinline '
                f'preload="auto" src="{src}"></video><figcaption>overlay.mp4, every fitted frame: '
                f'<span id="video-status">the browser is loading the video</span></figcaption>'
                f'</figure>')
        else:
            parts.append(f'<p>The overlay video is {len(data) / 2**20:.0f} MB, too large to embed: '
                         f'<a href="overlay.mp4">overlay.mp4</a> beside this page.</p>')
        if per_camera:
            names = cameras or list(capture.rig.names)
            links = []
            for cam in names:
                p = write_overlay_video(results.path / "overlays" / f"{cam}.mp4", results, capture,
                                        cameras=[cam])
                report.videos.append(p)
                links.append(f'<a href="overlays/{html.escape(cam)}.mp4">{html.escape(cam)}</a>')
            parts.append(f"<p>One video per camera beside this page: {', '.join(links)}.</p>")
    frames = _even_frames(results.frames, strip)
    figs = []
    for k, image in overlay_frames(results, capture, frames, cameras, scale=1):
        ok, jpg = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 88])
        if not ok:  # pragma: no cover - OpenCV encodes any uint8 image
            raise ValueError(f"frame {k}: JPEG encoding failed")
        picture(f"overlay_{k:06d}.jpg", jpg.tobytes())
        figs.append(page.figure(jpg.tobytes(), "image/jpeg", f"frame {k}", cls="strip"))
    if figs:
        parts.append('<div class="strip">' + "".join(figs) + "</div>")
    legend = ("white: the silhouette from background subtraction; yellow: the visual hull "
              "projected back into the camera; magenta: the tracked features; the fitted "
              "skeleton (the person's left blue-green, right orange, centre grey)"
              + ("; red: the true skeleton" if capture.truth_path else ""))
    return page.section("Overlays", f"<p class=legend>{legend}.</p>" + "".join(parts))


def _remove_stale(folder: Path, keep: list[Path]) -> None:
    if not folder.is_dir():
        return
    keep_names = {p.name for p in keep}
    for p in folder.iterdir():
        if p.is_file() and p.name.startswith(_STALE) and p.name not in keep_names:
            p.unlink(missing_ok=True)
