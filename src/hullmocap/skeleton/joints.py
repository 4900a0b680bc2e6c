"""Names and orders shared by every stage: the 15 standard joints, the 5 tracked features, limbs.

These orders are part of the file formats (docs/formats.md): arrays of joints are always
``(..., 15, 3)`` in ``JOINT_NAMES`` order, arrays of features ``(..., 5, ...)`` in
``FEATURE_NAMES`` order, arrays of limbs ``(..., 4)`` in ``LIMB_NAMES`` order.
"""

from __future__ import annotations

JOINT_NAMES: tuple[str, ...] = (
    "head", "neck", "pelvis",
    "l_shoulder", "l_elbow", "l_hand",
    "r_shoulder", "r_elbow", "r_hand",
    "l_hip", "l_knee", "l_foot",
    "r_hip", "r_knee", "r_foot",
)
JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(JOINT_NAMES)}

FEATURE_NAMES: tuple[str, ...] = ("head", "l_hand", "r_hand", "l_foot", "r_foot")
FEATURE_INDEX: dict[str, int] = {name: i for i, name in enumerate(FEATURE_NAMES)}
#: the hands' and the feet's rows among the features, left then right
HAND_FEATURES: tuple[int, int] = (FEATURE_INDEX["l_hand"], FEATURE_INDEX["r_hand"])
FOOT_FEATURES: tuple[int, int] = (FEATURE_INDEX["l_foot"], FEATURE_INDEX["r_foot"])
#: index into JOINT_NAMES of each feature (the features are standard joints)
FEATURE_JOINTS: tuple[int, ...] = tuple(JOINT_INDEX[n] for n in FEATURE_NAMES)

LIMB_NAMES: tuple[str, ...] = ("l_arm", "r_arm", "l_leg", "r_leg")
#: (root, middle, end) standard joints of each limb, in LIMB_NAMES order
LIMB_JOINTS: tuple[tuple[str, str, str], ...] = (
    ("l_shoulder", "l_elbow", "l_hand"),
    ("r_shoulder", "r_elbow", "r_hand"),
    ("l_hip", "l_knee", "l_foot"),
    ("r_hip", "r_knee", "r_foot"),
)
