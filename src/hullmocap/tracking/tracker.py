"""Colour tracking of head, hands and feet, triangulated to 3D (paper section 5).

Per tracked camera and feature, a continuously adaptive mean-shift tracker (OpenCV's
CAMShift, Bradski 1998) follows the back-projection of a hue-saturation histogram learned
from that feature's initialization region (:mod:`hullmocap.tracking.gvd`), restricted to the
silhouette and to a search window around the predicted position. 3D positions (world metres)
come from the rig's triangulation over the cameras that track the feature; the RMS
reprojection error (pixels) is the feature's confidence. Paper mode tracks in the front pair
only; ``mode="all"`` tracks in every camera.

Failures (lost, merged, swapped in one camera or in all, a hand's tracker on the face, states
wrong but consistent in the front pair) are handled by three components the tracker holds and
calls from :meth:`FeatureTracker.update`: ``identity``
(:class:`~hullmocap.tracking.identity.IdentityChecks`), ``redetection``
(:class:`~hullmocap.tracking.redetect.Redetection`) and ``audit``
(:class:`~hullmocap.tracking.audit.SkinAudit`, the skin audit); constants shared by all in
:mod:`hullmocap.tracking.common`. Everything the tracker carries from frame to frame is one
:class:`~hullmocap.tracking.state.TrackerState` (``tracker.state``), which each component is
given and reads and updates; the tracker is the components'
:class:`~hullmocap.tracking.services.TrackerServices` (the tracked cameras' geometry and the
per-frame calls a backend implements its own way). A run's checkpoint writes the state
(:meth:`FeatureTracker.checkpoint_state`). In the pipeline the
skeleton fit guides the trackers (:meth:`FeatureTracker.follow_body`). The hot parts are numba
kernels (:mod:`hullmocap.tracking.camshift`, :mod:`hullmocap.tracking.geometry`), each tested
against OpenCV or numpy; :mod:`hullmocap.tracking.reference` keeps the straightforward
per-frame code as the tests' oracle and the benchmark's baseline. The failure table, the
figures and why each setting: docs/tracking.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import cv2
import numpy as np

from hullmocap.camera.model import Rig
from hullmocap.fileio import check_state_fields
from hullmocap.skeleton.joints import FEATURE_NAMES, FOOT_FEATURES, JOINT_INDEX, JOINT_NAMES

from .audit import SkinAudit
from .camshift import backprojection_table, track_step
from .common import CAMSHIFT_TERM, HIST_RANGES, PAIRS, mask_box, window_overlap
from .config import TrackingConfig
from .geometry import RigGeometry
from .identity import IdentityChecks
from .redetect import Redetection
from .state import Track, TrackerState

__all__ = ["PAIRS", "TrackingConfig", "FrameFeatures", "FeatureTracker", "skin_histogram"]

#: the feet's rows of the features (5, ...)
FEET = list(FOOT_FEATURES)
#: fitted hips closer than this horizontally (m; about half a hip width) give no lateral axis
_MIN_HIP_WIDTH_M = 0.08
#: the fitted hips' lateral axis replaces the init pose's once they differ by more than this
#: plus the band, and gives way to it again below this minus the band (degrees)
_TURNED_DEG, _TURNED_BAND = 45.0, 5.0
#: in the init pose (arms spread), the shoulders lie this fraction of the way from the body's
#: axis to each hand (shoulder width about 0.26, hand-to-hand span about 0.9 of the height)
SHOULDER_FRACTION = 0.29
#: a hand may be this much (m) beyond reach_margin times its init-pose arm from its shoulder
REACH_SLACK_M = 0.05


@dataclass
class FrameFeatures:
    """One frame's features: ``xyz`` (5, 3) metres (NaN if unknown), ``uv`` (C, 5, 2) pixels in
    the tracked cameras (NaN where not tracked), ``confidence`` (5,) RMS reprojection error in
    pixels (NaN where not triangulated), ``reinitialized`` (5,) bool, ``predicted`` (5,) bool
    (fewer than two cameras: the 3D position is the constant-velocity prediction)."""

    xyz: np.ndarray
    uv: np.ndarray
    confidence: np.ndarray
    reinitialized: np.ndarray
    predicted: np.ndarray


def skin_histogram(hsv: np.ndarray, region: np.ndarray, config: TrackingConfig):
    """Hue-saturation histogram (hue_bins, sat_bins) float32 in [0, 255] of the pixels of
    ``region`` (H, W) bool within the colour interval around the region's median colour, and
    that interval's pixel mask (paper: "color intervals around these mean colors")."""
    pix = hsv[region]
    pix = pix[pix[:, 2] >= config.min_value]
    if len(pix) < 3:
        raise ValueError(f"skin region: only {len(pix)} usable pixels")
    h0, s0 = np.median(pix[:, 0]), np.median(pix[:, 1])
    dh = np.abs(((hsv[..., 0].astype(int) - int(h0) + 90) % 180) - 90)
    inside = (region & (dh <= config.hue_tolerance)
              & (np.abs(hsv[..., 1].astype(int) - int(s0)) <= config.sat_tolerance)
              & (hsv[..., 2] >= config.min_value))
    hist = cv2.calcHist([hsv], [0, 1], inside.astype(np.uint8), [config.hue_bins, config.sat_bins],
                        [0, 180, 0, 256])
    cv2.normalize(hist, hist, 0, 255, cv2.NORM_MINMAX)
    return hist, inside


