"""Calibration boards: board strings, object points, and detection in images.

Board strings (``docs/calibration.md`` section 1, "The board and its string"):

- ``checkerboard:COLSxROWS:SQUARE_M``: COLS x ROWS **inner corners** (OpenCV's checkerboard
  convention; the shared chessboards are ``checkerboard:9x6:0.025``), squares of SQUARE_M metres.
- ``charuco:COLSxROWS:SQUARE_M:MARKER_M:DICT``: COLS x ROWS **squares** (OpenCV's
  ``CharucoBoard``), squares of SQUARE_M and ArUco markers of MARKER_M metres from the predefined
  dictionary DICT (``DICT_4X4_50``, ``DICT_5X5_100``, ...).

Board frame (as OpenCV's object points): x along a row of corners (the COLS direction), y down
the columns, z = x cross y pointing *into* the board, away from the printed side; metres, z = 0
on the board. A checkerboard's corner ``j * COLS + i`` is at ``(i * square, j * square, 0)``; a
ChArUco corner ``j * (COLS - 1) + i`` at ``((i + 1) * square, (j + 1) * square, 0)``.

Corner order of a checkerboard detection is made canonical (OpenCV's own order depends on the
detector and the view): seen from the printed side, x runs left to right and y top to bottom
(the board frame's handedness), and corner 0 is the corner of the *dark* cell, i.e. the square
between corners 0, 1, COLS and COLS + 1 is the darker of the two candidates as seen in the
image. That makes the order the same in every camera that sees the board at once, which a rig
calibration needs. It is unique when COLS + ROWS is odd (9x6, 7x6, 8x5: one count odd, one
even); for a board with COLS + ROWS even the two 180-degree orders look alike and the one whose
corner 0 is nearer the image's top-left is taken (:attr:`Board.symmetric`). A board printed
in inverted polarity is found as well; its "dark" cell is then the other corner, the same way
in every camera. ChArUco corners carry their own ids, so their order is never ambiguous.

Detection (:func:`detect`, :func:`detect_explained`): OpenCV's ``findChessboardCornersSB`` (then
``findChessboardCorners``, each on the image and on its inverse), corners refined by
``cornerSubPix`` with a window scaled to the squares' size in the image; ChArUco through
``cv2.aruco.CharucoDetector`` on the image and its inverse (and OpenCV's pre-4.6 "legacy"
layout for boards with an even number of rows). A detection is refused, with a reason, when
the board is blurred (edges wider than ``max_blur_px``, measured across the squares' edges) or,
for ChArUco, when too few or collinear corners were found.
"""

from __future__ import annotations

import functools
import math
import re
from dataclasses import dataclass, field

import cv2
import numpy as np

__all__ = ["Board", "Detection", "parse_board", "detect", "detect_explained", "diagnose",
           "to_gray", "DEFAULT_MAX_BLUR_PX"]

#: Default limit on the measured edge width (pixels) above which a view counts as blurred.
DEFAULT_MAX_BLUR_PX = 6.0

_CHECKER_RE = re.compile(r"^\s*checkerboard\s*:\s*(\d+)\s*[xX]\s*(\d+)\s*:\s*([^:]+?)\s*$", re.I)
_CHARUCO_RE = re.compile(
    r"^\s*charuco\s*:\s*(\d+)\s*[xX]\s*(\d+)\s*:\s*([^:]+?)\s*:\s*([^:]+?)\s*:\s*([A-Za-z0-9_]+)\s*$",
    re.I)
_EXPECTED = ("expected 'checkerboard:COLSxROWS:SQUARE_M' (inner corners, e.g. "
             "'checkerboard:9x6:0.025') or 'charuco:COLSxROWS:SQUARE_M:MARKER_M:DICT' (squares, e.g. "
             "'charuco:7x5:0.04:0.03:DICT_4X4_50'); sizes in metres")


def _dictionaries() -> dict[str, int]:
    return {n: getattr(cv2.aruco, n) for n in dir(cv2.aruco)
            if n.startswith("DICT_") and isinstance(getattr(cv2.aruco, n), int)}


@functools.lru_cache(maxsize=None)
def _dictionary(name: str):
    return cv2.aruco.getPredefinedDictionary(_dictionaries()[name])


