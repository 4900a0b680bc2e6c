"""Motions from BVH files: joint-name map, axes and units, retargeting onto the synthetic body.

Retargeting is by bone *directions*: each bone of the synthetic skeleton
(:data:`~hullmocap.synth.bones.BONES`) takes the direction between the corresponding joints
of the file, and keeps the synthetic body's own length, so any file's proportions, rest pose and
units fit the body. The pelvis path is scaled by the ratio of leg lengths.

File axes: BVH is Y up; the file point (x, y, z) is the world point (x, -z, y) (the inverse of
the export's axis map, docs/conventions.md). A file whose up axis is Z can say ``up_axis="z"``.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass

import numpy as np
from scipy.signal import savgol_filter
from scipy.spatial.transform import Rotation

from hullmocap.skeleton.body import BodyDims

from .bones import BONES, B, MotionFrames, normalize, orthogonal_part
from .bvh_reader import BvhMotion, read_bvh

log = logging.getLogger(__name__)

#: BVH joint names tried for each keypoint, first match wins (case-insensitive, any
#: ``prefix:`` such as ``mixamorig:`` ignored). Order matters where rigs disagree: CMU's
#: "LeftShoulder" is the clavicle (its shoulder is "LeftArm"), 3ds Max's is the shoulder.
DEFAULT_JOINT_MAP: dict[str, tuple[str, ...]] = {
    "l_hip": ("LeftUpLeg", "LeftHip", "LHip", "LeftThigh", "LThigh", "L_Hip", "Left_Hip"),
    "r_hip": ("RightUpLeg", "RightHip", "RHip", "RightThigh", "RThigh", "R_Hip", "Right_Hip"),
    "l_knee": ("LeftKnee", "LeftLeg", "LKnee", "LeftShin", "LShin", "L_Knee", "Left_Knee"),
    "r_knee": ("RightKnee", "RightLeg", "RKnee", "RightShin", "RShin", "R_Knee", "Right_Knee"),
    "l_ankle": ("LeftAnkle", "LeftFoot", "LAnkle", "LFoot", "L_Ankle", "Left_Ankle"),
    "r_ankle": ("RightAnkle", "RightFoot", "RAnkle", "RFoot", "R_Ankle", "Right_Ankle"),
    "l_toe": ("LeftToeBase", "LeftToe", "LToe", "L_Toe", "LeftToe_End"),
    "r_toe": ("RightToeBase", "RightToe", "RToe", "R_Toe", "RightToe_End"),
    "neck": ("LowerNeck", "Neck", "Neck1", "Neck_01"),
    "head": ("Head",),
    "l_shoulder": ("LeftArm", "LeftUpperArm", "LeftShoulder", "LShoulder", "L_Shoulder",
                   "LUpperArm", "Left_Shoulder"),
    "r_shoulder": ("RightArm", "RightUpperArm", "RightShoulder", "RShoulder", "R_Shoulder",
                   "RUpperArm", "Right_Shoulder"),
    "l_elbow": ("LeftForeArm", "LeftElbow", "LElbow", "LeftLowerArm", "LForeArm", "L_Elbow"),
    "r_elbow": ("RightForeArm", "RightElbow", "RElbow", "RightLowerArm", "RForeArm", "R_Elbow"),
    "l_wrist": ("LeftWrist", "LeftHand", "LWrist", "LHand", "L_Wrist", "Left_Wrist"),
    "r_wrist": ("RightWrist", "RightHand", "RWrist", "RHand", "R_Wrist", "Right_Wrist"),
}
OPTIONAL_KEYPOINTS = ("l_toe", "r_toe")


def _plain(name: str) -> str:
    return name.rsplit(":", 1)[-1].lower()


def resolve_joint_map(motion: BvhMotion, overrides: dict[str, str] | None = None) -> dict[str, int]:
    """Keypoint -> joint index in ``motion``; ValueError naming what is missing.

    ``overrides`` maps keypoints (keys of :data:`DEFAULT_JOINT_MAP`) to the file's joint names.
    A missing toe falls back to the ankle's end site, then to the facing direction.
    """
    overrides = dict(overrides or {})
    bad = sorted(set(overrides) - set(DEFAULT_JOINT_MAP))
    if bad:
        raise ValueError(f"joint map: unknown keypoints {bad}; expected some of {sorted(DEFAULT_JOINT_MAP)}")
    by_name = {}
    for i, j in enumerate(motion.joints):
        by_name.setdefault(_plain(j.name), i)
    found, missing = {}, []
    for key, candidates in DEFAULT_JOINT_MAP.items():
        if key in overrides:
            if _plain(overrides[key]) not in by_name:
                raise ValueError(f"{motion.source}: joint map says {key} = {overrides[key]!r}, "
                                 f"but the file has no such joint; joints: {', '.join(motion.names)}")
            found[key] = by_name[_plain(overrides[key])]
            continue
        hit = next((by_name[_plain(c)] for c in candidates if _plain(c) in by_name), None)
        if hit is None and key in OPTIONAL_KEYPOINTS and key[0] + "_ankle" in found:
            ankle = found[key[0] + "_ankle"]
            hit = next((i for i, j in enumerate(motion.joints) if j.parent == ankle and j.is_end), None)
        if hit is None and key not in OPTIONAL_KEYPOINTS:
            missing.append(key)
        elif hit is not None:
            found[key] = hit
    if missing:
        raise ValueError(
            f"{motion.source}: cannot find joints for {', '.join(missing)} (tried "
            + "; ".join(f"{k}: {'/'.join(DEFAULT_JOINT_MAP[k])}" for k in missing)
            + f"); joints in the file: {', '.join(motion.names)}. Pass a joint map "
            "(--joint-map FILE.toml with lines like l_hip = \"MyLeftThigh\")")
    return found


@dataclass(frozen=True)
class BvhClip:
    """Keypoint positions of a BVH motion in the world frame (Z up), file units.

    ``points``: dict keypoint -> (F, 3); ``fps``: frames per second; ``rest``: dict keypoint
    -> (3,) the file's rest pose (every rotation zero: its skeleton's geometry), or None.
    """

    points: dict
    fps: float
    source: str
    rest: dict | None = None


def load_clip(path: str | os.PathLike, joint_map: dict[str, str] | None = None,
              up_axis: str = "y") -> BvhClip:
    """Read a BVH file and extract its keypoints in world axes (Z up)."""
    motion = read_bvh(path)
    if motion.n_frames < 2:
        raise ValueError(f"{path}: a motion needs at least 2 frames, the file has {motion.n_frames}")
    idx = resolve_joint_map(motion, joint_map)
    pos = motion.positions()
    rest = np.zeros((len(motion.joints), 3))
    for j, joint in enumerate(motion.joints):          # parents come first
        rest[j] = (rest[joint.parent] if joint.parent >= 0 else 0.0) + joint.offset
    if up_axis == "y":
        pos = np.stack([pos[..., 0], -pos[..., 2], pos[..., 1]], axis=-1)
        rest = np.stack([rest[:, 0], -rest[:, 2], rest[:, 1]], axis=-1)
    elif up_axis != "z":
        raise ValueError(f"up_axis: expected 'y' or 'z', got {up_axis!r}")
    points = {k: pos[:, i] for k, i in idx.items()}
    rest_points = {k: rest[i] for k, i in idx.items()}
    points["chest"] = _chain_middle(motion, pos, idx)
    head_end = next((i for i, j in enumerate(motion.joints)
                     if j.parent == idx["head"] and j.is_end), None)
    if head_end is not None:   # the head centre: between the Head joint and the top of the head
        points["head"] = (pos[:, idx["head"]] + pos[:, head_end]) / 2
    return _drop_leading_jumps(BvhClip(points, motion.fps, str(path), rest_points))


def _chain_middle(motion: BvhMotion, pos: np.ndarray, idx: dict[str, int]) -> np.ndarray:
    """(F, 3) the point halfway along the file's spine: the polyline from the hips' midpoint
    through the neck's ancestors (root first, e.g. Hips, LowerBack, Spine, Spine1) to the neck,
    at half its length in each frame."""
    chain, j = [], motion.joints[idx["neck"]].parent
    while j >= 0:
        chain.append(j)
        j = motion.joints[j].parent
    pts = np.stack([(pos[:, idx["l_hip"]] + pos[:, idx["r_hip"]]) / 2]
                   + [pos[:, c] for c in reversed(chain)] + [pos[:, idx["neck"]]], axis=1)
    seg = np.linalg.norm(np.diff(pts, axis=1), axis=-1)              # (F, n - 1)
    arc = np.concatenate([np.zeros((len(pts), 1)), np.cumsum(seg, axis=1)], axis=1)
    half = arc[:, -1:] / 2
    k = np.clip((arc[:, 1:] < half).sum(axis=1), 0, seg.shape[1] - 1)   # the segment holding it
    rows = np.arange(len(pts))
    w = (half[:, 0] - arc[rows, k]) / np.where(seg[rows, k] > 0, seg[rows, k], 1.0)
    return pts[rows, k] + w[:, None] * (pts[rows, k + 1] - pts[rows, k])


#: a keypoint moving faster than this many leg lengths per second is a jump in the data
JUMP_LEGS_PER_S = 20.0


def _drop_leading_jumps(clip: BvhClip) -> BvhClip:
    """Drop a clip's leading frames up to its last jump within the first quarter.

    Many files (CMU's among them) start with a calibration T-pose frame, then jump to the
    motion; such a jump would be a teleport in the rendered capture.
    """
    p = clip.points
    leg = np.median(np.linalg.norm(p["l_knee"] - p["l_hip"], axis=1)
                    + np.linalg.norm(p["l_ankle"] - p["l_knee"], axis=1))
    speed = np.max([np.linalg.norm(np.diff(v, axis=0), axis=1) for v in p.values()], axis=0)
    speed = speed * clip.fps / leg
    n = len(speed) + 1
    jumps = np.flatnonzero(speed[: n // 4] > JUMP_LEGS_PER_S)
    if len(jumps) == 0:
        return clip
    start = int(jumps[-1]) + 1
    log.info("%s: dropping the first %d frame(s), which jump to the motion", clip.source, start)
    return BvhClip({k: v[start:] for k, v in p.items()}, clip.fps, clip.source, clip.rest)


def resample(clip: BvhClip, fps: float) -> BvhClip:
    """The clip at ``fps`` (linear interpolation of the keypoints)."""
    n = next(iter(clip.points.values())).shape[0]
    duration = (n - 1) / clip.fps
    times = np.arange(0.0, duration + 1e-9, 1.0 / fps)
    src = np.arange(n) / clip.fps
    pts = {k: np.stack([np.interp(times, src, v[:, a]) for a in range(3)], axis=1)
           for k, v in clip.points.items()}
    return BvhClip(pts, fps, clip.source, clip.rest)


def clip_motion(clip: BvhClip, dims: BodyDims, keep_translation: bool = False,
                drift_window_s: float = 1.0, spine: str = "rigid", clavicles: str = "rest") -> MotionFrames:
    """Retarget ``clip`` onto ``dims`` (see module docstring), turned to face +Y at its start.

    ``spine="rigid"``: the spine is one straight bone along the file's pelvis-to-neck
    direction. ``"bent"``: it bends at the chest as the file's spine bends relative to the
    clip's first frame (:func:`spine_bend`); the pelvis-to-neck direction stays the file's.

    ``clavicles="rest"``: each clavicle (neck to shoulder) turns as the file's turns away from
    its direction in the file's rest pose, in the torso's frame (:func:`clavicle_dirs`): a
    file's neck joint lies above or below its shoulders by its skeleton's convention (-11 to
    +25 degrees in the shared files), which is not motion. ``"file"``: the file's neck-to-
    shoulder directions as they are (the generator before 2026-12-14: the synthetic clavicles
    then leave the init pose's shoulder line for the file's geometry during the blend).

    The pelvis starts above the origin. By default the horizontal drift of the pelvis (a moving
    average over ``drift_window_s``) is removed, as on a treadmill, keeping sway, height and
    turning (clips shorter than the window lose their whole horizontal path);
    ``keep_translation`` keeps the whole path. The pelvis height is in file units
    scaled to the body; grounding is left to the caller.
    """
    p = clip.points
    F = len(p["neck"])
    pelvis = (p["l_hip"] + p["r_hip"]) / 2
    hip_axis = p["l_hip"][0] - p["r_hip"][0]
    forward = np.cross(hip_axis, [0.0, 0.0, 1.0])
    heading = np.arctan2(forward[1], forward[0])
    turn = np.pi / 2 - heading
    c, s = np.cos(turn), np.sin(turn)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def world(v):
        return v @ Rz.T

    def direction(a, b):
        return normalize(world(p[b] - p[a]))

    leg_file = np.median(np.linalg.norm(p["l_knee"] - p["l_hip"], axis=1)
                         + np.linalg.norm(p["l_ankle"] - p["l_knee"], axis=1))
    dirs = np.zeros((F, len(BONES), 3))
    chord = normalize(world(p["neck"] - pelvis))
    dirs[:, B["spine"]] = dirs[:, B["upper_spine"]] = chord
    if spine == "bent":
        lower, upper = spine_bend(chord, normalize(world(p["chest"] - pelvis)),
                                  normalize(world(p["neck"] - p["chest"])),
                                  normalize(world(p["l_hip"] - p["r_hip"])))
        dirs[:, B["spine"]], dirs[:, B["upper_spine"]] = lower, upper
    elif spine != "rigid":
        raise ValueError(f"spine: expected 'rigid' or 'bent', got {spine!r}")
    dirs[:, B["hip_axis"]] = direction("r_hip", "l_hip")
    dirs[:, B["neck_head"]] = direction("neck", "head")
    if clavicles not in ("rest", "file"):
        raise ValueError(f"clavicles: expected 'rest' or 'file', got {clavicles!r}")
    hips_right = -dirs[:, B["hip_axis"]]                      # left to right hip
    for side in "lr":
        dirs[:, B[f"{side}_clavicle"]] = direction("neck", f"{side}_shoulder")
        if clavicles == "rest" and clip.rest is not None:
            r = clip.rest
            dirs[:, B[f"{side}_clavicle"]] = clavicle_dirs(
                dirs[:, B[f"{side}_clavicle"]], chord, hips_right,
                normalize(r[f"{side}_shoulder"] - r["neck"]),
                normalize(r["neck"] - (r["l_hip"] + r["r_hip"]) / 2), normalize(r["r_hip"] - r["l_hip"]),
                -1.0 if side == "l" else 1.0)
        dirs[:, B[f"{side}_upper_arm"]] = direction(f"{side}_shoulder", f"{side}_elbow")
        dirs[:, B[f"{side}_forearm"]] = direction(f"{side}_elbow", f"{side}_wrist")
        dirs[:, B[f"{side}_thigh"]] = direction(f"{side}_hip", f"{side}_knee")
        dirs[:, B[f"{side}_shank"]] = direction(f"{side}_knee", f"{side}_ankle")
        if f"{side}_toe" in p:
            dirs[:, B[f"{side}_toe"]] = _sole_direction(
                direction(f"{side}_ankle", f"{side}_toe"), dirs[:, B[f"{side}_shank"]],
                p[f"{side}_ankle"][:, 2], p[f"{side}_toe"][:, 2], PLANTED_FRACTION * leg_file)
        else:  # no toe in the file: feet point where the hips face
            left = dirs[:, B["hip_axis"]]
            dirs[:, B[f"{side}_toe"]] = normalize(np.cross(left, [0.0, 0.0, 1.0]))
    scale = (dims.segments.thigh + dims.ankle.knee_ankle) / leg_file
    path = world(pelvis - pelvis[0] * [1.0, 1.0, 0.0]) * scale
    if not keep_translation:
        window = 2 * int(round(drift_window_s * clip.fps / 2)) + 1
        if window < F:   # the drift: a local straight-line fit (no lag at the clip's ends)
            path[:, :2] -= savgol_filter(path[:, :2], window, 1, axis=0, mode="interp")
        else:
            path[:, :2] = 0.0
        path[:, :2] -= path[0, :2]
    return MotionFrames(path, dirs)


def _torso_frames(up: np.ndarray, right: np.ndarray) -> np.ndarray:
    """(..., 3, 3) frames with columns ``right`` (made orthogonal to ``up``), up x right, up."""
    right = orthogonal_part(right, up)
    return np.stack([right, np.cross(up, right), up], axis=-1)


def clavicle_dirs(clavicle: np.ndarray, chord: np.ndarray, hips: np.ndarray, rest_clavicle: np.ndarray,
                  rest_chord: np.ndarray, rest_hips: np.ndarray, side: float) -> np.ndarray:
    """One clavicle's synthetic directions (F, 3): the file's ``clavicle`` (F, 3) turned, in the
    torso's frame (up ``chord``, right along ``hips``, left-to-right hip directions; (F, 3)),
    by the rotation that takes its rest direction (``rest_clavicle`` in the rest frame of
    ``rest_chord``, ``rest_hips``; (3,)) onto the synthetic rest clavicle, ``side`` (-1 left,
    +1 right) times the frame's right: the file's skeleton geometry is dropped, its clavicle's
    motion (shrugs, protraction, the shoulders turning against the hips) kept."""
    rest_local = _torso_frames(rest_chord, rest_hips).T @ rest_clavicle
    turn, _ = Rotation.align_vectors([[side, 0.0, 0.0]], [rest_local])
    frames = _torso_frames(chord, hips)                                   # (F, 3, 3)
    local = np.einsum("fji,fj->fi", frames, clavicle)
    return normalize(np.einsum("fij,fj->fi", frames, turn.apply(local)))


def spine_bend(chord: np.ndarray, lower: np.ndarray, upper: np.ndarray,
               hips: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The synthetic spine's lower and upper directions (F, 3) from a file's spine.

    ``chord``: the file's pelvis-to-neck directions (F, 3); ``lower``, ``upper``: pelvis to
    the spine's middle and the middle to the neck; ``hips``: right-to-left hip directions.
    A file's spine is bent even at rest (its hips lie ahead of the lumbar spine), and the
    synthetic body's rest spine is straight, so only the change of bend is kept: the bend,
    as a rotation vector from ``lower`` to ``upper`` in the body's frame (hips, chord), less
    the first frame's, is split evenly about ``chord`` (the lower half turned back by half,
    the upper on by half), so that the chest-to-chord geometry is symmetric and the synthetic
    pelvis-to-neck direction is the file's."""
    frame = _torso_frames(chord, hips)                                   # (F, 3, 3) columns
    axis = np.cross(lower, upper)
    angle = np.arctan2(np.linalg.norm(axis, axis=-1), np.sum(lower * upper, axis=-1))
    vec = normalize(axis) * angle[:, None]                               # world rotation vectors
    local = np.einsum("fji,fj->fi", frame, vec)
    local = local - local[:1]
    half = 0.5 * np.einsum("fij,fj->fi", frame, local)
    return Rotation.from_rotvec(-half).apply(chord), Rotation.from_rotvec(half).apply(chord)


#: a foot is planted where its ankle and toe are both within this fraction of the leg length
#: of their lowest heights in the clip
PLANTED_FRACTION = 0.03


def _sole_direction(toe: np.ndarray, shank: np.ndarray, ankle_z: np.ndarray,
                    toe_z: np.ndarray, tolerance: float) -> np.ndarray:
    """Heel-to-toe directions (F, 3) of the sole from the BVH's ankle-to-toe directions ``toe``.

    A BVH's toe joint lies below its ankle joint, so the ankle-to-toe vector points down even
    when the foot stands flat (by 10-25 degrees in the shared files); body.toml's ``[ankle]``
    model and the synthetic foot take the sole's direction. The pitch of the ankle-to-toe
    vector in the frames where the foot is planted (ankle and toe both near their lowest) is
    taken as that anatomical offset and removed from every frame, by turning the toe
    direction about the foot's lateral axis (the normal of the shank-foot plane).
    ``tolerance``: how far above their lowest the ankle and toe of a planted foot may be, file
    units."""
    planted = (ankle_z <= ankle_z.min() + tolerance) & (toe_z <= toe_z.min() + tolerance)
    if not planted.any():
        return toe
    pitch = float(np.median(np.arcsin(np.clip(toe[planted, 2], -1.0, 1.0))))
    if not -np.radians(45) < pitch < 0.0:
        return toe
    lateral = np.cross(shank, toe)
    n = np.linalg.norm(lateral, axis=1, keepdims=True)
    ok = n[:, 0] > 1e-6
    lateral = lateral / np.where(n > 1e-6, n, 1.0)
    turned = np.cos(-pitch) * toe + np.sin(-pitch) * np.cross(lateral, toe)
    return normalize(np.where(ok[:, None], turned, toe))


def slerp_dirs(a: np.ndarray, b: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Spherical interpolation of unit vectors ``a`` -> ``b`` (..., 3) at weights ``w`` (n,).

    Returns (n, ..., 3).
    """
    dot = np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)
    omega = np.arccos(dot)[None]
    w = np.asarray(w, float).reshape((-1,) + (1,) * a.ndim)[..., 0]
    small = omega < 1e-6
    so = np.where(small, 1.0, np.sin(omega))
    ka = np.where(small, 1 - w, np.sin((1 - w) * omega) / so)
    kb = np.where(small, w, np.sin(w * omega) / so)
    return normalize(ka[..., None] * a + kb[..., None] * b)
