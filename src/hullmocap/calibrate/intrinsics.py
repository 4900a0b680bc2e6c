"""Intrinsic calibration of one camera from images or a video of a board.

:func:`calibrate_intrinsics` runs the whole chain: read the images (or every k-th frame of a
video), find the board in each (:func:`hullmocap.calibrate.boards.detect`), keep at most ``max_views``
well-spread views (:func:`select_views`), calibrate with OpenCV's
``calibrateCameraExtended`` (pinhole, 5 distortion coefficients ``k1 k2 p1 p2 k3``), drop views
whose reprojection error is far above the others and calibrate again, then report: the RMS
reprojection error, the standard deviation of every parameter, per-view errors, the views
refused and why, which regions of the image the corners covered, and warnings naming what to
improve (``docs/calibration.md``). :func:`collect_views` and :func:`calibrate_views` are the
two halves, for callers that detect once and calibrate several ways.

Errors are ``ValueError`` / ``FileNotFoundError`` naming files and frames, never an OpenCV
traceback: no board found anywhere (with what was tried and a hint from
:func:`hullmocap.calibrate.boards.diagnose`), images of mixed sizes, too few usable views.
"""

from __future__ import annotations

import logging
import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Sequence

import cv2
import numpy as np

from hullmocap.camera.model import Camera
from hullmocap.capture.sources import IMAGE_EXTENSIONS, VIDEO_EXTENSIONS, VideoFileSource

from .boards import DEFAULT_MAX_BLUR_PX, Board, Detection, detect_explained, diagnose, parse_board

__all__ = ["View", "Views", "IntrinsicsResult", "calibrate_intrinsics", "collect_views",
           "calibrate_views", "select_views", "coverage_grid", "PARAMETER_NAMES"]

log = logging.getLogger(__name__)

#: Names of the calibrated parameters, in the order of :attr:`IntrinsicsResult.std`.
PARAMETER_NAMES = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3")
_ROWS3 = ("top", "middle", "bottom")
_COLS4 = ("left", "centre-left", "centre-right", "right")
_COLS3 = ("left", "centre", "right")
MIN_VIEWS = 3


@dataclass(frozen=True)
class View:
    """One image or frame where the board was found: ``label`` names it (file, or video and
    frame), ``detection`` holds its corners."""

    label: str
    detection: Detection


@dataclass(frozen=True)
class Views:
    """What :func:`collect_views` found: ``found`` views, ``rejected`` ``(label, reason)``
    pairs, every ``tried`` label, the common image ``size`` (width, height), and ``notes``
    (e.g. a video that ended early)."""

    board: Board
    found: tuple[View, ...]
    rejected: tuple[tuple[str, str], ...]
    tried: tuple[str, ...]
    size: tuple[int, int]
    notes: tuple[str, ...] = ()
    samples: tuple[tuple[str, np.ndarray], ...] = field(default=(), repr=False, compare=False)


