"""The feet checked against the hull (hullmocap.fit.hull_feet) on hand-made occupancies: two boxes
for the feet, the cases the colour trackers get wrong in walks."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hullmocap.fit.hull_feet import HullFeet, foot_components, low_box
from hullmocap.hull.grid import VoxelGrid
from oracles.hull_feet import foot_components_reference, low_box_reference

GRID = VoxelGrid((-1.0, -1.0, 0.0), 0.03, (67, 67, 67))
RIGHT = np.array([1.0, 0.0, 0.0])


def occupancy(*feet, up_to=0.45):
    """Boxes for feet centred at ``feet`` (x, y) on the floor (25 x 10 cm, shins up to
    ``up_to``), plus a torso far above the slab."""
    occ = np.zeros(GRID.shape, bool)
    centres = GRID.origin + (np.indices(GRID.shape).transpose(1, 2, 3, 0) + 0.5) * GRID.voxel_size
    x, y, z = centres[..., 0], centres[..., 1], centres[..., 2]
    for fx, fy in feet:
        occ |= (abs(x - fx) <= 0.05) & (abs(y - fy) <= 0.125) & (z <= 0.08)
        occ |= (abs(x - fx) <= 0.05) & (abs(y - fy + 0.06) <= 0.05) & (z <= up_to)
    occ |= (abs(x) <= 0.15) & (abs(y) <= 0.1) & (z >= 0.9) & (z <= 1.5)
    return occ


def feet_at(*xy, z=0.04):
    return np.array([[x, y, z] for x, y in xy], float)


@pytest.fixture
def started():
    hf = HullFeet(GRID, height=1.75)
    hf.start(feet_at((-0.15, 0.0), (0.15, 0.0)), occupancy((-0.15, 0.0), (0.15, 0.0)))
    return hf


def test_the_compiled_low_box_equals_numpys():
    """low_box (one compiled pass) against the numpy footprint, on sparse random occupancies,
    an empty slab, a voxel in each corner, and the feet boxes at every slab height."""
    rng = np.random.default_rng(3)
    cases = [rng.random((20, 17, 12)) < p for p in (0.001, 0.01, 0.2)]
    corners = np.zeros((9, 8, 5), bool)
    corners[0, 0, 4] = corners[8, 7, 0] = True
    cases += [np.zeros((6, 5, 4), bool), corners]
    for occ in cases:
        for nz in range(1, occ.shape[2] + 1):
            assert low_box(occ, nz) == low_box_reference(occ, nz), (occ.shape, nz)
    feet = occupancy((-0.15, 0.0), (0.15, 0.1))
    for nz in (1, 3, 8, 20, 67):
        assert low_box(feet, nz) == low_box_reference(feet, nz) is not None
    assert low_box(np.zeros((4, 4, 4), bool), 4) is None


def test_the_compiled_components_equal_numpys():
    """foot_components (one compiled gathering pass) against the numpy oracle, field by field
    and to the bit: the feet boxes (apart, merged, with a hand) and random clutter with many
    components, ties in size among them."""
    rng = np.random.default_rng(5)
    hf = HullFeet(GRID, height=1.75)
    clutter = np.zeros(GRID.shape, bool)
    clutter[20:47, 20:47, :9] = rng.random((27, 27, 9)) < 0.08
    cases = [occupancy((-0.15, 0.0), (0.15, 0.1)), occupancy((-0.045, 0.0), (0.045, 0.0)),
             hand_box(occupancy((-0.15, 0.0)), -0.45, 0.3), clutter, np.zeros(GRID.shape, bool)]
    for occ in cases:
        for settings in (hf.settings, replace(hf.settings, min_volume=0.0)):
            fast = foot_components(occ, GRID, hf.slab_m, settings, 0.04)
            slow = foot_components_reference(occ, GRID, hf.slab_m, settings, 0.04)
            assert len(fast) == len(slow)
            for a, b in zip(fast, slow):
                assert a.bottom == b.bottom and a.leg is b.leg is None
                for name in ("points", "sole", "foot", "voxels"):
                    assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert len(foot_components(clutter, GRID, hf.slab_m, replace(hf.settings, min_volume=0.0), 0.04)) > 20


def test_components_and_foot_points():
    comps = foot_components(occupancy((-0.15, 0.0), (0.15, 0.1)), GRID, 0.245, HullFeet(GRID, 1.75).settings, 0.04)
    assert len(comps) == 2                               # the torso is above the slab
    foot = sorted(c.foot[:2].tolist() for c in comps)
    assert np.allclose(foot, [[-0.15, 0.0], [0.15, 0.1]], atol=GRID.voxel_size)


def test_true_feet_are_kept(started):
    feet = feet_at((-0.14, 0.02), (0.16, -0.01))
    out, replaced = started.correct(feet, occupancy((-0.15, 0.0), (0.15, 0.0)), RIGHT)
    assert not replaced.any() and np.array_equal(out, feet)


def test_both_trackers_on_one_foot(started):
    occ = occupancy((-0.15, 0.0), (0.15, 0.0))
    out, replaced = started.correct(feet_at((0.15, 0.0), (0.15, 0.0)), occ, RIGHT)
    assert replaced.tolist() == [True, False]
    assert np.linalg.norm(out[0, :2] - [-0.15, 0.0]) < GRID.voxel_size


def test_exchanged_trackers_follow_the_feet_not_the_labels(started):
    # the feet walk apart (left forward), the trackers exchanged both ways
    for step in range(1, 6):
        ly, ry = 0.04 * step, -0.04 * step
        occ = occupancy((-0.05, ly), (0.05, ry))
        out, replaced = started.correct(feet_at((0.05, ry), (-0.05, ly)), occ, RIGHT)
        assert replaced.all()
        assert np.linalg.norm(out[0, :2] - [-0.05, ly]) < GRID.voxel_size
        assert np.linalg.norm(out[1, :2] - [0.05, ry]) < GRID.voxel_size


def test_merged_feet_split_and_a_raised_foot(started):
    hf = started
    merged = occupancy((-0.04, 0.0), (0.04, 0.0))            # one component, two feet's volume
    assert len(foot_components(merged, GRID, hf.slab_m, hf.settings, 0.04)) == 1
    out, replaced = hf.correct(feet_at((0.04, 0.0), (0.04, 0.0)), merged, RIGHT)
    assert replaced.tolist() == [True, False] and out[0, 0] < 0.0
    # the right foot raised above the slab; the trackers exchanged: the left one up there
    hf.correct(feet_at((-0.15, 0.0), (0.15, 0.0)), occupancy((-0.15, 0.0), (0.15, 0.0)), RIGHT)
    raised = np.array([[0.15, 0.2, 0.4], [-0.15, 0.0, 0.04]])
    out, replaced = hf.correct(raised, occupancy((-0.15, 0.0)), RIGHT)
    assert replaced.all()
    assert np.allclose(out[1], raised[0]) and np.linalg.norm(out[0, :2] - [-0.15, 0.0]) < GRID.voxel_size


def test_merged_feet_a_flat_foot_tracked_off_its_half_takes_the_half(started):
    """On a merged component, a flat foot tracked on the component and nearer its own half
    but more than ``near`` from it (a tracker on the pair's merged blob, walk01's frames
    20-28: 40-100 mm off, the halves 2-30 mm) takes its half's point; a raised tracked foot
    there keeps its position (a swinging foot is not in the merged sole: the halves there were
    100-180 mm off in cmu_12_01)."""
    merged = occupancy((-0.045, 0.0), (0.045, 0.0))
    assert len(foot_components(merged, GRID, started.slab_m, started.settings, 0.04)) == 1
    off = feet_at((-0.045, 0.08), (0.045, 0.0))              # the left one 8 cm ahead, flat
    out, replaced = started.correct(off, merged, RIGHT)
    assert replaced.tolist() == [True, False]
    assert np.linalg.norm(out[0, :2] - [-0.045, 0.0]) < GRID.voxel_size
    assert np.array_equal(out[1], off[1])
    raised = off.copy()
    raised[0, 2] = 0.10                                      # the same, heel up: kept
    out, replaced = started.correct(raised, merged, RIGHT)
    assert not replaced[0] and np.array_equal(out[0], raised[0])


def test_correct_needs_start():
    with pytest.raises(RuntimeError, match="start"):
        HullFeet(GRID, 1.75).correct(feet_at((0, 0), (0, 0)), np.zeros(GRID.shape, bool), RIGHT)


def hand_box(occ, x, y, z=0.12):
    """A hand (a 10 cm cube) centred at (x, y, z) added to ``occ``."""
    centres = GRID.origin + (np.indices(GRID.shape).transpose(1, 2, 3, 0) + 0.5) * GRID.voxel_size
    return occ | np.all(np.abs(centres - [x, y, z]) <= 0.05, axis=-1)


def test_a_hand_below_the_knees_is_not_a_foot(started):
    # a crouch: the right foot raised above the slab, the left hand down by the left foot
    raised = np.array([[-0.15, 0.0, 0.04], [0.15, -0.3, 0.4]])
    hands = np.array([[-0.45, 0.3, 0.12], [0.0, 0.4, 1.0]])
    occ = hand_box(occupancy((-0.15, 0.0)), *hands[0])
    hf = started
    out, replaced = hf.correct(raised, occ, RIGHT, hands)
    assert not replaced.any() and np.array_equal(out, raised)
    # the same without the hands: a foot is put on the hand (what the check prevents)
    fresh = HullFeet(GRID, height=1.75)
    fresh.start(feet_at((-0.15, 0.0), (0.15, 0.0)), occupancy((-0.15, 0.0), (0.15, 0.0)))
    out, replaced = fresh.correct(raised, occ, RIGHT)
    assert replaced.any() and np.linalg.norm(out[:, :2] - hands[0, :2], axis=1).min() < 0.05


def test_a_hand_on_a_knee_leaves_the_leg_a_foot(started):
    # both hands resting on the shins' tops (the slab's top, 0.245 m): the legs stay feet
    occ = occupancy((-0.15, 0.0), (0.15, 0.0))
    hands = np.array([[-0.15, -0.06, 0.24], [0.15, -0.06, 0.24]])
    feet = feet_at((0.15, 0.0), (0.15, 0.0))                 # both trackers on the right foot
    out, replaced = started.correct(feet, occ, RIGHT, hands)
    assert replaced.tolist() == [True, False]
    assert np.linalg.norm(out[0, :2] - [-0.15, 0.0]) < GRID.voxel_size


def test_a_hand_on_the_floor_beside_a_foot_leaves_the_foot(started):
    # the tracked hand 9 cm beside the left foot's centre, 4 cm clear of its voxels: the foot's
    # component stays a foot (a hand within hand_sole of a foot point takes it only if it
    # touches it), so the left tracker on the right foot is still corrected
    occ = occupancy((-0.15, 0.0), (0.15, 0.0))
    hands = np.array([[-0.24, 0.0, 0.04], [0.5, 0.5, 1.0]])
    out, replaced = started.correct(feet_at((0.15, 0.0), (0.15, 0.0)), occ, RIGHT, hands)
    assert replaced.tolist() == [True, False]
    assert np.linalg.norm(out[0, :2] - [-0.15, 0.0]) < GRID.voxel_size


def legs_occupancy(l_foot, r_foot, hips=((-0.09, 0.0, 0.9), (0.09, 0.0, 0.9)), radius=0.05):
    """Two legs, each a rod of ``radius`` from its hip to its foot (x, y) on the floor, a foot
    box there (as :func:`occupancy`), and a pelvis joining the hips: the hull of a person."""
    centres = GRID.centres().reshape(GRID.shape + (3,))
    occ = np.zeros(GRID.shape, bool)
    for hip, (fx, fy) in zip(np.asarray(hips, float), (l_foot, r_foot)):
        foot = np.array([fx, fy, 0.06])
        d = foot - hip
        t = np.clip(((centres - hip) @ d) / (d @ d), 0.0, 1.0)
        occ |= np.linalg.norm(centres - (hip + t[..., None] * d), axis=-1) <= radius
        x, y, z = centres[..., 0], centres[..., 1], centres[..., 2]
        occ |= (abs(x - fx) <= 0.05) & (abs(y - fy) <= 0.125) & (z <= 0.08)
    x, y, z = centres[..., 0], centres[..., 1], centres[..., 2]
    occ |= (abs(x) <= 0.15) & (abs(y) <= 0.1) & (z >= 0.85) & (z <= 1.2)
    return occ


HIPS = np.array([[-0.09, 0.0, 0.9], [0.09, 0.0, 0.9]])


def test_each_foot_is_given_its_own_legs_component():
    """A narrow gait: the feet 4 cm apart laterally and out of lateral order, the left ahead;
    the predictions (and the trackers) exchanged, as after the feet passed merged. Without the
    hips the check follows the predictions (the feet exchanged); with them each foot takes the
    component its own hip's leg leads to (hull_feet.legs_of), whatever the predictions say."""
    l_foot, r_foot = (0.02, 0.25), (-0.02, -0.25)
    occ = legs_occupancy(l_foot, r_foot)
    hf = HullFeet(GRID, height=1.75)
    hf.start(feet_at((-0.15, 0.0), (0.15, 0.0)), legs_occupancy((-0.15, 0.0), (0.15, 0.0)))
    assert hf.one_foot is not None
    exchanged = feet_at(r_foot, l_foot)
    results = {}
    for hips in (None, HIPS):
        h = HullFeet(GRID, height=1.75)
        h.start(feet_at((-0.15, 0.0), (0.15, 0.0)), legs_occupancy((-0.15, 0.0), (0.15, 0.0)))
        h.pos = exchanged.copy()                                # the predictions exchanged,
        h.since = np.array([4, 4])                              # run on through a 4-frame merge
        out, _ = h.correct(exchanged, occ, RIGHT, hips=hips)
        results[hips is None] = out
    assert np.linalg.norm(results[True][0, :2] - r_foot) < GRID.voxel_size       # exchanged
    assert np.linalg.norm(results[False][0, :2] - l_foot) < GRID.voxel_size
    assert np.linalg.norm(results[False][1, :2] - r_foot) < GRID.voxel_size


