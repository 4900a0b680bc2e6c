"""Tests of hullmocap.export: motion.bvh, joints.trc, joints.npz.

motion.bvh is read back three ways and compared with the positions it was written from:
our own reader (hullmocap.synth.bvh_reader, within 1e-6 m), an independent reader from PyPI (bvhio, which
computes in float32: within 1 mm) and Blender itself (bpy, its importer with default settings,
in a subprocess: within 5 mm). bvhio and bpy tests skip where the package is absent, but fail
when ``CI=true`` (CI installs both, so a broken install must not turn into a green run).
joints.trc is parsed by a small reader that tokenizes rows the way OpenSim's TRCFileAdapter
does.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from helpers import BLENDER_SCRIPT, ENDS, required, world_from_bvh
from hullmocap.export import npz as npzmod
from hullmocap.export import read_joints, write_bvh, write_joints, write_trc
from hullmocap.export.bvh import BVH_FROM_WORLD, euler_zxy, matrix_zxy
from hullmocap.skeleton import standard as ss
from hullmocap.skeleton.body import BodyDims
from hullmocap.skeleton.joints import JOINT_NAMES
from hullmocap.synth.bvh_reader import read_bvh

DIMS = BodyDims()
JB = {name: i for i, name in enumerate(ss.BVH_JOINTS)}
HINGED = {"LeftForeArm": "l_arm", "RightForeArm": "r_arm", "LeftLeg": "l_leg", "RightLeg": "r_leg"}


def pose(seed: int, frames: int = 12, lock: bool = True):
    """(root (F, 3), global rotations (F, J, 3, 3)): random local rotations, elbows and knees
    as hinges, head/hands/feet identity local; with ``lock``, some joints at the BVH Euler
    order's gimbal lock (x = +-90 degrees, and a hair from it)."""
    rng = np.random.default_rng(seed)
    J = len(ss.BVH_JOINTS)
    loc = Rotation.random(frames * J, random_state=seed).as_matrix().reshape(frames, J, 3, 3)
    for joint, limb in HINGED.items():
        angle = rng.uniform(0.0, np.radians(170), frames)
        loc[:, JB[joint]] = Rotation.from_rotvec(angle[:, None] * ss.REST_HINGES[limb]).as_matrix()
    for joint in ENDS:
        loc[:, JB[joint]] = np.eye(3)
    if lock:
        m = BVH_FROM_WORLD
        for f, x in zip(range(frames), [90, -90, 90 - 1e-7, -90 + 1e-9] * frames):
            for joint in ("Hips", "LeftArm", "RightUpLeg", "Spine"):
                angles = np.radians([rng.uniform(-180, 180), x, rng.uniform(-180, 180)])
                loc[f, JB[joint]] = m.T @ matrix_zxy(angles) @ m
    return rng.normal(0.0, 1.0, (frames, 3)), ss.global_rotations(loc)


# -- motion.bvh --------------------------------------------------------------------------


def test_euler_zxy_round_trip_with_gimbal_lock():
    r = Rotation.random(300, random_state=1).as_matrix()
    rng = np.random.default_rng(2)
    lock = np.radians(np.stack([rng.uniform(-180, 180, 40),
                                np.repeat([90.0, -90.0, 90 - 1e-6, -90 + 1e-10], 10),
                                rng.uniform(-180, 180, 40)], axis=-1))
    r = np.concatenate([r, matrix_zxy(lock), np.eye(3)[None]])
    a = euler_zxy(r)
    np.testing.assert_allclose(matrix_zxy(a), r, atol=1e-14)
    assert np.all(np.abs(a[:, 1]) <= np.pi / 2) and np.all(np.abs(a) <= np.pi)
    np.testing.assert_allclose(euler_zxy(matrix_zxy(np.radians([[10.0, 20.0, 30.0]]))),
                               np.radians([[10.0, 20.0, 30.0]]), atol=1e-14)
    # the order: Rz @ Rx @ Ry, intrinsic
    z, x, y = np.radians([10.0, 20.0, 30.0])
    np.testing.assert_allclose(matrix_zxy([z, x, y]),
                               Rotation.from_euler("ZXY", [z, x, y]).as_matrix(), atol=1e-15)