@dataclass(frozen=True, eq=False)
class IntrinsicsResult:
    """An intrinsic calibration and how good it is.

    Attributes
    ----------
    K : (3, 3) float64
        ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``, pixels.
    dist : (5,) float64
        OpenCV distortion ``k1 k2 p1 p2 k3``.
    size : (int, int)
        Image ``(width, height)``.
    rms : float
        RMS reprojection error over every corner of the used views, pixels.
    std : (9,) float64
        Standard deviation of fx, fy, cx, cy (pixels), k1, k2, p1, p2, k3 (:data:`PARAMETER_NAMES`),
        from ``calibrateCameraExtended``; 0 for a parameter held fixed.
    view_errors : tuple of (str, float)
        Used views and their RMS reprojection error, pixels.
    rejected : tuple of (str, str)
        Views not used and why (no board, blurred, partial, an outlier).
    unselected : int
        Views with a good board left out to keep ``max_views``.
    coverage : (rows, cols) int array
        Corners of the used views in each cell of the image, top row first.
    tilts_deg : (V,) float64
        Angle between each used view's board normal and the optical axis, degrees.
    warnings : tuple of str
        What limits this calibration, in words (poor coverage naming the empty regions, few
        views, high error, large uncertainty, boards all facing the camera).
    board : Board
    tried : int
        Images or frames examined.
    """

    K: np.ndarray
    dist: np.ndarray
    size: tuple[int, int]
    rms: float
    std: np.ndarray
    view_errors: tuple[tuple[str, float], ...]
    rejected: tuple[tuple[str, str], ...]
    unselected: int
    coverage: np.ndarray
    tilts_deg: np.ndarray
    warnings: tuple[str, ...]
    board: Board
    tried: int

    @property
    def used(self) -> tuple[str, ...]:
        """Labels of the views the calibration used."""
        return tuple(label for label, _ in self.view_errors)

    @property
    def uncertainty(self) -> dict[str, float]:
        """Standard deviation per parameter name."""
        return dict(zip(PARAMETER_NAMES, self.std.tolist()))

    def camera(self, name: str, R_cam_world=None, t_cam_world=None) -> Camera:
        """A :class:`Camera` with these intrinsics; identity pose unless one is given."""
        R = np.eye(3) if R_cam_world is None else R_cam_world
        t = np.zeros(3) if t_cam_world is None else t_cam_world
        return Camera(name, self.K, self.dist, self.size, R, t)

    def summary(self) -> str:
        """A few lines for people: parameters with their uncertainty, views, coverage, warnings."""
        fx, fy, cx, cy = self.K[0, 0], self.K[1, 1], self.K[0, 2], self.K[1, 2]
        s = self.std
        lines = [f"RMS reprojection error {self.rms:.3f} px over {len(self.view_errors)} views "
                 f"({self.size[0]}x{self.size[1]}, board {self.board.spec})",
                 f"  fx = {fx:.2f} +- {s[0]:.2f} px   fy = {fy:.2f} +- {s[1]:.2f} px",
                 f"  cx = {cx:.2f} +- {s[2]:.2f} px   cy = {cy:.2f} +- {s[3]:.2f} px",
                 "  " + "   ".join(f"{n} = {v:.4f} +- {e:.4f}" for n, v, e in
                                   zip(PARAMETER_NAMES[4:], self.dist, s[4:]))]
        worst = sorted(self.view_errors, key=lambda x: -x[1])[:3]
        lines.append("  worst views: " + ", ".join(f"{lab} {e:.2f} px" for lab, e in worst))
        if self.rejected:
            reasons: dict[str, list[str]] = {}
            for lab, why in self.rejected:
                reasons.setdefault(why.split(":")[0], []).append(lab)
            lines.append(f"  {len(self.rejected)} of {self.tried} images/frames not used: " + "; ".join(
                f"{why} ({len(labs)}: {', '.join(labs[:5])}{', ...' if len(labs) > 5 else ''})"
                for why, labs in reasons.items()))
        if self.unselected:
            lines.append(f"  {self.unselected} further good views left out (max_views)")
        lines.append("  corners per region of the image:")
        for row in self.coverage:
            lines.append("    " + " ".join(f"{n:5d}" if n else "    ." for n in row))
        lines += [f"warning: {w}" for w in self.warnings]
        return "\n".join(lines)


# ---------------------------------------------------------------- input