class FeatureTracker:
    """Tracks the five features through a capture; build with :meth:`start`, then call
    :meth:`update` once per frame with that frame's images and silhouettes (all cameras).

    Made from ``rig`` (every camera), ``state`` (the tracker's whole carried state, held for
    its life: its components hold the same object) and ``config``. Attributes: ``sub`` the
    tracked cameras' :class:`~hullmocap.camera.model.Rig`, ``geometry`` their
    :class:`~hullmocap.tracking.geometry.RigGeometry`; the components ``identity``,
    ``redetection``, ``audit`` (module docstring), each made with the state, the configuration
    and this tracker as its :class:`~hullmocap.tracking.services.TrackerServices`."""

    def __init__(self, rig: Rig, state: TrackerState, config: TrackingConfig):
        self.rig, self.config, self._state = rig, config, state
        self.sub = rig.subset(state.cameras)
        self.geometry = RigGeometry(rig, state.cameras)
        self.identity = IdentityChecks(state, config, self)
        self.redetection = Redetection(state, config, self)
        self.audit = SkinAudit(state, config, rig, self)
        # per frame (set at the start of update): silhouettes, projected predictions, boxes
        self._masks = None
        self._pred_uv: dict = {}
        self._boxes: dict = {}
        self._boxes_of = None

    @classmethod
    def from_tracks(cls, rig: Rig, cameras: list[int], tracks: list[list[Track]], xyz: np.ndarray,
                    config: TrackingConfig, front: list[int] | None = None) -> "FeatureTracker":
        """The tracker of tracked cameras ``cameras`` (rig indices) with their ``tracks`` (per
        tracked camera, the five features' :class:`Track`) and the features at ``xyz`` (5, 3) m
        in the init pose, at rest; ``front`` the front pair (default: the first two cameras).
        The body's measures (arm's reach, lateral axis, foot height) from that pose."""
        shoulders, reach = _arm_reach(xyz, config.reach_margin)
        lateral, foot_top = _body_axes(xyz, config.foot_max_height)
        state = TrackerState(
            cameras, list(front) if front is not None else list(cameras[:2]), tracks, xyz.copy(),
            np.zeros_like(xyz), shoulders, reach, lateral, lateral.copy(), foot_top,
            float(xyz[FEET, 2].mean()), xyz[0, :2] - xyz[FEET, :2].mean(axis=0), float(xyz[0, 2]))
        return cls(rig, state, config)

    @property
    def state(self) -> TrackerState:
        """Everything the tracker carries from frame to frame (one object for the tracker's
        life, shared with its components)."""
        return self._state

    @property
    def cameras(self) -> list[int]:
        """The tracked cameras' rig indices."""
        return self.state.cameras

    @property
    def tracks(self) -> list[list[Track]]:
        """Per tracked camera, the five features' :class:`Track`."""
        return self.state.tracks

    @property
    def xyz(self) -> np.ndarray:
        """(5, 3) m: the features' last positions."""
        return self.state.xyz

    #: attributes rebuilt on resume (besides the state): the rig and configuration, the tracked
    #: cameras' geometry, the components (which hold caches only), per-frame scratch
    REBUILT = ("rig", "config", "sub", "geometry", "identity", "redetection", "audit", "_masks",
               "_pred_uv", "_boxes", "_boxes_of")
    #: a track's fields carried (its back-projection table is rebuilt from its histogram)
    TRACK_FIELDS = ("hist", "window", "centre", "velocity", "mass0", "lost", "size0", "lost_frames")

    def checkpoint_state(self) -> dict:
        """:attr:`state` as plain data: every field of :class:`TrackerState`, ``tracks`` as per
        tracked camera a list of five dicts of :attr:`TRACK_FIELDS`.
        :meth:`from_checkpoint_state` builds the tracker again from it."""
        check_state_fields(self, ("_state",), self.REBUILT)
        state = {f.name: getattr(self.state, f.name) for f in fields(TrackerState)}
        state["tracks"] = [[{f: getattr(t, f) for f in self.TRACK_FIELDS} for t in cam] for cam in self.tracks]
        return state

    @classmethod
    def from_checkpoint_state(cls, state: dict, rig: Rig, config: TrackingConfig) -> "FeatureTracker":
        """The tracker of :meth:`checkpoint_state`'s ``state``, on ``rig`` with ``config``
        (those it was made with)."""
        state = {**state, "tracks": [[Track(**t) for t in cam] for cam in state["tracks"]]}
        return cls(rig, TrackerState(**state), config)

    # -- initialization -----------------------------------------------------------------------
    @classmethod
    def start(cls, rig: Rig, front: list[int], images, masks, decompositions,
              config: TrackingConfig | None = None) -> "FeatureTracker":
        """Trackers from the init frame: ``images``/``masks`` of every camera, and the GVD
        ``decompositions`` of the front pair's silhouettes (one per camera in ``front``)."""
        config = config or TrackingConfig()
        per_cam = {}
        for c, dec in zip(front, decompositions):
            hsv = cv2.cvtColor(images[c], cv2.COLOR_BGR2HSV)
            per_cam[c] = [cls._track_from_region(hsv, dec.regions[n].mask, config) for n in FEATURE_NAMES]
        uv = np.stack([[t.centre for t in per_cam[c]] for c in front])
        xyz = rig.subset(front).triangulate(uv)
        if np.isnan(xyz).any():
            raise ValueError("initialization: the front pair's features do not triangulate "
                             f"({[n for n, x in zip(FEATURE_NAMES, xyz) if np.isnan(x).any()]})")
        cameras = list(front)
        if config.mode == "all":
            for c in range(len(rig)):
                if c in per_cam:
                    continue
                hsv = cv2.cvtColor(images[c], cv2.COLOR_BGR2HSV)
                per_cam[c] = cls._tracks_from_projection(rig[c], hsv, masks[c], xyz, per_cam[front[0]],
                                                         rig[front[0]], config)
            cameras = list(range(len(rig)))
        return cls.from_tracks(rig, cameras, [per_cam[c] for c in cameras], xyz, config, front=list(front))

    @staticmethod
    def _track_from_region(hsv, region, config) -> Track:
        hist, inside = skin_histogram(hsv, region, config)
        window, centre = _region_window(region)
        bp = cv2.calcBackProject([hsv], [0, 1], hist, [0, 180, 0, 256], 1)
        mass = float(bp[region].sum())
        return Track(hist, window, centre, np.zeros(2), max(mass, 1.0), size0=window[2:])

    @classmethod
    def _tracks_from_projection(cls, cam, hsv, mask, xyz, ref_tracks, ref_cam, config):
        uv = cam.project(xyz)
        depth_ref = ref_cam.to_camera(xyz)[:, 2]
        depth = cam.to_camera(xyz)[:, 2]
        tracks = []
        h, w = mask.shape
        for i, t in enumerate(ref_tracks):
            r = max(3.0, 0.5 * max(t.window[2], t.window[3]) * depth_ref[i] / depth[i])
            disk = np.zeros((h, w), np.uint8)
            if np.all(np.isfinite(uv[i])):
                cv2.circle(disk, (int(round(uv[i, 0])), int(round(uv[i, 1]))), int(round(r)), 1, -1)
            region = disk.astype(bool) & mask
            bp = cv2.calcBackProject([hsv], [0, 1], t.hist, [0, 180, 0, 256], 1)
            skin = region & (bp > 0)
            use = skin if skin.sum() >= 3 else region
            if use.sum() < 3:
                tracks.append(Track(t.hist, (0, 0, 1, 1), np.full(2, np.nan), np.zeros(2), t.mass0, lost=True))
                continue
            ys, xs = np.nonzero(use)
            box = (int(xs.min()), int(ys.min()), int(np.ptp(xs) + 1), int(np.ptp(ys) + 1))
            tracks.append(Track(t.hist, box, np.array([xs.mean(), ys.mean()]), np.zeros(2),
                                 max(float(bp[use].sum()), 1.0), size0=box[2:]))
        return tracks

    # -- per frame ------------------------------------------------------------------------------
    # The per-frame work is small (five windows of a few hundred pixels per camera), so what
    # counts is what is done per call: HSV only inside each search window, the silhouette test
    # on the few pixels a point projects to (not a dilated copy of every mask), one projection
    # of the triangulated points into every camera serving both the silhouette test and the
    # reprojection error, and the geometry without the rig's input checks
    # (:mod:`hullmocap.tracking.geometry`). The same results as the straightforward version
    # kept in :mod:`hullmocap.tracking.reference`.
    def update(self, images, masks) -> FrameFeatures:
        """Track one frame (``images``, ``masks``: one per camera of the rig)."""
        reinit = np.zeros(len(FEATURE_NAMES), bool)
        predicted_xyz = self.state.xyz + self.state.xyz_velocity
        self._masks = masks
        self._pred_uv = {}                  # the prediction projected, per tracked camera, on demand
        for k, c in enumerate(self.state.cameras):
            image, mask8 = images[c], masks[c].view(np.uint8)
            split = self.identity.split_masks(k, mask8)
            for i, t in enumerate(self.state.tracks[k]):
                if not t.lost:
                    self._step(t, image, split.get(i, mask8))
            self.identity.one_blob(k, image, mask8, predicted_xyz)
            self._resolve_merges(k, predicted_xyz)
        uv = self.state.centres()
        xyz, err, misses = self.triangulate_and_check(uv)
        if self.identity.fix_swaps(uv, xyz, err, misses, predicted_xyz):
            uv = self.state.centres()
            xyz, err, misses = self.triangulate_and_check(uv)
        uv, xyz, err, misses = self.identity.fix_reach(uv, xyz, err, misses, predicted_xyz)
        uv, xyz, err, misses = self.identity.fix_feet(uv, xyz, err, misses, predicted_xyz)
        if self.identity.fix_head(predicted_xyz):
            uv = self.state.centres()
            xyz, err, misses = self.triangulate_and_check(uv)
        dropped = self._drop_inconsistent(uv, misses, predicted_xyz)
        hsvs = {}

        def hsv_of(k):                   # once, when needed, in the silhouette's box only
            if k not in hsvs:                # (what re-detection looks at; zeros elsewhere)
                image = images[self.state.cameras[k]]
                hsvs[k] = np.zeros_like(image)
                box = self.silhouette_box(masks[self.state.cameras[k]])
                if box is not None:
                    x0, y0, x1, y1 = box
                    hsvs[k][y0:y1, x0:x1] = cv2.cvtColor(np.ascontiguousarray(image[y0:y1, x0:x1]),
                                                         cv2.COLOR_BGR2HSV)
            return hsvs[k]
        lost_any = self.redetection.redetect(hsv_of, masks, predicted_xyz, reinit)
        if lost_any or dropped:
            uv = self.state.centres()
            xyz, err, _ = self.triangulate_and_check(uv, silhouettes=False)
            if reinit[list(PAIRS[1])].any():            # a re-detected foot: its order again
                uv, xyz, err, _ = self.identity.order_feet(uv, xyz, err, np.zeros(len(FEATURE_NAMES), int),
                                                           predicted_xyz)
        if self.config.audit:
            uv, xyz, err = self.audit.run(images, masks, uv, xyz, err, reinit)
        return self._finish(uv, xyz, err, reinit, predicted_xyz)

    def reset(self, images, masks, decompositions) -> FrameFeatures:
        """Start every tracker again from GVD ``decompositions`` of the front pair's silhouettes
        in this frame (the person in the initialization pose again), keeping each feature's
        colour histogram; ``images``/``masks``: this frame, every camera. The 3D state is the
        triangulated regions' centroids, at rest. Returns this frame's features from there,
        ``reinitialized`` where a feature moved by more than ``reset_m``. ValueError when the
        regions do not triangulate."""
        cfg = self.config
        uv = np.full((len(self.state.cameras), len(FEATURE_NAMES), 2), np.nan)
        front = {c: dec for c, dec in zip(self.state.front, decompositions)}
        for k, c in enumerate(self.state.cameras):
            if c not in front:
                continue
            for i, n in enumerate(FEATURE_NAMES):
                t = self.state.tracks[k][i]
                t.window, t.centre = _region_window(front[c].regions[n].mask)
                t.velocity, t.lost, t.lost_frames = np.zeros(2), False, 0
                uv[k, i] = t.centre
        xyz = self.sub.triangulate(uv)
        if np.isnan(xyz).any():
            raise ValueError("reset: the front pair's regions do not triangulate")
        moved = np.linalg.norm(xyz - self.state.xyz, axis=1) > cfg.reset_m
        for k, c in enumerate(self.state.cameras):            # all mode: the others from the projection
            if c not in front:
                hsv = cv2.cvtColor(images[c], cv2.COLOR_BGR2HSV)
                ref = self.state.cameras.index(self.state.front[0])
                fresh = self._tracks_from_projection(self.rig[c], hsv, masks[c], xyz, self.state.tracks[ref],
                                                     self.rig[self.state.front[0]], cfg)
                for t, f in zip(self.state.tracks[k], fresh):
                    t.window, t.centre, t.velocity, t.lost, t.lost_frames = f.window, f.centre, f.velocity, f.lost, 0
        self.state.xyz, self.state.xyz_velocity = xyz, np.zeros_like(xyz)
        self.state.hand_hist, self.state.hands_entry, self.state.hands_apart = [], None, 0
        self.state.trusted = None                  # the skin audit trusts the new positions
        self._pred_uv = {}
        tracked = self.state.centres()
        err = self.sub.reprojection_error(xyz, tracked)               # (C_tracked, 5) pixels
        full_uv = np.full((len(self.rig), len(FEATURE_NAMES), 2), np.nan)
        full_uv[self.state.cameras] = tracked
        return FrameFeatures(xyz.copy(), full_uv, np.sqrt(np.nanmean(err ** 2, axis=0)), moved,
                             np.zeros(len(FEATURE_NAMES), bool))

    def relocate(self, i: int, point: np.ndarray) -> None:
        """Feature ``i`` is at ``point`` (3,) metres by another measurement (the skeleton fit's
        check of the feet against the hull): its 3D state moves there (at rest), and each
        camera's tracker of it farther than ``reacquire_px`` / 2 from where ``point`` projects
        is dropped, to be re-detected next to it in the next frame."""
        point = np.asarray(point, float)
        if point.shape != (3,) or not np.isfinite(point).all():
            raise ValueError(f"relocate: expected a finite point (3,), got {point!r}")
        self.state.xyz[i], self.state.xyz_velocity[i] = point, 0.0
        for k, c in enumerate(self.state.cameras):
            t = self.state.tracks[k][i]
            uv = self.geometry.project(c, point[None])[0]
            if not t.lost and not (np.linalg.norm(t.centre - uv) <= self.config.reacquire_px / 2):
                t.lost = True

    def follow_body(self, joints: np.ndarray) -> None:
        """The body as the skeleton fit has it this frame: ``joints`` (15, 3) metres, standard
        joints (:data:`hullmocap.skeleton.joints.JOINT_NAMES`). From the next frame on, the identity
        checks and re-detection take the shoulders where the fit put them (their offsets from
        the head, which move with the head) instead of at the init pose's offsets, and the
        body's lateral axis from the fitted hips (horizontal, left to right) instead of the init
        pose's hand-to-hand direction, once they differ by more than 50 degrees (and until they
        differ by less than 40): a person who turns away from the front pair keeps arm's reach
        and left/right of the feet right.
        (Below that the init axis is kept: in a walk towards the cameras the fitted pelvis
        swings by 10-15 degrees with the gait, and the feet pass each other close to the
        lateral line, where that swing relabelled them wrongly; measured in docs/tracking.md.) A frame whose fitted shoulders, head or
        hips are not finite, or whose hips are nearly above one another, changes nothing."""
        joints = np.asarray(joints, float)
        if joints.shape != (len(JOINT_NAMES), 3):
            raise ValueError(f"follow_body: expected joints ({len(JOINT_NAMES)}, 3), got {joints.shape}")
        shoulders = joints[[JOINT_INDEX["l_shoulder"], JOINT_INDEX["r_shoulder"]]] - joints[JOINT_INDEX["head"]]
        if np.isfinite(shoulders).all():
            self.state.shoulders = shoulders
        hips = joints[JOINT_INDEX["r_hip"], :2] - joints[JOINT_INDEX["l_hip"], :2]
        width = float(np.linalg.norm(hips))
        if np.isfinite(width) and width > _MIN_HIP_WIDTH_M:
            fitted = hips / width
            init = self.state.lateral0
            angle = math.degrees(math.acos(float(np.clip(fitted @ init, -1.0, 1.0))))
            band = -_TURNED_BAND if self.state.turned else _TURNED_BAND
            self.state.turned = angle > _TURNED_DEG + band
            self.state.lateral = fitted if self.state.turned else init

    def _finish(self, uv, xyz, err, reinit, predicted_xyz) -> FrameFeatures:
        """The frame's result from the final tracked centres ``uv`` (C_tracked, 5, 2), their
        triangulation ``xyz`` (5, 3) and reprojection errors ``err`` (C_tracked, 5): positions
        of the features not triangulated, confidence, and the prediction's state. Shared with
        the reference tracker (not a hot path)."""
        uv, xyz, err = self.identity.fix_hands_window(uv, xyz, err, predicted_xyz)
        seen = np.isfinite(uv[..., 0])
        n_seen = seen.sum(axis=0)
        with np.errstate(invalid="ignore", divide="ignore"):
            confidence = np.sqrt(np.where(seen, err ** 2, 0.0).sum(axis=0) / n_seen)
        predicted = ~np.isfinite(xyz).all(axis=1)
        if predicted.any():
            xyz[predicted] = self.state.xyz[predicted]
            for i in np.flatnonzero(predicted & (n_seen == 1)):
                k = int(np.flatnonzero(seen[:, i])[0])     # one camera: the point of its ray
                cam = self.sub[k]                           # nearest to the prediction
                ray = cam.rays(uv[k, i][None])[0]
                xyz[i] = cam.center + max(0.0, (xyz[i] - cam.center) @ ray) * ray
            confidence[predicted] = np.nan
            # only a triangulated position moves the prediction on: a guess (one view, or none)
            # feeding its own velocity would run away
            self.state.xyz_velocity = np.where(predicted[:, None], 0.0, xyz - self.state.xyz)
            xyz = np.where(predicted[:, None] & ~(n_seen == 1)[:, None], self.state.xyz, xyz)
        else:
            self.state.xyz_velocity = xyz - self.state.xyz
        self.state.xyz = xyz
        full_uv = np.full((len(self.rig), len(FEATURE_NAMES), 2), np.nan)
        full_uv[self.state.cameras] = uv
        return FrameFeatures(xyz.copy(), full_uv, confidence, reinit, predicted)

    # -- the components' services (hullmocap.tracking.services.TrackerServices) ----------------
    def triangulate_and_check(self, uv, silhouettes: bool = True):
        """Triangulate observations ``uv`` (C_tracked, N, 2) (the tracked centres, or some of
        them): positions (N, 3) (NaN with fewer than two views), reprojection errors
        (C_tracked, N) (NaN where not triangulated or not seen) and, with ``silhouettes``, how
        many cameras' silhouettes miss each position (N,) (else None)."""
        return self.geometry.check(uv, self._masks if silhouettes else None)

    def check_candidates(self, uv):
        """Candidate observations ``uv`` (C_tracked, N, 2): triangulated (N, 3), the worst
        reprojection error over the views (N,), silhouette misses (N,)."""
        X, err, miss = self.geometry.check(uv, self._masks)
        return X, np.where(np.isnan(err), -np.inf, err).max(axis=0), miss

    def predicted_uv(self, k: int, predicted_xyz) -> np.ndarray:
        """The 3D prediction (5, 3) projected into tracked camera ``k``: (5, 2), once a frame."""
        if k not in self._pred_uv:
            self._pred_uv[k] = self.geometry.project(self.state.cameras[k], predicted_xyz)
        return self._pred_uv[k]

    def forget_predicted_uv(self) -> None:
        """The prediction changed (features relabelled): :meth:`predicted_uv` projects it anew."""
        self._pred_uv = {}

    def silhouette_box(self, mask: np.ndarray):
        """:func:`mask_box` of one of this frame's silhouettes ``mask`` (H, W) bool, computed
        once per frame (the re-detection asks for it per lost feature)."""
        if self._boxes_of is not self._masks:
            self._boxes, self._boxes_of = {}, self._masks
        key = id(mask)
        if key not in self._boxes:
            self._boxes[key] = mask_box(mask)
        return self._boxes[key]

    # -- per frame, the backend's own -------------------------------------------------------------
    def _misses(self, points: np.ndarray) -> np.ndarray:
        """For each point (N, 3): how many of the rig's cameras see it outside their
        (slightly dilated) silhouette; a point of the body lies inside every one."""
        return self.geometry.misses_of_points(points, self._masks)

    def _drop_inconsistent(self, uv, misses, predicted_xyz) -> bool:
        """A feature triangulated outside a silhouette has a tracker on the wrong blob: drop
        the camera whose observation lies farther from where the prediction projects.
        Returns whether any tracker was dropped."""
        bad = np.flatnonzero(misses > 0)
        for i in bad:
            dev = [np.linalg.norm(uv[k, i] - self.predicted_uv(k, predicted_xyz)[i])
                   if np.isfinite(uv[k, i]).all() else -1 for k in range(len(self.state.cameras))]
            self.state.tracks[int(np.argmax(dev))][i].lost = True
        return len(bad) > 0

    def _step(self, t: Track, image, mask8) -> None:
        """One CAMShift step of track ``t`` in ``image`` (H, W, 3) BGR, the silhouette ``mask8``
        (H, W) uint8 0/1; HSV is computed for the search window only."""
        cfg = self.config
        h, w = mask8.shape
        x, y, ww, hh = t.window
        cx = t.centre[0] + t.velocity[0]
        cy = t.centre[1] + t.velocity[1]
        mx = max(cfg.search_min_px, cfg.search_margin * ww)
        my = max(cfg.search_min_px, cfg.search_margin * hh)
        x0, y0 = int(max(0, cx - ww / 2 - mx)), int(max(0, cy - hh / 2 - my))
        x1, y1 = int(min(w, cx + ww / 2 + mx + 1)), int(min(h, cy + hh / 2 + my + 1))
        if x1 - x0 < 2 or y1 - y0 < 2:
            t.lost = True
            return
        if t.table_of is not t.hist:                   # (histograms move in the identity checks)
            t.table, t.table_of = backprojection_table(t.hist, HIST_RANGES), t.hist
        ix, iy = int(max(0, cx - ww / 2 - x0)), int(max(0, cy - hh / 2 - y0))
        # HSV and back-projection inside the silhouette (mask is 0/1), CamShift, at most
        # max_growth times the initial size, the moments there: one call (tracking.camshift)
        wx, wy, wwid, whei, m00, m10, m01 = track_step(
            image[y0:y1, x0:x1], mask8[y0:y1, x0:x1], t.table,
            min(ix, x1 - x0 - 1), min(iy, y1 - y0 - 1),
            min(max(int(ww), 1), x1 - x0 - ix), min(max(int(hh), 1), y1 - y0 - iy),
            max(8, int(cfg.max_growth * t.size0[0])), max(8, int(cfg.max_growth * t.size0[1])),
            CAMSHIFT_TERM[1], CAMSHIFT_TERM[2])
        if m00 < cfg.lost_fraction * t.mass0:
            t.lost = True
            return
        centre = np.array([x0 + wx + m10 / m00, y0 + wy + m01 / m00])
        t.velocity = 0.5 * t.velocity + 0.5 * (centre - t.centre)
        t.centre = centre
        t.window = (x0 + wx, y0 + wy, wwid, whei)

    def _resolve_merges(self, k: int, predicted_xyz) -> None:
        tracks = self.state.tracks[k]
        limit = self.config.merge_overlap
        for i in range(len(tracks)):
            for j in range(i + 1, len(tracks)):
                a, b = tracks[i], tracks[j]
                if a.lost or b.lost or window_overlap(a.window, b.window) < limit:
                    continue
                proj = self.predicted_uv(k, predicted_xyz)
                da = np.linalg.norm(proj[i] - a.centre)
                db = np.linalg.norm(proj[j] - b.centre)
                (a if da > db else b).lost = True


