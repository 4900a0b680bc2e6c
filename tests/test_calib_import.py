"""Imports of other tools' calibrations: OpenCV YAML/XML/JSON (one camera, stereo pairs),
anipose/Pose2Sim TOML with units, Middlebury _par.txt, dispatch by file type, bad files, and
`hullmocap calibrate import`."""

from __future__ import annotations

import re

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from helpers import shared_path
from hullmocap.camera.importers import import_calibration, parse_units, read_opencv
from hullmocap.camera.model import Camera, Rig
from hullmocap.cli.main import main

K = np.array([[812.5, 0.0, 319.25], [0.0, 810.0, 241.5], [0.0, 0.0, 1.0]])
D = np.array([-0.21, 0.07, 0.001, -0.002, 0.01])


def _reference_numbers(text: str, key: str) -> np.ndarray:
    """The ``data: [...]`` of ``key`` in an OpenCV YAML file, read with a regular expression
    (an oracle independent of cv2.FileStorage)."""
    block = re.search(key + r": !!opencv-matrix.*?data: \[(.*?)\]", text, re.S).group(1)
    return np.array([float(v) for v in block.replace("\n", " ").split(",")])


def test_reference_yaml_imports_the_files_numbers():
    path = shared_path("opencv_chessboards", "left_intrinsics.yml")
    rig = import_calibration(path)
    text = path.read_text()
    assert len(rig) == 1
    cam = rig[0]
    assert cam.name == "left_intrinsics" and cam.size == (640, 480)
    assert np.array_equal(cam.K.ravel(), _reference_numbers(text, "camera_matrix"))
    assert np.array_equal(cam.dist, _reference_numbers(text, "distortion_coefficients"))
    assert cam.K[0, 0] == 5.3591573396163199e+02 and cam.K[1, 2] == 2.3557082909788173e+02
    assert np.array_equal(cam.R_cam_world, np.eye(3)) and not cam.t_cam_world.any()
    assert rig == read_opencv(path)
    assert import_calibration(path, names=["left"])[0].name == "left"


@pytest.mark.parametrize("ext", [".xml", ".yml", ".json"])
def test_opencv_files_written_by_opencv_read_back(tmp_path, ext):
    path = tmp_path / f"cam{ext}"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 640)
    fs.write("image_height", 480)
    fs.write("cameraMatrix", K)
    fs.write("distCoeffs", D.reshape(1, 5))
    fs.release()
    cam = import_calibration(path)[0]
    assert np.array_equal(cam.K, K) and np.array_equal(cam.dist, D) and cam.size == (640, 480)


def test_plain_yaml_and_size_keys(tmp_path):
    path = tmp_path / "plain.yaml"
    path.write_text("K: [[812.5, 0, 319.25], [0, 810, 241.5], [0, 0, 1]]\n"
                    "D: [-0.21, 0.07, 0.001, -0.002]\nimage_size: [640, 480]\n")
    cam = import_calibration(path)[0]
    assert np.array_equal(cam.K, K) and np.array_equal(cam.dist, D[:4]) and cam.size == (640, 480)
    path.write_text("camera_matrix: [[812.5, 0, 319.25], [0, 810, 241.5], [0, 0, 1]]\n")
    with pytest.raises(ValueError, match=r"no image size in the file .* pass size \(--size WxH\)"):
        import_calibration(path)
    cam = import_calibration(path, size=(640, 480))[0]
    assert cam.size == (640, 480) and len(cam.dist) == 0
    path.write_text("camera_matrix: [[812.5, 0, 319.25], [0, 810, 241.5], [0, 0, 1]]\n"
                    "image_width: 640\nimage_height: 480\n")
    with pytest.raises(ValueError, match="size 320x240 given, but the file says 640x480"):
        import_calibration(path, size=(320, 240))