def _inputs(sources, every: int | None, max_frames: int):
    """Yield (label, size or None, loader) for every image or examined video frame.

    ``sources``: a path (image, image folder, video), or a sequence of paths or of arrays, or a
    mapping label -> array. Videos are read lazily; loaders of video frames are only valid in
    order (they are consumed at once by collect_views)."""
    if isinstance(sources, (str, os.PathLike)):
        sources = [sources]
    if isinstance(sources, np.ndarray):
        raise ValueError("sources: expected a sequence of images or paths, got one array "
                         "(pass [image] for one image)")
    if isinstance(sources, dict):
        items = list(sources.items())
    else:
        items = list(sources)
        if not items:
            raise ValueError("sources: expected image files, folders, videos or image arrays, "
                             "got none")
        if all(isinstance(s, np.ndarray) for s in items):
            items = [(f"image {i}", s) for i, s in enumerate(items)]
    files: list[Path] = []
    arrays: list[tuple[str, np.ndarray]] = []
    for it in items:
        if isinstance(it, tuple) and len(it) == 2 and isinstance(it[1], np.ndarray):
            arrays.append((str(it[0]), it[1]))
        elif isinstance(it, (str, os.PathLike)):
            p = Path(it)
            if p.is_dir():
                inside = sorted(q for q in p.iterdir() if q.is_file() and not q.name.startswith(".")
                                and q.suffix.lower() in IMAGE_EXTENSIONS + VIDEO_EXTENSIONS)
                if not inside:
                    raise ValueError(f"{p}: no images or videos in this folder")
                files += inside
            elif p.is_file():
                files.append(p)
            else:
                raise FileNotFoundError(f"{p}: no such file or folder")
        else:
            raise ValueError(f"sources: expected paths or image arrays, got {type(it).__name__}")
    for label, a in arrays:
        size = (a.shape[1], a.shape[0]) if a.ndim >= 2 else None
        yield label, size, (lambda a=a: a)
    names = [f.name for f in files]
    for f in files:
        label = f.name if names.count(f.name) == 1 else str(f)
        ext = f.suffix.lower()
        if ext in VIDEO_EXTENSIONS:
            yield from _video_frames(f, label, every, max_frames)
        elif ext in IMAGE_EXTENSIONS:
            yield label, _image_size(f), (lambda f=f: _read_image(f))
        else:
            raise ValueError(f"{f}: not an image ({' '.join(IMAGE_EXTENSIONS)}) or video "
                             f"({' '.join(VIDEO_EXTENSIONS)})")


def _read_image(f: Path) -> np.ndarray:
    data = np.fromfile(f, dtype=np.uint8)
    img = cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None
    if img is None:
        raise ValueError(f"{f}: cannot decode (not an image OpenCV reads)")
    return img


def _image_size(f: Path) -> tuple[int, int] | None:
    """(width, height) from a PNG or JPEG header, None when the header does not tell."""
    from hullmocap.capture.sources import image_header_size
    try:
        with open(f, "rb") as fh:
            return image_header_size(fh, fh.read(32))
    except OSError as exc:
        raise ValueError(f"{f}: cannot read ({exc.strerror or exc})") from None


class _VideoEnded(Exception):
    pass


def _video_frames(path: Path, label: str, every: int | None, max_frames: int):
    """Loaders of every ``step``-th frame; they share one reader, opened at the first load and
    released after the last, and must be called in order (skipped frames are grabbed, not
    decoded)."""
    src = VideoFileSource(path)           # checks it opens and decodes; size, frame count
    n = src.n_frames
    step = every if every is not None else max(1, math.ceil(n / max_frames))
    wanted = list(range(0, n, step))
    state = {"cap": None, "next": 0}

    def loader(i):
        def load():
            if state["cap"] is None:
                state["cap"] = cv2.VideoCapture(str(path))
            cap = state["cap"]
            try:
                while state["next"] < i:        # skip without decoding
                    if not cap.grab():
                        raise _VideoEnded(f"{path}: the video ended at frame {state['next']} "
                                          f"(it announces {n} frames)")
                    state["next"] += 1
                ok, frame = cap.read()
                state["next"] += 1
                if not ok or frame is None:
                    raise _VideoEnded(f"{path}: the video ended at frame {i} (it announces "
                                      f"{n} frames)")
            except _VideoEnded:
                cap.release()
                state["next"] = n + 1            # later loaders end at once
                raise
            if i == wanted[-1]:
                cap.release()
            return frame
        return load

    for i in wanted:
        yield f"{label} frame {i}", src.size, loader(i)


# ---------------------------------------------------------------- detection

