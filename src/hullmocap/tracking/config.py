"""Settings of the feature trackers (:class:`TrackingConfig`, ``[tracking]`` of config.toml,
and what counts as the initialization pose, :class:`InitPoseConfig`, ``[tracking.init]``;
docs/config.md lists them with units, docs/tracking.md says what each check does). Kept apart
from :mod:`hullmocap.tracking.tracker` so that the tracker's module holds the tracking alone; it is
re-exported there (``hullmocap.tracking.tracker.TrackingConfig``)."""

from __future__ import annotations

from dataclasses import dataclass, field

from hullmocap.validate import nested_settings


@dataclass(frozen=True)
class InitPoseConfig:
    """What counts as the initialization pose (``[tracking.init]`` of config.toml; docs/tracking.md,
    "Initialization"): standing, facing the front pair, arms out to the sides, legs apart or
    next to each other, held still. Lengths are shares of the silhouette's height."""

    head_top: float = 0.12          # the head's tip at most this far below the silhouette's top
    feet_bottom: float = 0.12       # each foot's tip at most this far above its bottom
    arms_out: float = 0.25          # each hand at least this far sideways of the body's centre
    hands_above: float = 0.5        # the hands above this far down from the top (not lowered)
    min_width: float = 0.6          # the silhouette at least this wide (arms spread)
    min_protrusion: float = 0.04    # a medial-axis branch shorter than this is a spur
    legs_apart: float = 0.25        # legs that separate this far above the feet: the feet cut
    #                                 off their own branches; closer (legs next to each other) ...
    foot_band: float = 0.06         # ... the feet are the two blobs of the silhouette's lowest rows
    hold_frames: int = 3            # the pose in this many frames in a row ...
    hold_move: float = 0.003        # ... the silhouettes' boundary moving less than this over them

    def __post_init__(self):
        for name in ("head_top", "feet_bottom", "arms_out", "hands_above", "min_width",
                     "min_protrusion", "legs_apart", "foot_band", "hold_move"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value <= 1:
                raise ValueError(f"init {name}: expected a share of the height in (0, 1], got {value!r}")
        if isinstance(self.hold_frames, bool) or not isinstance(self.hold_frames, int) or self.hold_frames < 1:
            raise ValueError(f"init hold_frames: expected an integer >= 1, got {self.hold_frames!r}")


@dataclass(frozen=True)
class TrackingConfig:
    """Settings of the feature trackers (docs/tracking.md)."""

    mode: str = "paper"              # "paper": the front pair; "all": every camera
    hue_bins: int = 30
    sat_bins: int = 32
    hue_tolerance: int = 10          # OpenCV hue units (0-180) around the region's median
    sat_tolerance: int = 70          # saturation units (0-255)
    min_value: int = 25              # darker pixels carry no reliable hue
    search_margin: float = 0.5       # the search window grows by this fraction per side ...
    search_min_px: int = 6           # ... and at least this many pixels
    lost_fraction: float = 0.25      # mass below this fraction of the initial mass: lost
    merge_overlap: float = 0.5       # windows overlapping this much (of the smaller): merged
    swap_threshold: float = 15.0     # a pair scoring this badly (see _pair_score) is checked ...
    swap_gain: float = 2.0           # ... and exchanged in a camera when that scores this much better
    jump_px_per_m: float = 100.0     # 3D jumps count as this many pixels per metre in that score
    reacquire_px: float = 40.0       # a re-detected blob must lie this close to the prediction
    max_growth: float = 2.5          # a window never grows beyond this times its initial size
    head_fix: bool = True            # a hand's tracker on the face, the head's elsewhere: exchanged
    head_fix_near: float = 0.5       # ... a hand's tracker this close (of the head's size) to where
    head_fix_far: float = 1.0        # ... the head stands over the feet, the head's this far
    split_growth: float = 1.5        # a hand's window this many times its initial area: if it
    #                                  holds two skin blobs, it is shrunk to one (_one_blob) ...
    split_speed_m: float = 0.01      # ... while both hands move less than this per frame (held
    #                                  close, not crossing: there the window decision decides)
    reach_margin: float = 1.15       # a hand farther than this times its arm from its shoulder ...
    reach_swap_m: float = 0.10       # ... by this much, where exchanged both are within: relabel
    feet_order_m: float = 0.05       # the left foot this far right of the right one: relabel ...
    feet_order_raised_m: float = 0.20  # ... unless a foot is this far above its init-pose height
    #                                  (a raised foot crosses the midline: kicks, crossing steps)
    feet_apart_m: float = 0.06       # feet closer than this: one is on the other's blob
    foot_max_height: float = 0.35    # a foot above this fraction of the init height: wrong blob
    hands_close_m: float = 0.15      # hands closer than this: their labelling is decided ...
    hands_apart_m: float = 0.20      # ... once they are this far apart again for 3 frames ...
    hands_window_gain: float = 1.5   # ... by the smoother joining trajectories (this much smoother)
    split_hands: bool = False        # the hands' search windows overlapping: each steps on its
    #                                  side of the bisector of their predicted centres
    audit: bool = True               # the skin audit (tracking.audit): hands and feet checked
    #                                  against the skin blobs of every camera in 3D ...
    audit_every: int = 10            # ... every this many frames, and where a check says so ...
    audit_near_m: float = 0.30       # ... (a pair's two, or a hand and the head, this close) ...
    audit_px: float = 3.0            # ... a blob pair reprojecting within this is a skin point ...
    audit_join_m: float = 0.04       # ... points this close are one ...
    audit_on_m: float = 0.05         # ... a feature this close to one sits on it ...
    audit_gain_m: float = 0.05       # ... and a pair is re-placed when that costs this much less
    audit_support: int = 3           # ... onto points seen on a blob by this many cameras ...
    audit_head_m: float = 0.20       # ... and this far from the head ...
    audit_apart_m: float = 0.15      # ... and from the pair's own points (not the hand it holds)
    audit_side_w: float = 0.5        # ... a hand nearer the other shoulder than its own, or the
    #                                  feet the wrong way round, costs this much per metre
    reset_on_init_pose: bool = True  # the person in the init pose again: trackers restarted there ...
    reset_every: int = 30            # ... looked at most once per this many frames ...
    reset_aspect: float = 0.85       # ... when both front silhouettes are this wide at the init
    #                                  hand height, for their height, as in the init frame ...
    reset_m: float = 0.10            # ... and a feature's tracker is this far off its region
    init: InitPoseConfig = field(default_factory=InitPoseConfig)   # the pose: [tracking.init]

    def __post_init__(self):
        nested_settings(self, "init", InitPoseConfig, "tracking.init")    # [tracking.init]
        if self.mode not in ("paper", "all"):
            raise ValueError(f"tracking mode: expected 'paper' or 'all', got {self.mode!r}")