def test_stereo_pair_with_extrinsics_in_board_units(tmp_path):
    intr, extr = tmp_path / "intrinsics.yml", tmp_path / "extrinsics.yml"
    fs = cv2.FileStorage(str(intr), cv2.FILE_STORAGE_WRITE)
    for key, value in (("M1", K), ("D1", D.reshape(1, 5)), ("M2", K * [[1.01], [1.0], [1.0]]),
                       ("D2", np.zeros((1, 5)))):
        fs.write(key, value)
    fs.release()
    R = cv2.Rodrigues(np.array([0.01, -0.05, 0.002]))[0]
    T = np.array([[-3.4], [0.04], [0.1]])                     # squares of 25 mm
    fs = cv2.FileStorage(str(extr), cv2.FILE_STORAGE_WRITE)
    fs.write("R", R)
    fs.write("T", T)
    fs.release()
    with pytest.raises(ValueError, match="without R and T: pass the extrinsics file"):
        import_calibration(intr, size=(640, 480))
    rig = import_calibration(intr, "board:0.025", size=(640, 480), extrinsics=extr)
    assert rig.names == ("intrinsics_1", "intrinsics_2")
    one, two = rig
    assert np.array_equal(one.K, K) and not one.t_cam_world.any()
    assert np.allclose(two.R_cam_world, R, atol=1e-12)
    assert np.allclose(two.t_cam_world, T.ravel() * 0.025, rtol=1e-12)
    assert np.allclose(two.center, -R.T @ T.ravel() * 0.025)
    assert abs(np.linalg.norm(two.center) - 0.0851) < 1e-3      # the baseline, metres
    with pytest.raises(ValueError, match="extrinsics: only for OpenCV files"):
        import_calibration(tmp_path / "x.toml", extrinsics=extr)


def test_toml_with_units_and_middlebury_dispatch(tmp_path):
    cams = (Camera.look_at("a", [0, -3000, 1500], [0, 0, 1000], (320, 240), 300.0),
            Camera.look_at("b", [3000, 0, 1500], [0, 0, 1000], (320, 240), 300.0))
    Rig(cams).dump(tmp_path / "anipose.toml")                 # a rig in millimetres
    rig = import_calibration(tmp_path / "anipose.toml", "mm")
    assert np.allclose(rig.centers, [[0, -3, 1.5], [3, 0, 1.5]], atol=1e-9)
    assert np.allclose(import_calibration(tmp_path / "anipose.toml", 0.001).centers, rig.centers)
    assert import_calibration(tmp_path / "anipose.toml", "mm", names="c0, c1").names == ("c0", "c1")
    with pytest.raises(ValueError, match="holds 2 cameras .a, b., got 1 names"):
        import_calibration(tmp_path / "anipose.toml", names=["one"])
    with pytest.raises(ValueError, match="size 640x480 given, but the file says a 320x240"):
        import_calibration(tmp_path / "anipose.toml", size=(640, 480))


def test_middlebury_par_txt_through_import():
    from hullmocap.camera.importers import read_middlebury
    par = shared_path("middlebury_dino", "dinoSR_par.txt")
    rig = import_calibration(par)
    assert rig == read_middlebury(par)
    lines = [ln.split() for ln in par.read_text().splitlines()[1:] if ln.strip()]
    assert len(rig) == len(lines) == 16
    for cam, words in zip(rig, lines):
        v = np.array([float(w) for w in words[1:]])
        P = v[:9].reshape(3, 3) @ np.column_stack([v[9:18].reshape(3, 3), v[18:]])
        # the file's R is orthonormal to 1.4e-6 only, and a camera's R is a rotation: P agrees
        # to that (1e-9 would need a skewed K, which OpenCV's model and calibration.toml lack)
        assert np.abs(cam.P - P).max() <= 2e-6 * np.abs(P).max()
    scaled = import_calibration(par, "mm")
    assert np.allclose(scaled.centers, rig.centers * 0.001, rtol=1e-12, atol=0)


