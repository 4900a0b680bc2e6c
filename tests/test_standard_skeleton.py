"""Tests of hullmocap.skeleton.standard: the BVH skeleton's rest pose, rotations from fitted
joint positions, forward kinematics, degenerate cases and input checks.

The contract under test: forward kinematics of ``standard_rotations`` reproduces the joint
positions within 1e-6 m whenever they have the skeleton's constant lengths. Such poses are
built by FK of random rotations (elbows and knees as 1-DOF hinges) and from the synthetic
generator's motions (lengths adjusted to the skeleton's).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hullmocap.skeleton import standard as ss
from hullmocap.skeleton.body import BodyDims
from hullmocap.skeleton.joints import JOINT_INDEX, JOINT_NAMES, LIMB_JOINTS, LIMB_NAMES
from hullmocap.synth.bones import positions as synth_positions
from hullmocap.synth.motions import procedural_motion

DIMS = BodyDims()
JB = {name: i for i, name in enumerate(ss.BVH_JOINTS)}
HINGED = {"LeftForeArm": "l_arm", "RightForeArm": "r_arm", "LeftLeg": "l_leg", "RightLeg": "r_leg"}
ENDS = ("Head", "LeftHand", "RightHand", "LeftFoot", "RightFoot")


def random_pose(seed: int, frames: int = 50):
    """(root (F, 3), global rotations (F, J, 3, 3), flexion angles {joint: (F,)}): random local
    rotations, the elbows and knees turning about their rest hinge by 0..170 degrees, the
    head, hands and feet identity local (as standard_rotations makes them)."""
    rng = np.random.default_rng(seed)
    loc = Rotation.random(frames * len(ss.BVH_JOINTS), random_state=seed).as_matrix()
    loc = loc.reshape(frames, len(ss.BVH_JOINTS), 3, 3)
    angles = {}
    for joint, limb in HINGED.items():
        angles[joint] = rng.uniform(0.0, np.radians(170), frames)
        angles[joint][:3] = 0.0                      # straight limbs too
        loc[:, JB[joint]] = Rotation.from_rotvec(angles[joint][:, None]
                                                 * ss.REST_HINGES[limb]).as_matrix()
    for joint in ENDS:
        loc[:, JB[joint]] = np.eye(3)
    return rng.normal(0.0, 1.0, (frames, 3)), ss.global_rotations(loc), angles


def test_rest_table_is_the_t_pose():
    s = DIMS.segments
    off = ss.rest_offsets(DIMS)
    expected = {
        "Hips": (0, 0, 0), "Spine": (0, 0, 0), "Neck": (0, 0, s.neck_pelvis),
        "Head": (0, 0, s.head_neck), "LeftShoulder": (0, 0, 0), "LeftArm": (-s.neck_shoulder, 0, 0),
        "LeftForeArm": (-s.upper_arm, 0, 0), "LeftHand": (-s.forearm, 0, 0),
        "RightShoulder": (0, 0, 0), "RightArm": (s.neck_shoulder, 0, 0),
        "RightForeArm": (s.upper_arm, 0, 0), "RightHand": (s.forearm, 0, 0),
        "LeftUpLeg": (-s.pelvis_hip, 0, 0), "LeftLeg": (0, 0, -s.thigh),
        "LeftFoot": (0, 0, -s.shank), "RightUpLeg": (s.pelvis_hip, 0, 0),
        "RightLeg": (0, 0, -s.thigh), "RightFoot": (0, 0, -s.shank)}
    assert set(expected) == set(ss.BVH_JOINTS) and len(ss.BVH_JOINTS) == 18
    for name, value in expected.items():
        np.testing.assert_allclose(off[JB[name]], value, atol=1e-15, err_msg=name)
    parents = {n: (ss.BVH_JOINTS[p] if p >= 0 else None) for n, p in zip(ss.BVH_JOINTS, ss.BVH_PARENTS)}
    assert parents == {"Hips": None, "Spine": "Hips", "Neck": "Spine", "Head": "Neck",
                       "LeftShoulder": "Neck", "LeftArm": "LeftShoulder", "LeftForeArm": "LeftArm",
                       "LeftHand": "LeftForeArm", "RightShoulder": "Neck",
                       "RightArm": "RightShoulder", "RightForeArm": "RightArm",
                       "RightHand": "RightForeArm", "LeftUpLeg": "Hips", "LeftLeg": "LeftUpLeg",
                       "LeftFoot": "LeftLeg", "RightUpLeg": "Hips", "RightLeg": "RightUpLeg",
                       "RightFoot": "RightLeg"}
    assert all(p < j for j, p in enumerate(ss.BVH_PARENTS))     # parents first
    np.testing.assert_allclose(ss.end_site_offsets(), [[0, 0, 0.10], [-0.08, 0, 0], [0.08, 0, 0],
                                                       [0, 0.08, 0], [0, 0.08, 0]])
    assert [n for n, _ in ss.END_SITES] == list(ENDS)


def test_joint_to_bvh_maps_the_standard_joints():
    mapped = {JOINT_NAMES[k]: ss.BVH_JOINTS[j] for k, j in enumerate(ss.JOINT_TO_BVH)}
    assert mapped == {"head": "Head", "neck": "Neck", "pelvis": "Hips",
                      "l_shoulder": "LeftArm", "l_elbow": "LeftForeArm", "l_hand": "LeftHand",
                      "r_shoulder": "RightArm", "r_elbow": "RightForeArm", "r_hand": "RightHand",
                      "l_hip": "LeftUpLeg", "l_knee": "LeftLeg", "l_foot": "LeftFoot",
                      "r_hip": "RightUpLeg", "r_knee": "RightLeg", "r_foot": "RightFoot"}


def test_rest_pose_gives_identity_rotations():
    root = np.array([[0.3, -0.2, 1.0]])
    eye = np.broadcast_to(np.eye(3), (1, len(ss.BVH_JOINTS), 3, 3))
    pos = ss.forward_kinematics(root, eye, DIMS, end_sites=True)
    s = DIMS.segments
    np.testing.assert_allclose(pos[0, JB["LeftHand"]] - root[0],
                               [-(s.neck_shoulder + s.upper_arm + s.forearm), 0, s.neck_pelvis])
    np.testing.assert_allclose(pos[0, len(ss.BVH_JOINTS)] - root[0],      # head top
                               [0, 0, s.neck_pelvis + s.head_neck + 0.10])
    hinges = np.array([[ss.REST_HINGES[n] for n in LIMB_NAMES]])
    g = ss.standard_rotations(pos[:, list(ss.JOINT_TO_BVH)], pos[:, JB["Spine"]], np.eye(3)[None],
                              np.eye(3)[None], hinges, DIMS)
    np.testing.assert_allclose(g, eye, atol=1e-15)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fk_of_rotations_reproduces_positions(seed):
    root, g, angles = random_pose(seed)
    positions, spine, torso, pelvis, hinges = ss.standard_inputs(root, g, DIMS)
    torso = Rotation.random(len(root), random_state=seed + 10).as_matrix()   # any twist reference
    out = ss.standard_rotations(positions, spine, torso, pelvis, hinges, DIMS)
    fk = ss.forward_kinematics(positions[:, JOINT_INDEX["pelvis"]], out, DIMS)
    assert np.abs(fk[:, list(ss.JOINT_TO_BVH)] - positions).max() < 1e-6
    assert np.abs(fk[:, JB["Spine"]] - spine).max() < 1e-9
    # orthonormal, proper
    np.testing.assert_allclose(np.swapaxes(out, -1, -2) @ out,
                               np.broadcast_to(np.eye(3), out.shape), atol=1e-12)
    assert np.all(np.linalg.det(out) > 0.999999)
    # the hinge decides the limbs' twist: arms, forearms, thighs, shanks and Hips come back
    for joint in ("Hips", "LeftArm", "RightArm", "LeftUpLeg", "RightUpLeg", *HINGED):
        np.testing.assert_allclose(out[:, JB[joint]], g[:, JB[joint]], atol=1e-9, err_msg=joint)
    # elbows and knees are 1-DOF joints: a pure rotation about the rest hinge by the flexion
    loc = ss.local_rotations(out)
    for joint, limb in HINGED.items():
        rotvec = Rotation.from_matrix(loc[:, JB[joint]]).as_rotvec()
        np.testing.assert_allclose(rotvec, angles[joint][:, None] * ss.REST_HINGES[limb],
                                   atol=1e-9, err_msg=joint)
    # head, hands and feet: identity local
    for joint in ENDS:
        np.testing.assert_allclose(loc[:, JB[joint]], np.broadcast_to(np.eye(3), (len(root), 3, 3)),
                                   atol=1e-12)       # (1e-15 failed by one ulp with numpy 2.4 / scipy 1.17)


def test_local_global_and_fk_modes_agree():
    root, g, _ = random_pose(5, frames=10)
    loc = ss.local_rotations(g)
    np.testing.assert_allclose(ss.global_rotations(loc), g, atol=1e-14)
    a = ss.forward_kinematics(root, g, DIMS, end_sites=True)
    b = ss.forward_kinematics(root, loc, DIMS, local=True, end_sites=True)
    np.testing.assert_allclose(a, b, atol=1e-14)
    assert a.shape == (10, len(ss.BVH_JOINTS) + len(ss.END_SITES), 3)
    np.testing.assert_array_equal(a[:, :len(ss.BVH_JOINTS)], ss.forward_kinematics(root, g, DIMS))


def synth_pose(motion: str, frames: int = 40):
    """Inputs of standard_rotations from a synthetic motion, adjusted to the skeleton's lengths:
    the pelvis frame from the hip line and the spine, the neck moved onto the skeleton's
    two-piece spine (the upper body with it), each foot onto the shank length."""
    dims = DIMS
    s = dims.segments
    motion_frames = procedural_motion(motion, dims, frames, 30.0, n_init=3)
    p = synth_positions(dims, motion_frames)[:, :len(JOINT_NAMES)].copy()
    J = JOINT_INDEX
    right = _unit(p[:, J["r_hip"]] - p[:, J["l_hip"]])
    up = _unit(_perp(p[:, J["neck"]] - p[:, J["pelvis"]], right))
    pelvis = np.stack([right, np.cross(up, right), up], axis=-1)
    spine = p[:, J["pelvis"]].copy()          # the BVH's Spine sits at the pelvis
    neck = spine + s.neck_pelvis * _unit(p[:, J["neck"]] - spine)
    upper = [J[n] for n in ("head", "neck", "l_shoulder", "l_elbow", "l_hand",
                            "r_shoulder", "r_elbow", "r_hand")]
    p[:, upper] += (neck - p[:, J["neck"]])[:, None]
    for side in "lr":
        knee = p[:, J[f"{side}_knee"]]
        p[:, J[f"{side}_foot"]] = knee + s.shank * _unit(p[:, J[f"{side}_foot"]] - knee)
    shoulder_line = _unit(p[:, J["r_shoulder"]] - p[:, J["l_shoulder"]])
    t_up = _unit(_perp(p[:, J["neck"]] - p[:, J["pelvis"]], shoulder_line))
    torso = np.stack([shoulder_line, np.cross(t_up, shoulder_line), t_up], axis=-1)
    hinges = []
    for k, (a, b, c) in enumerate(LIMB_JOINTS):
        h = np.cross(p[:, J[b]] - p[:, J[a]], p[:, J[c]] - p[:, J[b]])
        straight = np.linalg.norm(h, axis=-1) < 1e-6
        # a straight limb: the hinge of the rest pose carried by the torso / pelvis frame
        frame = torso if k < 2 else pelvis
        rest = frame @ ss.REST_HINGES[LIMB_NAMES[k]]
        h[straight] = _perp(rest, _unit(p[:, J[b]] - p[:, J[a]]))[straight]
        hinges.append(_unit(h))
    return p, spine, torso, pelvis, np.stack(hinges, axis=1)


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _perp(v, d):
    return v - np.sum(v * d, axis=-1, keepdims=True) * d


@pytest.mark.parametrize("motion", ["wave", "squat", "step", "turn", "reach"])
def test_synthetic_motions_round_trip(motion):
    p, spine, torso, pelvis, hinges = synth_pose(motion)
    g = ss.standard_rotations(p, spine, torso, pelvis, hinges, DIMS)
    fk = ss.forward_kinematics(p[:, JOINT_INDEX["pelvis"]], g, DIMS)
    assert np.abs(fk[:, list(ss.JOINT_TO_BVH)] - p).max() < 1e-6
    loc = ss.local_rotations(g)
    for joint, limb in HINGED.items():   # 1-DOF elbows and knees
        np.testing.assert_allclose(loc[:, JB[joint]] @ ss.REST_HINGES[limb],
                                   np.broadcast_to(ss.REST_HINGES[limb], (len(p), 3)), atol=1e-9)


def test_wrong_lengths_keep_every_bone_direction():
    """Positions off the skeleton's lengths: each bone still points from where FK puts its
    start at the standard joint it aims at (errors do not bend later bones)."""
    p, spine, torso, pelvis, hinges = synth_pose("wave", frames=20)
    rng = np.random.default_rng(3)
    q = p + rng.normal(0.0, 0.02, p.shape)
    g = ss.standard_rotations(q, None, torso, pelvis, hinges, DIMS)
    fk = ss.forward_kinematics(q[:, JOINT_INDEX["pelvis"]], g, DIMS)
    for joint, target in (("LeftForeArm", "l_hand"), ("RightLeg", "r_foot"), ("Neck", "head"),
                          ("LeftArm", "l_elbow"), ("Spine", "neck")):
        child = ss.JOINT_TO_BVH[JOINT_INDEX[target]]
        got = _unit(fk[:, child] - fk[:, JB[joint]])
        want = _unit(q[:, JOINT_INDEX[target]] - fk[:, JB[joint]])
        np.testing.assert_allclose(got, want, atol=1e-12, err_msg=joint)


def test_degenerate_references_are_deterministic():
    root, g, _ = random_pose(7, frames=6)
    positions, spine, torso, pelvis, hinges = ss.standard_inputs(root, g, DIMS)
    fk = ss.forward_kinematics(root, g, DIMS)
    bone = _unit(fk[:, JB["Neck"]] - fk[:, JB["Spine"]])
    # torso forward along the spine bone: Spine falls back on Hips' image of rest forward
    torso_bad = torso.copy()
    for f in range(len(root)):
        other = _unit(np.cross(bone[f], [0.3, 0.5, 0.8]))
        torso_bad[f] = np.stack([other, bone[f], np.cross(other, bone[f])], axis=-1)
    out = ss.standard_rotations(positions, spine, torso_bad, pelvis, hinges, DIMS)
    want = _unit(_perp(pelvis[:, :, 1], bone))
    np.testing.assert_allclose(out[:, JB["Spine"]] @ [0, 1, 0], want, atol=1e-12)
    again = ss.standard_rotations(positions, spine, torso_bad, pelvis, hinges, DIMS)
    np.testing.assert_array_equal(out, again)
    new = ss.forward_kinematics(root, out, DIMS)
    assert np.abs(new[:, list(ss.JOINT_TO_BVH)] - positions).max() < 1e-6
    # a hinge along its limb (a fitter's mistake): no twist relative to the parent, exact FK
    hinges_bad = hinges.copy()
    hinges_bad[:, 0] = _unit(fk[:, JB["LeftForeArm"]] - fk[:, JB["LeftArm"]])
    out = ss.standard_rotations(positions, spine, torso, pelvis, hinges_bad, DIMS)
    assert np.isfinite(out).all()
    new = ss.forward_kinematics(root, out, DIMS)
    assert np.abs(new[:, list(ss.JOINT_TO_BVH)] - positions).max() < 1e-6


def test_both_fallbacks_and_zero_length_bone():
    # the Spine bone turned onto +Y, the torso forward (+Y) and the pelvis forward (+Y) along
    # it: the second fallback keeps the rest bone x rest reference axis (-X) as the parent has it
    eye = np.broadcast_to(np.eye(3), (1, len(ss.BVH_JOINTS), 3, 3)).copy()
    eye[0, JB["Spine"]] = Rotation.from_rotvec([-np.pi / 2, 0, 0]).as_matrix()
    pos = ss.forward_kinematics(np.zeros((1, 3)), eye, DIMS)
    hinges = np.array([[ss.REST_HINGES[n] for n in LIMB_NAMES]])
    torso = pelvis = np.eye(3)[None]
    out = ss.standard_rotations(pos[:, list(ss.JOINT_TO_BVH)], None, torso, pelvis, hinges, DIMS)
    g = out[0, JB["Spine"]]
    np.testing.assert_allclose(g @ [0, 0, 1], [0, 1, 0], atol=1e-12)      # aims at the neck
    np.testing.assert_allclose(g @ [-1, 0, 0], [-1, 0, 0], atol=1e-12)
    new = ss.forward_kinematics(np.zeros((1, 3)), out, DIMS)
    assert np.abs(new - pos).max() < 1e-9
    # an elbow on the shoulder: LeftArm keeps LeftShoulder's rotation
    p = pos[:, list(ss.JOINT_TO_BVH)].copy()
    p[:, JOINT_INDEX["l_elbow"]] = p[:, JOINT_INDEX["l_shoulder"]]
    out = ss.standard_rotations(p, None, torso, pelvis, hinges, DIMS)
    np.testing.assert_array_equal(out[:, JB["LeftArm"]], out[:, JB["LeftShoulder"]])
    assert np.isfinite(out).all()


def test_spine_must_be_where_the_pelvis_puts_it():
    root, g, _ = random_pose(8, frames=4)
    positions, spine, torso, pelvis, hinges = ss.standard_inputs(root, g, DIMS)
    np.testing.assert_allclose(ss.spine_position(root, pelvis, DIMS), spine, atol=1e-12)
    bad = spine.copy()
    bad[2] += [0.0, 0.01, 0.0]
    with pytest.warns(UserWarning, match=r"spine: in 1 of 4 frames \(worst: frame 2, 0\.01 m\)"):
        ss.standard_rotations(positions, bad, torso, pelvis, hinges, DIMS)


def test_level_pelvis_under_a_leaning_torso_is_exact():
    """The paper's pelvis keeps level while the torso leans 30 degrees: Spine sits at the pelvis
    (the one rigid spine bone), so the BVH still reproduces every joint."""
    lean = np.radians(30.0)
    s = DIMS.segments
    up = np.array([0.0, np.sin(lean), np.cos(lean)])
    eye = np.eye(3)[None]
    g = np.broadcast_to(np.eye(3), (1, len(ss.BVH_JOINTS), 3, 3)).copy()
    g[:, JB["Spine"]:JB["LeftUpLeg"]] = Rotation.from_rotvec([-lean, 0, 0]).as_matrix()
    pos = ss.forward_kinematics(np.zeros((1, 3)), g, DIMS)
    p = pos[:, list(ss.JOINT_TO_BVH)].copy()
    assert np.allclose(p[0, JOINT_INDEX["neck"]], s.neck_pelvis * up, atol=1e-12)
    hinges = np.stack([g[:, JB[j]] @ ss.REST_HINGES[l] for j, l in
                       (("LeftArm", "l_arm"), ("RightArm", "r_arm"),
                        ("LeftUpLeg", "l_leg"), ("RightUpLeg", "r_leg"))], axis=1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = ss.standard_rotations(p, np.zeros((1, 3)), g[:, JB["Spine"]], eye, hinges, DIMS)
    fk = ss.forward_kinematics(np.zeros((1, 3)), out, DIMS)
    assert np.abs(fk[:, list(ss.JOINT_TO_BVH)] - p).max() < 1e-9


def test_input_checks():
    root, g, _ = random_pose(9, frames=3)
    args = list(ss.standard_inputs(root, g, DIMS))

    def call(i, value, match):
        a = list(args)
        a[i] = value
        with pytest.raises(ValueError, match=match):
            ss.standard_rotations(*a, DIMS)

    call(0, args[0][:, :14], r"positions: expected shape \(N, 15, 3\), got \(3, 14, 3\)")
    nan = args[0].copy()
    nan[1, 4, 0] = np.nan
    call(0, nan, "positions: expected finite")
    call(1, args[1][:2], r"spine: expected shape \(3, 3\)")
    call(2, args[2] * 1.01, r"torso: expected rotation matrices.*frame 0")
    reflect = args[3].copy()
    reflect[1] = -reflect[1]
    call(3, reflect, r"pelvis: expected rotation matrices.*frame 1.*determinant -1")
    call(4, args[4][:, :3], r"hinges: expected shape \(3, 4, 3\)")
    call(4, args[4] * 1.1, r"hinges: expected unit vectors.*frame 0, limb l_arm")
    with pytest.raises(ValueError, match="dims: expected a hullmocap.skeleton.body.BodyDims"):
        ss.standard_rotations(*args, dims={"height": 1.7})
    with pytest.raises(ValueError, match=r"rotations: expected shape \(3, 18, 3, 3\)"):
        ss.forward_kinematics(root, g[:, :17], DIMS)
    with pytest.raises(ValueError, match=r"root_position: expected shape \(N, 3\)"):
        ss.forward_kinematics(root[:, :2], g, DIMS)
