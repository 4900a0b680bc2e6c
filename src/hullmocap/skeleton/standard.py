"""The standard animation skeleton of ``motion.bvh``: hierarchy, rest pose, rotations, FK.

Hierarchy (docs/formats.md section 14, "motion.bvh"; docs/export.md); each BVH joint sits at the
standard joint in brackets::

    Hips (pelvis)
    ├─ Spine (at the pelvis: the paper's one rigid spine bone, turned by the torso frame)
    │  └─ Neck (neck)
    │     ├─ Head (head) ── End Site (head top)
    │     ├─ LeftShoulder (neck: the clavicle) ─ LeftArm (l_shoulder) ─ LeftForeArm (l_elbow)
    │     │                                      ─ LeftHand (l_hand) ── End Site
    │     └─ RightShoulder ... as left
    ├─ LeftUpLeg (l_hip) ─ LeftLeg (l_knee) ─ LeftFoot (l_foot) ── End Site
    └─ RightUpLeg ... as left

Everything here is in **world axes** (Z up, metres, the person facing +Y in the rest pose, so
the person's left is -X); the BVH writer converts to BVH's Y-up axes at the file boundary.
The rest pose is a T-pose (:data:`REST`). A rotation ``G`` of a joint is **global**
(``world_from_rest``): a rest-pose vector attached to the joint's bone maps to ``G @ v`` in
the world, so ``child = joint + G_joint @ rest_offset_child``. Local rotations are
``G_parent.T @ G_joint`` (the root's local is its global).
"""

from __future__ import annotations

import warnings

import numpy as np

from hullmocap.validate import as_array

from .body import BodyDims
from .joints import JOINT_INDEX, JOINT_NAMES, LIMB_NAMES

__all__ = ["BVH_JOINTS", "BVH_PARENTS", "JOINT_TO_BVH", "END_SITES", "REST",
           "rest_offsets", "end_site_offsets", "spine_position", "standard_rotations",
           "standard_inputs", "local_rotations", "global_rotations", "check_rotations",
           "forward_kinematics", "REST_HINGES"]

_X, _Y, _Z = np.eye(3)
#: rest hinge axes per limb (LIMB_NAMES order): the flexion is a positive rotation about them
REST_HINGES = {"l_arm": -_Z, "r_arm": _Z, "l_leg": -_X, "r_leg": -_X}

# The one table of the skeleton. Per joint: name, parent, the standard joint it sits at (None:
# Spine), its rest offset from the parent as (unit direction, segment of BodyDims.segments or
# None, factor: offset = direction * factor * segment, or direction * factor metres without a
# segment), and how its global rotation is found (see standard_rotations):
#   ("pelvis",)                      the pelvis frame
#   ("aim", child, ref, rest_ref)    rest offset of ``child`` onto the current direction to it,
#                                    twist from ``ref`` ("torso" = torso forward, or a limb's
#                                    hinge) matched against ``rest_ref``
#   ("parent",)                      the parent's rotation (identity local)
REST = (
    ("Hips", None, "pelvis", (_Z, None, 0.0), ("pelvis",)),
    ("Spine", "Hips", None, (_Z, None, 0.0), ("aim", "Neck", "torso", _Y)),
    ("Neck", "Spine", "neck", (_Z, "neck_pelvis", 1.0), ("aim", "Head", "torso", _Y)),
    ("Head", "Neck", "head", (_Z, "head_neck", 1.0), ("parent",)),
) + tuple(
    row for side, name, sx in (("l", "Left", -1.0), ("r", "Right", 1.0)) for row in (
        (f"{name}Shoulder", "Neck", None, (sx * _X, None, 0.0),
         ("aim", f"{name}Arm", "torso", _Y)),
        (f"{name}Arm", f"{name}Shoulder", f"{side}_shoulder", (sx * _X, "neck_shoulder", 1.0),
         ("aim", f"{name}ForeArm", f"{side}_arm", REST_HINGES[f"{side}_arm"])),
        (f"{name}ForeArm", f"{name}Arm", f"{side}_elbow", (sx * _X, "upper_arm", 1.0),
         ("aim", f"{name}Hand", f"{side}_arm", REST_HINGES[f"{side}_arm"])),
        (f"{name}Hand", f"{name}ForeArm", f"{side}_hand", (sx * _X, "forearm", 1.0),
         ("parent",)),
    )
) + tuple(
    row for side, name, sx in (("l", "Left", -1.0), ("r", "Right", 1.0)) for row in (
        (f"{name}UpLeg", "Hips", f"{side}_hip", (sx * _X, "pelvis_hip", 1.0),
         ("aim", f"{name}Leg", f"{side}_leg", REST_HINGES[f"{side}_leg"])),
        (f"{name}Leg", f"{name}UpLeg", f"{side}_knee", (-_Z, "thigh", 1.0),
         ("aim", f"{name}Foot", f"{side}_leg", REST_HINGES[f"{side}_leg"])),
        (f"{name}Foot", f"{name}Leg", f"{side}_foot", (-_Z, "shank", 1.0), ("parent",)),
    )
)

