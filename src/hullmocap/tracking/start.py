"""Head, hands and feet through a whole capture: initialization (GVD) in the init frame, then
the trackers frame by frame. The composition the offline runner, the live runner and the tests
share; per-frame work stays in :mod:`hullmocap.tracking.gvd` and :mod:`hullmocap.tracking.tracker`."""

from __future__ import annotations

import cv2
import numpy as np

from hullmocap.camera.model import Rig
from hullmocap.fileio import check_state_fields
from hullmocap.skeleton.joints import FEATURE_NAMES, HAND_FEATURES

from .backends import tracker_backend
from .config import InitPoseConfig
from .gvd import NotInitPose, decompose, front_facing, person_left_in_image
from .tracker import FeatureTracker, FrameFeatures, TrackingConfig


def start_tracking(rig: Rig, front: tuple[str, str], volume_centre, images, masks,
                   config: TrackingConfig | None = None, backend: str = "camshift") -> FeatureTracker:
    """Decompose the front pair's init-frame silhouettes and start the trackers.

    ``images``/``masks``: the init frame, one per camera of ``rig``; ``front``: the front pair's
    names; ``volume_centre`` (3,): where the person stands, facing the front pair; ``backend``:
    the tracker's implementation (:data:`hullmocap.tracking.backends.BACKENDS`: ``"camshift"``,
    or ``"reference"`` the straightforward per-frame code, the same start).
    Raises :class:`hullmocap.tracking.gvd.NotInitPose` naming the camera when the frame is not the pose.
    """
    front_idx = [rig.index(n) for n in front]
    pose = (config or TrackingConfig()).init
    decs = [decompose(masks[c], left, name=f"the silhouette of {rig[c].name}", config=pose)
            for c, left in zip(front_idx, front_left_dirs(rig, front, volume_centre))]
    return tracker_backend(backend).start(rig, front_idx, images, masks, decs, config)


def front_left_dirs(rig: Rig, front: tuple[str, str], volume_centre) -> list[np.ndarray]:
    """Per front camera, the image direction of the person's left (the person at
    ``volume_centre`` facing the front pair): what the GVD labelling needs."""
    facing = front_facing(rig, front, volume_centre)
    return [person_left_in_image(rig[rig.index(n)], volume_centre, facing) for n in front]


class InitPoseRecovery:
    """Restart the trackers when the person stands in the initialization pose again.

    Colour trackers that have ended up on each other's skin (a hand held to the face, hands
    crossed at the head) stay there: nothing in one frame says which blob is whose. The init
    pose does. Per frame, cheapest test first:

    1. both front silhouettes are as wide, at the init frame's hand height and for their
       height, as there (``reset_aspect``: both arms out sideways);
    2. the tracked features are not laid out as in the init frame (some feature more than 15 cm
       off its place relative to the head: else nothing needs restarting);
    3. both front silhouettes decompose (GVD; the second only if the first does), and their
       regions are laid out as in the init frame (a walking stance with the arms out
       decomposes too, but its feet are fore and aft: left and right cannot be told in the
       front views);
    4. some feature's tracker is more than ``reset_m`` from its region.

    Then every tracker restarts from the regions, colours kept, the moved features flagged
    ``reinitialized``. After a look at step 3, the next is ``reset_every`` frames later (5 when
    the frame was not quite the pose: the person arriving in it). A user can so put a confused
    capture right by standing in the pose for a moment, live or offline.
    """

    LAYOUT_M = 0.15
    RETRY = 5                 # frames to the next look when the frame was not quite the pose

    def __init__(self, tracker: FeatureTracker, rig: Rig, front: tuple[str, str], volume_centre, masks):
        self.tracker, self.rig = tracker, rig
        self.front = [rig.index(n) for n in front]
        self.pair = rig.subset(list(front))
        self.left = front_left_dirs(rig, front, volume_centre)
        hands = [tracker.tracks[k] for k, c in enumerate(tracker.cameras) if c in self.front]
        self.arms0 = [_arm_line(masks[c], [tracks[i].centre for i in HAND_FEATURES]) for c, tracks in zip(self.front, hands)]
        self.layout0 = tracker.xyz - tracker.xyz[0]
        self.wait = 0

    #: attributes carried from frame to frame (:meth:`checkpoint_state`); ``tracker``, ``rig``
    #: and ``pair`` are rebuilt
    CARRIED = ("front", "left", "arms0", "layout0", "wait")
    REBUILT = ("tracker", "rig", "pair")

    def checkpoint_state(self) -> dict:
        """The attributes of :attr:`CARRIED` as plain data: ``front`` camera indices, ``left``
        per front camera the person's left in the image (2,), ``arms0`` per front camera the
        init frame's (hand row share, span), ``layout0`` (5, 3) m the init features relative to
        the head, ``wait`` frames to the next look."""
        check_state_fields(self, self.CARRIED, self.REBUILT)
        return {name: getattr(self, name) for name in self.CARRIED}

    @classmethod
    def from_checkpoint_state(cls, state: dict, tracker: FeatureTracker, rig: Rig,
                              front: tuple[str, str]) -> "InitPoseRecovery":
        """The recovery of :meth:`checkpoint_state`'s ``state``, restarting ``tracker``."""
        self = cls.__new__(cls)
        self.tracker, self.rig, self.pair = tracker, rig, rig.subset(list(front))
        for name in cls.CARRIED:
            setattr(self, name, state[name])
        return self

    def check(self, images, masks, ff: FrameFeatures) -> FrameFeatures:
        """``ff``, this frame's tracked features, or the restarted ones (flagged)."""
        cfg = self.tracker.config
        self.wait -= 1
        if not cfg.reset_on_init_pose or self.wait > 0:
            return ff
        if any(_span(masks[c], frac) < cfg.reset_aspect * span0 for c, (frac, span0) in zip(self.front, self.arms0)):
            return ff                                     # the arms are not out at the init height
        layout = ff.xyz - ff.xyz[0]
        if np.nanmax(np.linalg.norm(layout - self.layout0, axis=1)) <= self.LAYOUT_M:
            return ff                                     # laid out as in the init pose: fine
        try:
            # in order: the second camera is decomposed only if the first is the pose
            decs = [decompose(masks[c], left, config=cfg.init) for c, left in zip(self.front, self.left)]
        except NotInitPose:
            self.wait = self.RETRY                        # arriving in the pose: look again soon
            return ff
        uv = np.array([[dec.regions[n].centroid for n in FEATURE_NAMES] for dec in decs])
        regions = self.pair.triangulate(uv)
        if not np.isfinite(regions).all() or \
                np.max(np.linalg.norm(regions - regions[0] - self.layout0, axis=1)) > self.LAYOUT_M:
            self.wait = cfg.reset_every                   # five regions, but not laid out as the
            return ff                                     # pose (a walking stance, feet fore and aft)
        self.wait = cfg.reset_every
        if not (np.linalg.norm(regions - ff.xyz, axis=1) > cfg.reset_m).any():
            return ff
        restarted = self.tracker.reset(images, masks, decs)
        restarted.reinitialized |= ff.reinitialized
        return restarted


