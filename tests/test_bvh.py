"""Tests of hullmocap.synth.bvh_reader: real files from ../shared/data/bvh, synthetic strings, error cases.

Positions are checked against a separate, naive oracle: numbers read straight from the file
text with a regular expression, rotations built with scipy's ``Rotation.from_euler`` (intrinsic
uppercase axes), one chain of joints at a time; a position channel replaces the OFFSET on its
axis (Blender, bvh-toolbox). bvhtoolbox_walk01.bvh, whose root OFFSET is not zero, is also
checked against bvh-toolbox's published reference positions.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hullmocap.synth.bvh_reader import BvhMotion, parse_bvh, read_bvh

# file, joints (incl. end sites), frames, fps, chains root -> ... checked against the oracle
FILES = {
    "cmu_12_01_walk.bvh": (38, 524, 120, [["Hips", "LHipJoint", "LeftUpLeg", "LeftLeg"],
                                          ["Hips", "LowerBack", "Spine", "Spine1", "Neck",
                                           "Neck1", "Head"]]),
    "cmu_131_01.bvh": (38, 994, 120, [["Hips", "lowerback", "Chest", "Chest2", "LeftCollar",
                                       "LeftShoulder", "LeftElbow", "LeftWrist"],
                                      ["Hips", "RHipJoint", "RightHip", "RightKnee"]]),
    "bvhtoolbox_test_mocapbank.bvh": (24, 455, 30, [["Hips", "Chest", "Chest2", "Neck", "Head"],
                                                    ["Hips", "RightHip", "RightKnee"]]),
    "bvhtoolbox_walk01.bvh": (24, 101, 24, [["Hips", "RightUpLeg", "RightLeg", "RightFoot"],
                                            ["Hips", "Spine", "Spine1", "Neck", "Head"]]),
}

_JOINT_RE = re.compile(r"(?:ROOT|JOINT)\s+(\S+)\s*\{\s*OFFSET\s+(\S+)\s+(\S+)\s+(\S+)\s*"
                       r"CHANNELS\s+(\d+)((?:\s+[XYZ](?:position|rotation))+)")


def _oracle(text: str, chain: list[str], frame: int) -> np.ndarray:
    """Naive FK: world position of the last joint of ``chain`` in ``frame``, from raw text."""
    lines = [line.strip() for line in text.splitlines()]
    m = lines.index("MOTION")
    assert lines[m + 1].startswith("Frames:") and lines[m + 2].startswith("Frame Time:")
    values = [float(v) for v in lines[m + 3 + frame].split()]
    info, col = {}, 0
    for j in _JOINT_RE.finditer("\n".join(lines[:m])):
        chans = j.group(6).split()
        assert len(chans) == int(j.group(5))
        info[j.group(1)] = (np.array([float(j.group(k)) for k in (2, 3, 4)]), chans, col)
        col += len(chans)
    assert col == len(values)
    rot, pos = Rotation.identity(), np.zeros(3)
    for name in chain:
        offset, chans, c0 = info[name]
        vals = dict(zip(chans, values[c0:c0 + len(chans)]))
        t = [vals.get(f"{a}position", o) for a, o in zip("XYZ", offset)]  # replaces the offset
        axes = "".join(c[0] for c in chans if c.endswith("rotation"))
        pos = pos + rot.apply(t)
        rot = rot * Rotation.from_euler(axes, [vals[f"{a}rotation"] for a in axes], degrees=True)
    return pos


@pytest.mark.parametrize("fname", sorted(FILES))
def test_real_file_header_and_positions(bvh_dir, fname):
    n_joints, n_frames, fps, chains = FILES[fname]
    path = bvh_dir / fname
    text = path.read_text()
    mo = read_bvh(path)
    pos = mo.positions()
    header = text[:text.index("MOTION")]
    assert len(mo.joints) == n_joints == len(re.findall(r"\b(?:ROOT|JOINT)\s", header)) \
        + header.count("End Site")
    assert sum(j.is_end for j in mo.joints) == header.count("End Site")
    assert mo.n_frames == n_frames == int(re.search(r"Frames:\s*(\d+)", text).group(1))
    assert mo.frame_time == float(re.search(r"Frame Time:\s*(\S+)", text).group(1))
    assert mo.fps == pytest.approx(fps, rel=1e-4)
    assert mo.channels.shape == (n_frames, sum(int(c) for c in re.findall(r"CHANNELS\s+(\d+)",
                                                                             header)))
    assert pos.shape == (n_frames, n_joints, 3) and mo.source == str(path)
    assert all(j.parent < i for i, j in enumerate(mo.joints))
    for chain in chains:
        for a, b in zip(chain, chain[1:]):
            assert mo.joints[mo.index(b)].parent == mo.index(a)
        for frame in (0, n_frames // 2, n_frames - 1):
            want = _oracle(text, chain, frame)
            got = pos[frame, mo.index(chain[-1])]
            np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())
            np.testing.assert_allclose(mo.positions(frame)[0, mo.index(chain[-1])], got,
                                       rtol=1e-12, atol=1e-12 * np.abs(want).max())


def test_walk01_matches_bvhtoolbox_reference(bvh_dir):
    # root OFFSET 0 103.511 0 and frame-0 Yposition 103.511: the channel replaces the offset,
    # so the hips stand at y = 103.511, not 207.02; RightFoot from bvh-toolbox's reference
    # positions for this file, frame 0.
    path = bvh_dir / "bvhtoolbox_walk01.bvh"
    mo = read_bvh(path)
    assert mo.joints[0].name == "Hips" and mo.joints[0].offset[1] == 103.511
    assert mo.joints[0].channels[:3] == ("Xposition", "Yposition", "Zposition")
    pos = mo.positions(0)[0]
    np.testing.assert_allclose(pos[mo.index("Hips")], mo.channels[0, :3], rtol=0, atol=1e-12)
    assert pos[mo.index("Hips"), 1] == pytest.approx(103.511, abs=1e-9)
    np.testing.assert_allclose(pos[mo.index("RightFoot")], [-6.49047, 13.51030, -21.01957],
                               rtol=0, atol=1e-4)


def test_position_channels_replace_offset_per_axis():
    text = ("HIERARCHY\nROOT A\n{\nOFFSET 10 20 30\nCHANNELS 2 Zposition Xposition\n"
            "JOINT B\n{\nOFFSET 1 2 3\nCHANNELS 1 Yposition\n}\n}\nMOTION\nFrames: 1\n"
            "Frame Time: 0.1\n-5 7 0.5\n")
    pos = parse_bvh(text).positions()[0]
    np.testing.assert_allclose(pos, [[7, 20, -5], [8, 20.5, -2]], atol=1e-12)


def test_cmu_walk_head_above_hips(bvh_dir):
    mo = read_bvh(bvh_dir / "cmu_12_01_walk.bvh")
    pos = mo.positions()
    assert np.all(pos[:, mo.index("Head"), 1] > pos[:, mo.index("Hips"), 1])
    assert np.all(pos[:, mo.index("head_end"), 1] > pos[:, mo.index("Head"), 1])


def test_mocapbank_head_height_matches_readme(bvh_dir):
    # README: goes down into a crouch and back up, head from 1.49 m to 0.67 m; units centimetres.
    mo = read_bvh(bvh_dir / "bvhtoolbox_test_mocapbank.bvh")
    head_y = mo.positions()[:, mo.index("Head"), 1]
    assert head_y.max() == pytest.approx(149.0, abs=3.0)
    assert head_y.min() == pytest.approx(67.0, abs=3.0)
    assert head_y[0] > 140 and head_y[-1] > 140  # starts and ends standing


def test_walk01_travels_about_5_5_m(bvh_dir):
    mo = read_bvh(bvh_dir / "bvhtoolbox_walk01.bvh")  # centimetres, Y up
    hips = mo.positions()[:, mo.index("Hips")]
    assert np.linalg.norm(hips[-1, [0, 2]] - hips[0, [0, 2]]) == pytest.approx(550, abs=60)


def test_transforms_are_rigid(bvh_dir):
    mo = read_bvh(bvh_dir / "cmu_131_01.bvh")
    tf = mo.world_transforms(slice(0, None, 97))
    rot = tf[..., :3, :3]
    np.testing.assert_allclose(rot @ np.swapaxes(rot, -1, -2), np.broadcast_to(np.eye(3), rot.shape),
                               atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(rot), 1.0, atol=1e-12)
    np.testing.assert_array_equal(tf[..., 3, :], np.broadcast_to([0, 0, 0, 1.0], tf[..., 3, :].shape))


SIMPLE = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Yrotation Xrotation Zrotation
  JOINT Chest
  {
    OFFSET 0 1 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 0 2
    }
    End Site
    {
      OFFSET 1 0 0
    }
  }
}
MOTION
Frames: 2
Frame Time: .5
1 2 3 90 0 0 0 0 0
1 2 3 0 0 0 90 0 0
"""


