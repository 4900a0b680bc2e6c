"""Initialization by GVD decomposition and colour tracking of head, hands and feet, against the
truth of synthetic captures (4 cameras, 320x240, silhouettes from the background model)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from helpers import SIZE, centre_of, silhouettes, track_capture
from hullmocap.camera.model import Camera, Rig
from hullmocap.evaluation.evaluate import swap_and_recovery
from hullmocap.skeleton.joints import FEATURE_JOINTS, FEATURE_NAMES
from hullmocap.synth.motions import MOTIONS
from hullmocap.tracking.camshift import backprojection_table, bgr_to_hue_saturation, track_step
from hullmocap.tracking.geometry import RigGeometry
from hullmocap.tracking.gvd import (
    NotInitPose,
    check_init_pose,
    decompose,
    front_facing,
    person_left_in_image,
)
from hullmocap.tracking.reference import ReferenceTracker, _clamp_window
from hullmocap.tracking.start import InitPoseRecovery, stack, start_tracking, track_sequence
from hullmocap.tracking.tracker import FeatureTracker, TrackingConfig


def left_dirs(rec):
    c = centre_of(rec)
    facing = front_facing(rec.rig, ("cam0", "cam1"), c)
    return [person_left_in_image(rec.rig[i], c, facing) for i in (0, 1)]


def _check_regions(rec, masks, label, tol_px: float = 6.0):
    truth_uv = rec.rig.project(rec.scene.joints[0, list(FEATURE_JOINTS)])
    for c, left in enumerate(left_dirs(rec)):
        dec = decompose(masks[c], left)
        cents = np.array([dec.regions[n].centroid for n in FEATURE_NAMES])
        d = np.linalg.norm(cents[:, None] - truth_uv[c][None], axis=2)       # (found, true)
        assert np.array_equal(np.argmin(d, axis=1), np.arange(5)), (label, c, np.round(d, 1))
        assert np.all(np.diag(d) < tol_px), (label, c, np.round(np.diag(d), 1))
        for n in FEATURE_NAMES:
            assert dec.regions[n].mask.sum() >= 3


@pytest.mark.parametrize("motion", sorted(MOTIONS))
def test_initialization_finds_all_five_features_in_every_motion(rendered, motion):
    rec = rendered(motion, frames=12, sample=1, **SIZE)
    _check_regions(rec, silhouettes(rec)[0], motion)


@pytest.mark.slow
def test_initialization_in_captures_made_from_each_bvh_file(rendered, bvh_files):
    for f in bvh_files:
        rec = rendered(str(f), frames=26, sample=1, **SIZE)
        _check_regions(rec, silhouettes(rec)[0], f.name)


@pytest.mark.parametrize("splay, size", [(0.0, (320, 240)), (1.0, (320, 240)), (-1.5, (640, 480))])
def test_initialization_with_the_legs_next_to_each_other(rendered, splay, size):
    """The paper's pose: legs straight down, next to each other (0 degrees: the feet a hip
    width apart; -1.5: the legs touch down to the ankles, the feet apart by a few pixels at
    640x480): all five regions found where the features are."""
    rec = rendered("init", frames=12, sample=1, leg_splay_deg=splay, size=size, cameras=4)
    _check_regions(rec, silhouettes(rec)[0], f"leg splay {splay}", 6.0 * size[0] / 320)


def test_a_hold_is_told_from_a_movement_by_the_silhouettes_boundary():
    """The hold's measure: the mean displacement of the boundary over the silhouette's height,
    half a pixel of flicker allowed."""
    from hullmocap.tracking.start import _moved

    body = np.zeros((240, 320), bool)
    body[40:200, 140:180] = True                  # 160 px tall
    same = body.copy()
    same[40, 140:150] = False                     # flicker: 10 of 400 boundary pixels
    assert _moved([body], [same]) == 0.0
    shifted = np.roll(body, 4, axis=1)            # moved 4 px sideways
    boundary = 2 * (160 + 40) - 4
    assert _moved([body], [shifted]) == pytest.approx((2 * 4 * 160 / boundary - 0.5) / 160)


def test_frames_that_are_not_the_init_pose_are_refused_with_a_reason(rendered):
    rec = rendered("reach", frames=90, sample=10, **SIZE)       # hands crossed, then at the head
    masks = silhouettes(rec)
    left = left_dirs(rec)[0]
    assert check_init_pose(masks[0][0], left) == (True, "initialization pose")
    refused = [check_init_pose(m[0], left) for m in masks[4:8]]
    assert not any(ok for ok, _ in refused)
    assert all(reason for _, reason in refused)
    together = rendered("init", frames=12, sample=1, leg_splay_deg=-3.0, **SIZE)   # feet touch
    with pytest.raises(NotInitPose, match="feet together"):
        decompose(silhouettes(together)[0][0], left)
    with pytest.raises(NotInitPose, match="no person"):
        decompose(np.zeros((240, 320), bool), left)
    with pytest.raises(ValueError, match="bool mask"):
        decompose(np.zeros((240, 320), np.uint8), left)


def test_a_small_person_is_refused_with_a_hint_and_found_without_the_opening(rendered):
    """At 160x120 the person is 60 px tall and the arms 2-3 px thick: the silhouette's opening
    (radius 1) breaks them and the init pose is refused, with a hint that names the cause and
    the setting; without the opening it is found."""
    from hullmocap.silhouette.model import SilhouetteConfig, fit_rig, segment_frame
    rec = rendered("init", frames=12, sample=1, size=(160, 120), cameras=4)
    left = left_dirs(rec)[0]
    masks = segment_frame(fit_rig(rec.rig, rec.backgrounds), rec.images[0])
    with pytest.raises(NotInitPose, match=r"only \d+ px tall.*open_radius = 0"):
        decompose(masks[0], left)
    masks = segment_frame(fit_rig(rec.rig, rec.backgrounds, SilhouetteConfig(open_radius=0)), rec.images[0])
    assert check_init_pose(masks[0], left) == (True, "initialization pose")


@pytest.mark.parametrize("mode", ["paper", "all"])
@pytest.mark.parametrize("motion", ["wave", "squat", "step"])
@pytest.mark.slow
def test_tracking_accuracy(rendered, motion, mode):
    rec = rendered(motion, frames=90, sample=90, **SIZE)
    out, e2, e3 = track_capture(rec, mode)
    med2, med3 = np.nanmedian(e2), np.median(e3) * 1000
    print(f"\n{motion} {mode}: median 2D {med2:.2f} px, median 3D {med3:.1f} mm; per feature 3D "
          f"{np.round(np.median(e3, axis=0) * 1000, 1)} mm; re-initializations {int(out['reinitialized'].sum())}")
    assert med2 <= 3.0 and med3 <= 20.0
    assert np.isfinite(out["xyz"]).all()


def _exchange_head_and_left_hand(tracker) -> None:
    """Put the head's trackers on the left hand's blobs and back, in every camera, and their
    3D states with them (a permutation consistent in 3D)."""
    for tracks in tracker.tracks:
        a, b = tracks[0], tracks[1]
        (a.window, a.centre), (b.window, b.centre) = (b.window, b.centre), (a.window, a.centre)
    tracker.xyz[[0, 1]] = tracker.xyz[[1, 0]]


_REACH_MASKS = {}


def _reach_with_a_fault(rendered, config, frames, at, fault, recover=False):
    """Track the 130-frame ``reach`` capture's frames 1 .. ``frames`` - 1 with ``config``,
    ``fault(tracker)`` done just before frame ``at`` (InitPoseRecovery as in the pipeline with
    ``recover``): per frame, the FrameFeatures and the true features (5, 3)."""
    rec = rendered("reach", frames=130, sample=130, **SIZE)
    if id(rec) not in _REACH_MASKS:
        _REACH_MASKS[id(rec)] = silhouettes(rec)
    masks = _REACH_MASKS[id(rec)]
    truth = rec.scene.joints[rec.frame_indices][:, list(FEATURE_JOINTS)]
    tracker = start_tracking(rec.rig, ("cam0", "cam1"), centre_of(rec), rec.images[0], masks[0], config)
    recovery = InitPoseRecovery(tracker, rec.rig, ("cam0", "cam1"), centre_of(rec), masks[0]) if recover else None
    out = []
    for f in range(1, frames):
        if f == at:
            fault(tracker)
        ff = tracker.update(rec.images[f], masks[f])
        if recovery is not None:
            ff = recovery.check(rec.images[f], masks[f], ff)
        out.append(ff)
    return out, truth[1:frames]


@pytest.mark.slow
def test_trackers_restart_when_the_init_pose_recurs(rendered):
    """reach ends in the init pose. Trackers permuted there on purpose (the head's on the left
    hand and back, in both cameras: what a hand held to the face can leave behind) are put
    right by InitPoseRecovery within a few frames, and flagged; without it they stay wrong.
    (The head check, ``head_fix``, puts this permutation right too: it is off here, standing
    for the permutations no single-frame check sees.)"""
    errors = {}
    for recover in (False, True):   # frame 110: the head's trackers onto the left hand's blobs and back
        out, truth = _reach_with_a_fault(rendered, TrackingConfig(head_fix=False), 130, 110,
                                         _exchange_head_and_left_hand, recover)
        errors[recover] = np.array([np.linalg.norm(ff.xyz - t, axis=1).max() for ff, t in zip(out, truth)])
        if recover:
            assert any(ff.reinitialized[:2].all() for ff in out[109:115])
    assert errors[False][120:].min() > 0.3                    # head and hand stay exchanged
    # put right within 6 frames: as good as the unpermuted run there (per-frame worst feature
    # median 23 mm, at most 48)
    assert np.median(errors[True][116:]) < 0.03 and errors[True][116:].max() < 0.06


@pytest.mark.slow
def test_a_hand_tracker_on_the_face_is_given_back_to_the_head(rendered):
    """The head's trackers and the left hand's exchanged in both front cameras (what a hand
    passing the face can leave behind: consistent in 3D, the hand within reach on the face):
    the head check (``head_fix``: the head stands over the feet as in the init pose) exchanges
    them back within two frames (measured: right from the second, 7-19 mm after); without it
    they stay exchanged."""
    errors = {}
    for fix in (False, True):
        out, truth = _reach_with_a_fault(rendered, TrackingConfig(head_fix=fix), 36, 20,
                                         _exchange_head_and_left_hand)
        errors[fix] = np.array([np.linalg.norm(ff.xyz[:2] - t[:2], axis=1).max() for ff, t in zip(out, truth)])
    assert errors[False][20:].min() > 0.3
    assert errors[True][21:].max() < 0.04                      # frames 22-35


@pytest.mark.slow
def test_reach_keeps_identities_and_recovers_after_occlusions(rendered):
    rec = rendered("reach", frames=130, sample=130, **SIZE)
    out, _, e3 = track_capture(rec)
    truth = rec.scene.joints[rec.frame_indices[1:]][:, list(FEATURE_JOINTS)]
    # an identity swap: a feature the tracker reports as triangulated (not a guess) that lies
    # nearer the other hand's (foot's) truth than its own, the two being apart
    seen = rec.visible[1:, :2].all(axis=1)                               # (F, 5) in both front cameras
    longest, recovery = swap_and_recovery(out["xyz"], out["predicted"], truth, seen)
    print(f"\nreach: longest identity swap {longest} frames; back within 30 mm after occlusions "
          f"{recovery} frames; median 3D {np.median(e3) * 1000:.1f} mm")
    assert longest <= 5
    assert recovery and max(recovery) <= 10


# -- the optimized tracker against the straightforward one (tracking/reference.py) -------------

def _both(rec, mode):
    masks = silhouettes(rec)
    out = []
    for backend, cls in (("camshift", FeatureTracker), ("reference", ReferenceTracker)):
        tracker = start_tracking(rec.rig, ("cam0", "cam1"), centre_of(rec), rec.images[0], masks[0],
                                 TrackingConfig(mode=mode), backend=backend)
        assert type(tracker) is cls            # the same start; that backend's per-frame code
        out.append(stack(track_sequence(tracker, zip(rec.images[1:], masks[1:]))))
    return out


@pytest.mark.parametrize("motion, mode, frames", [("step", "paper", 90), ("squat", "all", 90),
                                                  ("reach", "paper", 130)])
@pytest.mark.slow
def test_optimized_tracker_gives_the_reference_trackers_results(rendered, motion, mode, frames):
    # captures with re-detections, dropped trackers and swap checks (step: 10 re-detections in
    # paper mode, squat: 102 in all mode, reach: hands crossing at the head)
    fast, ref = _both(rendered(motion, frames=frames, sample=frames, **SIZE), mode)
    assert ref["reinitialized"].any()
    for key in ("reinitialized", "predicted"):
        assert np.array_equal(fast[key], ref[key]), key
    for key in ("xyz", "uv", "confidence"):
        np.testing.assert_allclose(fast[key], ref[key], rtol=0, atol=1e-9, err_msg=key)


def _geometry_rig(dist):
    rng = np.random.default_rng(0)
    cams = []
    for i, a in enumerate(np.linspace(0, 2 * np.pi, 4, endpoint=False)):
        eye = [3 * np.cos(a), 3 * np.sin(a), 1.5 + 0.2 * i]
        cams.append(Camera.look_at(f"cam{i}", eye, [0, 0, 1], (320, 240), 300 * rng.uniform(0.9, 1.1),
                                   dist=dist))
    return Rig(tuple(cams))


@pytest.mark.parametrize("dist", [None, [-0.2, 0.05, 0.001, -0.002, 0.01]])
def test_tracking_geometry_agrees_with_the_rig(dist):
    rig = _geometry_rig(dist)
    rng = np.random.default_rng(0)
    geo = RigGeometry(rig, [1, 3])
    for _ in range(50):
        X = rng.uniform([-1, -1, 0], [1, 1, 2], (5, 3))
        X[rng.random(5) < 0.2] = np.nan
        if rng.random() < 0.3:
            X[0] = rig[0].center + 0.5 * (rig[0].center - [0, 0, 1])       # behind camera 0
        for c, cam in enumerate(rig):
            np.testing.assert_array_equal(geo.project(c, X), cam.project(X))
        uv = rig.subset([1, 3]).project(np.nan_to_num(X)) + rng.normal(0, 1.0, (2, 5, 2))
        uv[rng.random((2, 5)) < 0.15] = np.nan
        np.testing.assert_array_equal(geo.triangulate(uv), rig.subset([1, 3]).triangulate(uv, refine=False))


@pytest.mark.parametrize("dist", [None, [-0.2, 0.05, 0.001, -0.002, 0.01], [0.1, 0, 0, 0, 0, 0.05, 0, 0]])
def test_fused_check_agrees_with_the_numpy_geometry(dist):
    rig = _geometry_rig(dist)
    geo = RigGeometry(rig, [2, 0, 3])
    rng = np.random.default_rng(0)
    masks = [rng.random((240, 320)) < 0.9 for _ in rig]       # holes, some points miss
    for _ in range(50):
        X = rng.uniform([-1, -1, 0], [1, 1, 2], (6, 3))
        uv = rig.subset([2, 0, 3]).project(X) + rng.normal(0, 2.0, (3, 6, 2))
        uv[rng.random((3, 6)) < 0.3] = np.nan
        behind = rig[2].center + 0.5 * (rig[2].center - [0, 0, 1])      # behind camera 2, whose
        uv[:, 0] = rig.subset([2, 0, 3]).project(behind[None])[:, 0]     # pixel is of the mirror
        uv[0, 0] = rig[2].project(2 * rig[2].center[None] - behind)[0]  # image: no point
        xyz, err, misses = geo.check(uv, masks)
        expected = geo.triangulate(uv)
        proj = geo.project_all(expected)
        np.testing.assert_allclose(xyz, expected, rtol=0, atol=1e-12)
        np.testing.assert_allclose(err, np.linalg.norm(proj[[2, 0, 3]] - uv, axis=-1), rtol=0, atol=1e-9)
        np.testing.assert_array_equal(misses, geo.misses(proj, masks))
        assert np.isnan(xyz[0]).all()                       # (cameras 0 and 3 alone place it)
        assert np.isfinite(rig.subset([0, 3]).triangulate(uv[1:, :1], refine=False)).all()
        assert geo.check(uv)[2] is None


def test_silhouette_misses_equal_a_test_against_dilated_masks():
    rig = _geometry_rig(None)
    geo = RigGeometry(rig, [0, 1])
    rng = np.random.default_rng(0)
    masks = []
    for _ in rig:
        m = np.zeros((240, 320), np.uint8)
        for _ in range(6):
            cv2.circle(m, (int(rng.integers(0, 320)), int(rng.integers(0, 240))), int(rng.integers(2, 40)), 1, -1)
        masks.append(m.astype(bool))
    dilated = [cv2.dilate(m.view(np.uint8), np.ones((5, 5), np.uint8)) for m in masks]
    uv = rng.uniform([-5, -5], [325, 245], (len(rig), 400, 2))
    uv[:, ::7] = np.nan
    uv[:, 1::50] = [0.0, 0.0]                                           # corners and borders
    uv[:, 2::50] = [319.49, 239.49]
    uv[:, 3::50] = [-0.5, 120.0]
    uv[:, 4::50] = [319.5, 120.0]                                       # just outside
    expected = np.zeros(uv.shape[1], int)
    for c, d in enumerate(dilated):
        px = np.floor(uv[c] + 0.5)
        with np.errstate(invalid="ignore"):
            ok = (px[:, 0] >= 0) & (px[:, 0] < 320) & (px[:, 1] >= 0) & (px[:, 1] < 240)
        p = px[ok].astype(int)
        expected[ok] += d[p[:, 1], p[:, 0]] == 0
    assert 0 < expected.sum() and (expected < len(rig)).any()
    np.testing.assert_array_equal(geo.misses(uv, masks), expected)


def _opencv_step(hsv, mask8, hist, inner, max_size, criteria):
    """The OpenCV chain track_step replaces (the reference tracker's _step)."""
    bp = cv2.calcBackProject([hsv], [0, 1], hist, [0, 180, 0, 256], 1)
    np.multiply(bp, mask8, out=bp)
    _, win = cv2.CamShift(bp, inner, criteria)
    x, y, w, h = _clamp_window(win, max_size, 1.0, bp.shape)
    m = cv2.moments(bp[y:y + h, x:x + w])
    return x, y, w, h, m["m00"], m["m10"], m["m01"]


def test_camshift_kernel_gives_opencvs_windows_and_moments(rendered):
    rec = rendered("reach", frames=90, sample=10, **SIZE)
    masks = silhouettes(rec)
    rng = np.random.default_rng(0)
    for trial in range(1500):
        f, c = int(rng.integers(0, len(masks))), int(rng.integers(0, len(rec.rig)))
        hsv_full = cv2.cvtColor(rec.images[f][c], cv2.COLOR_BGR2HSV)
        mask8 = masks[f][c].view(np.uint8)
        if trial % 2:                                   # sparse random histogram
            hist = (rng.random((30, 32)) * 255 * (rng.random((30, 32)) < 0.3)).astype(np.float32)
        else:                                           # the colours of a random patch
            y, x = int(rng.integers(0, 210)), int(rng.integers(0, 290))
            hist = cv2.calcHist([hsv_full[y:y + 30, x:x + 30]], [0, 1], None, [30, 32], [0, 180, 0, 256])
            cv2.normalize(hist, hist, 0, 255, cv2.NORM_MINMAX)
        h, w = int(rng.integers(3, 120)), int(rng.integers(3, 160))
        y0, x0 = int(rng.integers(0, 240 - h + 1)), int(rng.integers(0, 320 - w + 1))
        hsv, m8 = hsv_full[y0:y0 + h, x0:x0 + w], mask8[y0:y0 + h, x0:x0 + w]
        ix, iy = int(rng.integers(0, w)), int(rng.integers(0, h))
        inner = (ix, iy, int(rng.integers(1, w - ix + 1)), int(rng.integers(1, h - iy + 1)))
        max_size = (int(rng.integers(8, 60)), int(rng.integers(8, 60)))
        iterations, eps = [(10, 0.5), (3, 0.5), (10, 1.0), (20, 2.5)][trial % 4]
        criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, iterations, eps)
        expected = _opencv_step(np.ascontiguousarray(hsv), np.ascontiguousarray(m8), hist, inner,
                                max_size, criteria)
        bgr = rec.images[f][c][y0:y0 + h, x0:x0 + w]
        got = track_step(bgr, m8, backprojection_table(hist), *inner, *max_size, iterations, eps)
        assert got == expected, (trial, inner, (w, h))


