"""Fitting the two-layer skeleton (:mod:`hullmocap.skeleton.model`) to one frame's visual hull and
tracked head, hands and feet, using the fit of the previous frame (paper section 7).

Per frame: the torso orientation from a PCA of the hull voxels in a cylinder about the spine
as placed at t-1 (7.1); layer 1 rooted at the tracked head, shoulders and pelvis rigid in the
torso frame, the layer-1 limbs running to the tracked hands and feet (7.2); layer 2, per limb
``phi`` by the cosine theorem and ``rho`` by sampling ``match(rho) = n^4`` over an interval
about rho(t-1) (7.3). ``mode="paper"`` does exactly that; ``mode="improved"`` (the default)
switches on the improvements of ``IMPROVED_DEFAULTS``, each a separate :class:`FitConfig`
switch (``pelvis_from_hull`` and ``pelvis_yaw_from_hull`` exist but are off).

Positions are world metres (Z up), rotations (3, 3) world_from_body frames, angles radians
(the settings' angles in degrees); joints in the standard 15-joint order
(docs/conventions.md). The joints written out are a rigid skeleton, so ``joints.npz`` and
``motion.bvh`` agree exactly. What each step and switch does: docs/fitting.md, "The fit, per
frame" and "Improved mode"; why each setting, with the figures: its "Why these settings".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

import numpy as np

from hullmocap.fileio import check_state_fields
from hullmocap.hull.grid import VoxelGrid
from hullmocap.skeleton.body import BodyDims
from hullmocap.skeleton.joints import FEATURE_INDEX, FOOT_FEATURES, HAND_FEATURES
from hullmocap.skeleton.joints import JOINT_INDEX as JI
from hullmocap.skeleton.model import (
    ARMS,
    LEGS,
    LIMB_JOINT_INDEX,
    UP,
    LimbPose,
    cross,
    cylinder_offsets,
    elbow_circle,
    limb_lengths,
    limb_radii,
    limb_reference,
    limb_samples,
    normalize,
    place_limb,
    rho_of_middle,
)
from hullmocap.skeleton.sample_counts import (
    NO_EXCLUSION,
    points_inside,
    turned_counts,
    turning_parts,
)
from hullmocap.validate import nested_settings

from .flags import (
    FLAG_EMPTY_HULL,
    FLAG_FEATURE_MISSING,
    FLAG_FEET_FROM_HULL,
    FLAG_HAND_OUT_OF_REACH,
    FLAG_LOW_SCORE,
    FLAG_RHO_CARRIED,
)
from .hull_feet import HullFeet, HullFeetSettings
from .smoothing import OneEuroFilter

MODES = ("paper", "improved")
FEET = list(FOOT_FEATURES)
HANDS = list(HAND_FEATURES)
#: a foot the hull moved farther than this (m, about a foot's length) from its tracked position
#: is passed back to the trackers (``SkeletonFitter.relocated``): a tracker on the other foot,
#: not one a few centimetres off on a merged blob (docs/fitting.md, "Why these settings")
RELOCATE_M = 0.20
IMPROVEMENTS = ("neck_on_axis", "pelvis_follows_torso", "ankle_model", "torso_exclusion",
                "wide_search", "feet_from_hull", "shoulder_reach", "hands_in_reach", "guide_trackers",
                "smooth_features", "steady_shoulder_line",
                "pelvis_from_hull", "pelvis_yaw_from_hull")
#: the improvements that improved mode switches on by default (docs/fitting.md measures each,
#: and why pelvis_from_hull and pelvis_yaw_from_hull are off: "Why these settings")
IMPROVED_DEFAULTS = tuple(k for k in IMPROVEMENTS if k not in ("pelvis_from_hull", "pelvis_yaw_from_hull"))


@dataclass(frozen=True)
class FitConfig:
    """Skeleton-fitting settings (``[fit]`` of config.toml). Angles in degrees.

    An improvement left at ``None`` follows the mode (off in ``paper``; in ``improved``, on
    when it is in IMPROVED_DEFAULTS)."""

    mode: str = "improved"
    samples: int = 64                # cylinder samples per limb structure (both segments)
    angles: int = 16                 # nu: rho values sampled per limb and frame
    search_deg: float = 30.0         # s: half-width of the rho search interval
    straight: float = 0.98           # layer-1 length / full limb length above which rho is carried
    torso_margin: float = 1.25       # torso cylinder radius = radii.torso * this
    min_torso_voxels: int = 20       # fewer torso voxels: keep the previous torso frame
    sample_radius: float = 0.8       # cylinder samples fill this fraction of each limb radius
    wide_below: float = 0.9          # wide_search: best share of samples inside that triggers it
    wide_margin: float = 0.1         # ... and its result taken only if it matches this share more
    wide_min_radius: float = 0.06    # ... only where the elbow circle is this wide (m): a nearly
    #                                  straight limb's rho hardly moves the samples
    low_score: float = 0.5           # share of samples inside below which a limb is flagged
    shoulder_shift: float = 0.06     # shoulder_reach: a shoulder moves at most this far (m)
    #                                  toward a hand out of reach
    smooth_min_cutoff: float = 8.0   # smooth_features: One Euro cutoff at rest (Hz) ...
    smooth_beta: float = 20.0        # ... plus this much per m/s of the feature's speed
    pelvis_slab: float = 0.05        # pelvis_from_hull: half-height (m) of the hip cross-section
    reach_margin: float = 0.15       # hands_in_reach: a hand this far (m) beyond the arm's reach
    #                                  of its shoulder is not the hand
    floor_height: float = 0.07       # ankle_model: foot centre below this (m) counts as flat on the floor
    elongation_low: float = 0.10     # steady_shoulder_line: a torso cross-section elongated less than
    elongation_high: float = 0.20    # ... this keeps the previous shoulder line, more than this takes the PCA's
    feet: HullFeetSettings = field(default_factory=HullFeetSettings)  # feet_from_hull: [fit.feet]
    neck_on_axis: bool | None = None
    pelvis_follows_torso: bool | None = None
    ankle_model: bool | None = None
    torso_exclusion: bool | None = None
    wide_search: bool | None = None
    feet_from_hull: bool | None = None
    shoulder_reach: bool | None = None
    hands_in_reach: bool | None = None
    guide_trackers: bool | None = None
    smooth_features: bool | None = None
    steady_shoulder_line: bool | None = None
    pelvis_from_hull: bool | None = None
    pelvis_yaw_from_hull: bool | None = None

    def __post_init__(self):
        nested_settings(self, "feet", HullFeetSettings, "fit.feet")       # [fit.feet]
        if self.mode not in MODES:
            raise ValueError(f"fit mode: expected one of {MODES}, got {self.mode!r}")
        for name, low in (("samples", 2), ("angles", 1), ("min_torso_voxels", 3)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise ValueError(f"fit {name}: expected an integer >= {low}, got {v!r}")
        for name, lo, hi in (("search_deg", 0.0, 180.0), ("straight", 0.5, 1.0),
                             ("torso_margin", 0.5, 3.0), ("sample_radius", 0.0, 1.0),
                             ("wide_below", 0.0, 1.0), ("low_score", 0.0, 1.0),
                             ("floor_height", 0.0, 1.0), ("wide_min_radius", 0.0, 1.0),
                             ("wide_margin", 0.0, 1.0), ("shoulder_shift", 0.0, 0.5),
                             ("smooth_min_cutoff", 0.01, 1000.0), ("smooth_beta", 0.0, 1e4),
                             ("pelvis_slab", 0.01, 0.5), ("reach_margin", 0.0, 2.0),
                             ("elongation_low", -1.0, 1.0), ("elongation_high", -1.0, 1.0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not lo <= v <= hi:
                raise ValueError(f"fit {name}: expected a number in [{lo}, {hi}], got {v!r}")
        if not self.elongation_low < self.elongation_high:
            raise ValueError(f"fit elongation_low ({self.elongation_low}) must be below elongation_high "
                             f"({self.elongation_high})")
        for name in IMPROVEMENTS:
            v = getattr(self, name)
            if v is not None and not isinstance(v, bool):
                raise ValueError(f"fit {name}: expected true, false or unset, got {v!r}")

    def uses(self, improvement: str) -> bool:
        """Whether ``improvement`` (one of IMPROVEMENTS) is on."""
        v = getattr(self, improvement)
        return (self.mode == "improved" and improvement in IMPROVED_DEFAULTS) if v is None else v

    def resolved(self) -> "FitConfig":
        """The same configuration with every improvement set explicitly (for config.toml)."""
        return replace(self, **{k: self.uses(k) for k in IMPROVEMENTS})


@dataclass
class FitState:
    """What the fit carries from frame to frame (checkpointed by the runner).

    ``torso``, ``pelvis`` (3, 3) world_from_body frames; ``neck`` (3,) metres; ``rho`` (4,)
    radians."""

    torso: np.ndarray
    pelvis: np.ndarray
    neck: np.ndarray
    rho: np.ndarray

    def copy(self) -> "FitState":
        return FitState(*(getattr(self, f.name).copy() for f in fields(self)))


@dataclass
class FrameFit:
    """One fitted frame.

    ``positions`` (15, 3) standard joints, metres; ``spine`` (3,) the BVH Spine joint (the
    root of the one rigid spine bone: the pelvis); ``torso``, ``pelvis`` (3, 3) frames; ``hinges`` (4, 3) unit elbow/knee axes;
    ``phi``, ``rho``, ``score`` (4,): flexion and rho in radians, share of cylinder samples
    inside the hull; ``flags`` int bit field (FLAG_*)."""

    positions: np.ndarray
    spine: np.ndarray
    torso: np.ndarray
    pelvis: np.ndarray
    hinges: np.ndarray
    phi: np.ndarray
    rho: np.ndarray
    score: np.ndarray
    flags: int = 0
    torso_voxels: int = 0


def body_frame(right: np.ndarray, up: np.ndarray) -> np.ndarray:
    """The frame (3, 3) with columns right, forward, up from an up (3,) and a rough right (3,)
    (made orthogonal to up)."""
    up = normalize(up)
    right = normalize(right - (right @ up) * up)
    return np.stack([right, cross(up, right), up], 1)


class Occupancy:
    """Fast point-in-hull lookups on one frame's occupancy (X, Y, Z) bool of ``grid``."""

    def __init__(self, grid: VoxelGrid, occupancy: np.ndarray):
        self.grid = grid
        self.occ = occupancy
        self.flat = occupancy.reshape(-1)
        self.origin = np.asarray(grid.origin, float)
        self.size = float(grid.voxel_size)
        self.shape = np.asarray(grid.shape)
        self.strides = np.array([grid.shape[1] * grid.shape[2], grid.shape[2], 1])

    def inside(self, points: np.ndarray) -> np.ndarray:
        """(...,) bool: points (..., 3) that fall in an occupied voxel."""
        ijk = np.floor((points - self.origin) / self.size).astype(np.int64)
        ok = np.all((ijk >= 0) & (ijk < self.shape), axis=-1)
        idx = np.where(ok, ijk @ self.strides, 0)
        return ok & self.flat[idx]

    def points_in_box(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Centres (N, 3) of occupied voxels whose indices lie in the box [lo, hi] metres."""
        a = np.clip(np.floor((lo - self.origin) / self.size).astype(int), 0, self.shape)
        b = np.clip(np.ceil((hi - self.origin) / self.size).astype(int) + 1, 0, self.shape)
        sub = self.occ[a[0]:b[0], a[1]:b[1], a[2]:b[2]]
        ijk = np.argwhere(sub) + a
        return self.origin + (ijk + 0.5) * self.size


class _Turning:
    """A limb's cylinder samples turned about its layer-1 axis: ``counts(xi, occ)`` gives the
    samples inside the hull at every angle of ``xi`` (A,) from one placement at rho = 0."""

    def __init__(self, pose: LimbPose, radii, pattern: np.ndarray):
        self.root = pose.root
        self.along, self.perp, self.side = turning_parts(limb_samples(pose, radii, pattern), pose.root, pose.end)

    def counts(self, xi: np.ndarray, occ: "Occupancy", exclude: "_Cylinder | None" = None) -> np.ndarray:
        """(A,) int (one compiled pass, :mod:`hullmocap.skeleton.sample_counts`; the numpy form is
        the tests' oracle, ``tests/oracles/fit.py``)."""
        return turned_counts(self.root, self.along, self.perp, self.side, xi, occ.flat, occ.origin,
                             occ.size, occ.shape, NO_EXCLUSION if exclude is None else exclude.packed)


def _turn_toward(prev: np.ndarray, new: np.ndarray, up: np.ndarray, share: float) -> np.ndarray:
    """The unit direction ``share`` (0..1) of the way from ``prev`` (3,), laid onto the plane
    across ``up`` (3,) unit, to ``new`` (3,) unit and in that plane, turning about ``up``."""
    start = prev - float(prev @ up) * up
    norm = math.sqrt(float(start @ start))
    if norm < 1e-9:
        return new
    start = start / norm
    side = np.array([up[1] * start[2] - up[2] * start[1], up[2] * start[0] - up[0] * start[2],
                     up[0] * start[1] - up[1] * start[0]])             # up x start (np.cross is slow)
    angle = share * math.atan2(float(new @ side), float(start @ new))
    return math.cos(angle) * start + math.sin(angle) * side


class _Cylinder:
    """A solid cylinder from ``top`` to ``bottom`` (3,) of ``radius`` metres."""

    def __init__(self, top: np.ndarray, bottom: np.ndarray, radius: float):
        axis = bottom - top
        self.length = float(np.linalg.norm(axis))
        self.top, self.axis, self.r2 = top, axis / self.length, radius * radius
        self.packed = np.array([*top, *self.axis, self.length, self.r2])     # for sample_counts

    def contains(self, pts: np.ndarray) -> np.ndarray:
        rel = pts - self.top
        t = rel @ self.axis
        perp = rel - t[..., None] * self.axis
        return (t >= 0) & (t <= self.length) & (np.einsum("...i,...i->...", perp, perp) <= self.r2)


@dataclass(frozen=True)
class GivenInputs:
    """Measurements of one frame replaced by given values (:meth:`SkeletonFitter.fit_given`):
    ``torso`` (frame (3, 3), a point (3,) of the spine axis, metres) instead of the torso PCA;
    ``middles`` (4, 3) metres, true elbows and knees: each limb takes the rho that puts its
    elbow/knee nearest them instead of the search; ``rho`` (4,) radians, each limb's rho set
    directly. None: measured as usual."""

    torso: tuple | None = None
    middles: np.ndarray | None = None
    rho: np.ndarray | None = None


#: nothing given: every input measured
NOTHING_GIVEN = GivenInputs()


class SkeletonFitter:
    """Fits the two-layer skeleton frame by frame (module docstring).

    ``start(features, occupancy)`` on the initialization frame, then ``fit(features,
    occupancy)`` on each following frame. ``features``: (5, 3) metres in FEATURE_NAMES order
    (NaN rows for a feature that could not be triangulated: its previous position is used and
    the frame flagged); ``occupancy``: (X, Y, Z) bool on ``grid``; ``rate``: the capture's
    frames per second (``smooth_features`` filters in time).
    """

    def __init__(self, dims: BodyDims, grid: VoxelGrid, config: FitConfig = FitConfig(), rate: float = 30.0):
        self.dims, self.grid, self.config = dims, grid, config
        self.lengths = limb_lengths(dims)
        self.radii = limb_radii(dims) * config.sample_radius
        self.pattern = cylinder_offsets(config.samples)
        s = config.search_deg * math.pi / 180
        self.offsets = np.linspace(-s, s, config.angles) if config.angles > 1 else np.zeros(1)
        self.state: FitState | None = None
        self._last_features: np.ndarray | None = None
        self._feet = HullFeet(grid, dims.height, config.feet) if config.uses("feet_from_hull") else None
        #: after each fit: features (5, 3) the fit put elsewhere than tracked, for the pipeline
        #: to pass back to the trackers (NaN rows elsewhere): feet the hull moved more than
        #: RELOCATE_M, hands out of reach carried with their shoulders
        self.relocated = np.full((5, 3), np.nan)
        self._last_positions: np.ndarray | None = None    # the previous frame's joints (15, 3)
        self._smooth = (OneEuroFilter(rate, config.smooth_min_cutoff, config.smooth_beta)
                        if config.uses("smooth_features") else None)
        self._missing = False      # the last frame had a feature missing

    #: attributes carried from frame to frame (:meth:`checkpoint_state`); the rest is rebuilt
    #: from the body, the grid and the configuration
    CARRIED = ("state", "_last_features", "relocated", "_last_positions", "_missing", "_feet", "_smooth")
    REBUILT = ("dims", "grid", "config", "lengths", "radii", "pattern", "offsets")

    def checkpoint_state(self) -> dict:
        """What the fit carries from frame to frame as plain data: ``state`` (the
        :class:`FitState`'s fields, or None before :meth:`start`), ``last_features`` (5, 3),
        ``relocated`` (5, 3), ``last_positions`` (15, 3) m (None before the first frame),
        ``missing``, ``feet`` (:meth:`HullFeet.checkpoint_state`, None without
        feet_from_hull), ``smooth`` (the feature filter's, None without smooth_features)."""
        check_state_fields(self, self.CARRIED, self.REBUILT)
        s = self.state
        return {"state": None if s is None else {f.name: getattr(s, f.name) for f in fields(s)},
                "last_features": self._last_features, "relocated": self.relocated,
                "last_positions": self._last_positions, "missing": self._missing,
                "feet": None if self._feet is None else self._feet.checkpoint_state(),
                "smooth": None if self._smooth is None else self._smooth.checkpoint_state()}

    def load_checkpoint_state(self, state: dict) -> None:
        """Take up :meth:`checkpoint_state`'s ``state`` (of a fitter with this body, grid and
        configuration); ValueError when it does not fit this configuration."""
        if (state["feet"] is None) != (self._feet is None) or (state["smooth"] is None) != (self._smooth is None):
            raise ValueError("checkpoint: the fitter's state is of another fit configuration")
        self.state = None if state["state"] is None else FitState(**state["state"])
        self._last_features, self.relocated = state["last_features"], state["relocated"]
        self._last_positions, self._missing = state["last_positions"], state["missing"]
        if self._feet is not None:
            self._feet.load_checkpoint_state(state["feet"])
        if self._smooth is not None:
            self._smooth.load_checkpoint_state(state["smooth"])

    # -- public ---------------------------------------------------------------------------
    def start(self, features: np.ndarray, occupancy: np.ndarray) -> FrameFit:
        """Fit the initialization frame (paper section 3: standing, facing the front cameras,
        arms spread, legs apart): upright torso, right from the left hand to the right hand,
        every limb straight with rho 0."""
        f = self._features(features, initial=True)
        head, lh, rh = f[FEATURE_INDEX["head"]], f[FEATURE_INDEX["l_hand"]], f[FEATURE_INDEX["r_hand"]]
        right = rh - lh
        right[2] = 0.0
        if np.linalg.norm(right) < 1e-6:
            raise ValueError("fit start: the hands are at the same place; not an initialization pose")
        torso = body_frame(right, UP)
        neck = head - self.dims.segments.head_neck * UP
        self.state = FitState(torso, torso.copy(), neck, np.zeros(4))
        if self._feet is not None:
            self._feet.start(f[FEET], self.grid.check(occupancy))
        return self._fit(features, occupancy, NOTHING_GIVEN, initial=True)

    def fit(self, features: np.ndarray, occupancy: np.ndarray) -> FrameFit:
        """Fit one frame from the state of the previous one; advances the state."""
        return self._fit(features, occupancy, NOTHING_GIVEN)

    def fit_given(self, features: np.ndarray, occupancy: np.ndarray, given: GivenInputs) -> FrameFit:
        """:meth:`fit` with measurements replaced by ``given`` values: the model floor's perfect
        inputs (:mod:`hullmocap.fit.model_floor`) and the generic optimizer's parameters
        (:class:`hullmocap.evaluation.bench.ScipyBaseline`)."""
        return self._fit(features, occupancy, given)

    def _fit(self, features: np.ndarray, occupancy: np.ndarray, given: GivenInputs,
             initial: bool = False) -> FrameFit:
        """One frame: the features checked, the torso, layer 1, layer 2 (paper section 7).
        ``initial``: the initialization frame, whose torso :meth:`start` has set."""
        if self.state is None:
            raise RuntimeError("SkeletonFitter.fit: call start() on the initialization frame first")
        feats = self._features(features)
        flags = FLAG_FEATURE_MISSING if self._missing else 0
        occ = Occupancy(self.grid, self.grid.check(occupancy))
        self.relocated = np.full((5, 3), np.nan)
        if not initial:
            flags |= self._check_features(feats, occ)
        if self._smooth is not None:
            feats = self._smooth.filter(feats)
        # 1. torso
        n_torso = 0
        if given.torso is not None:
            frame, axis_point = np.asarray(given.torso[0], float), np.asarray(given.torso[1], float)
        elif initial:
            frame, axis_point = self.state.torso, self.state.neck
        else:
            frame, axis_point, n_torso = self._torso_pca(occ)
            if frame is None:
                frame, axis_point = self.state.torso, self.state.neck
                flags |= FLAG_EMPTY_HULL
        # 2. layer 1
        p, pelvis = self._layer1(feats, frame, axis_point, occ,
                                 measured=given.torso is None and not initial)
        # 3. layer 2
        hinges, phi, rhos, score, limb_flags = self._limbs(p, feats, frame, pelvis, occ, given)
        self.state = FitState(frame.copy(), pelvis.copy(), p[JI["neck"]].copy(), rhos.copy())
        self._last_positions = p.copy()
        spine = p[JI["pelvis"]].copy()
        return FrameFit(p, spine, frame.copy(), pelvis.copy(), hinges, phi, rhos, score,
                        flags | limb_flags, n_torso)

    def _check_features(self, feats: np.ndarray, occ: "Occupancy") -> int:
        """The tracked features (5, 3) checked against the previous frame's body and the hull,
        in place: hands beyond their arm's reach (``hands_in_reach``), the feet against the
        hull's components (``feet_from_hull``); what moved far goes to ``relocated``. Returns
        the flags set."""
        flags = 0
        # the hands first: the feet's hull check leaves out the components the hands lie on,
        # and a hand's tracker on a foot (beyond reach) would take that foot's component away
        last = self._last_positions
        if self.config.uses("hands_in_reach") and last is not None:
            flags |= self._hands_in_reach(feats, last)
        if self._feet is not None:
            tracked = feats[FEET].copy()
            hips = None
            if last is not None:          # the hips as the previous frame had them, moved with the head
                hips = last[[JI["l_hip"], JI["r_hip"]]] + (feats[FEATURE_INDEX["head"]] - last[JI["head"]])
            feats[FEET], replaced = self._feet.correct(tracked, occ.occ, self.state.pelvis[:, 0],
                                                       feats[HANDS], hips)
            if replaced.any():
                flags |= FLAG_FEET_FROM_HULL
                far = replaced & (np.linalg.norm(feats[FEET] - tracked, axis=1) > RELOCATE_M)
                self.relocated[FEET] = np.where(far[:, None], feats[FEET], np.nan)
        return flags

    def _layer1(self, feats: np.ndarray, frame: np.ndarray, axis_point: np.ndarray,
                occ: "Occupancy", measured: bool) -> tuple[np.ndarray, np.ndarray]:
        """Layer 1 from the torso ``frame`` (3, 3) and a point of its axis: the head, neck,
        pelvis, shoulders and hips of the joints (15, 3) (the rest zero), and the pelvis frame
        (3, 3). ``measured``: the torso came from this frame's hull (the hull-based pelvis
        improvements apply)."""
        cfg, seg = self.config, self.dims.segments
        up, right = frame[:, 2], frame[:, 0]
        head = feats[FEATURE_INDEX["head"]]
        if cfg.uses("neck_on_axis"):
            neck = _sphere_line(head, seg.head_neck, axis_point, up)
        else:
            neck = head - seg.head_neck * UP
        pelvis_pos = neck - seg.neck_pelvis * up
        if cfg.uses("pelvis_from_hull") and measured:
            up, pelvis_pos = self._pelvis_from_hull(occ, neck, pelvis_pos, up)
        pelvis = body_frame(right, up) if cfg.uses("pelvis_follows_torso") else self.state.pelvis
        if cfg.uses("pelvis_yaw_from_hull") and measured:
            pelvis = body_frame(self._hip_line(occ, pelvis_pos, pelvis[:, 2], pelvis[:, 0]), pelvis[:, 2])
        p = np.zeros((15, 3))
        p[JI["head"]], p[JI["neck"]], p[JI["pelvis"]] = head, neck, pelvis_pos
        p[JI["l_shoulder"]] = neck - seg.neck_shoulder * right
        p[JI["r_shoulder"]] = neck + seg.neck_shoulder * right
        p[JI["l_hip"]] = pelvis_pos - seg.pelvis_hip * pelvis[:, 0]
        p[JI["r_hip"]] = pelvis_pos + seg.pelvis_hip * pelvis[:, 0]
        return p, pelvis

    def _limbs(self, p: np.ndarray, feats: np.ndarray, frame: np.ndarray, pelvis: np.ndarray,
               occ: "Occupancy", given: GivenInputs):
        """Layer 2 of the four limbs, completing ``p`` (15, 3) in place (shoulders moved by
        ``shoulder_reach``, elbows, knees, hands, feet): (hinges (4, 3), phi (4,), rho (4,),
        score (4,), flags)."""
        cfg, seg = self.config, self.dims.segments
        neck, pelvis_pos = p[JI["neck"]], p[JI["pelvis"]]
        flags = 0
        ends = {0: "l_hand", 1: "r_hand", 2: "l_foot", 3: "r_foot"}
        torso_volume = None
        if cfg.uses("torso_exclusion"):
            torso_volume = _Cylinder(neck, pelvis_pos, self.dims.radii.torso)
        hinges, phi, rhos, score = np.zeros((4, 3)), np.zeros(4), np.zeros(4), np.zeros(4)
        for limb, (r, m, e) in enumerate(LIMB_JOINT_INDEX):
            target = feats[FEATURE_INDEX[ends[limb]]]
            ref, fb = limb_reference(limb, frame, pelvis)
            upper, lower = self.lengths[limb]
            reach_to, circle_lower = target, lower
            if limb in LEGS and cfg.uses("ankle_model") and target[2] <= cfg.floor_height:
                reach_to, circle_lower = self._flat_foot_ankle(target, pelvis), self.dims.ankle.knee_ankle
            if limb in ARMS and cfg.uses("shoulder_reach"):        # the clavicle turns about the neck
                moved = _toward(p[r], reach_to, upper + circle_lower, cfg.shoulder_shift)
                p[r] = neck + seg.neck_shoulder * normalize(moved - neck)
            rho_given = None if given.rho is None else float(given.rho[limb])
            if given.middles is not None:
                rho_given = rho_of_middle(p[r], reach_to, np.asarray(given.middles[limb], float), ref, fb)
            exclude = torso_volume if limb in ARMS else None
            pose, sc, carried = self.layer2(limb, p[r], reach_to, upper, circle_lower, ref, fb,
                                             self.state.rho[limb], occ, rho_given, exclude)
            if carried:
                flags |= FLAG_RHO_CARRIED
            if sc < cfg.low_score and not carried:
                flags |= FLAG_LOW_SCORE
            p[m] = pose.middle
            p[e] = pose.middle + lower * normalize(target - pose.middle)
            hinges[limb], phi[limb], rhos[limb], score[limb] = pose.hinge, pose.phi, pose.rho, sc
        return hinges, phi, rhos, score, flags

    # -- steps ----------------------------------------------------------------------------
    def _features(self, features, initial: bool = False) -> np.ndarray:
        f = np.array(features, float)                 # a copy: the hull may correct the feet
        if f.shape != (5, 3):
            raise ValueError(f"features: expected shape (5, 3) metres (head, l_hand, r_hand, "
                             f"l_foot, r_foot), got {f.shape}")
        bad = ~np.all(np.isfinite(f), axis=1)
        self._missing = bool(bad.any())
        if bad.any():
            if initial or self._last_features is None:
                raise ValueError("features: every feature must be known in the initialization "
                                 f"frame; missing: {np.flatnonzero(bad).tolist()}")
            f = np.where(bad[:, None], self._last_features, f)
        self._last_features = f.copy()
        return f

    def _hands_in_reach(self, feats: np.ndarray, last: np.ndarray) -> int:
        """Replace, in ``feats`` (5, 3), each hand beyond its arm's reach (``hands_in_reach``,
        docs/fitting.md) by its previous place relative to its shoulder in ``last`` (15, 3), the
        previous frame's joints; the flag bits to set."""
        seg, cfg = self.dims.segments, self.config
        reach = seg.upper_arm + seg.forearm + cfg.shoulder_shift + cfg.reach_margin
        moved = feats[FEATURE_INDEX["head"]] - last[JI["head"]]     # the shoulders move with the head
        flags = 0
        for limb, name in enumerate(("l_hand", "r_hand")):
            r, _, e = LIMB_JOINT_INDEX[limb]
            shoulder = last[r] + moved
            k = FEATURE_INDEX[name]
            if np.linalg.norm(feats[k] - shoulder) > reach:
                feats[k] = shoulder + (last[e] - last[r])
                self.relocated[k] = feats[k]
                flags |= FLAG_HAND_OUT_OF_REACH
        return flags

    def _torso_pca(self, occ: Occupancy):
        """(frame, axis point, voxel count) of the torso voxels, or (None, None, n)."""
        pts = self.torso_voxels(occ)
        n = len(pts)
        if n < self.config.min_torso_voxels:
            return None, None, n
        frame, centre = self.torso_frame(pts)
        return frame, centre, n

    def torso_voxels(self, occ: Occupancy) -> np.ndarray:
        """Torso segmentation (7.1): the occupied voxels' centres (N, 3) inside the cylinder
        about the spine as the previous frame placed it (radius ``radii.torso`` times
        ``torso_margin``)."""
        st, seg, cfg = self.state, self.dims.segments, self.config
        up0, top = st.torso[:, 2], st.neck
        bottom = top - seg.neck_pelvis * up0
        radius = self.dims.radii.torso * cfg.torso_margin
        lo = np.minimum(top, bottom) - radius
        hi = np.maximum(top, bottom) + radius
        pts = occ.points_in_box(lo, hi)
        if len(pts):
            rel = pts - top
            along = rel @ (-up0)
            perp = rel + along[:, None] * up0
            keep = (along >= 0) & (along <= seg.neck_pelvis) & (np.einsum("ij,ij->i", perp, perp) <= radius * radius)
            pts = pts[keep]
        return pts

    def torso_frame(self, pts: np.ndarray):
        """(frame (3, 3), centroid (3,)) of torso voxels ``pts`` (N, 3): their principal
        components, up and right matched in order and sign to the previous frame's (7.1)."""
        st, cfg = self.state, self.config
        n, up0 = len(pts), st.torso[:, 2]
        centre = pts.mean(axis=0)
        rel = pts - centre
        cov = rel.T @ rel / (n - 1)                                 # np.cov, without its overhead
        variances, vecs = np.linalg.eigh(cov)
        vecs, variances = vecs[:, ::-1], variances[::-1]          # descending variance
        k_up = int(np.argmax(np.abs(vecs.T @ up0)))
        up = vecs[:, k_up] * np.sign(vecs[:, k_up] @ up0)
        rest = [k for k in range(3) if k != k_up]
        right0 = st.torso[:, 0]
        k_r = rest[int(np.argmax(np.abs(vecs[:, rest].T @ right0)))]
        right = vecs[:, k_r] * np.sign(vecs[:, k_r] @ right0)
        if cfg.uses("steady_shoulder_line"):
            k_o = rest[0] if rest[1] == k_r else rest[1]
            right = self._as_elongated(right0, right, up, variances[k_r], variances[k_o])
        return body_frame(right, up), centre

    def _as_elongated(self, prev, new, up, along: float, across: float) -> np.ndarray:
        """``new`` (3,) taken only as far as the section it is the long axis of is elongated
        along it (variances ``along`` it and ``across`` it): elongation ``(along - across) /
        (along + across)`` below ``elongation_low`` keeps ``prev`` (laid onto the plane across
        ``up``), above ``elongation_high`` takes ``new``, in between turns that share of the way
        (``steady_shoulder_line``, ``pelvis_yaw_from_hull``)."""
        cfg = self.config
        elongation = (along - across) / max(along + across, 1e-12)
        share = (elongation - cfg.elongation_low) / (cfg.elongation_high - cfg.elongation_low)
        return _turn_toward(prev, new, up, float(np.clip(share, 0.0, 1.0)))

    def layer2(self, limb, root, target, upper, lower, ref, fb, rho_prev, occ, given, exclude=None):
        """(LimbPose, score, carried) of one limb: the layer-2 search for its rho (7.2).

        ``limb`` indexes LIMB_NAMES; ``root`` (3,) the shoulder or hip, ``target`` (3,) the hand
        or ankle it reaches for; ``upper``, ``lower`` the segments' lengths; ``ref``, ``fb`` the
        limb's reference frame (:func:`limb_reference`); ``rho_prev`` the previous frame's rho,
        the search's centre; ``occ`` the hull (:class:`Occupancy`); ``given`` a rho to place the
        limb at without a search, or None; ``exclude`` voxels the samples do not count (the
        torso's, for the arms). ``score`` is the share of the cylinder samples in occupied
        voxels; ``carried`` is True where the limb is almost straight and keeps ``rho_prev``.

        The layer-2 limb turns rigidly about its layer-1 axis as rho changes, so its cylinder
        samples are placed once (at rho = 0) and turned to every sampled angle (the tests'
        oracle, ``tests/oracles/fit.py``, places the limb anew for each angle)."""
        cfg = self.config
        d = float(np.linalg.norm(target - root))
        if given is not None:
            return self._placed(limb, root, target, given, upper, lower, ref, fb, occ, exclude) + (False,)
        if d / (upper + lower) >= cfg.straight:
            return self._placed(limb, root, target, rho_prev, upper, lower, ref, fb, occ, exclude) + (True,)
        turn = _Turning(place_limb(root, target, 0.0, upper, lower, ref, fb), self.radii[limb], self.pattern)
        xi = rho_prev + self.offsets
        n = turn.counts(xi, occ, exclude)
        if cfg.uses("wide_search") and n.max() < cfg.wide_below * len(self.pattern) and \
                elbow_circle(d, upper, lower)[1] >= cfg.wide_min_radius:
            wide = rho_prev + np.linspace(-math.pi, math.pi, 2 * cfg.angles, endpoint=False)
            nw = turn.counts(wide, occ, exclude)
            if nw.max() >= n.max() + cfg.wide_margin * len(self.pattern):
                xi = wide[int(np.argmax(nw))] + self.offsets
                n = turn.counts(xi, occ, exclude)
        match = n.astype(float) ** 4
        total = match.sum()
        rho = float((xi * match).sum() / total) if total > 0 else float(rho_prev)
        rho = math.remainder(rho, 2 * math.pi)
        pose = place_limb(root, target, rho, upper, lower, ref, fb)
        return pose, float(turn.counts(np.array([rho]), occ, exclude)[0]) / len(self.pattern), False

    def _placed(self, limb, root, target, rho, upper, lower, ref, fb, occ, exclude=None):
        pose = place_limb(root, target, rho, upper, lower, ref, fb)
        pts = limb_samples(pose, self.radii[limb], self.pattern)
        n = points_inside(pts, occ.flat, occ.origin, occ.size, occ.shape,
                          NO_EXCLUSION if exclude is None else exclude.packed)
        return pose, float(n) / len(self.pattern)

    def _pelvis_from_hull(self, occ: Occupancy, neck, pelvis_pos, up):
        """(up, pelvis position): the spine turned about the neck so that the pelvis lies over
        the centroid of the hull's cross-section at its height (voxels within ``radii.torso``
        of it, ``pelvis_slab`` metres up or down); unchanged with fewer than 10 voxels there."""
        r, half = self.dims.radii.torso, self.config.pelvis_slab
        pts = occ.points_in_box(pelvis_pos - np.array([r, r, half]), pelvis_pos + np.array([r, r, half]))
        if len(pts):
            d = pts[:, :2] - pelvis_pos[:2]
            pts = pts[np.einsum("ij,ij->i", d, d) <= r * r]
        if len(pts) < 10:
            return up, pelvis_pos
        centre = np.array([*pts[:, :2].mean(axis=0), pelvis_pos[2]])
        up = normalize(neck - centre)
        return up, neck - self.dims.segments.neck_pelvis * up

    def _hip_line(self, occ: Occupancy, pelvis_pos, up, right):
        """The hip line (3,) unit: the long axis of the hull's cross-section across ``up`` at
        the pelvis (voxels within ``radii.torso`` of the spine axis, ``pelvis_slab`` metres up
        or down), sign nearest ``right``, taken as far as the section is elongated (as
        ``steady_shoulder_line``); ``right`` where fewer than 10 voxels lie there."""
        r, half = self.dims.radii.torso, self.config.pelvis_slab
        reach = np.full(3, r + half)
        pts = occ.points_in_box(pelvis_pos - reach, pelvis_pos + reach)
        rel = pts - pelvis_pos
        along = rel @ up
        perp = rel - along[:, None] * up
        keep = (np.abs(along) <= half) & (np.einsum("ij,ij->i", perp, perp) <= r * r)
        perp = perp[keep]
        if len(perp) < 10:
            return right
        perp = perp - perp.mean(axis=0)
        fwd = cross(up, right)
        a, b = perp @ right, perp @ fwd
        caa, cbb, cab = float(a @ a), float(b @ b), float(a @ b)
        angle = 0.5 * math.atan2(2 * cab, caa - cbb)          # the long axis, from right
        big = 0.5 * (caa + cbb) + math.hypot(0.5 * (caa - cbb), cab)
        small = caa + cbb - big
        line = math.cos(angle) * right + math.sin(angle) * fwd
        if float(line @ right) < 0:
            line = -line
        return self._as_elongated(right, line, up, big, small)

    def _flat_foot_ankle(self, foot: np.ndarray, pelvis: np.ndarray) -> np.ndarray:
        """The ankle (3,) of a foot flat on the floor, toes along the pelvis's forward:
        ``foot_forward`` behind the foot centre and ``foot_down`` above it."""
        toe = pelvis[:, 1].copy()
        toe[2] = 0.0
        toe = normalize(toe)
        a = self.dims.ankle
        return foot - a.foot_forward * toe + a.foot_down * UP


def _toward(root: np.ndarray, target: np.ndarray, length: float, most: float) -> np.ndarray:
    """``root`` (3,) moved toward ``target`` (3,) by what ``target`` lies beyond ``length``
    from it, at most ``most`` metres (a shoulder following a hand out of the arm's reach)."""
    d = target - root
    n = float(np.linalg.norm(d))
    excess = min(n - length, most)
    return root + (excess / n) * d if excess > 0 else root


def _sphere_line(centre: np.ndarray, radius: float, point: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """The point of the line ``point + s * direction`` at ``radius`` from ``centre`` on the
    side opposite ``direction`` (below the head along the spine). Where the line passes
    further away than ``radius``: the point at ``radius`` from ``centre`` toward the line's
    nearest point (the head-to-neck bone keeps its length: the skeleton stays rigid and
    motion.bvh, whose offsets are constant, agrees with joints.npz)."""
    w = centre - point
    s = float(w @ direction)
    disc = radius * radius - (float(w @ w) - s * s)
    if disc >= 0.0:
        return point + (s - math.sqrt(disc)) * direction
    return centre + radius * normalize(point + s * direction - centre)


def fit_sequence(dims: BodyDims, grid: VoxelGrid, features, hulls, config: FitConfig = FitConfig(),
                 rate: float = 30.0) -> list[FrameFit]:
    """Fit a whole sequence whose first frame is the initialization pose.

    ``features``: iterable of (5, 3) metres per frame; ``hulls``: iterable of (X, Y, Z) bool
    per frame (the same length; both may be generators: frames are streamed); ``rate``: frames
    per second (the feature filter, ``smooth_features``, works in time)."""
    fitter = SkeletonFitter(dims, grid, config, rate=rate)
    out = []
    for i, (f, occ) in enumerate(zip(features, hulls)):
        out.append(fitter.start(f, occ) if i == 0 else fitter.fit(f, occ))
    return out


def stack_fits(fits: list[FrameFit]) -> dict[str, np.ndarray]:
    """Per-frame fits as arrays: ``positions`` (F, 15, 3), ``spine`` (F, 3), ``torso``,
    ``pelvis`` (F, 3, 3), ``hinges`` (F, 4, 3), ``phi``, ``rho``, ``score`` (F, 4), ``flags`` (F,)."""
    keys = ("positions", "spine", "torso", "pelvis", "hinges", "phi", "rho", "score")
    out = {k: np.stack([getattr(f, k) for f in fits]) for k in keys}
    out["flags"] = np.array([f.flags for f in fits], np.int64)
    return out