def collect_views(sources, board: Board | str, *, size: tuple[int, int] | None = None,
                  every: int | None = None, max_frames: int = 200,
                  max_blur_px: float = DEFAULT_MAX_BLUR_PX, min_corners: int | None = None,
                  workers: int | None = None,
                  progress: Callable[[int, int | None], None] | None = None) -> Views:
    """Find ``board`` in every image of ``sources`` (every ``every``-th frame of a video).

    Parameters
    ----------
    sources : path, sequence of paths, sequence of (H, W, 3) uint8 arrays, or dict label -> array
        Image files, folders of images, videos (``.mp4 .avi .mov .mkv``).
    board : Board or str
        A :class:`Board` or a board string.
    size : (int, int), optional
        The expected image ``(width, height)``; images of another size are an error.
    every : int, optional
        Examine every ``every``-th video frame; default: about ``max_frames`` frames per video,
        spread over it.
    max_blur_px, min_corners
        Passed to :func:`hullmocap.calibrate.boards.detect`.
    workers : int, optional
        Threads for detection (OpenCV releases the GIL); default: up to 4 CPU cores.
    progress : callable(done, total or None), optional

    Raises
    ------
    ValueError
        Images of mixed sizes (naming them, by size), or not of ``size``; an image that does not
        decode; a board string that does not parse.
    FileNotFoundError
        A source that does not exist.
    """
    board = parse_board(board) if isinstance(board, str) else board
    if not isinstance(board, Board):
        raise ValueError(f"board: expected a Board or a board string, got {board!r}")
    if every is not None and (isinstance(every, bool) or not isinstance(every, int) or every < 1):
        raise ValueError(f"every: expected a positive integer, got {every!r}")
    inputs = list(_inputs(sources, every, max_frames))
    _check_sizes([(lab, s) for lab, s, _ in inputs if s is not None], size)
    workers = workers or min(4, os.cpu_count() or 1)
    found, rejected, tried, sizes, notes = [], [], [], [], []
    samples: dict[str, tuple[str, np.ndarray]] = {}   # first and last image without a board

    def work(item):
        label, _, load = item
        image = load()
        det, why = detect_explained(board, image, max_blur_px=max_blur_px, min_corners=min_corners)
        if det is None:
            samples.setdefault("first", (label, image))
            if samples["first"][0] != label:
                samples["last"] = (label, image)
        return label, (image.shape[1], image.shape[0]), det, why

    def loaded(items):
        # Loading stays in this thread (videos read in order); detection goes to the pool.
        for item in items:
            label, s, load = item
            try:
                image = load()
            except _VideoEnded as exc:
                notes.append(str(exc))
                log.warning("%s", exc)
                continue
            yield (label, s, (lambda image=image: image))

    total = len(inputs)
    with ThreadPoolExecutor(max_workers=workers) as pool:
        pending = []
        done = 0
        for item in loaded(inputs):
            pending.append(pool.submit(work, item))
            if len(pending) >= 2 * workers:
                done = _drain(pending[:workers], found, rejected, tried, sizes, done, total, progress)
                pending = pending[workers:]
        _drain(pending, found, rejected, tried, sizes, done, total, progress)
    if not tried:
        raise ValueError("sources: no images or frames to examine")
    _check_sizes(list(zip(tried, sizes)), size)
    return Views(board, tuple(found), tuple(rejected), tuple(tried), sizes[0], tuple(notes),
                 tuple(samples.values()))


def _drain(futures, found, rejected, tried, sizes, done, total, progress):
    for fut in futures:
        label, s, det, why = fut.result()
        tried.append(label)
        sizes.append(s)
        if det is None:
            rejected.append((label, why))
        else:
            found.append(View(label, det))
        done += 1
        if progress is not None:
            progress(done, total)
    return done


def _check_sizes(labelled: list[tuple[str, tuple[int, int]]], size) -> None:
    if size is not None:
        wrong = [(lab, s) for lab, s in labelled if tuple(s) != tuple(size)]
        if wrong:
            raise ValueError(f"images not of the expected size {size[0]}x{size[1]}: "
                             + _list_sizes(wrong))
        return
    groups: dict[tuple[int, int], list[str]] = {}
    for lab, s in labelled:
        groups.setdefault(tuple(s), []).append(lab)
    if len(groups) > 1:
        raise ValueError("images of mixed sizes (one camera, one size): " + _list_sizes(labelled)
                         + "; calibrate each size separately")


def _list_sizes(labelled) -> str:
    groups: dict[tuple[int, int], list[str]] = {}
    for lab, s in labelled:
        groups.setdefault(tuple(s), []).append(lab)
    parts = []
    for (w, h), labs in sorted(groups.items(), key=lambda kv: -len(kv[1])):
        shown = ", ".join(labs[:6]) + (f", ... ({len(labs)} in all)" if len(labs) > 6 else "")
        parts.append(f"{w}x{h}: {shown}")
    return "; ".join(parts)


# ---------------------------------------------------------------- view selection