#: the J = 18 BVH joints, in the depth-first order of the file (every parent first)
BVH_JOINTS: tuple[str, ...] = tuple(row[0] for row in REST)
_BVH_INDEX = {name: i for i, name in enumerate(BVH_JOINTS)}
#: index of each BVH joint's parent in BVH_JOINTS (-1 for Hips)
BVH_PARENTS: tuple[int, ...] = tuple(-1 if row[1] is None else _BVH_INDEX[row[1]] for row in REST)
#: for each of the 15 standard joints (JOINT_NAMES order), the BVH joint that sits at it
JOINT_TO_BVH: tuple[int, ...] = tuple(
    next(i for i, row in enumerate(REST) if row[2] == name) for name in JOINT_NAMES)
#: end sites: (parent BVH joint, rest offset in metres, world axes); file order
END_SITES: tuple[tuple[str, tuple[float, float, float]], ...] = (
    ("Head", (0.0, 0.0, 0.10)),
    ("LeftHand", (-0.08, 0.0, 0.0)),
    ("RightHand", (0.08, 0.0, 0.0)),
    ("LeftFoot", (0.0, 0.08, 0.0)),
    ("RightFoot", (0.0, 0.08, 0.0)),
)

#: a reference axis closer than this (sine of the angle) to the bone is degenerate
DEGENERATE_SINE = 1e-6
#: a bone shorter than this (metres) has no direction
DEGENERATE_LENGTH = 1e-9
#: largest accepted deviation from orthonormality of input rotation matrices, and from unit
#: length of input hinge axes
ROTATION_TOLERANCE = 1e-5
HINGE_TOLERANCE = 1e-3
#: how far (metres) the ``spine`` argument may lie from where the pelvis frame puts Spine
SPINE_TOLERANCE = 1e-3


def rest_offsets(dims: BodyDims) -> np.ndarray:
    """(J, 3) rest offset of each BVH joint from its parent, metres, world axes (Hips: 0)."""
    _check_dims(dims)
    out = np.zeros((len(REST), 3))
    for i, (_, _, _, (direction, segment, factor), _) in enumerate(REST):
        length = factor * (getattr(dims.segments, segment) if segment else 1.0)
        out[i] = direction * length
    return out


def _check_dims(dims) -> None:
    if not isinstance(dims, BodyDims):
        raise ValueError(f"dims: expected a hullmocap.skeleton.body.BodyDims, got {type(dims).__name__}")


def end_site_offsets() -> np.ndarray:
    """(5, 3) rest offsets of the end sites (:data:`END_SITES` order) from their joints, metres."""
    return np.array([offset for _, offset in END_SITES], dtype=np.float64)


def spine_position(pelvis_position, pelvis, dims: BodyDims) -> np.ndarray:
    """(F, 3) where the BVH puts Spine: at the pelvis (``pelvis_position``; zero offset from
    Hips: the paper's one rigid spine bone from the pelvis to the neck, turned by Spine).

    Parameters
    ----------
    pelvis_position : (F, 3) float array, metres
    pelvis : (F, 3, 3) float array
        Pelvis frames ``world_from_rest`` (columns right, forward, up).
    """
    _check_dims(dims)
    p = as_array(pelvis_position, "pelvis_position", (None, 3))
    r = check_rotations(pelvis, "pelvis", (len(p),))
    return p + 0.0 * r[:, :, 2]