def test_bvh_layout(tmp_path):
    root, g = pose(0, frames=3)
    path = tmp_path / "motion.bvh"
    write_bvh(path, root, g, DIMS, fps=25.0)
    text = path.read_text()
    lines = text.splitlines()
    assert lines[:5] == ["HIERARCHY", "ROOT Hips", "{", "\tOFFSET 0.000000000 0.000000000 0.000000000",
                         "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"]
    assert text.count("CHANNELS 3 Zrotation Xrotation Yrotation") == len(ss.BVH_JOINTS) - 1
    assert text.count("End Site") == 5
    i = lines.index("MOTION")
    assert lines[i + 1:i + 3] == ["Frames: 3", "Frame Time: 0.04"]
    assert len(lines) == i + 3 + 3 and text.endswith("\n")
    m = read_bvh(path)
    assert [j.name for j in m.joints if not j.is_end] == list(ss.BVH_JOINTS)
    assert m.fps == pytest.approx(25.0)
    offsets = {j.name: j.offset for j in m.joints}
    rest = ss.rest_offsets(DIMS)
    for name in ss.BVH_JOINTS:      # Y up: world (x, y, z) is written (x, z, -y)
        np.testing.assert_allclose(world_from_bvh(offsets[name]), rest[JB[name]], atol=1e-12)
    np.testing.assert_allclose(offsets["LeftArm"], [-DIMS.segments.neck_shoulder, 0, 0])
    np.testing.assert_allclose(offsets["LeftLeg"], [0, -DIMS.segments.thigh, 0])
    np.testing.assert_allclose(offsets["LeftFoot_End"], [0, 0, -0.08])    # forward = -Z in BVH
    np.testing.assert_allclose(m.channels[:, :3], root @ BVH_FROM_WORLD.T, atol=1e-9)


@pytest.mark.parametrize("seed", [1, 2])
def test_bvh_read_back_with_our_reader(tmp_path, seed):
    root, g = pose(seed, frames=40)
    want = ss.forward_kinematics(root, g, DIMS, end_sites=True)
    write_bvh(tmp_path / "m.bvh", root, g, DIMS, fps=30.0)
    m = read_bvh(tmp_path / "m.bvh")
    got = world_from_bvh(m.positions())
    names = list(ss.BVH_JOINTS) + [f"{n}_End" for n in ENDS]
    idx = [m.index(n) for n in names]
    assert np.abs(got[:, idx] - want).max() < 1e-6
    # the world rotations come back too (written local, rebuilt by the reader)
    rot = BVH_FROM_WORLD.T @ m.world_transforms()[:, idx[:len(ss.BVH_JOINTS)], :3, :3] @ BVH_FROM_WORLD
    assert np.abs(rot - g).max() < 1e-7


def test_bvh_from_fitted_joints_round_trip(tmp_path):
    """The exporter's whole path: joints -> standard_rotations -> motion.bvh -> joints."""
    root, g = pose(3, frames=20, lock=False)
    positions, spine, torso, pelvis, hinges = ss.standard_inputs(root, g, DIMS)
    rot = ss.standard_rotations(positions, spine, torso, pelvis, hinges, DIMS)
    write_bvh(tmp_path / "m.bvh", positions[:, JOINT_NAMES.index("pelvis")], rot, DIMS, 30.0)
    m = read_bvh(tmp_path / "m.bvh")
    got = world_from_bvh(m.positions())[:, [m.index(ss.BVH_JOINTS[j]) for j in ss.JOINT_TO_BVH]]
    assert np.abs(got - positions).max() < 1e-6


def test_bvh_independent_reader_bvhio(tmp_path):
    required("bvhio")
    import bvhio

    root, g = pose(4, frames=15)
    want = ss.forward_kinematics(root, g, DIMS)
    write_bvh(tmp_path / "m.bvh", root, g, DIMS, fps=30.0)
    hierarchy = bvhio.readAsHierarchy(str(tmp_path / "m.bvh"))
    joints = {j.Name: j for j, _, _ in hierarchy.layout()}
    assert set(joints) == set(ss.BVH_JOINTS)
    worst = 0.0
    for f in range(len(root)):
        hierarchy.loadPose(f)
        got = world_from_bvh([list(joints[n].PositionWorld) for n in ss.BVH_JOINTS])
        worst = max(worst, np.abs(got - want[f]).max())
    assert worst < 1e-3, f"bvhio disagrees by {worst * 1000:.3f} mm"