@dataclass(frozen=True)
class Board:
    """A planar calibration board (parse one with :func:`parse_board` / :meth:`Board.parse`).

    Parameters
    ----------
    kind : {"checkerboard", "charuco"}
    cols, rows : int
        Checkerboard: inner corners along x and y; ChArUco: squares along x and y.
    square : float
        Side of a square, metres.
    marker : float or None
        ChArUco only: side of an ArUco marker, metres (< square).
    dictionary : str or None
        ChArUco only: OpenCV predefined dictionary name, e.g. ``"DICT_4X4_50"``.
    """

    kind: str
    cols: int
    rows: int
    square: float
    marker: float | None = None
    dictionary: str | None = None
    _points: np.ndarray = field(init=False, repr=False, compare=False, hash=False)

    def __post_init__(self):
        if self.kind not in ("checkerboard", "charuco"):
            raise ValueError(f"board kind: expected 'checkerboard' or 'charuco', got {self.kind!r}")
        for name in ("cols", "rows"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
                raise ValueError(f"board {name}: expected an integer, got {v!r}")
        low = 3 if self.kind == "checkerboard" else 2
        what = "inner corners" if self.kind == "checkerboard" else "squares"
        if self.cols < low or self.rows < low or self.cols * self.rows < (9 if low == 3 else 6):
            raise ValueError(f"board size: expected at least {low}x{low} {what} "
                             f"({'3x3' if low == 3 else '3x2 or 2x3'} at least), got "
                             f"{self.cols}x{self.rows}")
        _check_length(self.square, "SQUARE_M (square size)")
        if self.kind == "checkerboard":
            if self.marker is not None or self.dictionary is not None:
                raise ValueError("board: a checkerboard has no marker size or dictionary")
        else:
            _check_length(self.marker, "MARKER_M (marker size)")
            if not self.marker < self.square:
                raise ValueError(f"board MARKER_M: expected a marker smaller than the square "
                                 f"({self.square:g} m), got {self.marker:g} m")
            names = _dictionaries()
            if self.dictionary not in names:
                lower = ("h5", "h9", "h10", "h11", "h12")    # AprilTag spellings listed twice
                known = ", ".join(sorted(n for n in names if not n.endswith(lower)))
                raise ValueError(f"board DICT: expected an OpenCV ArUco dictionary ({known}), got "
                                 f"{self.dictionary!r}")
            n_markers = (self.cols * self.rows) // 2
            capacity = _dictionary(self.dictionary).bytesList.shape[0]
            if n_markers > capacity:
                raise ValueError(f"board DICT: a {self.cols}x{self.rows} ChArUco board needs "
                                 f"{n_markers} markers but {self.dictionary} has {capacity}")
        object.__setattr__(self, "cols", int(self.cols))
        object.__setattr__(self, "rows", int(self.rows))
        object.__setattr__(self, "square", float(self.square))
        if self.marker is not None:
            object.__setattr__(self, "marker", float(self.marker))
        pts = self._make_points()
        pts.setflags(write=False)
        object.__setattr__(self, "_points", pts)

    @classmethod
    def parse(cls, text: str) -> "Board":
        """Parse a board string; see :func:`parse_board`."""
        return parse_board(text)

    def _make_points(self) -> np.ndarray:
        gc, gr = self.grid
        off = 0.0 if self.kind == "checkerboard" else self.square
        j, i = np.mgrid[0:gr, 0:gc]
        return np.column_stack([i.ravel() * self.square + off, j.ravel() * self.square + off,
                                np.zeros(gc * gr)])

    @property
    def grid(self) -> tuple[int, int]:
        """(columns, rows) of the corner grid: the inner corners of either kind of board."""
        if self.kind == "checkerboard":
            return self.cols, self.rows
        return self.cols - 1, self.rows - 1

    @property
    def n_corners(self) -> int:
        gc, gr = self.grid
        return gc * gr

    @property
    def object_points(self) -> np.ndarray:
        """(N, 3) float64, metres: every corner in the board frame (z = 0), index = corner id."""
        return self._points

    @property
    def ids(self) -> np.ndarray:
        """(N,) int: the corner ids ``0 .. N-1`` (row by row)."""
        return np.arange(self.n_corners)

    @property
    def symmetric(self) -> bool:
        """True for a checkerboard whose two 180-degree corner orders look alike (COLS + ROWS
        even): corner 0 then cannot be told from the opposite corner (see the module notes)."""
        return self.kind == "checkerboard" and (self.cols + self.rows) % 2 == 0

    @property
    def spec(self) -> str:
        """The board string; ``parse_board(board.spec) == board``."""
        if self.kind == "checkerboard":
            return f"checkerboard:{self.cols}x{self.rows}:{self.square:g}"
        return (f"charuco:{self.cols}x{self.rows}:{self.square:g}:{self.marker:g}:"
                f"{self.dictionary}")

    def __str__(self) -> str:
        return self.spec

    def opencv_board(self, legacy: bool = False):
        """The ``cv2.aruco.CharucoBoard`` of a ChArUco board (``legacy``: OpenCV < 4.6 layout)."""
        if self.kind != "charuco":
            raise ValueError(f"board {self.spec}: not a ChArUco board")
        return _charuco(self.cols, self.rows, self.square, self.marker, self.dictionary, legacy)


def _check_length(v, what: str) -> None:
    ok = isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
    if not ok or not math.isfinite(v) or v <= 0:
        raise ValueError(f"board {what}: expected a positive number of metres, got {v!r}")
    if v > 1.0:
        raise ValueError(f"board {what}: {v:g} m is implausible; sizes are in metres "
                         f"({v:g} mm is {v / 1000:g})")


def parse_board(text: str) -> Board:
    """Parse ``checkerboard:COLSxROWS:SQUARE_M`` or ``charuco:COLSxROWS:SQUARE_M:MARKER_M:DICT``.

    Raises ValueError naming what is expected and what was received.

    >>> parse_board("checkerboard:9x6:0.025").object_points.shape
    (54, 3)
    """
    if not isinstance(text, str):
        raise ValueError(f"board: {_EXPECTED}; got {text!r}")
    m = _CHECKER_RE.match(text)
    kind = "checkerboard"
    if not m:
        m = _CHARUCO_RE.match(text)
        kind = "charuco"
    if not m:
        head = text.strip().split(":")[0].lower()
        hint = ""
        if head == "checkerboard" and text.count(":") != 2:
            hint = " (a checkerboard takes COLSxROWS and SQUARE_M)"
        elif head == "charuco" and text.count(":") != 4:
            hint = " (a ChArUco board takes COLSxROWS, SQUARE_M, MARKER_M and DICT)"
        elif head not in ("checkerboard", "charuco"):
            hint = f" (unknown kind {head!r})"
        raise ValueError(f"board: {_EXPECTED}; got {text!r}{hint}")
    cols, rows = int(m.group(1)), int(m.group(2))
    fields = ("SQUARE_M",) if kind == "checkerboard" else ("SQUARE_M", "MARKER_M")
    sizes = []
    for g, what in zip(m.groups()[2:], fields):
        try:
            sizes.append(float(g))
        except ValueError:
            raise ValueError(f"board {what}: expected a number of metres, got {g!r} in "
                             f"{text!r}") from None
    if kind == "checkerboard":
        return Board("checkerboard", cols, rows, sizes[0])
    dname = m.group(5).upper()
    return Board("charuco", cols, rows, sizes[0], sizes[1], dname)


@functools.lru_cache(maxsize=32)
def _charuco(cols, rows, square, marker, dname, legacy):
    b = cv2.aruco.CharucoBoard((cols, rows), square, marker, _dictionary(dname))
    if legacy:
        b.setLegacyPattern(True)
    return b


@functools.lru_cache(maxsize=32)
def _charuco_detector(cols, rows, square, marker, dname, legacy):
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    return cv2.aruco.CharucoDetector(_charuco(cols, rows, square, marker, dname, legacy),
                                     cv2.aruco.CharucoParameters(), params)


@dataclass(frozen=True, eq=False)
class Detection:
    """A board found in one image.

    Attributes
    ----------
    corners : (N, 2) float64, pixels
        Corner positions (u, v), origin at the centre of the top-left pixel.
    ids : (N,) int
        Corner ids: ``board.object_points[ids]`` are the matching board points.
    image_size : (int, int)
        ``(width, height)`` of the image.
    method : str
        ``"sb"``, ``"classic"`` (checkerboard detectors) or ``"charuco"``, ``"charuco-legacy"``.
    inverted : bool
        True when the board was found in the inverted image (a ChArUco board printed in inverse
        polarity; a checkerboard detector may find an inverted print without it).
    blur_px : float
        Measured edge width in pixels (the larger of the two edge directions; a sharp board
        gives about 2, a Gaussian blur of sigma s about 2.5 s).
    """

    corners: np.ndarray
    ids: np.ndarray
    image_size: tuple[int, int]
    method: str
    inverted: bool
    blur_px: float

    def object_points(self, board: Board) -> np.ndarray:
        """(N, 3) board points of the detected corners, metres."""
        return board.object_points[self.ids]

    def __len__(self) -> int:
        return len(self.ids)


def to_gray(image, label: str = "image") -> np.ndarray:
    """An 8-bit grey image from an (H, W), (H, W, 1), (H, W, 3) BGR or (H, W, 4) BGRA array
    (uint8, or uint16 scaled to 8 bits); ValueError naming ``label`` otherwise."""
    if not isinstance(image, np.ndarray):
        raise ValueError(f"{label}: expected an image array (H, W) or (H, W, 3), got "
                         f"{type(image).__name__}")
    if image.dtype == np.uint16:
        image = (image >> 8).astype(np.uint8)
    if image.dtype != np.uint8:
        raise ValueError(f"{label}: expected a uint8 image, got dtype {image.dtype}")
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if image.ndim == 2:
        gray = image
    elif image.ndim == 3 and image.shape[2] in (3, 4):
        gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY if image.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
    else:
        raise ValueError(f"{label}: expected shape (H, W) or (H, W, 3), got {image.shape}")
    if gray.shape[0] < 16 or gray.shape[1] < 16:
        raise ValueError(f"{label}: image of {gray.shape[1]}x{gray.shape[0]} pixels is too small")
    return np.ascontiguousarray(gray)


def detect(board: Board, image, *, max_blur_px: float = DEFAULT_MAX_BLUR_PX,
           min_corners: int | None = None) -> Detection | None:
    """Find ``board`` in ``image``; None when it is not found or the detection is refused.

    Parameters
    ----------
    board : Board
    image : (H, W, 3) uint8 BGR or (H, W) uint8 array
    max_blur_px : float
        Refuse a detection whose edges are wider than this (pixels); ``inf`` disables the test.
    min_corners : int, optional
        ChArUco only: refuse views with fewer corners (default: a quarter of the board's
        corners, at least 6).

    See :func:`detect_explained` for the reason of a refusal.
    """
    return detect_explained(board, image, max_blur_px=max_blur_px, min_corners=min_corners)[0]


def detect_explained(board: Board, image, *, max_blur_px: float = DEFAULT_MAX_BLUR_PX,
                     min_corners: int | None = None) -> tuple[Detection | None, str]:
    """Like :func:`detect`, but returns ``(detection, "")`` or ``(None, reason)``."""
    if not isinstance(board, Board):
        raise ValueError(f"board: expected a Board (parse_board('checkerboard:9x6:0.025')), got "
                         f"{board!r}")
    gray = to_gray(image)
    if board.kind == "checkerboard":
        found = _find_checkerboard(gray, board)
        if found is None:
            return None, "no board found"
        corners, method, inverted = found
        ids = board.ids
    else:
        need = min_corners if min_corners is not None else max(6, board.n_corners // 4)
        found = _find_charuco(gray, board, need)
        if found is None:
            return None, "no board found"
        corners, ids, method, inverted = found
        if len(ids) < need:
            return None, (f"partial board: {len(ids)} of {board.n_corners} ChArUco corners "
                          f"(need {need})")
        gc = board.grid[0]
        if len(np.unique(ids // gc)) < 2 or len(np.unique(ids % gc)) < 2:
            return None, f"partial board: the {len(ids)} ChArUco corners found lie on one line"
    rc = np.column_stack([ids // board.grid[0], ids % board.grid[0]])
    blur = _edge_width(gray, corners, rc, _edge_reach(board))
    if not blur <= max_blur_px:
        return None, f"blurred: edges {blur:.1f} px wide (limit {max_blur_px:g} px)"
    h, w = gray.shape
    det = Detection(corners, np.asarray(ids, dtype=np.int64), (w, h), method, inverted, blur)
    for a in (det.corners, det.ids):
        a.setflags(write=False)
    return det, ""


# ---------------------------------------------------------------- checkerboards

def _find_checkerboard(gray: np.ndarray, board: Board):
    size = (board.cols, board.rows)
    n = board.n_corners
    # SB on the plain image first: with CALIB_CB_NORMALIZE_IMAGE it misses small boards in
    # otherwise clean frames (most boards under ~150 px wide in the synthetic ring captures)
    attempts = (("sb", False, 0), ("sb", False, cv2.CALIB_CB_NORMALIZE_IMAGE),
                ("sb", True, cv2.CALIB_CB_NORMALIZE_IMAGE), ("classic", False, 0), ("classic", True, 0))
    for method, inverted, normalize in attempts:
        img = 255 - gray if inverted else gray
        try:
            if method == "sb":
                ok, c = cv2.findChessboardCornersSB(img, size, flags=normalize | cv2.CALIB_CB_ACCURACY)
            else:
                ok, c = cv2.findChessboardCorners(
                    img, size, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
                    | cv2.CALIB_CB_FAST_CHECK)
        except cv2.error:
            ok, c = False, None
        if ok and c is not None and len(c) == n:
            c = _canonical_order(gray, c.reshape(-1, 2).astype(np.float64), board)
            return _refine(gray, c, board), method, inverted
    return None


def _canonical_order(gray: np.ndarray, c: np.ndarray, board: Board) -> np.ndarray:
    """Reorder checkerboard corners (N, 2): x left to right, y top to bottom as seen, corner 0
    at the dark cell (see the module notes)."""
    g = c.reshape(board.rows, board.cols, 2)
    dx = (g[:, 1:] - g[:, :-1]).mean(axis=(0, 1))
    dy = (g[1:, :] - g[:-1, :]).mean(axis=(0, 1))
    if dx[0] * dy[1] - dx[1] * dy[0] < 0:       # seen mirrored: flip the rows' direction
        g = g[:, ::-1]
    if board.symmetric:
        flip = g[-1, -1].sum() < g[0, 0].sum()  # corner 0 nearer the image's top-left
    else:
        first, last = g[:2, :2].reshape(-1, 2).mean(0), g[-2:, -2:].reshape(-1, 2).mean(0)
        flip = _mean_near(gray, last, g) < _mean_near(gray, first, g)
    if flip:
        g = g[::-1, ::-1]
    return np.ascontiguousarray(g.reshape(-1, 2))


def _mean_near(gray: np.ndarray, p: np.ndarray, g: np.ndarray) -> float:
    """Mean intensity in a small square around p, a fifth of a square's side."""
    side = np.linalg.norm(g[0, 1] - g[0, 0])
    r = max(1, int(0.2 * side))
    x, y = int(round(p[0])), int(round(p[1]))
    h, w = gray.shape
    patch = gray[max(0, y - r): min(h, y + r + 1), max(0, x - r): min(w, x + r + 1)]
    return float(patch.mean()) if patch.size else 0.0


def _spacing(corners: np.ndarray, rc: np.ndarray) -> np.ndarray:
    """Distance from each corner to its nearest grid neighbour (N,), pixels (inf if none)."""
    index = {(int(r), int(c)): i for i, (r, c) in enumerate(rc)}
    out = np.full(len(corners), np.inf)
    for i, (r, c) in enumerate(rc):
        for dr, dc in ((0, 1), (1, 0), (0, -1), (-1, 0)):
            j = index.get((int(r) + dr, int(c) + dc))
            if j is not None:
                out[i] = min(out[i], float(np.linalg.norm(corners[j] - corners[i])))
    return out


def _refine(gray: np.ndarray, c: np.ndarray, board: Board) -> np.ndarray:
    """cornerSubPix with a half-window of 0.3 of the smallest square side in the image (2..11 px).

    A fixed 11 px half-window (OpenCV's samples) reaches into neighbouring squares where they are
    small or foreshortened and pulls corners off by pixels (OpenCV's own reference calibration of
    the shared chessboards has a 1.2 px view from that); 0.3 of the side stays inside the four
    squares around a corner.
    """
    gc, gr = board.grid
    rc = np.column_stack(np.divmod(np.arange(len(c)), gc))
    side = float(np.min(_spacing(c, rc)))
    half = int(np.clip(round(0.3 * side), 2, 11))
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 50, 1e-3)
    try:
        out = cv2.cornerSubPix(gray, c.astype(np.float32).reshape(-1, 1, 2), (half, half),
                               (-1, -1), crit).reshape(-1, 2).astype(np.float64)
    except cv2.error:
        return c
    moved = np.linalg.norm(out - c, axis=1) > max(1.0, 0.25 * side)
    out[moved] = c[moved]        # a corner that jumped: keep the detector's estimate
    return out


# ---------------------------------------------------------------- ChArUco

def _charuco_try(gray, board: Board, legacy: bool):
    det = _charuco_detector(board.cols, board.rows, board.square, board.marker,
                            board.dictionary, legacy)
    try:
        cc, ci, mc, mi = det.detectBoard(gray)
    except cv2.error:
        return None, 0
    n_markers = 0 if mi is None else len(mi)
    if ci is None or len(ci) == 0:
        return None, n_markers
    return (cc.reshape(-1, 2).astype(np.float64), ci.ravel().astype(np.int64)), n_markers


def _find_charuco(gray: np.ndarray, board: Board, need: int):
    best = None
    variants = [(False, False), (True, False)]
    if board.rows % 2 == 0:
        variants += [(False, True), (True, True)]
    for inverted, legacy in variants:
        img = 255 - gray if inverted else gray
        found, _ = _charuco_try(img, board, legacy)
        if found is not None and (best is None or len(found[1]) > len(best[1])):
            best = (found[0], found[1], "charuco-legacy" if legacy else "charuco", inverted)
        if best is not None and len(best[1]) >= need:
            break
    if best is None:
        return None
    order = np.argsort(best[1])
    return best[0][order], best[1][order], best[2], best[3]


# ---------------------------------------------------------------- blur

def _edge_reach(board: Board) -> float:
    """How far across an edge, as a fraction of the square's side, the profile may reach while
    staying on plain black or white (ChArUco: inside the white margin around a marker)."""
    if board.kind == "checkerboard":
        return 0.35
    return float(min(0.35, 0.8 * (1 - board.marker / board.square) / 2))


def _edge_width(gray: np.ndarray, corners: np.ndarray, rc: np.ndarray, reach: float) -> float:
    """Width of the board's edges in pixels: contrast / steepest slope across each edge between
    neighbouring corners (a ramp's width; ~2.5 sigma for a Gaussian blur), median per edge
    direction, the larger of the two directions (motion blur widens one direction)."""
    index = {(int(r), int(c)): i for i, (r, c) in enumerate(rc)}
    contrast = _contrast(gray, corners)
    if contrast <= 0:
        return float("inf")
    g = gray.astype(np.float32)
    widths = []
    for dr, dc in ((0, 1), (1, 0)):
        pairs = [(i, index[(int(r) + dr, int(c) + dc)]) for i, (r, c) in enumerate(rc)
                 if (int(r) + dr, int(c) + dc) in index]
        if not pairs:
            continue
        p, q = corners[[a for a, _ in pairs]], corners[[b for _, b in pairs]]
        d = q - p
        s = np.linalg.norm(d, axis=1)
        e = d / s[:, None]
        n = np.column_stack([-e[:, 1], e[:, 0]])
        m = (p + q) / 2
        half = np.maximum(1.5, reach * s)                            # (M,)
        k = 33
        t = np.linspace(-1, 1, k)[None, :] * half[:, None]           # (M, K)
        tau = np.array([-0.15, -0.075, 0.0, 0.075, 0.15])[None, :] * s[:, None]  # (M, T)
        pts = (m[:, None, None, :] + tau[:, :, None, None] * e[:, None, None, :]
               + t[:, None, :, None] * n[:, None, None, :])           # (M, T, K, 2)
        mx = np.ascontiguousarray(pts[..., 0].reshape(-1, k), dtype=np.float32)
        my = np.ascontiguousarray(pts[..., 1].reshape(-1, k), dtype=np.float32)
        prof = cv2.remap(g, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        prof = prof.reshape(len(pairs), -1, k).mean(axis=1)          # (M, K)
        dt = 2 * half / (k - 1)
        step = np.maximum(1, np.round(1.0 / dt).astype(int))         # slope over about 1 px
        slopes = np.array([np.abs(pr[st:] - pr[:-st]).max() / (st * h) if st < k else 0.0
                           for pr, st, h in zip(prof, step, dt)])
        with np.errstate(divide="ignore"):
            widths.append(float(np.median(contrast / slopes)))
    return max(widths) if widths else float("inf")


def _contrast(gray: np.ndarray, corners: np.ndarray) -> float:
    """Black-to-white range on the board: 95th minus 5th percentile inside the corners' hull."""
    hull = cv2.convexHull(corners.astype(np.float32)).reshape(-1, 2)
    x0, y0 = np.floor(hull.min(0)).astype(int)
    x1, y1 = np.ceil(hull.max(0)).astype(int) + 1
    h, w = gray.shape
    x0, y0, x1, y1 = max(0, x0), max(0, y0), min(w, x1), min(h, y1)
    if x1 - x0 < 2 or y1 - y0 < 2:
        return 0.0
    mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
    cv2.fillConvexPoly(mask, np.round(hull - [x0, y0]).astype(np.int32), 1)
    vals = gray[y0:y1, x0:x1][mask > 0]
    if vals.size < 4:
        return 0.0
    lo, hi = np.percentile(vals, [5, 95])
    return float(hi - lo)


# ---------------------------------------------------------------- diagnosis

_FAMILIES = ("DICT_4X4_1000", "DICT_5X5_1000", "DICT_6X6_1000", "DICT_7X7_1000",
             "DICT_ARUCO_ORIGINAL", "DICT_APRILTAG_36h11")


def _markers(gray: np.ndarray, dname: str) -> np.ndarray:
    det = cv2.aruco.ArucoDetector(_dictionary(dname), cv2.aruco.DetectorParameters())
    best = np.zeros(0, int)
    for img in (gray, 255 - gray):
        try:
            _, ids, _ = det.detectMarkers(img)
        except cv2.error:
            continue
        if ids is not None and len(ids) > len(best):
            best = ids.ravel()
    return best


def _smallest_dict(family: str, max_id: int) -> str:
    if not family.endswith("_1000"):
        return family
    for n in (50, 100, 250, 1000):
        if max_id < n:
            return family.replace("_1000", f"_{n}")
    return family


def diagnose(board: Board, image) -> str:
    """A hint for a board that :func:`detect` does not find in ``image`` ("" when none).

    Tries the usual mistakes: squares counted instead of inner corners (or the reverse), a
    ChArUco board given as a checkerboard (or the reverse), another ArUco dictionary, COLS and
    ROWS swapped on a ChArUco board.
    """
    gray = to_gray(image)
    if board.kind == "checkerboard":
        flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_FAST_CHECK
        for dc in (1, -1):              # a sub-board of a larger one is found too: larger first
            size = (board.cols + dc, board.rows + dc)
            if min(size) < 3:
                continue
            for img in (gray, 255 - gray):
                try:
                    ok, _ = cv2.findChessboardCorners(img, size, flags=flags)
                except cv2.error:
                    ok = False
                if ok:
                    what = ("COLSxROWS counts inner corners, one fewer than squares along each side"
                            if dc < 0 else "COLSxROWS counts inner corners")
                    return f"a checkerboard:{size[0]}x{size[1]} board is in the image ({what})"
        for fam in _FAMILIES[:4]:
            ids = _markers(gray, fam)
            if len(ids) >= 2:
                return (f"the image shows {len(ids)} ArUco markers of {_smallest_dict(fam, ids.max())}"
                        f": a ChArUco board? (charuco:COLSxROWS:SQUARE_M:MARKER_M:DICT, squares)")
        return ""
    ids = _markers(gray, board.dictionary)
    if len(ids) == 0:
        for fam in _FAMILIES:
            found = _markers(gray, fam)
            if len(found) >= 2:
                return (f"no {board.dictionary} markers, but {len(found)} markers of "
                        f"{_smallest_dict(fam, found.max())}: check DICT")
        size = (board.cols - 1, board.rows - 1)
        try:
            ok, _ = cv2.findChessboardCornersSB(gray, size)
        except cv2.error:
            ok = False
        if ok:
            return (f"no markers, but a plain checkerboard:{size[0]}x{size[1]}"
                    f" (inner corners) is in the image")
        return f"no ArUco markers of {board.dictionary} in the image"
    swapped = Board("charuco", board.rows, board.cols, board.square, board.marker, board.dictionary)
    found = _find_charuco(gray, swapped, 6)
    if found is not None and len(found[1]) >= 6:
        return (f"{len(ids)} {board.dictionary} markers seen; the board reads as "
                f"charuco:{board.rows}x{board.cols} (COLS and ROWS swapped?)")
    hint = f"{len(ids)} {board.dictionary} markers seen (ids {ids.min()}..{ids.max()}) but no corners"
    if ids.max() >= (board.cols * board.rows) // 2:
        hint += (f"; ids beyond the {(board.cols * board.rows) // 2} markers of a "
                 f"{board.cols}x{board.rows} board: check COLSxROWS (squares)")
    return hint