def standard_rotations(positions, spine, torso, pelvis, hinges, dims: BodyDims) -> np.ndarray:
    """Global (``world_from_rest``) rotation of every BVH joint from fitted joint positions.

    Parameters
    ----------
    positions : (F, 15, 3) float array, metres
        The standard joints (``hullmocap.skeleton.joints.JOINT_NAMES`` order), finite.
    spine : (F, 3) float array, metres, or None
        The Spine joint's position. The BVH cannot put Spine anywhere but
        :func:`spine_position` (Hips is the pelvis frame and its Spine offset is constant), so
        ``spine`` is only checked: more than :data:`SPINE_TOLERANCE` from that point in any
        frame gives a ``UserWarning`` saying in how many frames and how far the BVH's neck
        (and everything above it) then is from ``positions``. None skips the check.
    torso : (F, 3, 3) float array
        Torso frames ``world_from_rest`` (columns right along the shoulder line, forward, up
        along the spine); only its forward axis is used, as the twist reference of Spine, Neck
        and the shoulders.
    pelvis : (F, 3, 3) float array
        Pelvis frames ``world_from_rest`` (right from l_hip to r_hip, forward, up): Hips' rotation.
    hinges : (F, 4, 3) float array
        Unit hinge axes of the elbows and knees (``LIMB_NAMES`` order): the axis about which
        the lower segment turns when the limb flexes, right-handed (a bent limb's
        ``normalize(upper x lower)``), defined by the fitter also when the limb is straight.
        In the rest T-pose they are -Z (left arm), +Z (right arm), -X (legs).
    dims : BodyDims
        The rest offsets (:func:`rest_offsets`).

    Returns
    -------
    (F, J, 3, 3) float array
        Global rotations of :data:`BVH_JOINTS`, exactly orthonormal.

    Notes
    -----
    Rules, joint by joint in :data:`BVH_JOINTS` order (each joint's position is first found by
    forward kinematics from its parent, so an error in a length does not bend later bones):

    - Hips: the pelvis frame (re-orthonormalized).
    - A joint that aims (Spine, Neck, the shoulders, arms, forearms, thighs, shanks): the
      rotation that maps the rest offset of its child onto the direction from the joint to the
      child's standard joint (Spine aims at neck, Neck at head, LeftShoulder at l_shoulder,
      LeftArm at l_elbow, LeftForeArm at l_hand, LeftUpLeg at l_knee, LeftLeg at l_foot), with
      the twist that maps a rest reference axis as near as possible onto a current one: the
      torso's forward (rest +Y) for Spine, Neck and the shoulders, the limb's hinge (rest
      :data:`REST_HINGES`) for the arm and forearm, thigh and shank. When the hinge is
      orthogonal to both segments, the forearm's (shank's) local rotation is a pure rotation
      about its rest hinge axis.
    - Head, hands, feet: the parent's rotation (identity local): the head's, hands' and feet's
      own orientations are not tracked.
    - Degenerate cases, deterministic: a current reference within :data:`DEGENERATE_SINE` of
      the bone direction is replaced by the parent's image of the rest reference
      (``G_parent @ rest_ref``: no twist relative to the parent), and if that is degenerate
      too, the parent's image of ``rest_bone x rest_ref`` is matched to itself instead. A
      bone shorter than :data:`DEGENERATE_LENGTH` keeps the parent's rotation. LeftShoulder's
      zero offset (it sits at the neck) needs no rule: its position is the neck's.

    The contract: :func:`forward_kinematics` of the result, from ``positions[:, pelvis]``,
    reproduces ``positions`` within 1e-6 m whenever they have the body's constant lengths in
    this skeleton's sense: l_hip and r_hip at ``pelvis_hip`` along the pelvis frame's right,
    the neck at ``neck_pelvis`` from the pelvis (:func:`spine_position`), the other bones at their
    :class:`BodyDims` lengths, the shoulders at ``neck_shoulder`` from the neck.
    """
    _check_dims(dims)
    p = as_array(positions, "positions", (None, len(JOINT_NAMES), 3))
    F = len(p)
    torso_r = check_rotations(torso, "torso", (F,))
    pelvis_r = check_rotations(pelvis, "pelvis", (F,))
    h = as_array(hinges, "hinges", (F, len(LIMB_NAMES), 3))
    norms = np.linalg.norm(h, axis=-1)
    off_unit = np.abs(norms - 1.0) > HINGE_TOLERANCE
    if off_unit.any():
        f, k = np.unravel_index(int(np.argmax(off_unit)), norms.shape)   # the first one
        raise ValueError(f"hinges: expected unit vectors (within {HINGE_TOLERANCE}), got length "
                         f"{norms[f, k]:.6g} at frame {f}, limb {LIMB_NAMES[k]}")
    h = h / norms[..., None]
    pelvis_pos = p[:, JOINT_INDEX["pelvis"]]
    spine_err = None
    if spine is not None:
        s = as_array(spine, "spine", (F, 3))
        spine_err = np.linalg.norm(s - spine_position(pelvis_pos, pelvis_r, dims), axis=-1)
    offsets = rest_offsets(dims)
    refs = {"torso": torso_r[:, :, 1]}
    refs.update({name: h[:, k] for k, name in enumerate(LIMB_NAMES)})
    G = np.empty((F, len(REST), 3, 3))
    pos = np.empty((F, len(REST), 3))
    for j, (name, _, _, _, rule) in enumerate(REST):
        parent = BVH_PARENTS[j]
        if parent < 0:
            pos[:, j], G[:, j] = pelvis_pos, pelvis_r
            continue
        pos[:, j] = pos[:, parent] + np.einsum("fij,j->fi", G[:, parent], offsets[j])
        if rule[0] == "parent":
            G[:, j] = G[:, parent]
            continue
        _, child, ref, rest_ref = rule
        c = _BVH_INDEX[child]
        target = p[:, JOINT_INDEX[REST[c][2]]]
        rest_dir = offsets[c] / np.linalg.norm(offsets[c])
        G[:, j] = _aim(rest_dir, target - pos[:, j], rest_ref, refs[ref], G[:, parent])
    if spine_err is not None and F and spine_err.max() > SPINE_TOLERANCE:
        bad = spine_err > SPINE_TOLERANCE
        neck = np.linalg.norm(pos[:, _BVH_INDEX["Neck"]] - p[:, JOINT_INDEX["neck"]], axis=-1)
        f = int(np.argmax(spine_err))
        warnings.warn(
            f"spine: in {int(bad.sum())} of {F} frames (worst: frame {f}, {spine_err[f]:.4g} m) "
            f"the Spine point is not where the BVH can put it (at the pelvis, "
            f"spine_position): the BVH's neck, and every joint above it, is off by up to "
            f"{neck[bad].max():.4g} m in those frames", UserWarning, stacklevel=2)
    return G