def test_hue_and_saturation_equal_opencvs_for_every_colour():
    every = np.arange(1 << 24, dtype=np.uint32)
    image = np.stack([every >> 16, (every >> 8) & 255, every & 255], axis=-1).astype(np.uint8)
    image = image.reshape(4096, 4096, 3)
    np.testing.assert_array_equal(bgr_to_hue_saturation(image), cv2.cvtColor(image, cv2.COLOR_BGR2HSV)[..., :2])


# -- identity checks: swaps the geometry of one frame cannot see ----------------------------------

def _tracker_at_init(rendered):
    rec = rendered("reach", frames=90, sample=10, **SIZE)       # frames 0-1: the init pose
    masks = silhouettes(rec)
    tracker = start_tracking(rec.rig, ("cam0", "cam1"), centre_of(rec), rec.images[0], masks[0])
    truth = rec.scene.joints[rec.frame_indices[1]][list(FEATURE_JOINTS)]
    return rec, masks, tracker, truth


def _exchange(tracker, k, i=1, j=2):
    """Put feature i's tracker (its colours too) where j's is in tracked camera k, and back."""
    tr = tracker.tracks[k]
    for a in ("window", "centre", "velocity", "size0"):
        va, vb = getattr(tr[i], a), getattr(tr[j], a)
        setattr(tr[i], a, vb)
        setattr(tr[j], a, va)


