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
import datetime as _dt
import html
import importlib.util
import logging
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Sequence

import cv2
import numpy as np

from .. import __version__
from ..capture import Capture
from ..fileio import atomic_write_bytes, atomic_write_text
from ..joints import JOINT_NAMES
from .metrics import joint_errors, summarize_errors, true_flexion
from .overlay import overlay_frames, truth_positions, write_overlay_video
from .plots import figure_png, plot_joint_errors, plot_limb_angles, plot_stage_times
from .results import Results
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
    capture : the capture folder (path or open :class:`~hullmocap.capture.Capture`) the run was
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
    sections.append(_summary_section(results, capture))
    errors = true_phi = None
    if truth is not None:
        from ..evaluate import evaluate_results

        errors = joint_errors(results.joints.positions, results.frames, truth)
        true_phi = true_flexion(capture.truth_path, results.frames)
        try:
            report.metrics = evaluate_results(results.path, capture.path)
        except (FileNotFoundError, ValueError, KeyError) as exc:
            report.notes.append(f"hullmocap eval failed ({exc}); MPJPE from joints.npz only")
        sections.append(_metrics_section(summarize_errors(errors), report.metrics))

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
    timing = _timing_section(results.run)
    if results.run is not None and isinstance(results.run.get("seconds"), dict) and results.run.get("frames"):
        plots.append(("stage_times.png", figure_png(plot_stage_times(results.run)),
                      "time per frame of each stage"))
    for name, data, _ in plots:
        picture(name, data)
    sections.append(_section("Plots", "".join(_figure(data, "image/png", caption)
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
        figs.append(_figure(data, "image/png", f"frame {k}: hull surface voxels (grey), fitted "
                            f"skeleton (left blue-green, right orange)"
                            + (", true skeleton (red)" if truth is not None else "")))
    if figs:
        sections.append(_section("3D views", "".join(figs)))
    if timing:
        sections.append(timing)

    _remove_stale(pictures_dir, report.pictures)
    atomic_write_text(report.path, _page(results, report.notes, sections))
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
        figs.append(_figure(jpg.tobytes(), "image/jpeg", f"frame {k}", cls="strip"))
    if figs:
        parts.append('<div class="strip">' + "".join(figs) + "</div>")
    legend = ("white: the silhouette from background subtraction; yellow: the visual hull "
              "projected back into the camera; magenta: the tracked features; the fitted "
              "skeleton (the person's left blue-green, right orange, centre grey)"
              + ("; red: the true skeleton" if capture.truth_path else ""))
    return _section("Overlays", f"<p class=legend>{legend}.</p>" + "".join(parts))


def _summary_section(results: Results, capture) -> str:
    run = results.run or {}
    rows = [("results folder", str(results.path)),
            ("capture", str(capture.path) if capture is not None else "not given"),
            ("frames fitted", f"{results.n_frames} (capture frames {int(results.frames[0])}.."
                              f"{int(results.frames[-1])})" if results.n_frames else "0"),
            ("frames per second (video)", f"{results.fps:g}")]
    if "init_frame" in run:
        rows.append(("initialization pose at frame", str(run["init_frame"])))
    if "fps" in run:
        rows.append(("processing speed", f"{run['fps']:.2f} frames/s"))
    for key, label in (("reinitialized", "tracker re-initializations"),
                       ("empty_hull_frames", "frames with an empty hull")):
        if key in run:
            rows.append((label, str(run[key])))
    if capture is not None:
        rows.append(("cameras", ", ".join(capture.rig.names)))
    body = _table(("", ""), rows, header=False)
    warnings = run.get("warnings") or []
    if warnings:
        body += "<p><b>Warnings of the run:</b></p><ul>" + "".join(
            f"<li>{html.escape(str(w))}</li>" for w in warnings) + "</ul>"
    return _section("Run", body)


def _metrics_section(summary, ev: dict | None) -> str:
    """MPJPE and per-joint errors (with the model floor), flexion, features, silhouettes and
    hull from ``hullmocap eval``'s dict ``ev``; only ``summary``'s MPJPE where ``ev`` is None."""
    ev = ev or {}
    mpjpe = ev.get("mpjpe_mm", summary.mpjpe_mm)
    head = (f'<p class="big">MPJPE <b id="mpjpe">{mpjpe:.1f} mm</b> over {summary.frames} '
            f"frames and {len(JOINT_NAMES)} joints (largest single error {summary.max_mm:.1f} mm"
            + (f"; the model floor, the best this skeleton can do, {ev['model_floor_mm']:.1f} mm"
               if "model_floor_mm" in ev else "")
            + (f"; {summary.missing} joint-frames without a position" if summary.missing else "")
            + ")</p>")
    per = ev.get("mpjpe_per_joint_mm") or dict(zip(JOINT_NAMES, summary.per_joint_mm))
    floor = ev.get("model_floor_per_joint_mm", {})
    tables = [_table(("joint", "mean error (mm)", "model floor (mm)"),
                     [(n, _num(per.get(n)), _num(floor.get(n))) for n in JOINT_NAMES])]
    flex = ev.get("flexion_error_deg")
    if flex:
        rows = [(n, _num(v)) for n, v in flex.get("per_limb_median", {}).items()]
        rows += [("all limbs", _num(flex.get("median"))),
                 ("where bent 30 degrees or more", _num(flex.get("median_where_bent_30")))]
        tables.append(_table(("limb", "median flexion error (degrees)"), rows))
    feats = ev.get("features")
    if feats:
        rows = [(n, _num(v)) for n, v in feats.get("per_feature_median_3d_mm", {}).items()]
        rows += [("all (3D, mm)", _num(feats.get("median_3d_mm"))),
                 ("all (2D, pixels)", _num(feats.get("median_2d_px"), 2))]
        tables.append(_table(("feature", "median error (mm)"), rows))
    sil = ev.get("silhouette")
    if sil:
        tables.append(_table(("camera", "precision", "recall", "outside the 1-px band: P / R"),
                             [(c, _num(v.get("precision"), 3), _num(v.get("recall"), 3),
                               f"{_num(v.get('precision_outside_band'), 3)} / "
                               f"{_num(v.get('recall_outside_band'), 3)}") for c, v in sil.items()]))
    iou = ev.get("hull_iou")
    if iou:
        tables.append(_table(("hull IoU against the true body", ""),
                             [(k, _num(iou.get(k), 3)) for k in ("mean", "median", "min")]))
    extra = ""
    if "reinitialized" in ev:
        extra = f"<p>Tracker re-initializations: {int(ev['reinitialized'])}.</p>"
    return _section("Accuracy against the truth",
                    head + '<div class="cols">' + "".join(tables) + "</div>" + extra)


def _num(v, digits: int = 1) -> str:
    if v is None or not isinstance(v, (int, float, np.floating)) or not np.isfinite(v):
        return "n/a"
    return f"{float(v):.{digits}f}"


def _timing_section(run: dict | None) -> str:
    if not run or not isinstance(run.get("seconds"), dict):
        return ""
    frames = run.get("frames") or 0
    seconds = {k: float(v) for k, v in run["seconds"].items()}
    stages = {k: v for k, v in seconds.items() if k != "wall"}
    total = sum(stages.values())
    rows = [(k, f"{v:.3f}", f"{v / frames * 1000:.2f}" if frames else "n/a",
             f"{100 * v / total:.0f} %" if total > 0 else "n/a") for k, v in stages.items()]
    if "wall" in seconds:
        w = seconds["wall"]
        rows.append(("whole run (wall, with decoding and writing)", f"{w:.3f}",
                     f"{w / frames * 1000:.2f}" if frames else "n/a", ""))
    return _section("Timing", _table(("stage", "seconds", "ms per frame", "share of stages"), rows))


def _section(title: str, body: str) -> str:
    return f"<section><h2>{html.escape(title)}</h2>{body}</section>\n"


def _figure(data: bytes, mime: str, caption: str, cls: str = "") -> str:
    src = f"data:{mime};base64," + base64.b64encode(data).decode("ascii")
    c = f' class="{cls}"' if cls else ""
    return (f'<figure{c}><img src="{src}" alt="{html.escape(caption)}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")


def _table(head: tuple, rows: list[tuple], header: bool = True) -> str:
    th = "<tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in head) + "</tr>" if header else ""
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>"
                   for r in rows)
    return f"<table>{th}{body}</table>"


def _remove_stale(folder: Path, keep: list[Path]) -> None:
    if not folder.is_dir():
        return
    keep_names = {p.name for p in keep}
    for p in folder.iterdir():
        if p.is_file() and p.name.startswith(_STALE) and p.name not in keep_names:
            p.unlink(missing_ok=True)


_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:2em auto;
max-width:1300px;padding:0 1em;color:#222;background:#fff}
h1{font-size:1.6em;margin-bottom:.2em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em}
table{border-collapse:collapse;margin:.5em 1.5em .5em 0}td,th{border:1px solid #ddd;
padding:.25em .6em;text-align:left}th{background:#f3f3f3}
figure{margin:1em 0}figure img,figure video{max-width:100%;height:auto;border:1px solid #ddd}
figcaption{font-size:.9em;color:#555}.strip{display:grid;gap:.5em;
grid-template-columns:repeat(auto-fill,minmax(380px,1fr))}.strip figure{margin:0}
.cols{display:flex;flex-wrap:wrap;align-items:flex-start}.big{font-size:1.2em}
.notes{background:#fff8e0;border:1px solid #e8d9a0;padding:.5em 1em}.legend{color:#444}
"""

_SCRIPT = """
(function(){var v=document.getElementById('overlay-video'),s=document.getElementById('video-status');
if(!v||!s)return;v.addEventListener('loadeddata',function(){s.textContent='playable, '+
v.videoWidth+'x'+v.videoHeight+', '+v.duration.toFixed(2)+' s';s.dataset.state='ok';});
v.addEventListener('error',function(){s.textContent='this browser cannot play it (H.264 MP4): '+
'open overlay.mp4 in a video player';s.dataset.state='error';});})();
"""


def _page(results: Results, notes: list[str], sections: list[str]) -> str:
    when = _dt.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M")
    note_html = ("<div class=notes><ul>" + "".join(f"<li>{html.escape(n)}</li>" for n in notes)
                 + "</ul></div>") if notes else ""
    title = f"hullmocap report: {results.path.name}"
    return (f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>{html.escape(title)}</title><style>{_CSS}</style></head>\n<body>"
            f"<h1>{html.escape(title)}</h1><p>hullmocap {html.escape(__version__)}, {when}. "
            f"How to read this page: docs/report.md.</p>{note_html}\n"
            + "".join(sections) + f"<script>{_SCRIPT}</script></body></html>\n")
