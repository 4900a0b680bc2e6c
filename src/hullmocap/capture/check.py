"""``hullmocap check CAPTURE``: validate a capture folder in seconds, before a long run, and
say what to fix (docs/run.md, "hullmocap check")."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hullmocap.skeleton.anthropometry import SEGMENT_RANGES, body_findings
from hullmocap.skeleton.body import BodyDims

from .folder import Capture

#: two cameras whose viewing directions are within this angle (degrees) of parallel or
#: anti-parallel see nearly the same silhouette (docs/fitting.md, "Limits")
PAIRED_AXES_DEG = 25.0


@dataclass(frozen=True)
class Finding:
    """One result of a check: ``level`` "ok", "warning" or "error", and the message."""

    level: str
    message: str


def check_capture(path: str | os.PathLike, init_search: int | None = None,
                  background_frames: int | None = None, silhouette=None,
                  init_pose=None) -> list[Finding]:
    """Every check of a capture folder, in order; an "error" means ``hullmocap run`` would
    fail or give nothing useful. ``init_search``, ``background_frames``, ``silhouette`` (a
    SilhouetteConfig) and ``init_pose`` (an InitPoseConfig) are a run's (None: their
    defaults), so that the initialization frame found is the run's."""
    from hullmocap.silhouette.model import BACKGROUND_FRAMES, fit_rig
    from hullmocap.tracking.start import INIT_SEARCH

    init_search = INIT_SEARCH if init_search is None else init_search
    background_frames = BACKGROUND_FRAMES if background_frames is None else background_frames
    from hullmocap.tracking.start import find_init_frame

    out: list[Finding] = []
    try:
        capture = Capture.open(path)
    except (FileNotFoundError, ValueError) as exc:
        return [Finding("error", str(exc))]
    with capture:
        rig = capture.rig
        out.append(Finding("ok", f"{len(rig)} cameras ({', '.join(capture.camera_names)}), "
                                 f"{capture.n_frames} frames at {capture.fps:g} fps"))
        out += _volume_checks(capture)
        out += _layout_checks(capture)
        n_bg = [capture.background_source(c).n_frames for c in capture.camera_names]
        if min(n_bg) < 5:
            out.append(Finding("warning", f"few background frames ({dict(zip(capture.camera_names, n_bg))}); "
                                          "record at least 20 of the empty scene per camera"))
        if capture.body_path:
            try:
                dims = BodyDims.load(capture.body_path)
                errors, notes = body_findings(dims, capture.body_path.name)
                out += [Finding("error", e) for e in errors] + [Finding("warning", n) for n in notes]
                if not errors:
                    s = dims.segments
                    out.append(Finding("ok", f"{capture.body_path.name}: the body used: height {dims.height:.2f} m, "
                                             + ", ".join(f"{k} {getattr(s, k):.3f}" for k in SEGMENT_RANGES)))
            except ValueError as exc:
                out.append(Finding("error", str(exc)))
        else:
            out.append(Finding("ok", "no body.toml: the run measures the body in the init hold and writes "
                                     "it to OUT/body.toml, warning where a segment is outside the usual range"))
        try:
            models = fit_rig(rig, [capture.background_frames(c, background_frames) for c in capture.camera_names],
                             silhouette)
            first, stop = capture.frame_range
            k = find_init_frame(capture, models, first, stop, init_search, init_pose)
            out.append(Finding("ok", f"initialization pose found at frame {k}"))
        except ValueError as exc:
            out.append(Finding("error", str(exc)))
    return out


def _volume_points(capture: Capture, n: int = 6) -> np.ndarray:
    lo, hi = np.asarray(capture.config.volume_min), np.asarray(capture.config.volume_max)
    t = (np.arange(n) + 0.5) / n
    g = np.stack(np.meshgrid(t, t, t, indexing="ij"), -1).reshape(-1, 3)
    return lo + g * (hi - lo)


def _volume_checks(capture: Capture) -> list[Finding]:
    pts = _volume_points(capture)
    out = []
    for cam in capture.rig:
        uv = cam.project(pts)
        w, h = cam.size
        inside = np.isfinite(uv).all(1) & (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
        share = inside.mean()
        if share < 0.999:
            out.append(Finding("warning" if share > 0.8 else "error",
                               f"camera {cam.name} sees {share:.0%} of the capture volume "
                               f"(capture.toml [volume]); voxels it cannot see are carved away "
                               "unless min_views allows: shrink the volume or turn the camera"))
    if not out:
        out.append(Finding("ok", "every camera sees the whole capture volume"))
    return out


def _layout_checks(capture: Capture) -> list[Finding]:
    rig = capture.rig
    centre = (np.asarray(capture.config.volume_min) + np.asarray(capture.config.volume_max)) / 2
    dirs = {c.name: (centre - c.center) / np.linalg.norm(centre - c.center) for c in rig}
    a, b = capture.front_cameras
    out = []
    angle = np.degrees(np.arccos(np.clip(dirs[a] @ dirs[b], -1, 1)))
    if angle < 10:
        out.append(Finding("warning", f"the front pair {a}, {b} is only {angle:.0f} degrees apart: "
                                      "triangulated features will be imprecise in depth"))
    else:
        out.append(Finding("ok", f"front pair {a}, {b}, {angle:.0f} degrees apart"))
    names = list(dirs)
    for i, p in enumerate(names):
        for q in names[i + 1:]:
            axis = np.degrees(np.arccos(min(abs(float(dirs[p] @ dirs[q])), 1.0)))
            if axis < PAIRED_AXES_DEG and {p, q} != {a, b}:
                out.append(Finding("warning", f"cameras {p} and {q} look along nearly the same axis "
                                              f"({axis:.0f} degrees): they see nearly the same silhouette, "
                                              "so the hull is carved from fewer directions (docs/fitting.md)"))
    return out


def format_findings(findings: list[Finding], path: Path) -> str:
    marks = {"ok": "ok     ", "warning": "WARNING", "error": "ERROR  "}
    lines = [f"{marks[f.level]} {f.message}" for f in findings]
    n_err = sum(f.level == "error" for f in findings)
    n_warn = sum(f.level == "warning" for f in findings)
    lines.append(f"{path}: " + ("ready for hullmocap run" if not n_err else f"{n_err} error(s) to fix")
                 + (f", {n_warn} warning(s)" if n_warn else ""))
    return "\n".join(lines)