def _arm_line(mask: np.ndarray, hands) -> tuple[float, float]:
    """The init frame's arms in one view: the hands' mean row as a share of the silhouette's
    height from its top, and the silhouette's width along that row over its height."""
    rows = np.flatnonzero(mask.any(axis=1))
    top, height = rows[0], rows[-1] - rows[0] + 1
    frac = (float(np.mean([h[1] for h in hands])) - top) / height
    return frac, _span(mask, frac)


def _span(mask: np.ndarray, frac: float) -> float:
    """The silhouette's width, over its height, in a band of rows at ``frac`` of its height from
    its top (scale-free: the person may stand nearer or farther than in the init frame); 0 for
    an empty silhouette."""
    rows = np.flatnonzero(mask.any(axis=1))
    if len(rows) == 0:
        return 0.0
    top, height = rows[0], rows[-1] - rows[0] + 1
    r = int(round(top + frac * height))
    half = max(2, int(0.02 * height))
    cols = np.flatnonzero(mask[max(0, r - half):r + half + 1].any(axis=0))
    return (cols[-1] - cols[0] + 1) / height if len(cols) else 0.0


def track_sequence(tracker: FeatureTracker, frames, recovery: InitPoseRecovery | None = None) -> list[FrameFeatures]:
    """Run ``tracker`` over ``frames``, an iterable of (images, masks) per frame (with
    ``recovery``, the trackers restart where the init pose recurs)."""
    out = []
    for images, masks in frames:
        ff = tracker.update(images, masks)
        out.append(recovery.check(images, masks, ff) if recovery is not None else ff)
    return out


def stack(results: list[FrameFeatures]) -> dict[str, np.ndarray]:
    """Per-frame results as arrays: ``xyz`` (F, 5, 3), ``uv`` (C, F, 5, 2), ``confidence``
    (F, 5), ``reinitialized`` (F, 5), ``predicted`` (F, 5) (the features.npz layout)."""
    return {"xyz": np.stack([r.xyz for r in results]),
            "uv": np.stack([r.uv for r in results], axis=1),
            "confidence": np.stack([r.confidence for r in results]),
            "reinitialized": np.stack([r.reinitialized for r in results]),
            "predicted": np.stack([r.predicted for r in results])}


#: capture frames searched for the initialization pose, from the first (``[run] init_search``)
INIT_SEARCH = 300