def select_views(views: Sequence[View], size: tuple[int, int], max_views: int = 40,
                 board: Board | None = None) -> list[View]:
    """At most ``max_views`` views chosen for coverage of the image and variety of pose.

    Greedy: each step takes the view that adds most, counting the cells of an 8 x 6 grid of the
    image its corners fall in (a cell already covered k times adds 1 / (k + 1)) and its pose
    class (the board's tilt from the optical axis, 0-15, 15-30, 30-45, over 45 degrees, and
    the tilt's direction in four quadrants; poses from ``solvePnP`` with a rough pinhole
    calibration of a spread subset). Sharper views win ties. The input order is kept.
    """
    views = list(views)
    if len(views) <= max_views:
        return views
    w, h = size
    cells = [_cells(v.detection.corners, size, (8, 6)) for v in views]
    if board is not None:
        poses = _pose_classes(views, board, size)
    else:
        poses = [0] * len(views)
    per_view = np.median([len(c) for c in cells]) or 1.0
    count: dict[int, int] = {}
    pose_count: dict[int, int] = {}
    chosen: list[int] = []
    left = set(range(len(views)))
    while left and len(chosen) < max_views:
        best, best_gain = None, -np.inf
        for i in sorted(left):
            gain = sum(1.0 / (1 + count.get(c, 0)) for c in cells[i])
            gain += per_view / (1 + pose_count.get(poses[i], 0))
            gain -= 1e-3 * views[i].detection.blur_px
            if gain > best_gain:
                best, best_gain = i, gain
        chosen.append(best)
        left.discard(best)
        for c in cells[best]:
            count[c] = count.get(c, 0) + 1
        pose_count[poses[best]] = pose_count.get(poses[best], 0) + 1
    return [views[i] for i in sorted(chosen)]


