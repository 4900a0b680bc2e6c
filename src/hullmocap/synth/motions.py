"""Built-in procedural motions, each starting in the initialization pose (paper section 3).

A motion is built in the person's own frame (facing +Y, left -X, up +Z), as bone directions
(:class:`~hullmocap.synth.bones.MotionFrames`), so bone lengths stay exact. Frames
``0 .. n_init - 1`` hold the initialization pose; the motion then starts from it smoothly (its
amplitude ramps up over :data:`RAMP_S` seconds).

- ``init``: the initialization pose, static.
- ``wave``: arms raising and lowering, elbows bending.
- ``squat``: knees bending, pelvis going down and back, arms coming forward.
- ``step``: walking in place, knees lifted, arms swinging.
- ``turn``: rotating about the vertical axis (+-100 degrees).
- ``reach``: hands crossing in front of the torso, then coming near the head (occlusions).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from hullmocap.skeleton.body import BodyDims

from .bones import FORWARD, LEFT, UP, B, MotionFrames, init_pose_dirs, normalize, orthogonal_part

RAMP_S = 0.6  # seconds over which a motion's amplitude grows from zero


def smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def _col(a: np.ndarray) -> np.ndarray:
    return np.asarray(a, float)[:, None]


def arm_direction(lat: np.ndarray, elev, swing) -> np.ndarray:
    """Upper-arm direction (F, 3) from elevation above horizontal and forward swing (radians)."""
    e, s = _col(elev), _col(swing)
    return np.cos(e) * np.cos(s) * lat + np.cos(e) * np.sin(s) * FORWARD + np.sin(e) * UP


def bend(v: np.ndarray, toward: np.ndarray, angle) -> np.ndarray:
    """Rotate unit vectors ``v`` (F, 3) by ``angle`` (F,) radians toward ``toward`` (F, 3) or (3,)."""
    perp = orthogonal_part(np.broadcast_to(toward, v.shape), v)
    a = _col(angle)
    return normalize(np.cos(a) * v + np.sin(a) * perp)


def knee_from_ik(hip: np.ndarray, ankle: np.ndarray, thigh: float, shank: float,
                 forward: np.ndarray) -> np.ndarray:
    """Knee positions (F, 3) of a two-bone leg reaching ``ankle`` from ``hip``, bending forward."""
    d = ankle - hip
    n = np.linalg.norm(d, axis=1, keepdims=True)
    n_clamped = np.clip(n, 1e-6, thigh + shank - 1e-9)
    u = d / n
    x = (thigh**2 - shank**2 + n_clamped**2) / (2 * n_clamped)
    h = np.sqrt(np.clip(thigh**2 - x**2, 0.0, None))
    return hip + x * u + h * orthogonal_part(np.broadcast_to(forward, d.shape), u)


def _still(n: int, splay: float) -> MotionFrames:
    return MotionFrames(np.zeros((n, 3)), np.repeat(init_pose_dirs(splay)[None], n, axis=0))


def _wave(t, amp, dims, splay):
    m = _still(len(t), splay)
    w = 2 * np.pi / 2.5
    for side, lat, phase in (("l", LEFT, 0.0), ("r", -LEFT, np.pi / 2)):
        elev = amp * np.radians(50) * np.sin(w * t + phase)
        upper = arm_direction(lat, elev, np.zeros_like(t))
        elbow = amp * np.radians(85) * (0.5 - 0.5 * np.cos(w * t + phase))
        m.dirs[:, B[f"{side}_upper_arm"]] = upper
        m.dirs[:, B[f"{side}_forearm"]] = bend(upper, UP, elbow)
    return m


def _step(t, amp, dims, splay):
    m = _still(len(t), splay)
    w = 2 * np.pi / 1.4
    for side, lat, phase in (("l", LEFT, 0.0), ("r", -LEFT, np.pi)):
        lift = amp * np.clip(np.sin(w * t + phase), 0, None) ** 1.5
        thigh = bend(np.broadcast_to(m.dirs[0, B[f"{side}_thigh"]], (len(t), 3)).copy(),
                     FORWARD, np.radians(65) * lift)
        m.dirs[:, B[f"{side}_thigh"]] = thigh
        m.dirs[:, B[f"{side}_shank"]] = bend(thigh, -FORWARD, np.radians(95) * lift)
        swing = -amp * np.radians(25) * np.sin(w * t + phase)
        upper = arm_direction(lat, -amp * np.radians(45), swing)
        m.dirs[:, B[f"{side}_upper_arm"]] = upper
        m.dirs[:, B[f"{side}_forearm"]] = bend(upper, FORWARD, amp * np.radians(20))
    return m


def _squat(t, amp, dims, splay):
    m = _still(len(t), splay)
    w = 2 * np.pi / 3.0
    depth = amp * (0.5 - 0.5 * np.cos(w * t))
    s, a = dims.segments, dims.ankle
    scale = s.thigh / 0.43
    m.pelvis[:, 2] = -0.30 * scale * depth
    m.pelvis[:, 1] = -0.10 * scale * depth
    spine = bend(np.broadcast_to(UP, (len(t), 3)).copy(), FORWARD, np.radians(30) * depth)
    m.dirs[:, B["spine"]] = spine
    m.dirs[:, B["upper_spine"]] = spine
    m.dirs[:, B["neck_head"]] = bend(spine, -FORWARD, np.radians(20) * depth)
    leg = s.thigh + a.knee_ankle
    for side, lat in (("l", LEFT), ("r", -LEFT)):
        hip = m.pelvis + s.pelvis_hip * lat
        ankle0 = s.pelvis_hip * lat + leg * init_pose_dirs(splay)[B[f"{side}_thigh"]]
        ankle = np.broadcast_to(ankle0, hip.shape)
        knee = knee_from_ik(hip, ankle, s.thigh, a.knee_ankle, FORWARD + 0.15 * lat)
        bent = (depth > 0)[:, None]   # standing frames keep the exact init-pose legs
        for bone, v in (("thigh", knee - hip), ("shank", ankle - knee)):
            k = B[f"{side}_{bone}"]
            m.dirs[:, k] = np.where(bent, normalize(v), m.dirs[:, k])
        upper = arm_direction(lat, np.zeros_like(t), np.radians(70) * depth)
        m.dirs[:, B[f"{side}_upper_arm"]] = upper
        m.dirs[:, B[f"{side}_forearm"]] = upper
    return m


def _turn(t, amp, dims, splay):
    m = _still(len(t), splay)
    heading = amp * np.radians(100) * np.sin(2 * np.pi / 5.0 * t)
    c, s = np.cos(heading), np.sin(heading)
    rot = np.zeros((len(t), 3, 3))
    rot[:, 0, 0], rot[:, 0, 1], rot[:, 1, 0], rot[:, 1, 1], rot[:, 2, 2] = c, -s, s, c, 1
    m.dirs[:] = np.einsum("fij,fbj->fbi", rot, m.dirs)
    return m


# reach: key poses per arm (fraction of the 4 s cycle, swing, elevation, elbow, bend weights
# medial/up); the right arm is lower while crossing so that the arms pass each other
_REACH_KEYS = np.array([
    # phase, swing, elev_l, elev_r, elbow, medial, up
    [0.00, 0, 0, 0, 0, 1, 0],
    [0.30, 100, -5, -18, 35, 1, 0],
    [0.55, 75, 45, 45, 125, 0.3, 1],
    [0.80, 0, 0, 0, 0, 1, 0],
    [1.00, 0, 0, 0, 0, 1, 0],
])


def _reach(t, amp, dims, splay):
    m = _still(len(t), splay)
    phase = (t / 4.0) % 1.0
    k = np.searchsorted(_REACH_KEYS[:, 0], phase, side="right") - 1
    k = np.clip(k, 0, len(_REACH_KEYS) - 2)
    lo, hi = _REACH_KEYS[k], _REACH_KEYS[k + 1]
    x = smoothstep((phase - lo[:, 0]) / (hi[:, 0] - lo[:, 0]))[:, None]
    key = lo + (hi - lo) * x
    for side, lat, col in (("l", LEFT, 2), ("r", -LEFT, 3)):
        upper = arm_direction(lat, amp * np.radians(key[:, col]), amp * np.radians(key[:, 1]))
        toward = normalize(key[:, 5:6] * -lat + key[:, 6:7] * UP)
        m.dirs[:, B[f"{side}_upper_arm"]] = upper
        m.dirs[:, B[f"{side}_forearm"]] = bend(upper, toward, amp * np.radians(key[:, 4]))
    return m


MOTIONS: dict[str, Callable] = {"init": lambda t, amp, dims, splay: _still(len(t), splay), "wave": _wave,
                                "squat": _squat, "step": _step, "turn": _turn, "reach": _reach}


def procedural_motion(name: str, dims: BodyDims, n_frames: int, fps: float, n_init: int,
                      leg_splay: float = np.radians(6.0)) -> MotionFrames:
    """A built-in motion of ``n_frames`` frames at ``fps``, the first ``n_init`` in the init pose
    (legs ``leg_splay`` radians from the vertical).

    The pelvis is at the origin horizontally; its height is set later by grounding the feet.
    """
    if name not in MOTIONS:
        raise ValueError(f"motion: unknown built-in motion {name!r}; choose one of "
                         f"{sorted(MOTIONS)} or give a .bvh file")
    t = np.maximum(np.arange(n_frames) - n_init, 0) / fps
    amp = smoothstep(t / RAMP_S)
    return MOTIONS[name](t, amp, dims, leg_splay)