def test_hands_swapped_in_every_camera_are_relabelled_by_arms_reach(rendered):
    # arms spread: the left hand's tracker on the right hand, in both cameras and in 3D (the
    # prediction too), is consistent geometry; only the reach from its shoulder tells
    rec, masks, tracker, truth = _tracker_at_init(rendered)
    for k in range(len(tracker.cameras)):
        _exchange(tracker, k)
    tracker.xyz[[1, 2]] = tracker.xyz[[2, 1]]
    out = tracker.update(rec.images[1], masks[1])
    assert np.all(np.linalg.norm(out.xyz[[1, 2]] - truth[[1, 2]], axis=1) < 0.03)


def test_hands_swapped_in_one_camera_with_the_other_lost_there_are_exchanged(rendered):
    # cam1's left-hand tracker on the right hand, cam1's right-hand tracker lost (its blob held
    # by the other): the right hand is seen by cam0 only, the left hand triangulates wrongly
    rec, masks, tracker, truth = _tracker_at_init(rendered)
    _exchange(tracker, 1)
    tracker.tracks[1][2].lost = True
    out = tracker.update(rec.images[1], masks[1])
    assert np.all(np.linalg.norm(out.xyz[[1, 2]] - truth[[1, 2]], axis=1) < 0.03)
    assert np.isfinite(out.uv[:2, [1, 2]]).all()