def test_bvh_in_blender(tmp_path):
    required("bpy")
    root, g = pose(5, frames=30)
    want = ss.forward_kinematics(root, g, DIMS, end_sites=True)
    path = tmp_path / "motion.bvh"
    write_bvh(path, root, g, DIMS, fps=30.0)
    frames = [0, 1, 2, 3, 17, 29]
    proc = subprocess.run([sys.executable, "-c", BLENDER_SCRIPT, str(path), json.dumps(frames),
                           json.dumps(list(ss.BVH_JOINTS)), json.dumps(ENDS)],
                          capture_output=True, text=True, timeout=300)
    result = [line for line in proc.stdout.splitlines() if line.startswith("RESULT ")]
    assert proc.returncode == 0 and result, \
        f"Blender import failed (rc {proc.returncode}):\n{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}"
    out = json.loads(result[0][len("RESULT "):])
    heads, tails = np.array(out["heads"]), np.array(out["tails"])
    err = np.abs(heads - want[frames, :len(ss.BVH_JOINTS)]).max()
    assert err < 5e-3, f"Blender {out['version']}: joints off by {err * 1000:.2f} mm"
    # the bones of the head, hands and feet end at the end sites
    err = np.abs(tails - want[frames, len(ss.BVH_JOINTS):]).max()
    assert err < 5e-3, f"Blender {out['version']}: end sites off by {err * 1000:.2f} mm"


def test_bvh_bad_input_writes_nothing(tmp_path):
    root, g = pose(6, frames=4)
    path = tmp_path / "m.bvh"
    path.write_text("old")
    cases = [
        (dict(root_positions=root[:, :2]), r"root_positions: expected shape \(N, 3\)"),
        (dict(root_positions=root[:0]), "root_positions: expected at least one frame"),
        (dict(global_rotations=g[:3]), r"global_rotations: expected shape \(4, 18, 3, 3\)"),
        (dict(global_rotations=g * 1.1), r"global_rotations: expected rotation matrices.*frame 0, joint 0"),
        (dict(fps=0.0), "fps: expected a positive number"),
        (dict(dims=None), "dims: expected a hullmocap.skeleton.body.BodyDims"),
    ]
    nan = root.copy()
    nan[1, 2] = np.nan
    cases.append((dict(root_positions=nan), "root_positions: expected finite"))
    for change, match in cases:
        kwargs = dict(path=path, root_positions=root, global_rotations=g, dims=DIMS, fps=30.0)
        kwargs.update(change)
        with pytest.raises(ValueError, match=match):
            write_bvh(**kwargs)
    assert path.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.bvh"]


# -- joints.trc --------------------------------------------------------------------------


def _opensim_tokens(line: str) -> list[str]:
    """Split on tabs like OpenSim's FileAdapter::tokenize: a field per delimiter (empty ones
    included), plus the rest of the line only if it is not empty."""
    fields = line.rstrip("\r").split("\t")
    return fields[:-1] if fields and fields[-1] == "" else fields


def _read_trc(path):
    """A small TRC reader: (header dict, names, (F,) frame numbers, (F,) times, (F, M, 3) mm)."""
    lines = path.read_text().split("\n")
    keys, values = _opensim_tokens(lines[1]), _opensim_tokens(lines[2])
    header = dict(zip(keys, values))
    names = [t for t in _opensim_tokens(lines[3]) if t][2:]
    m = int(header["NumMarkers"])
    rows = [_opensim_tokens(x) for x in lines[6:] if x]
    assert all(len(r) == 2 + 3 * m for r in rows), "a row with the wrong number of fields"
    data = np.array([[float(v) if v else np.nan for v in r[2:]] for r in rows]).reshape(len(rows), m, 3)
    return header, names, [int(r[0]) for r in rows], [float(r[1]) for r in rows], data