def find_init_frame(capture, models, start: int, stop: int, limit: int,
                    config: InitPoseConfig | None = None) -> int:
    """The first frame of the first hold of the initialization pose in
    [start, min(stop, start + limit)): ``hold_frames`` frames in a row whose front-pair
    silhouettes both show the pose and move less than ``hold_move`` of their height from the
    first (:func:`_moved`; a frame passing through the pose is not a hold; fewer frames in the
    range than a hold: all of them). ValueError with the reasons otherwise.

    ``capture``: a :class:`~hullmocap.capture.folder.Capture` (its rig, front cameras, volume
    and frames); ``models``: one background model per camera
    (:func:`hullmocap.silhouette.model.fit_rig`); ``config``: what counts as the pose."""
    cfg = config or InitPoseConfig()
    end = min(stop, start + limit)
    need = min(cfg.hold_frames, end - start)
    lefts = _capture_left_dirs(capture)
    reasons: dict[str, int] = {}
    hold: list[tuple[int, list]] = []          # (frame, its front silhouettes)
    for k, images in capture.frames(start, end):
        pose = _front_pose(capture, models, lefts, k, images, cfg)
        if isinstance(pose, str):
            reasons[pose] = reasons.get(pose, 0) + 1
            hold = []
            continue
        hold.append((k, pose))
        while len(hold) > 1 and _moved(hold[0][1], hold[-1][1]) > cfg.hold_move:
            reasons["moving (not held)"] = reasons.get("moving (not held)", 0) + 1
            hold.pop(0)
        if len(hold) >= need:
            return hold[0][0]
    top = ", ".join(f"{r} ({n} frames)" for r, n in sorted(reasons.items(), key=lambda x: -x[1])[:4])
    raise ValueError(f"{capture.path}: no frame in [{start}, {end}) starts a hold of the "
                     f"initialization pose ({need} frames standing still, facing "
                     f"{' and '.join(capture.front_cameras)}, arms spread horizontally, legs apart or "
                     f"next to each other) in both front cameras; the reasons: {top or 'none'}. "
                     "Pass --init-frame N if you know it; [tracking.init] in config.toml sets the "
                     "limits (docs/config.md).")


def init_pose_doubts(capture, models, frame: int, config: InitPoseConfig | None = None) -> list[str]:
    """What speaks against ``frame`` (forced with ``--init-frame``) as the start of a hold of
    the initialization pose: the front cameras' reasons, or the silhouettes moving over the
    ``hold_frames`` frames from it. Empty when nothing does."""
    cfg = config or InitPoseConfig()
    stop = min(capture.frame_range[1], frame + cfg.hold_frames)
    lefts = _capture_left_dirs(capture)
    poses = [(k, _front_pose(capture, models, lefts, k, images, cfg))
             for k, images in capture.frames(frame, stop)]
    k0, first = poses[0]
    if isinstance(first, str):
        return [f"init frame {frame}: {first}"]
    for k, pose in poses[1:]:
        if isinstance(pose, str):
            return [f"init frame {frame}: the pose is not held: frame {k}: {pose}"]
        moved = _moved(first, pose)
        if moved > cfg.hold_move:
            return [f"init frame {frame}: the pose is not held: the silhouettes move "
                    f"{moved:.2%} of their height by frame {k} (a hold, at most {cfg.hold_move:.2%})"]
    return []


def _capture_left_dirs(capture) -> list[np.ndarray]:
    """Per front camera of ``capture``, the person's left in the image (the person at the
    capture volume's centre, facing the front pair)."""
    lo, hi = capture.config.volume_min, capture.config.volume_max
    return front_left_dirs(capture.rig, capture.front_cameras, (np.asarray(lo) + np.asarray(hi)) / 2)


def _front_pose(capture, models, lefts, k: int, images, cfg: InitPoseConfig):
    """The front pair's silhouettes of frame ``k`` (two (H, W) bool) if both show the pose,
    else the reason (text naming the camera) they do not; ``lefts``: the person's left in each
    front camera (:func:`_capture_left_dirs`)."""
    rig = capture.rig
    masks = []
    for name, left in zip(capture.front_cameras, lefts):
        c = rig.index(name)
        mask = models[c].segment(images[c], name=f"camera {name} frame {k}")
        try:
            decompose(mask, left, config=cfg)
        except NotInitPose as exc:
            return f"{name}: {exc.reason}"
        masks.append(mask)
    return masks


def _moved(a: list[np.ndarray], b: list[np.ndarray]) -> float:
    """How far the silhouettes ``b`` moved from ``a`` (one (H, W) bool per front camera): the
    mean displacement of the boundary, the changed pixels over the boundary's length, as a
    share of the silhouette's height; the larger of the cameras'. A still person's silhouette
    flickers by a fraction of a pixel; a moving arm sweeps pixels. (At least half a pixel of
    displacement is allowed however small the person.)"""
    out = 0.0
    for m0, m1 in zip(a, b):
        rows = np.flatnonzero(m0.any(axis=1))
        height = rows[-1] - rows[0] + 1
        contours, _ = cv2.findContours(m0.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        boundary = max(1, sum(len(c) for c in contours))
        shift = max(0.0, float((m0 ^ m1).sum()) / boundary - _FLICKER_PX)
        out = max(out, shift / height)
    return out


#: boundary displacement (pixels) taken as flicker, not movement, at any resolution
_FLICKER_PX = 0.5