@pytest.mark.parametrize("raised, relabelled", [(0.0, True), (0.35, False)])
def test_feet_the_wrong_way_round_are_relabelled_unless_one_is_raised(rendered, raised, relabelled):
    # the right foot 10 cm left of the left foot: both on the floor, the labels are wrong (a
    # walk's feet passing); the right foot raised 35 cm (a kick across the midline, cmu_131),
    # its order tells nothing and the labels stay
    _, _, tracker, truth = _tracker_at_init(rendered)
    lateral = np.r_[tracker.state.lateral, 0.0]
    xyz = truth.copy()
    xyz[1:3] = np.nan                                    # hands unknown: only the feet's checks
    mid = truth[3:5].mean(axis=0)
    xyz[3], xyz[4] = mid + 0.05 * lateral, mid - 0.05 * lateral + [0.0, 0.0, raised]
    cams = len(tracker.cameras)
    uv, err = np.arange(cams * 10.0).reshape(cams, 5, 2), np.zeros((cams, 5))
    predicted = xyz.copy()
    _, out, _, misses = tracker.identity.fix_feet(uv, xyz.copy(), err, np.zeros(5, int), predicted)
    assert not misses.any()
    expected = xyz[[0, 1, 2, 4, 3]] if relabelled else xyz
    np.testing.assert_array_equal(out[3:], expected[3:])