def test_trc_layout_and_values(tmp_path):
    rng = np.random.default_rng(0)
    p = rng.normal(0.0, 1.0, (5, 15, 3))
    p[1, 3] = np.nan          # a missing marker
    p[2] = np.nan             # a whole frame missing
    p[3, 14, 1] = np.nan      # the last marker, one coordinate
    path = tmp_path / "joints.trc"
    write_trc(path, p, fps=50.0)
    lines = path.read_text().split("\n")
    assert lines[0] == "PathFileType\t4\t(X/Y/Z)\tjoints.trc"
    assert lines[1] == ("DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\t"
                        "OrigDataStartFrame\tOrigNumFrames")
    assert lines[2] == "50.0\t50.0\t5\t15\tmm\t50.0\t1\t5"
    assert lines[3] == "Frame#\tTime\t" + "".join(f"{n}\t\t\t" for n in JOINT_NAMES)
    assert lines[4] == "\t\t" + "".join(f"X{k}\tY{k}\tZ{k}\t" for k in range(1, 16))
    assert lines[5] == "" and lines[-1] == "" and len(lines) == 6 + 5 + 1
    header, names, numbers, times, mm = _read_trc(path)
    assert names == list(JOINT_NAMES) and numbers == [1, 2, 3, 4, 5]
    np.testing.assert_allclose(times, np.arange(5) / 50.0, atol=1e-12)
    assert header["Units"] == "mm" and header["NumFrames"] == "5"
    want = 1000.0 * np.stack([p[..., 0], p[..., 2], -p[..., 1]], axis=-1)   # Y up: (x, z, -y)
    want[3, 14] = np.nan
    np.testing.assert_allclose(mm, want, atol=6e-5)           # 4 decimals of a millimetre
    assert np.isnan(mm[1, 3]).all() and np.isnan(mm[2]).all() and np.isnan(mm[3, 14]).all()
    row3 = lines[6 + 2]
    assert row3 == "3\t0.04000000\t" + "\t" * 45        # a missing frame: 45 empty fields
    assert lines[6 + 3].endswith("\t\t\t")


def test_trc_custom_names_and_errors(tmp_path):
    p = np.zeros((2, 3, 3))
    write_trc(tmp_path / "a.trc", p, fps=30, names=["A", "B", "C"])
    assert _read_trc(tmp_path / "a.trc")[1] == ["A", "B", "C"]
    bad = [
        (dict(positions=np.zeros((2, 15, 2))), r"positions: expected shape \(N, N, 3\)"),
        (dict(positions=np.zeros((0, 15, 3))), "at least one frame"),
        (dict(positions=np.full((1, 15, 3), np.inf)), "infinities"),
        (dict(fps=-1), "fps: expected a positive number"),
        (dict(names=JOINT_NAMES[:14]), "names: expected 15 names"),
        (dict(names=("a\tb",) + JOINT_NAMES[1:]), "names: expected non-empty names without tabs"),
        (dict(names=("neck",) + JOINT_NAMES[1:]), "names: expected distinct names, got neck twice"),
    ]
    for change, match in bad:
        kwargs = dict(path=tmp_path / "b.trc", positions=np.zeros((2, 15, 3)), fps=30.0)
        kwargs.update(change)
        with pytest.raises(ValueError, match=match):
            write_trc(**kwargs)
    assert not (tmp_path / "b.trc").exists()


# -- joints.npz --------------------------------------------------------------------------


def _joints_args(frames=6, seed=0):
    rng = np.random.default_rng(seed)
    return dict(positions=rng.normal(size=(frames, 15, 3)), fps=30.0,
                phi=rng.uniform(0, 3, (frames, 4)), rho=rng.uniform(-3, 3, (frames, 4)),
                score=rng.uniform(0, 1, (frames, 4)),
                flags=np.array([0, 1, 2 | 8, 31, 16, 4])[:frames])


def test_npz_round_trip(tmp_path):
    args = _joints_args()
    args["positions"][2, 5] = np.nan
    _, g = pose(1, frames=6, lock=False)
    path = tmp_path / "joints.npz"
    write_joints(path, **args, rotations=g, extra={"mpjpe": np.arange(6.0)})
    raw = np.load(path)        # default allow_pickle=False: no object arrays
    assert set(raw.files) == {"format_version", "positions", "names", "fps", "phi", "rho",
                              "score", "flags", "rotations", "bvh_joints", "mpjpe"}
    assert raw["positions"].dtype == np.float64 and raw["flags"].dtype == np.uint32
    assert raw["names"].dtype.kind == "U" and raw["fps"].shape == () and int(raw["format_version"]) == 1
    got = read_joints(path)
    np.testing.assert_array_equal(got.positions, args["positions"])
    for key in ("phi", "rho", "score", "flags"):
        np.testing.assert_array_equal(getattr(got, key), args[key])
    assert got.fps == 30.0 and got.names == JOINT_NAMES and got.n_frames == 6
    np.testing.assert_array_equal(got.rotations, g)
    assert got.bvh_joints == ss.BVH_JOINTS
    np.testing.assert_array_equal(got.extra["mpjpe"], np.arange(6.0))
    write_joints(path, **args)                            # without rotations
    got = read_joints(path)
    assert got.rotations is None and got.bvh_joints is None and got.extra == {}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["joints.npz"]   # no temporary left


