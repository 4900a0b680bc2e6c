"""The synthetic person's volume: capsules and ellipsoids placed on the skeleton's joints.

Skin only where the paper's trackers look (head, hands, bare feet); a long-sleeved shirt and
long trousers elsewhere. Every standard joint lies inside one of the primitives, so it projects
inside the silhouette of every camera that sees it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hullmocap.skeleton.body import BodyDims

from .bones import J, foot_down, normalize, orthogonal_part
from .shapes import Capsule, CutEllipsoid, Ellipsoid

SKIN, SHIRT, TROUSERS = 1, 2, 3
#: how far sleeves and trousers reach over the hand and foot (metres): enough for a solid joint
OVERLAP = 0.02
MATERIAL_NAMES = {SKIN: "skin", SHIRT: "shirt", TROUSERS: "trousers"}

#: names of the primitives, in the order :func:`body_primitives` returns them
PRIMITIVE_NAMES: tuple[str, ...] = (
    "head", "neck", "torso", "shoulders", "hips",
    "l_upper_arm", "l_forearm", "l_hand", "r_upper_arm", "r_forearm", "r_hand",
    "l_thigh", "l_shank", "l_foot", "r_thigh", "r_shank", "r_foot",
    "chest",    # the torso's upper half ("torso" is its lower half; docs/synth.md)
)
#: primitive index of each tracked feature, in FEATURE_NAMES order
FEATURE_PRIMITIVES: tuple[int, ...] = tuple(
    PRIMITIVE_NAMES.index(n) for n in ("head", "l_hand", "r_hand", "l_foot", "r_foot"))
#: the limb each feature is attached to (it covers the feature's own end, which is no occlusion)
FEATURE_LIMBS: tuple[int, ...] = tuple(
    PRIMITIVE_NAMES.index(n) for n in ("neck", "l_forearm", "r_forearm", "l_shank", "r_shank"))


@dataclass(frozen=True)
class BodyShape:
    """Sizes of the synthetic volumes that ``body.toml`` does not hold, metres (1.745 m person;
    :meth:`for_body` scales them with the body's height)."""

    head_semi: tuple[float, float, float] = (0.075, 0.095, 0.11)  # lateral, front-back, vertical
    neck_radius: float = 0.05
    torso_depth: float = 0.11          # front-back semi-axis of the torso ellipsoid
    torso_width_factor: float = 1.15   # lateral semi-axis / radii.torso
    shoulder_radius: float = 0.065
    hip_radius: float = 0.10
    hand_radius: float = 0.045         # across the hand (along it: wrist to hand centre)
    foot_semi: tuple[float, float, float] = (0.11, 0.048, 0.04)  # heel-toe, lateral, vertical

    def scaled(self, k: float) -> "BodyShape":
        return BodyShape(tuple(k * v for v in self.head_semi), k * self.neck_radius,
                         k * self.torso_depth, self.torso_width_factor, k * self.shoulder_radius,
                         k * self.hip_radius, k * self.hand_radius,
                         tuple(k * v for v in self.foot_semi))

    @classmethod
    def for_body(cls, dims: BodyDims) -> "BodyShape":
        """The default shape scaled like ``dims`` (by its spine length against the default)."""
        return cls().scaled(dims.segments.neck_pelvis / BodyDims().segments.neck_pelvis)


def _frame(primary: np.ndarray, hint: np.ndarray) -> np.ndarray:
    """Orthonormal axes (3, 3) as columns: ``hint`` made orthogonal, ``primary``, their cross.

    Where ``hint`` is (nearly) parallel to ``primary`` (a forearm along the shoulder line), the
    world axis least aligned with ``primary`` is used instead, so the axes stay orthonormal.
    """
    z = normalize(primary)
    h = normalize(hint)
    if abs(h @ z) > 0.9 or not np.any(h):
        h = np.eye(3)[int(np.argmin(np.abs(z)))]
    x = orthogonal_part(h, z)
    return np.stack([x, np.cross(z, x), z], axis=1)


def body_primitives(p: np.ndarray, toe_dirs: np.ndarray, dims: BodyDims, shape: BodyShape):
    """Primitives ``[(primitive, material), ...]`` for one frame.

    ``p``: joints (len(SYNTH_JOINTS), 3) metres; ``toe_dirs``: (2, 3) heel-to-toe directions of
    the left and right foot.

    Order as :data:`PRIMITIVE_NAMES`.
    """
    r = dims.radii
    toes = {"l": toe_dirs[0], "r": toe_dirs[1]}
    up = normalize(p[J["head"]] - p[J["neck"]])
    lateral = p[J["l_shoulder"]] - p[J["r_shoulder"]]
    head_axes = _frame(up, lateral)          # columns: lateral, front-back, up
    hs = shape.head_semi
    head = Ellipsoid(p[J["head"]], head_axes, np.array(hs))
    # clothing ends where the skin begins, so that each skin region is whole and its centre is
    # the feature's joint (the neck's cap reaches just under the chin)
    neck_top = p[J["head"]] - (hs[2] + 0.2 * shape.neck_radius) * up
    neck = Capsule(p[J["neck"]] - 0.02 * up, neck_top, shape.neck_radius)
    # the torso: an ellipsoid about the chest along each half of the spine, cut where the two
    # meet (the plane across the mean spine direction); one ellipsoid where the spine is straight
    chest = p[J["chest"]]
    lower, upper = normalize(chest - p[J["pelvis"]]), normalize(p[J["neck"]] - chest)
    cut = normalize(lower + upper)
    torso_len = np.linalg.norm(chest - p[J["pelvis"]]) + np.linalg.norm(p[J["neck"]] - chest)
    semi = np.array([shape.torso_width_factor * r.torso, shape.torso_depth, 0.58 * torso_len])
    hint = p[J["l_hip"]] - p[J["r_hip"]] + lateral
    torso = CutEllipsoid(Ellipsoid(chest, _frame(lower, hint), semi), chest, cut)
    chest_piece = CutEllipsoid(Ellipsoid(chest, _frame(upper, hint), semi), chest, -cut)
    shoulders = Capsule(p[J["l_shoulder"]], p[J["r_shoulder"]], shape.shoulder_radius)
    hips = Capsule(p[J["l_hip"]], p[J["r_hip"]], shape.hip_radius)
    prims = [(head, SKIN), (neck, SHIRT), (torso, SHIRT), (shoulders, SHIRT), (hips, TROUSERS)]
    for side in "lr":
        sh, el, wr, ha = (p[J[f"{side}_{n}"]] for n in ("shoulder", "elbow", "wrist", "hand"))
        along = normalize(ha - el)
        hand = Ellipsoid(ha, _frame(along, lateral), np.array(
            [shape.hand_radius, shape.hand_radius, np.linalg.norm(ha - wr)]))
        sleeve_end = wr - (r.forearm - OVERLAP) * along   # the sleeve ends just past the wrist
        prims += [(Capsule(sh, el, r.upper_arm), SHIRT), (Capsule(el, sleeve_end, r.forearm), SHIRT),
                  (hand, SKIN)]
    for side in "lr":
        hip, kn, an, ft = (p[J[f"{side}_{n}"]] for n in ("hip", "knee", "ankle", "foot"))
        toe = normalize(toes[side])
        down = foot_down(an - kn, toe)
        fs = shape.foot_semi
        foot_axes = np.stack([np.cross(down, toe), toe, -down], axis=1)  # lateral, toe, up
        foot = Ellipsoid(ft, foot_axes, np.array([fs[1], fs[0], fs[2]]))
        hem = an - (r.shank - OVERLAP) * normalize(an - kn)   # the trousers end at the ankle
        prims += [(Capsule(hip, kn, r.thigh), TROUSERS), (Capsule(kn, hem, r.shank), TROUSERS),
                  (foot, SKIN)]
    prims.append((chest_piece, SHIRT))
    return prims


def lowest_point(prims) -> float:
    """Lowest z (metres) of the two feet (the last primitive of each leg)."""
    z = []
    for name in ("l_foot", "r_foot"):
        foot = prims[PRIMITIVE_NAMES.index(name)][0]
        z.append(foot.centre[2] - np.sqrt(np.sum((foot.semi * foot.axes[2, :]) ** 2)))
    return float(min(z))