def test_the_lateral_cue_follows_the_heading_not_the_torsos_swing():
    """A walk's fitted pelvis yaws with the torso, which counter-rotates against the hips at
    every stride: the left/right cue follows the pelvis's right axis averaged over about 20
    frames (a 10-degree swing moves it by half a degree), settles on a walk's own heading (20
    degrees off the first), takes a quick turn of more than 40 degrees at once, and starts
    anew with the sequence."""
    grid = VoxelGrid((0.0, 0.0, 0.0), 0.02, (10, 10, 10))
    feet = HullFeet(grid, 1.75)

    def yawed(deg):
        a = np.radians(deg)
        return np.array([np.cos(a), np.sin(a), 0.1])       # (a little tilt: only the plane counts)

    def angle(v):
        return np.degrees(np.arctan2(v[1], v[0]))

    first = feet._lateral_axis(yawed(0))
    np.testing.assert_allclose(first, [1.0, 0.0, 0.0])
    assert abs(angle(feet._lateral_axis(yawed(-10)))) < 1.0
    for k in range(150):                                   # a walk heading 20 degrees off, swinging
        cue = feet._lateral_axis(yawed(20 + 10 * np.sin(2 * np.pi * k / 30)))
    assert abs(angle(cue) - 20) < 3.0 and cue[2] == 0.0
    assert abs(angle(feet._lateral_axis(yawed(80))) - 80) < 1e-9      # a quick turn: at once
    assert feet._lateral_axis(None) is None
    occupancy = np.zeros(grid.shape, bool)
    feet.start(np.array([[0.05, 0.1, 0.03], [0.15, 0.1, 0.03]]), occupancy)
    np.testing.assert_allclose(feet._lateral_axis(yawed(-30)), yawed(-30) * [1, 1, 0] / np.linalg.norm(yawed(-30)[:2]))
