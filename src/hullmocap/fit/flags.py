"""The per-frame flags of a fitted frame (``joints.npz`` ``flags``, a bit field), in one place
for the fitter, the pipeline and the exports (docs/formats.md, section 14.1)."""

from __future__ import annotations

#: a tracker was re-initialized in this frame
FLAG_REINITIALIZED = 1
#: at least one limb's rho was carried over from the previous frame (limb almost straight)
FLAG_RHO_CARRIED = 2
#: the visual hull of this frame was empty
FLAG_EMPTY_HULL = 4
#: a feature could not be triangulated; its position is predicted
FLAG_FEATURE_MISSING = 8
#: at least one limb's match score is below the configured threshold
FLAG_LOW_SCORE = 16
#: a tracked foot was not on its own component of the hull below the knees and the hull's foot
#: point replaced it (fit improvement ``feet_from_hull``)
FLAG_FEET_FROM_HULL = 32
#: a tracked hand lay beyond its arm's reach of its shoulder (its tracker on another blob, a
#: foot or the other hand): the fit carried the hand with the shoulder instead (fit
#: improvement ``hands_in_reach``)
FLAG_HAND_OUT_OF_REACH = 64
#: bit -> name, in bit order
FLAG_NAMES: dict[int, str] = {FLAG_REINITIALIZED: "reinitialized", FLAG_RHO_CARRIED: "rho_carried",
                              FLAG_EMPTY_HULL: "empty_hull",
                              FLAG_FEATURE_MISSING: "feature_missing",
                              FLAG_LOW_SCORE: "low_score", FLAG_FEET_FROM_HULL: "feet_from_hull",
                              FLAG_HAND_OUT_OF_REACH: "hand_out_of_reach"}
ALL_FLAGS = sum(FLAG_NAMES)


def tracking_flags(reinitialized, predicted) -> int:
    """The bits a frame's tracked features set: :data:`FLAG_REINITIALIZED` where any tracker
    was re-initialized, :data:`FLAG_FEATURE_MISSING` where any feature is predicted
    (``reinitialized``, ``predicted``: (5,) bool, one per feature)."""
    flags = 0
    if reinitialized.any():
        flags |= FLAG_REINITIALIZED
    if predicted.any():
        flags |= FLAG_FEATURE_MISSING
    return flags


def flag_names(value: int) -> list[str]:
    """Names of the bits set in one ``flags`` value, in bit order (ValueError on unknown bits)."""
    value = int(value)
    if value < 0 or value & ~ALL_FLAGS:
        raise ValueError(f"flags: unknown bits in {value}; known bits sum to {ALL_FLAGS}")
    return [name for bit, name in FLAG_NAMES.items() if value & bit]
