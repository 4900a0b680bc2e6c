"""The two-layer skeleton and its fit (paper section 7) against synthetic ground truth.

Fitting alone: true features and the visual hull of the true masks (4 cameras, 320x240, 64^3
voxels); the model floor: perfect inputs (hullmocap.fit.model_floor). End to end (our silhouettes, hull
and trackers): tests/test_fit_end_to_end.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hullmocap.fit.fitter import (
    FitConfig,
    Occupancy,
    SkeletonFitter,
    _Cylinder,
    _Turning,
    body_frame,
    fit_sequence,
    stack_fits,
)
from hullmocap.fit.model_floor import model_floor
from hullmocap.hull.grid import VoxelGrid
from hullmocap.skeleton.body import BodyDims
from hullmocap.skeleton.body_estimate import estimate_body
from hullmocap.skeleton.joints import JOINT_NAMES
from hullmocap.skeleton.model import (
    LIMB_JOINT_INDEX,
    bend_angle,
    cylinder_offsets,
    limb_samples,
    normalize,
    place_limb,
    rho_of_middle,
)
from hullmocap.synth.bones import J as SJ
from hullmocap.synth.config import SynthConfig
from oracles.fit import counts_numpy, counts_slow, limb_samples_numpy

MOTIONS = ("wave", "squat", "step")
#: per motion, the limbs (0-3: l_arm, r_arm, l_leg, r_leg) it flexes by 30 degrees or more, in
#: 22-68 of the 81 frames after the init pose (truth and fit alike): the flexion and rho checks
#: are made on them
BENT_LIMBS = {"wave": (0, 1), "squat": (2, 3), "step": (2, 3)}


def fitted(d, mode):
    i = d.init_frame
    fits = fit_sequence(d.scene.dims, d.grid, d.features[i:], d.hulls[i:], FitConfig(mode=mode))
    arrays = stack_fits(fits)
    err = np.linalg.norm(arrays["positions"] - d.joints[i:], axis=-1)
    return arrays, err


def true_flexion(d):
    """(F, 4) true elbow and knee flexion (radians) from the synthetic joints (knee: thigh vs
    knee-to-ankle)."""
    p = d.scene.joints[d.init_frame:]
    out = []
    for root, mid, end in (("l_shoulder", "l_elbow", "l_hand"), ("r_shoulder", "r_elbow", "r_hand"),
                           ("l_hip", "l_knee", "l_ankle"), ("r_hip", "r_knee", "r_ankle")):
        a = p[:, SJ[mid]] - p[:, SJ[root]]
        b = p[:, SJ[end]] - p[:, SJ[mid]]
        c = np.sum(a * b, 1) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)
        out.append(np.arccos(np.clip(c, -1, 1)))
    return np.stack(out, 1)


# -- geometry ---------------------------------------------------------------------------------
def test_place_limb_and_rho_of_middle_are_inverse():
    rng = np.random.default_rng(3)
    reached = 0
    for _ in range(50):
        root, ref, fb = rng.normal(size=3), rng.normal(size=3), np.array([0, 0, 1.0])
        target = root + rng.normal(size=3) * 0.2
        rho = rng.uniform(-math.pi, math.pi)
        pose = place_limb(root, target, rho, 0.3, 0.33, ref, fb)
        assert abs(np.linalg.norm(pose.middle - root) - 0.3) < 1e-9
        assert abs(np.linalg.norm(pose.end - pose.middle) - 0.33) < 1e-9
        if np.linalg.norm(target - root) < 0.63:
            reached += 1
            assert np.allclose(pose.end, target, atol=1e-9)
            assert abs(math.remainder(rho_of_middle(root, target, pose.middle, ref, fb) - rho, 2 * math.pi)) < 1e-9
        assert abs(np.linalg.norm(pose.hinge) - 1) < 1e-9
    assert reached >= 40               # most targets within reach: the inverse is checked


def test_bend_angle_by_the_cosine_theorem():
    assert bend_angle(0.62, 0.3, 0.32) == pytest.approx(0.0)
    assert bend_angle(math.hypot(0.3, 0.4), 0.3, 0.4) == pytest.approx(math.pi / 2)
    assert bend_angle(5.0, 0.3, 0.4) == pytest.approx(0.0, abs=1e-6)       # clamped


@pytest.mark.parametrize("samples", [64, 7])
def test_cylinder_samples_fill_both_segments_of_the_limb(samples):
    """``samples`` per limb structure (paper: 64), half on each segment, each half spread over
    its whole segment and its cross-section (near the elbow too, where rho moves them most)."""
    pattern = cylinder_offsets(samples)
    assert pattern.shape == (samples, 3)
    pose = place_limb(np.zeros(3), np.array([0.45, 0.0, 0.0]), 0.7, 0.3, 0.33,
                      np.array([0.0, -1.0, 0.0]), np.array([0, 0, 1.0]))
    pts = limb_samples(pose, (0.05, 0.04), pattern)
    assert pts.shape == (samples, 3)
    half = samples // 2
    for seg, (a, b, radius) in enumerate(((pose.root, pose.middle, 0.05), (pose.middle, pose.end, 0.04))):
        mine = pts[:half] if seg == 0 else pts[half:]
        axis = (b - a) / np.linalg.norm(b - a)
        t = (mine - a) @ axis / np.linalg.norm(b - a)
        r = np.linalg.norm((mine - a) - np.outer((mine - a) @ axis, axis), axis=1)
        assert np.all((t > 0) & (t < 1)) and t.min() < 1 / len(t) and t.max() > 1 - 1 / len(t), np.round(t, 2)
        assert r.max() <= radius + 1e-12 and r.max() > 0.6 * radius
        if len(mine) >= 16:
            assert r.min() < 0.4 * radius
    with pytest.raises(ValueError, match="at least 2"):
        cylinder_offsets(1)


def _limb_hull(pose, radius):
    """(grid, occupancy) of a hand-made hull: the voxels within ``radius`` of the two
    segments of a placed limb."""
    grid = VoxelGrid.from_bounds([-0.5, -0.5, -0.5], [0.5, 0.5, 0.5], 100)      # 1 cm voxels
    c = grid.centres().reshape(-1, 3)
    near = np.zeros(len(c), bool)
    for a, b in ((pose.root, pose.middle), (pose.middle, pose.end)):
        ab = b - a
        t = np.clip((c - a) @ ab / (ab @ ab), 0, 1)
        near |= np.linalg.norm(c - a - t[:, None] * ab, axis=1) <= radius
    return grid, near.reshape(grid.shape)


@pytest.mark.parametrize("mode", ["paper", "improved"])
@pytest.mark.parametrize("off_deg, within_deg", [(4.0, 1.0), (20.0, 5.0)])
def test_rho_search_finds_a_bent_limb_between_its_sampled_angles(mode, off_deg, within_deg):
    """Section 7.3 on a hand-made hull (the voxels within a sample radius of an arm bent 70
    degrees at rho = 0.5 rad), searched from rho(t-1) ``off_deg`` away: the sampled angles
    (every 4 degrees over +-30) fall 2 degrees either side of the truth. The match-weighted
    mean of n^4 lands within 1 degree of it from 4 degrees off (the argmax: 2 degrees off; a
    mean weighted by n: 2.6) and within 5 from 20 degrees off (weighted by n: 13, pulled back
    toward rho(t-1)); the limb is not carried and its samples are all in the hull."""
    dims = BodyDims()
    cfg = FitConfig(mode=mode)
    fitter = SkeletonFitter(dims, VoxelGrid.from_bounds([-0.5, -0.5, -0.5], [0.5, 0.5, 0.5], 100), cfg)
    upper, lower = fitter.lengths[0]
    ref, fb = np.array([0.0, -1.0, 0.0]), np.array([0.0, 0.0, 1.0])
    root, truth = np.array([-0.25, 0.0, 0.2]), 0.5
    d = math.sqrt(upper ** 2 + lower ** 2 - 2 * upper * lower * math.cos(math.radians(110)))
    target = root + d * normalize(np.array([1.0, 0.3, -0.8]))
    pose = place_limb(root, target, truth, upper, lower, ref, fb)
    grid, occ = _limb_hull(pose, fitter.radii[0].max() + 0.005)
    assert (cfg.angles, cfg.search_deg) == (16, 30.0)       # the sampled angles above
    prev = truth + math.radians(off_deg)
    found, score, carried = fitter.layer2(0, root, target, upper, lower, ref, fb, prev, Occupancy(grid, occ), None)
    assert not carried and score >= 0.95
    assert abs(math.degrees(found.rho - truth)) < within_deg, math.degrees(found.rho - truth)


def test_a_nearly_straight_limb_passes_its_rho_on():
    """Section 7.3: no search where the layer-1 segment is almost the full limb length
    (``straight``): rho(t-1) is passed on (and the frame flagged)."""
    dims = BodyDims()
    fitter = SkeletonFitter(dims, VoxelGrid.from_bounds([-0.5, -0.5, -0.5], [0.5, 0.5, 0.5], 100),
                            FitConfig(mode="paper"))
    upper, lower = fitter.lengths[0]
    ref, fb = np.array([0.0, -1.0, 0.0]), np.array([0.0, 0.0, 1.0])
    root = np.array([-0.3, 0.0, 0.0])
    target = root + 0.99 * (upper + lower) * np.array([1.0, 0.0, 0.0])
    pose = place_limb(root, target, 1.2, upper, lower, ref, fb)
    grid, occ = _limb_hull(pose, 0.05)
    found, _, carried = fitter.layer2(0, root, target, upper, lower, ref, fb, -0.4, Occupancy(grid, occ), None)
    assert carried and found.rho == pytest.approx(-0.4)


def test_turned_samples_equal_the_limb_placed_anew(inputs):
    """The fast rho search (samples placed once and turned about the layer-1 axis) against the
    oracle that places the limb anew for every angle."""
    d = inputs("squat")
    f = d.init_frame + 40
    fitter = SkeletonFitter(d.scene.dims, d.grid)
    occ = Occupancy(d.grid, d.hulls[f])
    torso, pelvis = np.eye(3), np.eye(3)
    xi = np.linspace(-math.pi, math.pi, 33)
    took = []
    for limb, (r, m, e) in enumerate(LIMB_JOINT_INDEX):
        root, target = d.joints[f, r], d.joints[f, e]
        upper, lower = fitter.lengths[limb]
        ref, fb = (-torso[:, 1], torso[:, 2]) if limb < 2 else (pelvis[:, 1], pelvis[:, 2])
        turn = _Turning(place_limb(root, target, 0.0, upper, lower, ref, fb), fitter.radii[limb], fitter.pattern)
        slow = counts_slow(fitter, limb, root, target, upper, lower, ref, fb, xi, occ)
        assert np.array_equal(turn.counts(xi, occ), slow)
        assert slow.max() > 0
        # the compiled counts (hullmocap.skeleton.sample_counts) against their numpy form, the torso's
        # cylinder excluded too (it takes samples away from the arms)
        torso_volume = _Cylinder(d.joints[f, 1], d.joints[f, 6], d.scene.dims.radii.torso)
        assert np.array_equal(turn.counts(xi, occ), counts_numpy(turn, xi, occ))
        excluded = turn.counts(xi, occ, torso_volume)
        assert np.array_equal(excluded, counts_numpy(turn, xi, occ, torso_volume))
        pose = place_limb(root, target, 0.4, upper, lower, ref, fb)
        pts = limb_samples(pose, fitter.radii[limb], fitter.pattern)
        np.testing.assert_allclose(pts, limb_samples_numpy(pose, fitter.radii[limb], fitter.pattern), atol=1e-14)
        inside = occ.inside(pts) & ~torso_volume.contains(pts)
        assert fitter._placed(limb, root, target, 0.4, upper, lower, ref, fb, occ, torso_volume)[1] == \
            inside.sum() / len(pts)
        took.append(slow.sum() - excluded.sum())
    assert took[0] + took[1] > 0          # the torso takes some of the arms' samples at some angles


def test_fit_config_is_checked():
    with pytest.raises(ValueError, match="fit mode"):
        FitConfig(mode="fast")
    with pytest.raises(ValueError, match="fit angles"):
        FitConfig(angles=0)
    with pytest.raises(ValueError, match="straight"):
        FitConfig(straight=1.5)
    with pytest.raises(ValueError, match="elongation_low"):
        FitConfig(elongation_low=0.3, elongation_high=0.2)
    paper = FitConfig(mode="paper").resolved()
    assert not any((paper.neck_on_axis, paper.pelvis_follows_torso, paper.ankle_model, paper.wide_search))
    improved = FitConfig().resolved()
    assert improved.neck_on_axis and improved.torso_exclusion and improved.ankle_model
    assert improved.wide_search and not FitConfig(wide_search=False).uses("wide_search")
    assert FitConfig(mode="paper", ankle_model=True).uses("ankle_model")


#: a T pose's head, hands and feet (5, 3) m, for the torso tests on hand-made occupancies
T_POSE = np.array([[0, 0, 1.72], [-0.8, 0, 1.5], [0.8, 0, 1.5], [-0.1, 0, 0.05], [0.1, 0, 0.05]])
TORSO_GRID = VoxelGrid.from_bounds([-1, -1, 0], [1, 1, 2], 64)


def _torso_box(deg: float):
    """A box "torso" (36 x 18 x 60 cm, centred 1.2 m up) turned ``deg`` degrees about the
    vertical, on TORSO_GRID: (occupancy, its right axis (3,))."""
    a = math.radians(deg)
    right, fwd = np.array([math.cos(a), math.sin(a), 0]), np.array([-math.sin(a), math.cos(a), 0])
    rel = TORSO_GRID.centres().reshape(TORSO_GRID.shape + (3,)) - np.array([0, 0, 1.2])
    occ = (np.abs(rel @ right) < 0.18) & (np.abs(rel @ fwd) < 0.09) & (np.abs(rel[..., 2]) < 0.3)
    return occ, right


def _torso_pca(occ, config: FitConfig = FitConfig(), right0=None):
    """SkeletonFitter._torso_pca on ``occ`` with the previous neck 1.5 m up and, given
    ``right0`` (3,), the previous shoulder line along it: (frame, centre, voxel count)."""
    fitter = SkeletonFitter(BodyDims(), TORSO_GRID, config)
    fitter.start(T_POSE, occ)
    fitter.state.neck = np.array([0, 0, 1.5])
    if right0 is not None:
        fitter.state.torso = body_frame(np.asarray(right0, float), np.array([0, 0, 1.0]))
    return fitter._torso_pca(Occupancy(TORSO_GRID, occ))


def test_torso_pca_finds_a_turned_box():
    """A box-shaped "torso" turned 30 degrees about the vertical: the shoulder line is found."""
    occ, right = _torso_box(30)
    frame, centre, n = _torso_pca(occ)
    assert n > 100
    assert abs(frame[:, 0] @ right) > math.cos(math.radians(3))
    assert frame[:, 0] @ right > 0 and frame[:, 2] @ np.array([0, 0, 1.0]) > 0.99
    assert np.allclose(frame.T @ frame, np.eye(3), atol=1e-9) and np.linalg.det(frame) > 0


def test_features_are_checked_and_missing_ones_carried(inputs):
    d = inputs("wave")
    fitter = SkeletonFitter(d.scene.dims, d.grid)
    with pytest.raises(RuntimeError, match="start"):
        fitter.fit(d.features[d.init_frame], d.hulls[d.init_frame])
    with pytest.raises(ValueError, match=r"\(5, 3\)"):
        fitter.start(d.features[d.init_frame][:4], d.hulls[d.init_frame])
    bad = d.features[d.init_frame].copy()
    bad[1] = np.nan
    with pytest.raises(ValueError, match="initialization frame"):
        fitter.start(bad, d.hulls[d.init_frame])
    fitter.start(d.features[d.init_frame], d.hulls[d.init_frame])
    out = fitter.fit(bad, d.hulls[d.init_frame + 1])
    assert out.flags & 8 and np.all(np.isfinite(out.positions))


# -- accuracy ---------------------------------------------------------------------------------
@pytest.mark.parametrize("motion", MOTIONS)
@pytest.mark.slow
def test_fitting_alone_accuracy(inputs, motion):
    d = inputs(motion)
    res = {}
    for mode in ("paper", "improved"):
        arrays, err = fitted(d, mode)
        res[mode] = (arrays, err)
        print(f"\n{motion} {mode}: MPJPE {err.mean() * 1000:.1f} mm; per joint "
              + ", ".join(f"{n} {e * 1000:.0f}" for n, e in zip(JOINT_NAMES, err.mean(0))))
    arrays, err = res["improved"]
    assert err.mean() <= 0.020
    assert res["paper"][1].mean() <= 0.040
    flex_true = true_flexion(d)
    bent = flex_true >= math.radians(30)
    assert bent.sum(axis=0)[list(BENT_LIMBS[motion])].min() >= 15, bent.sum(axis=0)
    flex_err = np.degrees(np.abs(arrays["phi"] - flex_true))[bent]
    print(f"{motion}: flexion error median {np.median(flex_err):.1f} deg over {bent.sum()} bent limb-frames")
    assert np.median(flex_err) <= 8.0
    assert np.all(np.isfinite(arrays["positions"]))


@pytest.mark.parametrize("motion", MOTIONS)
@pytest.mark.slow
def test_rho_is_smooth_where_the_limb_is_bent(inputs, motion):
    """No rho step over 15 degrees between frames where the limb is flexed 30 degrees or more
    (below that the elbow circle is a few centimetres wide and rho hardly moves the elbow)."""
    arrays, _ = fitted(inputs(motion), "improved")
    phi, rho = arrays["phi"], arrays["rho"]
    bent = (phi[1:] >= math.radians(30)) & (phi[:-1] >= math.radians(30))
    assert bent.sum(axis=0)[list(BENT_LIMBS[motion])].min() >= 15, bent.sum(axis=0)
    jumps = np.degrees(np.abs(np.vectorize(math.remainder)(np.diff(rho, axis=0), 2 * math.pi)))
    print(f"\n{motion}: largest rho step where bent {jumps[bent].max():.1f} deg")
    assert jumps[bent].max() <= 15.0


@pytest.mark.parametrize("motion", MOTIONS)
@pytest.mark.slow
def test_model_floor_of_the_built_in_motions(inputs, motion):
    d = inputs(motion)
    paper = model_floor(d.joints, d.scene.dims, FitConfig(mode="paper"), d.init_frame)
    improved = model_floor(d.joints, d.scene.dims, FitConfig(mode="improved"), d.init_frame)
    print(f"\n{motion}: model floor paper {paper.mean() * 1000:.1f} mm, improved {improved.mean() * 1000:.1f} mm")
    assert improved.mean() <= 0.015


def test_model_floor_on_the_shared_bvh_files(bvh_files):
    """Improved-mode floor on captures made from the shared BVH files: the target, an
    average <= 20 mm (measured over these 120 frames: 10.5, paper mode's 44.9 / 43.8 / 15.2 /
    28.6; docs/fitting.md gives the 90-frame captures')."""
    from hullmocap.synth.generate import build_scene
    floors = []
    for f in bvh_files:
        scene = build_scene(SynthConfig(motion=str(f), frames=120, size=(160, 120)))
        paper = model_floor(scene.joints[:, :15], scene.dims, FitConfig(mode="paper"), int(scene.init_frames[-1]))
        impr = model_floor(scene.joints[:, :15], scene.dims, FitConfig(), int(scene.init_frames[-1]))
        floors.append(impr.mean())
        print(f"\n{f.name}: model floor paper {paper.mean() * 1000:.1f} mm, improved {impr.mean() * 1000:.1f} mm")
        assert impr.mean() < paper.mean()
    print(f"\nmean improved floor over the shared BVH files {np.mean(floors) * 1000:.1f} mm")
    assert np.mean(floors) <= 0.020


@pytest.mark.slow
def test_wide_search_recovers_the_elbows_after_the_arms_cross(inputs):
    """reach: hands crossing in front of the torso, then near the head. Carrying rho(t-1) keeps
    a wrong elbow; the wide search moves it back once the hull clearly says so."""
    d = inputs("reach")
    _, err = fitted(d, "improved")
    i = d.init_frame
    fits = fit_sequence(d.scene.dims, d.grid, d.features[i:], d.hulls[i:], FitConfig(wide_search=False))
    narrow = np.linalg.norm(stack_fits(fits)["positions"] - d.joints[i:], axis=-1)
    print(f"\nreach improved: MPJPE {err.mean() * 1000:.1f} mm, without the wide search {narrow.mean() * 1000:.1f} mm")
    assert err.mean() <= 0.020 and err.mean() < 0.6 * narrow.mean()


def test_a_round_torso_keeps_its_shoulder_line():
    """A torso whose cross-section is round (a cylinder) says nothing about the shoulder line:
    steady_shoulder_line keeps the previous one (30 degrees turned); a box elongated along
    the previous line is followed (test_torso_pca_finds_a_turned_box)."""
    rel = TORSO_GRID.centres().reshape(TORSO_GRID.shape + (3,)) - np.array([0, 0, 1.2])
    occ = (np.hypot(rel[..., 0], rel[..., 1]) < 0.14) & (np.abs(rel[..., 2]) < 0.3)
    a = math.radians(30)
    right = np.array([math.cos(a), math.sin(a), 0])
    found = {}
    for steady in (True, False):
        frame, _, _ = _torso_pca(occ, FitConfig(steady_shoulder_line=steady), right0=right)
        found[steady] = math.degrees(math.acos(min(1.0, abs(frame[:, 0] @ right))))
    print(f"\nround torso: shoulder line moved {found[True]:.1f} deg (steady), {found[False]:.1f} deg (PCA's)")
    assert found[True] < 0.5 and found[False] > 10.0      # (the two rules differ here)


def test_turn_toward_turns_about_up_by_the_share():
    """steady_shoulder_line's turn: ``share`` of the signed angle from the previous line (laid
    onto the plane across up) to the new one, a unit vector across up; the new line where the
    previous one is parallel to up."""
    from hullmocap.fit.fitter import _turn_toward
    up = np.array([0.0, 0.0, 1.0])
    prev = np.array([1.0, 0.0, 0.3])                          # off the plane: laid onto it
    for deg in (-60.0, -10.0, 25.0, 80.0):
        a = math.radians(deg)
        new = np.array([math.cos(a), math.sin(a), 0.0])
        for share in (0.0, 0.5, 1.0):
            got = _turn_toward(prev, new, up, share)
            assert abs(np.linalg.norm(got) - 1.0) < 1e-12 and abs(got @ up) < 1e-12
            assert math.isclose(math.atan2(got[1], got[0]), share * a, abs_tol=1e-12)
    new = np.array([0.0, 1.0, 0.0])
    assert np.array_equal(_turn_toward(up.copy(), new, up, 0.5), new)


def test_an_intermediate_elongation_turns_part_of_the_way():
    """Between elongation_low and elongation_high the shoulder line turns that share of the way
    toward the PCA's: a box turned 30 degrees (36 x 18 cm, the torso cylinder clips its corners:
    e about 0.55 in voxels) turns fully with the defaults, part of the way (7 degrees measured)
    with the band moved to 0.5-0.7."""
    occ, _ = _torso_box(30)
    turned = {}
    for band in ((0.10, 0.20), (0.5, 0.7)):
        frame, _, _ = _torso_pca(occ, FitConfig(elongation_low=band[0], elongation_high=band[1]),
                                 right0=(1.0, 0.0, 0.0))
        turned[band] = math.degrees(math.atan2(frame[1, 0], frame[0, 0]))
    print(f"\nbox turned 30 deg: shoulder line turned {turned[(0.10, 0.20)]:.1f} (defaults), "
          f"{turned[(0.5, 0.7)]:.1f} deg (band 0.5-0.7)")
    assert abs(turned[(0.10, 0.20)] - 30.0) < 2.0
    assert 3.0 < turned[(0.5, 0.7)] < 25.0


@pytest.mark.slow
def test_steady_shoulder_line_with_paired_camera_axes():
    """Cameras whose viewing axes pair up (the ``ring`` layout: opposite cameras see the same
    outline) carve a round torso: the PCA's shoulder line wanders (step: shoulders 10 cm off);
    steady_shoulder_line keeps it."""
    from hullmocap.synth.fitdata import fit_inputs
    d = fit_inputs(SynthConfig(motion="step", frames=60, camera_layout="ring"))
    i = d.init_frame
    shoulders = [JOINT_NAMES.index("l_shoulder"), JOINT_NAMES.index("r_shoulder")]
    err = {}
    for steady in (True, False):
        fits = fit_sequence(d.scene.dims, d.grid, d.features[i:], d.hulls[i:], FitConfig(steady_shoulder_line=steady))
        err[steady] = np.linalg.norm(stack_fits(fits)["positions"] - d.joints[i:], axis=-1)[:, shoulders].mean()
    print(f"\nring step: shoulder error {err[True] * 1000:.0f} mm steady, {err[False] * 1000:.0f} mm without")
    assert err[True] < 0.03 and err[False] > 0.06


@pytest.mark.slow
def test_paper_mode_keeps_the_hips_initial_heading_and_the_neck_upright(inputs):
    d = inputs("turn")
    arrays, err = fitted(d, "paper")
    assert np.allclose(arrays["pelvis"], arrays["pelvis"][0], atol=1e-12)
    # section 7.2: the neck bone upright in the world, whatever the torso does
    head, neck = (arrays["positions"][:, JOINT_NAMES.index(n)] for n in ("head", "neck"))
    assert np.allclose(head - neck, [0.0, 0.0, d.scene.dims.segments.head_neck], atol=1e-12)
    arrays_i, err_i = fitted(d, "improved")
    hip = [JOINT_NAMES.index("l_hip"), JOINT_NAMES.index("r_hip")]
    print(f"\nturn: hip error paper {err[:, hip].mean() * 1000:.0f} mm, improved {err_i[:, hip].mean() * 1000:.0f} mm")
    assert err_i[:, hip].mean() < 0.5 * err[:, hip].mean()


def test_outputs_are_a_rigid_skeleton(inputs):
    d = inputs("squat")
    arrays, _ = fitted(d, "improved")
    p = arrays["positions"]
    s = d.scene.dims.segments
    for (r, m, e), (up, lo) in zip(LIMB_JOINT_INDEX, [(s.upper_arm, s.forearm)] * 2 + [(s.thigh, s.shank)] * 2):
        assert np.allclose(np.linalg.norm(p[:, m] - p[:, r], axis=1), up, atol=1e-9)
        assert np.allclose(np.linalg.norm(p[:, e] - p[:, m], axis=1), lo, atol=1e-9)
    neck, head, pelvis = (JOINT_NAMES.index(n) for n in ("neck", "head", "pelvis"))
    assert np.allclose(np.linalg.norm(p[:, head] - p[:, neck], axis=1), s.head_neck, atol=1e-9)
    assert np.allclose(np.linalg.norm(p[:, pelvis] - p[:, neck], axis=1), s.neck_pelvis, atol=1e-9)
    for frame in arrays["torso"]:
        assert np.allclose(frame.T @ frame, np.eye(3), atol=1e-9)


# -- body dimensions --------------------------------------------------------------------------
@pytest.mark.slow
def test_body_dimensions_estimated_from_the_init_frame(inputs):
    """A shorter person with longer arms and legs than the default proportions."""
    body = {"segments": {"upper_arm": 0.31, "forearm": 0.35, "thigh": 0.46, "shank": 0.50,
                         "head_neck": 0.2}}
    d = inputs("wave", body=body, size=(160, 120))
    est = estimate_body(d.features[d.init_frame], d.hulls[d.init_frame], d.grid)
    t = d.scene.dims
    assert abs(est.height - t.height) <= 1.5 * d.grid.voxel_size
    ts, es = t.segments, est.segments
    assert abs((es.upper_arm + es.forearm) - (ts.upper_arm + ts.forearm)) <= 0.02
    assert abs((es.thigh + es.shank) - (ts.thigh + ts.shank)) <= 0.03
    assert abs(es.head_neck - ts.head_neck) <= 0.02
    with pytest.raises(ValueError, match="empty"):
        estimate_body(d.features[d.init_frame], np.zeros(d.grid.shape, bool), d.grid)
    with pytest.raises(ValueError, match="initialization"):
        estimate_body(d.features[40], d.hulls[40], d.grid)
    # the same person facing another way (features turned 90 degrees about the vertical; the
    # hull gives only the height): the same body, the legs' spread measured hand to hand
    turned = d.features[d.init_frame] @ np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    est90 = estimate_body(turned, d.hulls[d.init_frame], d.grid)
    assert est90.segments.thigh == pytest.approx(est.segments.thigh, abs=1e-9)
    assert est90.segments.shank == pytest.approx(est.segments.shank, abs=1e-9)


def test_the_neck_on_the_torso_axis_keeps_the_head_neck_length():
    """neck_on_axis: the neck is the axis point at head_neck below the head; an axis passing
    farther from the head than that (a torso PCA thrown off) gives the point at head_neck
    toward it, not a longer or shorter bone."""
    from hullmocap.fit.fitter import _sphere_line

    head, down = np.array([0.0, 0.0, 1.6]), np.array([0.0, 0.0, 1.0])
    near = _sphere_line(head, 0.21, np.array([0.05, 0.0, 1.0]), down)
    assert np.linalg.norm(near - head) == pytest.approx(0.21) and near[0] == pytest.approx(0.05)
    assert near[2] < head[2]
    far = _sphere_line(head, 0.21, np.array([0.5, 0.0, 1.0]), down)
    assert np.linalg.norm(far - head) == pytest.approx(0.21)
    np.testing.assert_allclose(far, head + [0.21, 0.0, 0.0])


def test_body_frame_is_a_rotation():
    f = body_frame(np.array([1.0, 0.2, 0.1]), np.array([0.1, 0.0, 1.0]))
    assert np.allclose(f.T @ f, np.eye(3)) and np.linalg.det(f) == pytest.approx(1.0)


def test_pelvis_from_hull_puts_the_pelvis_over_the_hip_cross_section(inputs):
    """pelvis_from_hull (off by default): the spine turns about the neck so that the pelvis
    lies over the hull's cross-section at hip height; the skeleton stays rigid, and on step
    (fitting alone) the pelvis is not much worse than along the PCA axis (why it is off by
    default: docs/fitting.md, "Why these settings")."""
    d = inputs("step")
    i = d.init_frame
    out = {}
    for on in (False, True):
        fits = fit_sequence(d.scene.dims, d.grid, d.features[i:], d.hulls[i:], FitConfig(pelvis_from_hull=on))
        out[on] = stack_fits(fits)["positions"]
    pelvis, neck = JOINT_NAMES.index("pelvis"), JOINT_NAMES.index("neck")
    err = {on: np.linalg.norm(p[:, pelvis] - d.joints[i:, pelvis], axis=1).mean() for on, p in out.items()}
    moved = np.linalg.norm(out[True][:, pelvis] - out[False][:, pelvis], axis=1)
    print(f"\nstep: pelvis error along the PCA axis {err[False] * 1000:.1f} mm, from the hull {err[True] * 1000:.1f} mm")
    assert moved.max() > 0.005                                        # it acts
    assert err[True] <= err[False] + 0.003
    assert np.allclose(np.linalg.norm(out[True][:, pelvis] - out[True][:, neck], axis=1),
                       d.scene.dims.segments.neck_pelvis, atol=1e-9)


def test_hip_line_from_the_hull_cross_section():
    """pelvis_yaw_from_hull (off by default): the hip line is the long axis of the hull's
    section across the spine at the pelvis, as far as the section is elongated: a box hip
    section (36 x 18 cm) turned 25 degrees from the torso's right is followed, a round one
    (which is what 4 cameras carve of a real pelvis: docs/fitting.md) keeps the torso's right."""
    fitter = SkeletonFitter(BodyDims(), TORSO_GRID, FitConfig(pelvis_yaw_from_hull=True))
    rel = TORSO_GRID.centres().reshape(TORSO_GRID.shape + (3,)) - np.array([0, 0, 1.0])
    a = math.radians(25)
    hip, fwd = np.array([math.cos(a), math.sin(a), 0]), np.array([-math.sin(a), math.cos(a), 0])
    slab = np.abs(rel[..., 2]) < 0.1
    boxed = slab & (np.abs(rel @ hip) < 0.18) & (np.abs(rel @ fwd) < 0.09)
    rounded = slab & (np.hypot(rel[..., 0], rel[..., 1]) < 0.14)
    right, up, pelvis = np.array([1.0, 0, 0]), np.array([0, 0, 1.0]), np.array([0, 0, 1.0])
    line = fitter._hip_line(Occupancy(TORSO_GRID, boxed), pelvis, up, right)
    # within 6 degrees: the section is 9 voxels of 3.1 cm across (measured 4.9 off at 64^3, 1.0 at 128^3)
    assert line @ hip > math.cos(math.radians(6)) and abs(line @ up) < 1e-9
    assert np.allclose(fitter._hip_line(Occupancy(TORSO_GRID, rounded), pelvis, up, right), right, atol=1e-6)
    assert np.array_equal(fitter._hip_line(Occupancy(TORSO_GRID, ~slab & slab), pelvis, up, right), right)


def test_a_hand_out_of_reach_is_carried_with_its_shoulder_and_passed_back(inputs):
    """hands_in_reach: a hand tracker that went onto a foot (frames 30-37 of wave, the left
    hand's feature at the right foot) is not followed: the hand is held where it was relative
    to the shoulder (measured 1139 mm followed, 103 mm held, growing from 22 to 200 mm as the
    waving arm moves on: holding is all the fit can do without the hand),
    the frames are flagged hand_out_of_reach, and the point is offered back to the trackers
    (``relocated``)."""
    from hullmocap.fit.flags import FLAG_HAND_OUT_OF_REACH
    d = inputs("wave")
    i = d.init_frame
    feats = d.features[i:].copy()
    bad = np.arange(30, 38)
    feats[bad, 1] = feats[bad, 4]
    lh = JOINT_NAMES.index("l_hand")
    out = {}
    for on in (False, True):
        fitter = SkeletonFitter(d.scene.dims, d.grid, FitConfig(hands_in_reach=on))
        fits, relocated = [fitter.start(feats[0], d.hulls[i])], []
        for f in range(1, len(feats)):
            fits.append(fitter.fit(feats[f], d.hulls[i + f]))
            relocated.append(fitter.relocated.copy())
        out[on] = (stack_fits(fits), np.array(relocated))
    err = {on: np.linalg.norm(a["positions"][bad, lh] - d.joints[i + bad, lh], axis=1) for on, (a, _) in out.items()}
    print(f"\nwave, left hand tracked on the right foot: hand error {err[False].mean() * 1000:.0f} mm "
          f"followed, {err[True].mean() * 1000:.0f} mm carried")
    arrays, relocated = out[True]
    assert err[False].min() > 0.5
    assert err[True].max() < 0.25
    assert all(arrays["flags"][bad] & FLAG_HAND_OUT_OF_REACH)
    good = np.setdiff1d(np.arange(1, len(feats)), bad)
    assert not any(arrays["flags"][good] & FLAG_HAND_OUT_OF_REACH)
    assert np.isfinite(relocated[bad - 1, 1]).all() and np.isnan(relocated[good - 1, 1]).all()
    assert np.isnan(relocated[:, [0, 2]]).all()


def test_a_hand_tracked_on_a_foot_does_not_take_the_foots_hull_component(inputs):
    """The feet's hull check leaves out a component a tracked hand lies on (a crouch's hands),
    so the hands go in after hands_in_reach: a hand's tracker on the right foot (frames 30-37
    of wave) while the right foot's is on the left foot; the hull still puts the right foot
    back (measured 4-5 mm; with the raw hands, 327-358 mm)."""
    d = inputs("wave")
    i = d.init_frame
    feats = d.features[i:].copy()
    bad = np.arange(30, 38)
    feats[bad, 1] = d.features[i + bad, 4]            # the left hand's tracker on the right foot
    feats[bad, 4] = d.features[i + bad, 3]            # the right foot's on the left foot
    fits = fit_sequence(d.scene.dims, d.grid, feats, d.hulls[i:], FitConfig())
    rf = JOINT_NAMES.index("r_foot")
    err = np.linalg.norm(stack_fits(fits)["positions"][bad, rf] - d.joints[i + bad, rf], axis=1)
    print(f"\nwave, a hand on the right foot, the right foot on the left: right foot error "
          f"{err.mean() * 1000:.0f} mm")
    assert err.max() < 0.03
