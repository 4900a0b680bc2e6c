"""A fitted motion written out (joints.npz, motion.bvh, joints.trc, body.toml) and read back:
the BVH, through our reader, an independent one (bvhio) and Blender's importer, reproduces
joints.npz (docs/export.md, docs/formats.md section 14)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from hullmocap.export import read_joints
from hullmocap.export.writer import write_results
from hullmocap.fit.fitter import FitConfig, fit_sequence
from hullmocap.skeleton import standard as ss
from hullmocap.skeleton.body import BodyDims
from hullmocap.synth.bvh_reader import read_bvh
from test_export import _BLENDER_SCRIPT, ENDS, _required, _world


@pytest.fixture(scope="module")
def written(inputs, tmp_path_factory):
    d = inputs("squat")
    i = d.init_frame
    fits = fit_sequence(d.scene.dims, d.grid, d.features[i:], d.hulls[i:], FitConfig())
    out = tmp_path_factory.mktemp("results")
    paths = write_results(out, fits, d.scene.dims, 30.0)
    return d, fits, paths


def test_results_files(written):
    d, fits, paths = written
    j = read_joints(paths["joints"])
    assert np.array_equal(j.positions, np.array([f.positions for f in fits]))
    assert j.rotations.shape == (len(fits), len(ss.BVH_JOINTS), 3, 3)
    assert j.fps == 30.0 and j.flags.shape == (len(fits),)
    assert BodyDims.load(paths["body"]) == d.scene.dims
    assert paths["trc"].read_text().startswith("PathFileType\t4")


def test_bvh_of_the_fit_matches_joints_npz(written):
    _, _, paths = written
    positions = read_joints(paths["joints"]).positions
    m = read_bvh(paths["bvh"])
    got = _world(m.positions())[:, [m.index(ss.BVH_JOINTS[k]) for k in ss.JOINT_TO_BVH]]
    assert np.abs(got - positions).max() < 1e-6


def test_bvh_of_the_fit_in_bvhio(written):
    _required("bvhio")
    import bvhio

    _, _, paths = written
    positions = read_joints(paths["joints"]).positions
    hierarchy = bvhio.readAsHierarchy(str(paths["bvh"]))
    joints = {j.Name: j for j, _, _ in hierarchy.layout()}
    worst = 0.0
    for f in range(0, len(positions), 7):
        hierarchy.loadPose(f)
        got = _world([list(joints[ss.BVH_JOINTS[k]].PositionWorld) for k in ss.JOINT_TO_BVH])
        worst = max(worst, np.abs(got - positions[f]).max())
    assert worst < 1e-3, f"bvhio disagrees with joints.npz by {worst * 1000:.3f} mm"


def test_bvh_of_the_fit_in_blender(written):
    _required("bpy")
    _, _, paths = written
    positions = read_joints(paths["joints"]).positions
    frames = [0, 1, 20, 40, len(positions) - 1]
    proc = subprocess.run([sys.executable, "-c", _BLENDER_SCRIPT, str(paths["bvh"]), json.dumps(frames),
                           json.dumps(list(ss.BVH_JOINTS)), json.dumps(ENDS)],
                          capture_output=True, text=True, timeout=300)
    result = [line for line in proc.stdout.splitlines() if line.startswith("RESULT ")]
    assert proc.returncode == 0 and result, f"Blender import failed:\n{proc.stderr[-3000:]}"
    heads = np.array(json.loads(result[0][len("RESULT "):])["heads"])
    got = heads[:, list(ss.JOINT_TO_BVH)]
    err = np.linalg.norm(got - positions[frames], axis=-1).max()
    assert err < 5e-3, f"Blender's bone heads are {err * 1000:.2f} mm from joints.npz"