def _region_window(region: np.ndarray) -> tuple[tuple, np.ndarray]:
    """A feature region's (H, W) bool tracker window (x, y, w, h) and centroid (u, v)."""
    ys, xs = np.nonzero(region)
    x0, y0 = int(xs.min()), int(ys.min())
    return (x0, y0, int(xs.max()) + 1 - x0, int(ys.max()) + 1 - y0), np.array([xs.mean(), ys.mean()])


def _arm_reach(xyz, margin):
    """From the init pose's features ``xyz`` (5, 3) (arms spread to the sides): the
    shoulders' offsets from the head (2, 3) (left, right) and how far each hand may be from
    its shoulder (2,), metres: ``margin`` times the init arm, plus REACH_SLACK_M. The shoulders
    lie on the line between the hands, below the head, SHOULDER_FRACTION of the way from the
    body's axis to the hand."""
    head, hands = xyz[0], xyz[[1, 2]]
    axis = np.array([head[0], head[1], hands[:, 2].mean()])
    shoulders = axis + SHOULDER_FRACTION * (hands - axis)
    reach = margin * np.linalg.norm(hands - shoulders, axis=1) + REACH_SLACK_M
    return shoulders - head, reach


def _body_axes(xyz, top):
    """From the init pose's features ``xyz`` (5, 3): the body's lateral axis (2,), horizontal,
    the left hand towards the right one, and the height (m) above which a foot is no foot:
    ``top`` times the head's height above the feet, above the feet."""
    lateral = xyz[2, :2] - xyz[1, :2]
    lateral = lateral / max(float(np.linalg.norm(lateral)), 1e-9)
    feet = float(xyz[3:, 2].mean())
    return lateral, feet + top * (float(xyz[0, 2]) - feet)