def test_synthetic_known_answer():
    mo = parse_bvh(SIMPLE)
    assert mo.names == ("Hips", "Chest", "Chest_End", "Chest_End1")
    assert [j.parent for j in mo.joints] == [-1, 0, 1, 1]
    assert [j.is_end for j in mo.joints] == [False, False, True, True]
    assert mo.joints[0].channels[3:] == ("Yrotation", "Xrotation", "Zrotation")
    assert mo.joints[2].channels == () and mo.source == "<string>"
    assert mo.fps == 2.0 and mo.n_frames == 2 and mo.index("CHEST") == 1
    pos = mo.positions()
    # frame 0: root at (1,2,3) turned 90 deg about Y; child offset (0,1,0) is on the axis
    np.testing.assert_allclose(pos[0, :2], [[1, 2, 3], [1, 3, 3]], atol=1e-12)
    # end sites: Ry(90) maps z -> x and x -> -z
    np.testing.assert_allclose(pos[0, 2:], [[3, 3, 3], [1, 3, 2]], atol=1e-12)
    # frame 1: chest turned 90 deg about Z: x -> y; z unchanged
    np.testing.assert_allclose(pos[1, 2:], [[1, 3, 5], [1, 4, 3]], atol=1e-12)
    tf = mo.world_transforms(1)
    assert tf.shape == (1, 4, 4, 4)
    np.testing.assert_allclose(tf[0, 1, :3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)
    assert mo.positions([1, 0]).shape == (2, 4, 3)
    with pytest.raises(ValueError, match="frames"):
        mo.positions(5)
    with pytest.raises(KeyError, match="Hips, Chest, Chest_End"):
        mo.index("Spine")


@pytest.mark.parametrize("order", ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"])
def test_channel_orders_are_intrinsic(order):
    angles = [30.0, -50.0, 70.0]
    chans = " ".join(f"{a}rotation" for a in order)
    text = (f"HIERARCHY\nROOT A\n{{\nOFFSET 0 0 0\nCHANNELS 3 {chans}\nJOINT B\n{{\n"
            f"OFFSET 0.3 -0.5 0.7\nCHANNELS 0\n}}\n}}\nMOTION\nFrames: 1\nFrame Time: 0.1\n"
            + " ".join(map(str, angles)) + "\n")
    mo = parse_bvh(text)
    rot = Rotation.from_euler(order, angles, degrees=True)
    np.testing.assert_allclose(mo.world_transforms()[0, 0, :3, :3], rot.as_matrix(), atol=1e-12)
    np.testing.assert_allclose(mo.positions()[0, 1], rot.apply([0.3, -0.5, 0.7]), atol=1e-12)


def test_whitespace_crlf_and_tabs():
    messy = SIMPLE.replace("JOINT Chest\n  {", "JOINT Chest {").replace("Xrotation", "Xrotation ")
    messy = messy.replace("Frames: 2", "Frames:\t2").replace("\n", " \r\n").replace("  ", "\t")
    assert "JOINT Chest {" in messy and "\t\t" in messy
    a, b = parse_bvh(SIMPLE), parse_bvh(messy + "\r\n\r\n")
    assert a.names == b.names
    np.testing.assert_array_equal(a.positions(), b.positions())


def test_read_bvh_and_value_type(tmp_path):
    path = tmp_path / "simple.bvh"
    path.write_bytes(SIMPLE.replace("\n", "\r\n").encode())
    mo = read_bvh(path)
    assert isinstance(mo, BvhMotion) and mo.source == str(path)
    assert not mo.channels.flags.writeable and not mo.joints[1].offset.flags.writeable
    with pytest.raises(FileNotFoundError, match="missing.bvh"):
        read_bvh(tmp_path / "missing.bvh")


def _lines_without(text: str, k: int) -> str:
    lines = text.splitlines()
    return "\n".join(lines[:k] + lines[k + 1:])


@pytest.mark.parametrize("text, pattern", [
    ("", r"line 1: expected HIERARCHY, got end of file"),
    ("   \n\n", r"expected HIERARCHY, got end of file"),
    (SIMPLE[:SIMPLE.index("1 2 3 0")], r"line 23: truncated motion data: expected 2 frames "
                                       r"\(header\), found 1"),
    (SIMPLE[:SIMPLE.index("MOTION")], r"line 19: expected MOTION, got end of file"),
    (SIMPLE[:SIMPLE.index("End Site")], r"expected JOINT, End Site or '}' closing Chest, "
                                        r"got end of file"),
    (SIMPLE.replace("90 0 0\n", "90 0\n"), r"line 24 \(frame 1\): expected 9 values, got 8"),
    (SIMPLE.replace("90 0 0\n", "90 0 0 4\n"), r"line 24 \(frame 1\): expected 9 values, got 10"),
    (SIMPLE.replace("1 2 3 90", "1 2 abc 90"), r"line 23: expected a finite number in frame 0, "
                                              r"got 'abc'"),
    (SIMPLE.replace("1 2 3 90", "1 2 nan 90"), r"line 23: expected a finite number in frame 0, "
                                              r"got 'nan'"),
    (SIMPLE.replace("Zrotation Xrotation Y", "Zrotation Wrotation Y"),
     r"line 9: unknown channel 'Wrotation' in Chest, expected one of Xposition"),
    (SIMPLE.replace("CHANNELS 3", "CHANNELS three"), r"line 9: expected a channel count in Chest, "
                                                     r"got 'three'"),
    (SIMPLE.replace("OFFSET 0 1 0", "OFFSET 0 x 0"), r"line 8: expected a finite number in OFFSET "
                                                     r"of Chest, got 'x'"),
    (_lines_without(SIMPLE, 6), r"line 7: expected '\{' opening Chest, got 'OFFSET'"),
    (_lines_without(SIMPLE, 17), r"line 19: expected JOINT, End Site or '\}' closing Hips, "
                                 r"got MOTION"),
    (_lines_without(SIMPLE, 12), r"line 13: expected '\}' closing End Site of Chest, got 'End'"),
    (SIMPLE + "1 2 3 0 0 0 0 0 0\n", r"line 25: extra motion data: expected 2 frames"),
    (SIMPLE.replace("Frames: 2", "Frames 2"), r"line 21: expected 'Frames: <number>', "
                                              r"got 'Frames 2'"),
    (SIMPLE.replace("Frame Time: .5", "Frame Time: 0"), r"line 21: .*Frame Time > 0, got 2.0 and 0"),
    (SIMPLE.replace("JOINT Chest", "JOINT Hips"), r"joint names appear twice .*: hips"),
    (SIMPLE.replace("}\nMOTION", "}\n}\nMOTION"), r"line 20: expected ROOT or MOTION after the "
                                                   r"hierarchy, got '}'"),
])
def test_errors_name_source_line_and_expectation(text, pattern):
    with pytest.raises(ValueError) as err:
        parse_bvh(text, source="<test>")
    assert str(err.value).startswith("<test>: ")
    assert re.search(pattern, str(err.value)), str(err.value)


def test_error_names_the_file(tmp_path):
    path = tmp_path / "bad.bvh"
    path.write_text(SIMPLE.replace("1 2 3 90", "1 2 abc 90"))
    with pytest.raises(ValueError, match=re.escape(f"{path}: line 23")):
        read_bvh(path)


def test_several_roots_and_unique_end_site_names():
    text = SIMPLE.replace("}\nMOTION", "}\nROOT Chest_End\n{\nOFFSET 5 6 -4\n"
                          "CHANNELS 1 Xposition\n}\nMOTION")
    text = text.replace("90 0 0 0 0 0\n", "90 0 0 0 0 0 1\n").replace("90 0 0\n", "90 0 0 2\n")
    mo = parse_bvh(text)
    # a real joint already called Chest_End: Chest's end sites take the next free names
    assert mo.names == ("Hips", "Chest", "Chest_End1", "Chest_End2", "Chest_End")
    assert [j.parent for j in mo.joints] == [-1, 0, 1, 1, -1]
    # Xposition replaces the offset's x; y and z (no position channel) keep the offset
    np.testing.assert_allclose(mo.positions()[:, -1], [[1, 6, -4], [2, 6, -4]])