def test_flag_bits():
    assert (npzmod.FLAG_REINITIALIZED, npzmod.FLAG_RHO_CARRIED, npzmod.FLAG_EMPTY_HULL,
            npzmod.FLAG_FEATURE_MISSING, npzmod.FLAG_LOW_SCORE, npzmod.FLAG_FEET_FROM_HULL,
            npzmod.FLAG_HAND_OUT_OF_REACH) == (1, 2, 4, 8, 16, 32, 64)
    assert npzmod.flag_names(2 | 16 | 32 | 64) == ["rho_carried", "low_score", "feet_from_hull",
                                                   "hand_out_of_reach"]
    assert npzmod.flag_names(0) == []
    with pytest.raises(ValueError, match="unknown bits"):
        npzmod.flag_names(128)


def test_npz_write_checks(tmp_path):
    path = tmp_path / "joints.npz"
    cases = [
        (dict(positions=np.zeros((6, 14, 3))), r"positions: expected shape \(N, 15, 3\)"),
        (dict(phi=np.zeros((5, 4))), r"phi: expected shape \(6, 4\)"),
        (dict(rho=np.zeros((6, 3))), r"rho: expected shape \(6, 4\)"),
        (dict(score=np.full((6, 4), np.inf)), "score: expected finite numbers or NaN"),
        (dict(flags=np.zeros(6, float)), r"flags: expected \(6,\) integers"),
        (dict(flags=np.array([0, 0, 128, 0, 0, 0])), "flags: frame 2 has unknown bits in 128"),
        (dict(flags=np.array([0, -1, 0, 0, 0, 0])), "flags: frame 1 has unknown bits"),
        (dict(fps=0), "fps: expected a positive number"),
        (dict(bvh_joints=ss.BVH_JOINTS), "bvh_joints: given without rotations"),
        (dict(rotations=np.zeros((6, 17, 3, 3))), r"rotations: expected shape \(6, 18, 3, 3\)"),
        (dict(extra={"phi": np.zeros(3)}), "extra: expected new identifier keys"),
        (dict(extra={"x": np.array([object()])}), r"extra\['x'\]: expected an array of numbers"),
    ]
    for change, match in cases:
        args = _joints_args()
        args.update(change)
        with pytest.raises(ValueError, match=match):
            write_joints(path, **args)
    assert not path.exists()


def test_npz_read_checks(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such joints.npz"):
        read_joints(tmp_path / "none.npz")
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="bad.npz: not a readable joints.npz"):
        read_joints(tmp_path / "bad.npz")
    good = dict(format_version=np.int64(1), names=np.array(JOINT_NAMES), **_joints_args())
    good["flags"] = good["flags"].astype(np.uint32)
    good["fps"] = np.float64(30.0)

    def fails(match, **change):
        data = {k: v for k, v in {**good, **change}.items() if v is not None}
        np.savez(tmp_path / "x.npz", **data)
        with pytest.raises(ValueError, match=match):
            read_joints(tmp_path / "x.npz")

    fails("missing keys score", score=None)
    fails("names: expected head, neck", names=np.array(JOINT_NAMES[::-1]))
    fails("format_version 2 is newer", format_version=np.int64(2))
    fails("flags: expected dtype an integer", flags=np.zeros(6))
    fails("positions: expected dtype float64", positions=np.zeros((6, 15, 3), int))
    fails(r"phi: expected shape \(6, 4\)", phi=np.zeros((6, 5)))
    fails("fps: expected a scalar", fps=np.array([30.0]))
    fails("rotations: given without bvh_joints", rotations=np.zeros((6, 18, 3, 3)))
    fails("bvh_joints: given without rotations", bvh_joints=np.array(ss.BVH_JOINTS))
    np.savez(tmp_path / "ok.npz", **{k: v for k, v in good.items() if k != "format_version"})
    assert read_joints(tmp_path / "ok.npz").n_frames == 6    # a version-less file reads