@pytest.mark.parametrize("case", ["two trackers on one hand", "a hand's tracker on a foot"])
@pytest.mark.slow
def test_the_skin_audit_puts_a_hand_back_on_its_own_blob(rendered, case):
    """States every front-pair check accepts, which the skin audit (every camera's skin blobs
    in 3D) sees: the right hand's trackers on the left hand's blob in both front cameras, its
    3D state too (the right hand then untracked); or on the right foot's, the foot's trackers
    lost. Measured: with the audit every feature is within 21 mm (two on one hand) and 57 mm
    (on a foot) in that frame, 32 mm after; without it the right hand stays over a metre off."""
    other = 1 if case == "two trackers on one hand" else 4

    def fault(tracker):
        for tracks in tracker.tracks:
            tracks[2].window, tracks[2].centre = tracks[other].window, tracks[other].centre.copy()
            if other == 4:
                tracks[4].lost = True
        tracker.xyz[2] = tracker.xyz[other]

    errors = {}
    for audit in (False, True):
        out, truth = _reach_with_a_fault(rendered, TrackingConfig(audit=audit), 35, 20, fault)
        errors[audit] = np.array([np.linalg.norm(ff.xyz - t, axis=1).max() for ff, t in zip(out, truth)])
        if audit:
            assert out[19].reinitialized[2]                      # re-placed in frame 20, reported
            print(f"\n{case}: worst feature from frame 20 (mm)", np.round(errors[audit][19:] * 1000).astype(int))
    assert errors[False][19:].min() > 0.5
    assert errors[True][19] < 0.08 and errors[True][20:].max() < 0.05


