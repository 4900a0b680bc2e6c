"""The two-layer skeleton as joint frames (hullmocap.skeleton.two_layer): a fitted frame expressed as
the paper's model (root at the head, a local (R, t) per layer-1 joint, layer-1 lengths, phi and
rho) gives the fitted joints back by forward kinematics, and in paper mode holds what section
7.2 holds fixed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hullmocap.fit.fitter import FitConfig, fit_sequence
from hullmocap.skeleton.joints import JOINT_INDEX
from hullmocap.skeleton.model import place_limb
from hullmocap.skeleton.two_layer import (
    LAYER1_JOINTS,
    REST_DIRECTIONS,
    TwoLayerPose,
    _align,
    forward_kinematics,
    from_fit,
    rest_translations,
)


def _fits(d, mode):
    i = d.init_frame
    return fit_sequence(d.scene.dims, d.grid, d.features[i:], d.hulls[i:], FitConfig(mode=mode))


@pytest.mark.parametrize("motion", ["turn", "squat"])
@pytest.mark.parametrize("mode", ["paper", "improved"])
def test_forward_kinematics_gives_the_fitted_joints_back(inputs, motion, mode):
    d = inputs(motion)
    dims = d.scene.dims
    for fit in _fits(d, mode):
        pose = from_fit(fit, dims)
        assert pose.rotations.shape == (7, 3, 3) and pose.translations.shape == (7, 3)
        for r in pose.rotations:
            np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
            assert np.linalg.det(r) == pytest.approx(1.0)
        np.testing.assert_allclose(forward_kinematics(pose, dims), fit.positions, atol=1e-6)


def test_paper_mode_holds_what_section_7_2_holds(inputs):
    """The neck bone upright in the world (the root's rotation the identity), every bone at its
    rest offset (only the limb segments change length), the pelvis's world frame that of the
    initialization (its rotation relative to the neck undoes the neck's), and phi and rho those
    of the fit (the layer-1 segments are the fit's)."""
    d = inputs("turn")
    dims = d.scene.dims
    fits = _fits(d, "paper")
    rest = rest_translations(dims)
    first = from_fit(fits[0], dims)
    turned, bent_frames = 0.0, 0
    for fit in fits:
        pose = from_fit(fit, dims)
        np.testing.assert_allclose(pose.rotations[0], np.eye(3), atol=1e-12)
        np.testing.assert_allclose(pose.translations[1:], rest[1:], atol=1e-12)
        frames, _ = pose.world()
        np.testing.assert_allclose(frames[2], first.world()[0][2], atol=1e-12)
        np.testing.assert_allclose(pose.rotations[2], pose.rotations[1].T @ first.world()[0][2], atol=1e-12)
        np.testing.assert_allclose(pose.phi, fit.phi, atol=1e-6)
        bent = fit.phi > 0.02                 # (a straight limb's elbow is on its axis: no rho)
        np.testing.assert_allclose(np.cos(pose.rho - fit.rho)[bent], 1.0, atol=1e-9)
        bent_frames += int(bent.sum())
        turned = max(turned, math.degrees(math.acos(np.clip((np.trace(pose.rotations[1]) - 1) / 2, -1, 1))))
    assert turned > 30 and bent_frames > 20      # the neck turned, limbs bent: not a still pose


def test_improved_mode_shows_its_departures_as_moving_offsets(inputs):
    """neck_on_axis tilts the head-to-neck bone (the root's rotation leaves the identity) but
    keeps its length; the clavicles (shoulder_reach may turn them) keep theirs."""
    d = inputs("squat")
    dims = d.scene.dims
    s = dims.segments
    tilts = []
    for fit in _fits(d, "improved"):
        pose = from_fit(fit, dims)
        tilts.append(math.degrees(math.acos(np.clip(pose.rotations[0][2, 2], -1, 1))))
        assert np.linalg.norm(pose.translations[1]) == pytest.approx(s.head_neck)
        np.testing.assert_allclose(np.linalg.norm(pose.translations[3:5], axis=1), s.neck_shoulder)
    assert max(tilts) > 5


def test_a_pose_built_by_hand_is_placed_as_the_paper_describes():
    """Rest rotations: the init pose (arms spread sideways along the neck frame's x, legs down);
    a root turned 90 degrees about the vertical turns the whole body; a bent limb's elbow lies
    at rho on its circle."""
    from hullmocap.skeleton.body import BodyDims

    dims = BodyDims()
    s = dims.segments
    rest = rest_translations(dims)
    root = np.array([0.0, 0.0, 1.6])
    lengths = np.array([s.upper_arm + s.forearm, s.upper_arm + s.forearm, s.thigh + s.shank, s.thigh + s.shank])
    t = rest.copy()
    t[0] = root
    pose = TwoLayerPose(np.stack([np.eye(3)] * 7), t, lengths, np.zeros(4), np.zeros(4))
    p = forward_kinematics(pose, dims)
    names = JOINT_INDEX
    np.testing.assert_allclose(p[names["neck"]], root - [0, 0, s.head_neck])
    np.testing.assert_allclose(p[names["l_hand"]], p[names["l_shoulder"]] - [lengths[0], 0, 0])
    np.testing.assert_allclose(p[names["r_foot"]], p[names["r_hip"]] - [0, 0, lengths[3]])
    quarter = _align(np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    turned = TwoLayerPose(np.concatenate([quarter[None], np.stack([np.eye(3)] * 6)]), t, lengths,
                          np.zeros(4), np.zeros(4))
    q = forward_kinematics(turned, dims)
    np.testing.assert_allclose(q - root, (p - root) @ quarter.T, atol=1e-12)
    bent = TwoLayerPose(pose.rotations, t, lengths * np.array([0.8, 1, 1, 1]), np.zeros(4),
                        np.array([0.7, 0, 0, 0]))
    b = forward_kinematics(bent, dims)
    shoulder = b[names["l_shoulder"]]
    expected = place_limb(shoulder, shoulder + 0.8 * lengths[0] * REST_DIRECTIONS[0], 0.7, s.upper_arm, s.forearm,
                          np.array([0.0, -1.0, 0.0]), np.array([0.0, 0.0, 1.0]))
    np.testing.assert_allclose(b[names["l_elbow"]], expected.middle, atol=1e-12)
    assert len(LAYER1_JOINTS) == 7 and 3 + 3 * len(LAYER1_JOINTS) == 24


def test_align_takes_one_direction_onto_another():
    rng = np.random.default_rng(0)
    for _ in range(20):
        a, b = rng.normal(size=3), rng.normal(size=3)
        r = _align(a, b)
        np.testing.assert_allclose(r @ (a / np.linalg.norm(a)), b / np.linalg.norm(b), atol=1e-12)
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(_align(np.array([0, 0, 1.0]), np.array([0, 0, -1.0])) @ [0, 0, 1.0], [0, 0, -1.0])