@pytest.mark.parametrize("units, scale", [("m", 1.0), ("MM", 0.001), ("cm", 0.01),
                                          ("board:0.025", 0.025), (" board : 0.1 ", 0.1), (2.5, 2.5)])
def test_parse_units(units, scale):
    assert parse_units(units) == scale


@pytest.mark.parametrize("units", ["inch", "board:", "board:25", "board:x", -1, 0, True, None])
def test_bad_units(units):
    with pytest.raises(ValueError, match="units"):
        parse_units(units)


def test_bad_files_say_what_is_wrong(tmp_path):
    with pytest.raises(FileNotFoundError, match="missing.yml: no such file"):
        import_calibration(tmp_path / "missing.yml")
    (tmp_path / "empty.yml").write_text("")
    with pytest.raises(ValueError, match="empty.yml: empty file"):
        import_calibration(tmp_path / "empty.yml")
    (tmp_path / "broken.yml").write_text("camera_matrix: [1, 2\n")
    with pytest.raises(ValueError, match="broken.yml: not an OpenCV YAML/XML/JSON file"):
        import_calibration(tmp_path / "broken.yml")
    (tmp_path / "garbage.xml").write_text("<<<>>> not xml")
    with pytest.raises(ValueError, match="garbage.xml: not an OpenCV"):
        import_calibration(tmp_path / "garbage.xml")
    (tmp_path / "other.yml").write_text("%YAML:1.0\nfoo: 1\nbar: [1, 2]\n")
    with pytest.raises(ValueError, match="other.yml: no camera matrix: .*the file has foo, bar"):
        import_calibration(tmp_path / "other.yml")
    (tmp_path / "shape.yml").write_text("camera_matrix: [1, 2, 3]\nimage_size: [64, 48]\n")
    with pytest.raises(ValueError,
                       match=r"key 'camera_matrix': expected a 3x3 camera matrix, got shape \(3,\)"):
        import_calibration(tmp_path / "shape.yml")
    (tmp_path / "skew.yml").write_text("K: [[500, 1, 320], [0, 500, 240], [0, 0, 1]]\n"
                                       "image_size: [640, 480]\n")
    with pytest.raises(ValueError, match="skew.yml: key 'K': .*expected zero skew"):
        import_calibration(tmp_path / "skew.yml")
    (tmp_path / "cam.ini").write_text("x")
    with pytest.raises(ValueError, match="unknown calibration file type '.ini'"):
        import_calibration(tmp_path / "cam.ini")


def test_cli_import(tmp_path):
    yml = shared_path("opencv_chessboards", "left_intrinsics.yml")
    out = tmp_path / "calibration.toml"
    runner = CliRunner()
    r = runner.invoke(main, ["calibrate", "import", str(yml), "--out", str(out), "--name", "left"])
    assert r.exit_code == 0, r.output
    assert "imported 1 camera" in r.output and "fx 535.92" in r.output
    assert Rig.load(out)["left"] == import_calibration(yml, names=["left"])[0]
    Rig((Camera.look_at("far", [0, -2000, 1000], [0, 0, 1000], (64, 48), 50.0),)).dump(
        tmp_path / "mm.toml")
    r = runner.invoke(main, ["calibrate", "import", str(tmp_path / "mm.toml"), "--out", str(out),
                             "--units", "mm"])
    assert r.exit_code == 0, r.output
    rig = Rig.load(out)
    assert rig.names == ("left", "far") and np.allclose(rig["far"].center, [0, -2, 1])
    r = runner.invoke(main, ["calibrate", "import", str(yml), "--out", str(out), "--units", "feet"])
    assert r.exit_code == 1 and "Error: units: expected m, cm, mm or board:SQUARE_M" in r.output
    r = runner.invoke(main, ["calibrate", "import", str(tmp_path / "nope.yml"), "--out", str(out)])
    assert r.exit_code == 1 and "nope.yml: no such file" in r.output
    assert isinstance(r.exception, SystemExit)