def test_the_fitted_body_guides_the_trackers_once_the_person_turns(rendered):
    """FeatureTracker.follow_body (the pipeline calls it after each fit, ``guide_trackers``):
    the shoulders are taken as fitted (offsets from the head), and the hips' lateral axis
    replaces the init pose's once the two differ by more than 50 degrees, until they differ by
    less than 40 (in a walk the fitted pelvis swings with the gait; facing the front pair the
    init axis is the better)."""
    from hullmocap.skeleton.joints import JOINT_INDEX as JI

    rec, masks, tracker, _ = _tracker_at_init(rendered)
    joints = rec.scene.joints[rec.frame_indices[1], :15].copy()
    init_lateral = tracker.state.lateral.copy()
    centre = joints[JI["pelvis"]]

    def turned(deg):
        a = np.radians(deg)
        rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
        return (joints - centre) @ rz.T + centre

    tracker.follow_body(turned(20))
    assert np.allclose(tracker.state.lateral, init_lateral)                      # kept
    body = turned(90)
    tracker.follow_body(body)
    hips = body[JI["r_hip"], :2] - body[JI["l_hip"], :2]
    assert np.allclose(tracker.state.lateral, hips / np.linalg.norm(hips))
    assert abs(float(tracker.state.lateral @ init_lateral)) < 0.2                # turned 90 degrees
    assert np.allclose(tracker.state.shoulders, body[[JI["l_shoulder"], JI["r_shoulder"]]] - body[JI["head"]])
    before, lateral = tracker.state.shoulders.copy(), tracker.state.lateral.copy()
    tracker.follow_body(np.full((15, 3), np.nan))                           # nothing to go by
    assert np.allclose(tracker.state.shoulders, before) and np.allclose(tracker.state.lateral, lateral)
    tracker.follow_body(turned(44))                     # turned back, within the 40-50 band:
    assert not np.allclose(tracker.state.lateral, init_lateral)                  # still the fitted
    tracker.follow_body(turned(30))
    assert np.allclose(tracker.state.lateral, init_lateral)                      # the init axis again
    tracker.follow_body(turned(47))                                         # not yet turned
    assert np.allclose(tracker.state.lateral, init_lateral)
    with pytest.raises(ValueError, match="follow_body"):
        tracker.follow_body(np.zeros((5, 3)))