def _cells(corners: np.ndarray, size, grid) -> set[int]:
    gc, gr = grid
    w, h = size
    i = np.clip((corners[:, 0] + 0.5) * gc // w, 0, gc - 1).astype(int)
    j = np.clip((corners[:, 1] + 0.5) * gr // h, 0, gr - 1).astype(int)
    return set((j * gc + i).tolist())


def _pose_classes(views: list[View], board: Board, size) -> list[int]:
    w, h = size
    K = np.array([[0.9 * max(w, h), 0, (w - 1) / 2], [0, 0.9 * max(w, h), (h - 1) / 2], [0, 0, 1]])
    sub = views[:: max(1, len(views) // 15)][:15]
    try:
        flags = (cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST
                 | cv2.CALIB_USE_INTRINSIC_GUESS)
        _, K, _, _, _ = cv2.calibrateCamera([v.detection.object_points(board) for v in sub],
                                            [v.detection.corners for v in sub], (w, h), K.copy(),
                                            np.zeros(5), flags=flags)
    except cv2.error:
        pass
    out = []
    for v in views:
        tilt, az = _tilt(v.detection, board, K, np.zeros(5))
        if tilt is None or tilt < 15:
            out.append(0)
        else:
            out.append(1 + 4 * min(2, int(tilt // 15) - 1) + int(((az + np.pi) / (np.pi / 2)) % 4))
    return out


def _tilt(det: Detection, board: Board, K, dist):
    """Angle (degrees) between the board normal and the optical axis, and the azimuth of the
    tilt (radians), from solvePnP; (None, 0) when it fails."""
    try:
        ok, rvec, _ = cv2.solvePnP(det.object_points(board), det.corners, K, dist)
    except cv2.error:
        return None, 0.0
    if not ok:
        return None, 0.0
    n = cv2.Rodrigues(rvec)[0][:, 2]          # board z axis in the camera frame
    tilt = math.degrees(math.acos(min(1.0, abs(n[2]))))
    return tilt, math.atan2(n[1], n[0])


# ---------------------------------------------------------------- calibration

def coverage_grid(corner_sets: Iterable[np.ndarray], size: tuple[int, int],
                  grid: tuple[int, int] = (4, 3)) -> np.ndarray:
    """Corners per cell of a ``grid`` = (cols, rows) division of the image: (rows, cols) int."""
    gc, gr = grid
    w, h = size
    out = np.zeros((gr, gc), dtype=int)
    for c in corner_sets:
        i = np.clip((c[:, 0] + 0.5) * gc // w, 0, gc - 1).astype(int)
        j = np.clip((c[:, 1] + 0.5) * gr // h, 0, gr - 1).astype(int)
        np.add.at(out, (j, i), 1)
    return out


def _cell_name(j: int, i: int, grid: tuple[int, int]) -> str:
    gc, gr = grid
    row = _ROWS3[j] if gr == 3 else f"row {j + 1}"
    col = {4: _COLS4, 3: _COLS3}.get(gc, None)
    col = col[i] if col else f"column {i + 1}"
    return f"{row} {col}"


def calibrate_views(views: Views | Sequence[View], board: Board | str | None = None,
                    size: tuple[int, int] | None = None, *, rejected: Sequence[tuple[str, str]] = (),
                    tried: int | None = None, max_views: int = 40, fix_k3: bool = False,
                    fix_aspect_ratio: bool = False, zero_tangent: bool = False,
                    outlier_factor: float = 3.0, outlier_floor_px: float = 1.0,
                    grid: tuple[int, int] = (4, 3), notes: Sequence[str] = ()) -> IntrinsicsResult:
    """Calibrate from views already found (a :class:`Views`, or views with ``board`` and ``size``).

    Parameters
    ----------
    views : Views or sequence of View
    board, size
        Needed when ``views`` is a plain sequence.
    rejected, tried
        Carried into the result (a :class:`Views` brings its own).
    max_views : int
        More views than this are thinned by :func:`select_views`.
    fix_k3, fix_aspect_ratio, zero_tangent : bool
        Hold k3 at 0, fx / fy at 1, or p1 = p2 = 0 (OpenCV's ``CALIB_FIX_K3``,
        ``CALIB_FIX_ASPECT_RATIO``, ``CALIB_ZERO_TANGENT_DIST``).
    outlier_factor, outlier_floor_px : float
        A view whose RMS error exceeds both ``outlier_factor`` times the median view's and
        ``outlier_floor_px`` is dropped and the calibration run again (up to 3 rounds).
    grid : (cols, rows)
        Coverage grid over the image.

    Raises
    ------
    ValueError
        Fewer than 3 usable views; OpenCV failing (message names the views).
    """
    if isinstance(views, Views):
        board, size = views.board, views.size
        rejected = tuple(views.rejected) + tuple(rejected)
        tried = len(views.tried) if tried is None else tried
        notes = tuple(views.notes) + tuple(notes)
        found = list(views.found)
    else:
        found = list(views)
        if board is None or size is None:
            raise ValueError("board and size: required when views is a plain sequence")
        board = parse_board(board) if isinstance(board, str) else board
    rejected = list(rejected)
    tried = len(found) + len(rejected) if tried is None else tried
    if isinstance(max_views, bool) or not isinstance(max_views, int) or max_views < MIN_VIEWS:
        raise ValueError(f"max_views: expected an integer >= {MIN_VIEWS}, got {max_views!r}")
    if len(found) < MIN_VIEWS:
        raise ValueError(_too_few(board, found, rejected, tried))
    selected = select_views(found, size, max_views, board)
    unselected = len(found) - len(selected)
    flags = ((cv2.CALIB_FIX_K3 if fix_k3 else 0) | (cv2.CALIB_ZERO_TANGENT_DIST if zero_tangent else 0)
             | (cv2.CALIB_FIX_ASPECT_RATIO if fix_aspect_ratio else 0))
    for _ in range(3):
        out = _calibrate(selected, board, size, flags)
        errors = out[5]
        limit = max(outlier_floor_px, outlier_factor * float(np.median(errors)))
        bad = [i for i, e in enumerate(errors) if e > limit]
        if not bad or len(selected) - len(bad) < MIN_VIEWS:
            break
        med = float(np.median(errors))
        for i in bad:
            rejected.append((selected[i].label, f"outlier: reprojection error {errors[i]:.2f} px "
                             f"(median view {med:.2f} px)"))
        selected = [v for i, v in enumerate(selected) if i not in bad]
    rms, K, dist, rvecs, std, errors = out
    tilts = []
    for rv in rvecs:
        n = cv2.Rodrigues(rv)[0][:, 2]
        tilts.append(math.degrees(math.acos(min(1.0, abs(float(n[2]))))))
    coverage = coverage_grid([v.detection.corners for v in selected], size, grid)
    result_warnings = _warnings(K, std, rms, len(selected), coverage, grid, np.array(tilts),
                                size, board) + list(notes)
    return IntrinsicsResult(
        K=K, dist=dist, size=tuple(size), rms=rms, std=std,
        view_errors=tuple((v.label, float(e)) for v, e in zip(selected, errors)),
        rejected=tuple(rejected), unselected=unselected, coverage=coverage,
        tilts_deg=np.array(tilts), warnings=tuple(result_warnings), board=board, tried=tried)


def _calibrate(views: list[View], board: Board, size, flags):
    obj = [np.ascontiguousarray(v.detection.object_points(board), dtype=np.float32) for v in views]
    img = [np.ascontiguousarray(v.detection.corners, dtype=np.float32).reshape(-1, 1, 2) for v in views]
    K0 = np.eye(3)
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    try:
        rms, K, dist, rvecs, _, std_in, _, per_view = cv2.calibrateCameraExtended(
            obj, img, tuple(int(s) for s in size), K0, np.zeros(5), flags=flags, criteria=crit)
    except cv2.error as exc:
        msg = str(exc).strip().splitlines()[-1] if str(exc).strip() else type(exc).__name__
        raise ValueError(f"calibration failed on {len(views)} views "
                         f"({', '.join(v.label for v in views[:8])}{', ...' if len(views) > 8 else ''})"
                         f": OpenCV says {msg}") from None
    K = np.asarray(K, dtype=np.float64)
    K[0, 1] = K[1, 0] = K[2, 0] = K[2, 1] = 0.0
    K[2, 2] = 1.0
    dist = np.asarray(dist, dtype=np.float64).ravel()[:5]
    std = np.asarray(std_in, dtype=np.float64).ravel()[:9]
    if not (np.isfinite(K).all() and np.isfinite(dist).all() and K[0, 0] > 0 and K[1, 1] > 0):
        raise ValueError(f"calibration failed on {len(views)} views: non-finite or negative "
                         f"focal length; the views may all be alike (tilt the board)")
    return float(rms), K, dist, rvecs, std, np.asarray(per_view, dtype=np.float64).ravel()


def _too_few(board: Board, found, rejected, tried) -> str:
    reasons: dict[str, int] = {}
    for _, why in rejected:
        reasons[why.split(":")[0]] = reasons.get(why.split(":")[0], 0) + 1
    why = ", ".join(f"{n} {r}" for r, n in reasons.items())
    return (f"board {board.spec}: only {len(found)} usable views of {tried} images/frames "
            f"(need at least {MIN_VIEWS}; 15 to 40 are better){': ' + why if why else ''}")


def _warnings(K, std, rms, n_views, coverage, grid, tilts, size, board) -> list[str]:
    out = []
    few = max(1, board.n_corners // 10)          # a tenth of a board: hardly covered
    empty = [(j, i) for j in range(coverage.shape[0]) for i in range(coverage.shape[1])
             if coverage[j, i] < few]
    if empty:
        names = ", ".join(_cell_name(j, i, grid) for j, i in empty)
        out.append(f"poor coverage: fewer than {few} corners in {len(empty)} of {coverage.size} "
                   f"regions of the image ({names}); distortion there is extrapolated: add views "
                   "with the board in those regions, near the edges and corners of the image")
    if n_views < 10:
        out.append(f"only {n_views} views: 15 to 40 views at different positions and tilts give "
                   "a steadier calibration")
    if rms > 1.0:
        out.append(f"RMS reprojection error {rms:.2f} px is high (under 0.5 px is usual): "
                   "check the board's square size is uniform and the board flat, and look at "
                   "the worst views")
    fx, fy = K[0, 0], K[1, 1]
    if std[0] > 0.01 * fx or std[1] > 0.01 * fy:
        out.append(f"focal length uncertain (fx +- {std[0]:.1f} px, {100 * std[0] / fx:.1f} %): "
                   "tilt the board more (30 to 45 degrees) and fill more of the image")
    if max(std[2], std[3]) > 0.02 * max(size):
        out.append(f"principal point uncertain (cx +- {std[2]:.1f} px, cy +- {std[3]:.1f} px): "
                   "add tilted views in every part of the image")
    if len(tilts) and float(np.max(tilts)) < 15:
        out.append(f"every view faces the camera (largest tilt {np.max(tilts):.0f} degrees): "
                   "focal length and distance cannot be told apart; tilt the board 30 to 45 "
                   "degrees in several directions")
    if board.symmetric:
        out.append(f"board {board.cols}x{board.rows}: with COLS + ROWS even the board looks the "
                   "same turned half round; fine for intrinsics, but for a rig calibration use a "
                   "board with one odd and one even count (e.g. 9x6) or a ChArUco board")
    return out


def _no_board_message(board: Board, views: Views, hint_images: list[tuple[str, np.ndarray]]) -> str:
    tried = list(views.tried)
    shown = ", ".join(tried[:8]) + (f", ... ({len(tried)} in all)" if len(tried) > 8 else "")
    refusals = [f"{lab}: {why}" for lab, why in views.rejected if why != "no board found"]
    msg = (f"board {board.spec} not found in any image: found 0 of {len(tried)} "
           f"images/frames tried ({shown})")
    if refusals:
        msg = (f"board {board.spec}: no usable view in {len(tried)} images/frames: "
               + "; ".join(refusals[:5]) + ("; ..." if len(refusals) > 5 else ""))
    hints: dict[str, list[str]] = {}
    for lab, img in hint_images:
        try:
            h = diagnose(board, img)
        except ValueError:
            h = ""
        if h:
            hints.setdefault(h, []).append(lab)
    if hints:
        msg += "; hint: " + "; ".join(f"{h} ({', '.join(labs)})" for h, labs in hints.items())
    kind_help = ("COLSxROWS counts a checkerboard's inner corners: a board of 10 x 7 squares "
                 "is checkerboard:9x6:SQUARE_M" if board.kind == "checkerboard" else
                 "COLSxROWS counts a ChArUco board's squares, and DICT must be its markers' "
                 "dictionary")
    return msg + f". Check the board string ({kind_help}) and that the whole board is in view."


def calibrate_intrinsics(sources, board: Board | str, *, size: tuple[int, int] | None = None,
                         every: int | None = None, max_frames: int = 200, max_views: int = 40,
                         max_blur_px: float = DEFAULT_MAX_BLUR_PX, min_corners: int | None = None,
                         fix_k3: bool = False, fix_aspect_ratio: bool = False,
                         zero_tangent: bool = False, workers: int | None = None,
                         progress: Callable[[int, int | None], None] | None = None
                         ) -> IntrinsicsResult:
    """Calibrate one camera's intrinsics from images or a video of ``board``.

    Parameters
    ----------
    sources : path, sequence of paths, sequence of (H, W, 3) uint8 BGR arrays, or dict
        Images, folders of images, or videos of one camera (see :func:`collect_views`).
    board : Board or str
        ``checkerboard:COLSxROWS:SQUARE_M`` or ``charuco:COLSxROWS:SQUARE_M:MARKER_M:DICT``.
    size : (width, height), optional
        Refuse images of another size.
    every, max_frames
        Video frames examined: every ``every``-th, by default about ``max_frames`` per video.
    max_views : int
        At most this many views are used, chosen for coverage and pose (:func:`select_views`).
    max_blur_px, min_corners
        Detection limits (:func:`hullmocap.calibrate.boards.detect`).
    fix_k3, fix_aspect_ratio, zero_tangent
        Model options (:func:`calibrate_views`).

    Returns
    -------
    IntrinsicsResult
        ``result.camera(name)`` gives the :class:`Camera`.

    Raises
    ------
    ValueError
        The board is found in no image (the message lists what was tried and hints at the
        usual board-string mistakes), images of mixed sizes, fewer than 3 usable views.
    FileNotFoundError
        A source that does not exist.
    """
    board = parse_board(board) if isinstance(board, str) else board
    views = collect_views(sources, board, size=size, every=every, max_frames=max_frames,
                          max_blur_px=max_blur_px, min_corners=min_corners, workers=workers,
                          progress=progress)
    if not views.found:
        raise ValueError(_no_board_message(board, views, list(views.samples)))
    return calibrate_views(views, max_views=max_views, fix_k3=fix_k3,
                           fix_aspect_ratio=fix_aspect_ratio, zero_tangent=zero_tangent)