def _aim(d0: np.ndarray, bone: np.ndarray, r0: np.ndarray, ref: np.ndarray,
         parent: np.ndarray) -> np.ndarray:
    """(F, 3, 3) rotations mapping unit ``d0`` (3,) onto the direction of ``bone`` (F, 3) and
    the unit ``r0`` (3,), orthogonal to ``d0``, as near as possible onto ``ref`` (F, 3); the
    degenerate cases of :func:`standard_rotations` fall back on ``parent`` (F, 3, 3)."""
    length = np.linalg.norm(bone, axis=-1, keepdims=True)
    d = bone / np.where(length > DEGENERATE_LENGTH, length, 1.0)
    rest_a, a = np.broadcast_to(r0, ref.shape).copy(), _perp(ref, d)
    for fallback_rest in (r0, np.cross(d0, r0)):
        bad = np.linalg.norm(a, axis=-1) < DEGENERATE_SINE
        if not bad.any():
            break
        alt = np.einsum("fij,j->fi", parent, fallback_rest)
        rest_a[bad], a[bad] = fallback_rest, _perp(alt[bad], d[bad])
    a /= np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), 1e-300)
    rest_frame = np.stack([np.broadcast_to(d0, a.shape), rest_a, np.cross(d0, rest_a)], -1)
    frame = np.stack([d, a, np.cross(d, a)], -1)
    out = frame @ np.swapaxes(rest_frame, -1, -2)
    short = length[:, 0] <= DEGENERATE_LENGTH
    bad = np.linalg.norm(a, axis=-1) < 0.5   # both fallbacks degenerate: cannot happen for
    out[short | bad] = parent[short | bad]    # orthonormal parents, kept as a guard
    return out


def _perp(v: np.ndarray, d: np.ndarray) -> np.ndarray:
    """The part of ``v`` (F, 3) orthogonal to the unit ``d`` (F, 3)."""
    return v - np.sum(v * d, axis=-1, keepdims=True) * d


def check_rotations(value, name: str, shape: tuple = (None,)) -> np.ndarray:
    """Rotation matrices ``value`` of shape ``shape + (3, 3)`` (None: any length) checked to be
    orthonormal within :data:`ROTATION_TOLERANCE` with determinant +1 (else ValueError naming
    ``name`` and the first bad index), returned exactly orthonormal (their polar factor)."""
    r = as_array(value, name, tuple(shape) + (3, 3))
    if not r.size:
        return r
    dev = np.abs(np.swapaxes(r, -1, -2) @ r - np.eye(3)).max(axis=(-1, -2))
    det = np.linalg.det(r)
    bad = (dev > ROTATION_TOLERANCE) | (det <= 0)
    if bad.any():
        at = np.unravel_index(int(np.argmax(bad)), bad.shape)
        where = f"frame {at[0]}" + (f", joint {at[1]}" if len(at) > 1 else "")
        raise ValueError(f"{name}: expected rotation matrices (orthonormal within "
                         f"{ROTATION_TOLERANCE}, determinant +1); at {where} the deviation is "
                         f"{dev[at]:.3g} and the determinant {det[at]:.6g}")
    u, _, vt = np.linalg.svd(r)
    return u @ vt