def test_skin_points_lie_on_the_head_hands_and_feet(rendered):
    """The skin audit's 3D skin points (every camera pair's skin blobs triangulated, checked
    against every silhouette) in the init pose: one within 35 mm of each feature's truth
    (measured: head and feet 6-7 mm, hands 30-31: a pair's blob centres, several points per
    hand 30-50 mm off), and no ghost among the points seen on a blob by 3 or more cameras, which
    are all the audit moves a tracker to (the two seen by 2 are 320 and 440 mm off)."""
    rec, masks, tracker, truth = _tracker_at_init(rendered)
    blobs = [tracker.audit.skin_blobs(c, rec.images[1][c], masks[1][c]) for c in range(len(rec.rig))]
    points, seen, support = tracker.audit.skin_points(blobs, masks[1])
    d = np.linalg.norm(truth[:, None] - points[None], axis=-1)                 # (5, P)
    print("\nskin points: nearest to each feature (mm)", np.round(d.min(axis=1) * 1000),
          "; each point's nearest feature (mm)", np.round(d.min(axis=0) * 1000), "support", support)
    assert np.all(d.min(axis=1) < 0.035), np.round(d.min(axis=1) * 1000)
    assert np.all(d.min(axis=0)[support >= 3] < 0.06), np.round(d.min(axis=0) * 1000)
    assert len(seen) == len(points) and np.all(support >= 2) and np.sum(support >= 3) >= 5


@pytest.mark.parametrize("backend", ["camshift", "reference"])
def test_the_components_hold_the_trackers_state_and_call_back_its_backend(rendered, monkeypatch, backend):
    """The identity checks, re-detection and skin audit hold the tracker's one TrackerState
    (a tracker built from its checkpoint state too) and call back the tracker itself as their
    services: a lost tracker's re-detection checks its candidates with the backend's own
    ``check_candidates`` (the reference tracker's, for the reference backend)."""
    rec, masks, _, _ = _tracker_at_init(rendered)
    tracker = start_tracking(rec.rig, ("cam0", "cam1"), centre_of(rec), rec.images[0], masks[0],
                             backend=backend)
    resumed = type(tracker).from_checkpoint_state(tracker.checkpoint_state(), rec.rig, tracker.config)
    for tr in (tracker, resumed):
        for part in (tr.identity, tr.redetection, tr.audit):
            assert part.state is tr.state and part.config is tr.config and part.services is tr
    calls = []
    own = type(tracker).check_candidates

    def counted(self, uv):
        calls.append(uv.shape)
        return own(self, uv)
    monkeypatch.setattr(type(tracker), "check_candidates", counted)
    tracker.tracks[1][1].lost = True                     # cam1's left hand: re-detected
    out = tracker.update(rec.images[1], masks[1])
    assert calls and out.reinitialized[1] and not tracker.tracks[1][1].lost


def test_a_restart_gives_the_skin_audit_new_trusted_positions(rendered):
    """After FeatureTracker.reset (the init pose again) the audit trusts the restarted
    positions, not those from before; the hands' relabelling, which exchanges the trusted
    positions too, works in between, and tracking goes on."""
    rec, masks, tracker, truth = _tracker_at_init(rendered)
    tracker.update(rec.images[1], masks[1])
    assert tracker.state.trusted is not None
    decs = [decompose(masks[1][c], left) for c, left in zip((0, 1), left_dirs(rec))]
    tracker.reset(rec.images[1], masks[1], decs)
    assert tracker.state.trusted is None
    uv = tracker.state.centres()
    xyz = tracker.sub.triangulate(uv)
    tracker.identity.relabel(uv, xyz, np.zeros((2, 5)), np.zeros(5, int), xyz.copy(), 1, 2)
    tracker.identity.relabel(uv, xyz, np.zeros((2, 5)), np.zeros(5, int), xyz.copy(), 1, 2)
    out = tracker.update(rec.images[1], masks[1])
    assert np.all(np.linalg.norm(tracker.state.trusted[1:] - truth[1:], axis=1) < 0.05)
    assert np.all(np.linalg.norm(out.xyz - truth, axis=1) < 0.06)


def test_the_audit_trusts_only_points_seen_by_three_cameras(rendered):
    """A foot alone on a skin point is trusted there only if three cameras see the point on a
    blob: a point one camera's blob supports is where a tracker that jumped onto a merged blob
    sits (mocapbank's kneeling right foot, hidden from one front camera, jumped onto the hands;
    trusted there, it stayed: docs/tracking.md, "Why these settings")."""
    rec, masks, tracker, truth = _tracker_at_init(rendered)
    tracker.update(rec.images[1], masks[1])
    before = tracker.state.trusted.copy()
    xyz = truth.copy()
    xyz[4] = truth[4] + (0.0, 0.3, 0.0)                      # the right foot's tracker elsewhere
    points = xyz.copy()                                      # everybody on a point of its own
    near, holds = np.arange(5), np.ones(5, bool)
    for support, moved in ((np.array([4, 4, 4, 4, 2]), False), (np.array([4, 4, 4, 4, 3]), True)):
        tracker.state.trusted = before.copy()
        tracker.audit.update_trust(xyz, points, near, holds, tracker.audit.supported(support))
        assert np.allclose(tracker.state.trusted[4], points[4]) == moved
        assert np.allclose(tracker.state.trusted[3], points[3])   # the left foot: seen by four