def standard_inputs(root_position, rotations, dims: BodyDims) -> tuple[np.ndarray, ...]:
    """The arguments of :func:`standard_rotations` that describe a pose of this skeleton.

    The inverse of :func:`standard_rotations` up to twist: ``standard_rotations(*
    standard_inputs(root, G, dims), dims)`` gives a pose with the same joint positions.

    Parameters
    ----------
    root_position : (F, 3) float array, metres
    rotations : (F, J, 3, 3) float array, global rotations of :data:`BVH_JOINTS`
    dims : BodyDims

    Returns
    -------
    positions (F, 15, 3), spine (F, 3), torso (F, 3, 3) (Spine's rotation: up along the
    spine), pelvis (F, 3, 3) (Hips' rotation), hinges (F, 4, 3) (each arm's and thigh's
    rotation applied to its rest hinge axis).
    """
    g = check_rotations(rotations, "rotations", (None, len(REST)))
    pos = forward_kinematics(root_position, g, dims)
    hinges = np.stack([g[:, _BVH_INDEX[joint]] @ REST_HINGES[limb] for joint, limb in
                       (("LeftArm", "l_arm"), ("RightArm", "r_arm"),
                        ("LeftUpLeg", "l_leg"), ("RightUpLeg", "r_leg"))], axis=1)
    return (pos[:, list(JOINT_TO_BVH)], pos[:, _BVH_INDEX["Spine"]], g[:, _BVH_INDEX["Spine"]],
            g[:, 0], hinges)


def local_rotations(global_rotations) -> np.ndarray:
    """(F, J, 3, 3) local rotations ``G_parent.T @ G`` (the root's: its global) of (F, J, 3, 3)
    global rotations of :data:`BVH_JOINTS`."""
    g = as_array(global_rotations, "global_rotations", (None, len(REST), 3, 3))
    out = g.copy()
    for j, parent in enumerate(BVH_PARENTS):
        if parent >= 0:
            out[:, j] = np.swapaxes(g[:, parent], -1, -2) @ g[:, j]
    return out


def global_rotations(local) -> np.ndarray:
    """(F, J, 3, 3) global rotations from (F, J, 3, 3) local ones (inverse of
    :func:`local_rotations`)."""
    loc = as_array(local, "local", (None, len(REST), 3, 3))
    out = loc.copy()
    for j, parent in enumerate(BVH_PARENTS):
        if parent >= 0:
            out[:, j] = out[:, parent] @ loc[:, j]
    return out


def forward_kinematics(root_position, rotations, dims: BodyDims, *, local: bool = False,
                       end_sites: bool = False) -> np.ndarray:
    """World positions of the BVH joints from the root position and joint rotations.

    Parameters
    ----------
    root_position : (F, 3) float array, metres
        Hips, i.e. the pelvis.
    rotations : (F, J, 3, 3) float array
        Global (``world_from_rest``) rotations of :data:`BVH_JOINTS`, or local ones with
        ``local=True``.
    dims : BodyDims
        The rest offsets (:func:`rest_offsets`).
    end_sites : bool
        Also return the 5 end sites (:data:`END_SITES` order) after the joints.

    Returns
    -------
    (F, J, 3) or (F, J + 5, 3) float array, metres
        ``positions[:, JOINT_TO_BVH]`` are the 15 standard joints in ``JOINT_NAMES`` order.
    """
    root = as_array(root_position, "root_position", (None, 3))
    rot = as_array(rotations, "rotations", (len(root), len(REST), 3, 3))
    g = global_rotations(rot) if local else rot
    offsets = rest_offsets(dims)
    pos = np.empty((len(root), len(REST), 3))
    for j, parent in enumerate(BVH_PARENTS):
        pos[:, j] = root if parent < 0 else \
            pos[:, parent] + np.einsum("fij,j->fi", g[:, parent], offsets[j])
    if not end_sites:
        return pos
    ends = [pos[:, _BVH_INDEX[name]] + np.einsum("fij,j->fi", g[:, _BVH_INDEX[name]], off)
            for name, off in zip((n for n, _ in END_SITES), end_site_offsets())]
    return np.concatenate([pos, np.stack(ends, axis=1)], axis=1)