def test_skin_points_without_one_cameras_silhouette_and_no_audit_with_two_cameras(rendered):
    """A camera whose silhouette is empty (a segmentation dropout) is left out of the skin
    points' silhouette and image tests: the other three still give a point near every feature.
    A two-camera rig has no audit (its skin points would be the trackers' own pairs)."""
    rec, masks, tracker, truth = _tracker_at_init(rendered)
    dropped = [m if c != 3 else np.zeros_like(m) for c, m in enumerate(masks[1])]
    blobs = [tracker.audit.skin_blobs(c, rec.images[1][c], dropped[c]) for c in range(len(rec.rig))]
    points, _, support = tracker.audit.skin_points(blobs, dropped)
    d = np.linalg.norm(truth[:, None] - points[None], axis=-1)
    assert np.all(d.min(axis=1) < 0.035), np.round(d.min(axis=1) * 1000)
    assert support.max() <= 3

    pair = rec.rig.subset([0, 1])
    two = start_tracking(pair, ("cam0", "cam1"), centre_of(rec), rec.images[0][:2], masks[0][:2])
    uv = two.state.centres()
    xyz, err, _ = two.triangulate_and_check(uv, silhouettes=False)
    reinit = np.zeros(5, bool)
    out = two.audit.run(rec.images[1][:2], masks[1][:2], uv, xyz, err, reinit)
    assert out[0] is uv and not reinit.any() and two.state.trusted is None


def test_a_hidden_hand_re_detected_on_the_heads_blob_is_dropped_again(rendered):
    """A hand lost in every camera whose re-detection in one camera took the head's blob (a
    hand hidden at the hip, cmu_131's last 50 frames): the skin audit drops that view again,
    so that the hand stays where it was instead of on the ray through the head (docs/tracking.md,
    "Why these settings"). A hand last seen near the head (held to the face) keeps the view."""
    rec, masks, tracker, truth = _tracker_at_init(rendered)
    tracker.update(rec.images[1], masks[1])                    # the audit's trusted positions
    images = [im.copy() for im in rec.images[1]]               # the left hand hidden: grey
    for c, im in enumerate(images):
        u, v = rec.rig[c].project(truth[1][None])[0]
        cv2.circle(im, (int(round(u)), int(round(v))), 9, (90, 90, 90), -1)
    for near_head in (False, True):
        if near_head:
            tracker.state.trusted[1] = tracker.xyz[0] + (0.0, 0.0, -0.15)
        t = tracker.tracks[1][1]                                 # cam1's left hand, re-detected
        t.window, t.centre, t.lost = tracker.tracks[1][0].window, tracker.tracks[1][0].centre.copy(), False
        tracker.tracks[0][1].lost = True                         # and lost in cam0
        tracker.state.audited_at = -100                               # an audit is due
        uv = tracker.state.centres()
        xyz, err, _ = tracker.triangulate_and_check(uv, silhouettes=False)
        reinit = np.zeros(5, bool)
        reinit[1] = True
        head = tracker.tracks[1][0].centre.copy()
        uv, _, _ = tracker.audit.run(images, masks[1], uv, xyz, err, reinit)
        assert t.lost != near_head
        assert (not t.lost and np.linalg.norm(t.centre - head) < 2.0) == near_head


def test_tracking_warnings_say_which_feature_where_and_how_many_frames_it_costs():
    from hullmocap.tracking.summary import tracking_warnings

    frames = np.arange(100, 200)
    reinit = np.zeros((100, 5), bool)
    predicted = np.zeros((100, 5), bool)
    reinit[[10, 50, 52, 55], 4] = True                   # the right foot: three near frame 150
    predicted[20:26, 1] = True                           # the left hand: frames 120-125
    predicted[80, 1] = True
    lines = tracking_warnings(reinit, predicted, frames)
    assert lines[0] == ("tracking: the left hand only predicted (seen by fewer than two cameras) "
                        "in 7 frames (the longest stretch frames 120-125)")
    assert lines[1] == "tracking: the right foot re-found 4 times (most in frames 150-155)"
    assert lines[2].startswith("tracking: 11 of 100 frames have a feature re-found or only predicted")
    assert tracking_warnings(np.zeros((3, 5), bool), np.zeros((3, 5), bool), np.arange(3)) == []
    with pytest.raises(ValueError, match="expected"):
        tracking_warnings(reinit[:, :4], predicted, frames)
