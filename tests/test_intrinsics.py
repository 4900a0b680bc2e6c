"""Intrinsic calibration: the real OpenCV chessboards against OpenCV's reference intrinsics,
view selection, outlier views, coverage warnings, videos, the errors users meet (no board,
mixed sizes, too few views), and `hullmocap calibrate intrinsics`."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from helpers import shared_path
from hullmocap.calibrate.boards import Detection, parse_board
from hullmocap.calibrate.intrinsics import (
    PARAMETER_NAMES,
    View,
    calibrate_intrinsics,
    calibrate_views,
    collect_views,
    coverage_grid,
    select_views,
)
from hullmocap.camera.importers import read_opencv
from hullmocap.camera.model import Rig
from hullmocap.cli.main import main

CHESS = "checkerboard:9x6:0.025"


@pytest.fixture(scope="session")
def chess_dir():
    return shared_path("opencv_chessboards")


@pytest.fixture(scope="session")
def left_files(chess_dir):
    files = sorted(chess_dir.glob("left*.jpg"))
    assert len(files) == 13, files
    return files


@pytest.fixture(scope="session")
def left_views(left_files):
    """The board found in the 13 left images, once per session (about 3 s)."""
    return collect_views(left_files, CHESS)


@pytest.fixture(scope="session")
def reference(chess_dir):
    """OpenCV's reference intrinsics, read with our own importer."""
    return read_opencv(chess_dir / "left_intrinsics.yml")[0]


def test_left_camera_matches_opencv_reference(left_views, reference):
    assert len(left_views.found) == 13 and not left_views.rejected
    res = calibrate_views(left_views)
    got = res.K[[0, 1, 0, 1], [0, 1, 2, 2]]
    ref = reference.K[[0, 1, 0, 1], [0, 1, 2, 2]]
    rel = got / ref - 1
    msg = f"fx fy cx cy {got.round(2)} vs reference {ref.round(2)} ({(100 * rel).round(2)} %)"
    assert np.all(np.abs(rel) < 0.01), msg
    assert res.rms < 0.5, res.rms
    # measured: 533.10 533.17 342.24 234.06 vs 535.92 535.92 342.28 235.57, RMS 0.18 px
    # (the reference, 0.39 px, refines corners with a fixed 11 px window: 1.2 px on left02)
    assert res.rms < 0.25
    assert res.size == (640, 480) and res.K.shape == (3, 3) and res.dist.shape == (5,)
    assert len(res.view_errors) == 13 and max(e for _, e in res.view_errors) < 0.5
    assert res.used[0] == "left01.jpg"
    assert res.std.shape == (9,) and np.all(res.std > 0) and res.std[0] < 0.005 * got[0]
    assert list(res.uncertainty) == list(PARAMETER_NAMES)
    assert np.all((res.tilts_deg > 10) & (res.tilts_deg < 60))


def test_coverage_grid_and_warnings_name_the_empty_regions(left_views):
    res = calibrate_views(left_views)
    assert res.coverage.shape == (3, 4) and res.coverage.sum() == 13 * 54
    assert res.coverage[0, 0] == 0 and res.coverage[1, 0] == 0      # the left camera's gap
    warn = [w for w in res.warnings if w.startswith("poor coverage")]
    assert warn and "fewer than 5 corners in 3 of 12 regions" in warn[0]
    assert "(top left, middle left, bottom left)" in warn[0]
    text = res.summary()
    assert "RMS reprojection error 0.1" in text and "fx = 533." in text and "+-" in text
    assert "warning: poor coverage" in text
    # a full image gives no coverage warning
    grid = coverage_grid([np.array([[x, y] for x in range(0, 640, 40) for y in range(0, 480, 40)],
                                   float)], (640, 480))
    assert grid.min() > 0


def test_camera_from_result_round_trips_through_calibration_toml(left_views, tmp_path):
    res = calibrate_views(left_views, fix_aspect_ratio=True, fix_k3=True)
    assert res.K[0, 0] == res.K[1, 1] and res.dist[4] == 0 and res.std[8] == 0
    cam = res.camera("left")
    assert np.array_equal(cam.K, res.K) and np.array_equal(cam.R_cam_world, np.eye(3))
    Rig((cam,)).dump(tmp_path / "calibration.toml")
    assert Rig.load(tmp_path / "calibration.toml")[0] == cam


def test_select_views_spreads_over_the_image(left_views):
    views = list(left_views.found)
    chosen = select_views(views, (640, 480), max_views=5, board=left_views.board)
    assert len(chosen) == 5 and len(set(v.label for v in chosen)) == 5
    cells = lambda vs: (coverage_grid([v.detection.corners for v in vs], (640, 480),  # noqa: E731
                                      (8, 6)) > 0).sum()
    assert cells(chosen) >= cells(views[:5]) and cells(chosen) >= cells(views[-5:])
    res = calibrate_views(left_views, max_views=5)
    assert len(res.view_errors) == 5 and res.unselected == 8
    assert any("only 5 views" in w for w in res.warnings)
    assert select_views(views, (640, 480), max_views=40) == views


def test_outlier_view_is_dropped_with_its_reason(left_views):
    bad = left_views.found[3]
    noisy = bad.detection.corners + np.random.default_rng(1).normal(0, 4.0, (54, 2))
    d = bad.detection
    corrupt = View("corrupt.jpg", Detection(noisy, d.ids, d.image_size, d.method, False, d.blur_px))
    res = calibrate_views(list(left_views.found) + [corrupt], left_views.board, (640, 480))
    assert "corrupt.jpg" not in res.used and len(res.used) == 13 and res.rms < 0.25
    reason = dict(res.rejected)["corrupt.jpg"]
    assert reason.startswith("outlier: reprojection error") and "median view" in reason


def test_no_board_found_names_what_was_tried():
    noise = [np.random.default_rng(i).integers(0, 256, (240, 320, 3), dtype=np.uint8)
             for i in range(3)]
    with pytest.raises(ValueError) as err:
        calibrate_intrinsics(noise, CHESS)
    msg = str(err.value)
    assert "board checkerboard:9x6:0.025 not found in any image: found 0 of 3" in msg
    assert "image 0, image 1, image 2" in msg and "Check the board string" in msg


def test_wrong_board_string_gets_a_hint(left_files):
    with pytest.raises(ValueError) as err:
        calibrate_intrinsics(left_files[:1], "checkerboard:10x7:0.025")
    msg = str(err.value)
    assert "found 0 of 1" in msg and "left01.jpg" in msg
    assert "hint: a checkerboard:9x6 board is in the image" in msg


def test_mixed_sizes_are_refused_by_name(left_files, tmp_path):
    small = tmp_path / "small.png"
    cv2.imwrite(str(small), cv2.resize(cv2.imread(str(left_files[0])), (320, 240)))
    with pytest.raises(ValueError) as err:
        collect_views([*left_files[:3], small], CHESS)
    msg = str(err.value)
    assert "images of mixed sizes" in msg
    assert "640x480: left01.jpg, left02.jpg, left03.jpg" in msg and "320x240: small.png" in msg
    with pytest.raises(ValueError, match="not of the expected size 640x480: 320x240: small.png"):
        collect_views([small], CHESS, size=(640, 480))
    arrays = {"a": np.zeros((48, 64, 3), np.uint8), "b": np.zeros((40, 64, 3), np.uint8)}
    with pytest.raises(ValueError, match="64x48: a; 64x40: b"):
        collect_views(arrays, CHESS)


def test_bad_inputs(tmp_path, left_views):
    with pytest.raises(FileNotFoundError, match="nothing.jpg: no such file"):
        collect_views([tmp_path / "nothing.jpg"], CHESS)
    (tmp_path / "notes.txt").write_text("x")
    with pytest.raises(ValueError, match="notes.txt: not an image"):
        collect_views([tmp_path / "notes.txt"], CHESS)
    (tmp_path / "broken.png").write_bytes(b"not a png")
    with pytest.raises(ValueError, match="broken.png: cannot decode"):
        collect_views([tmp_path / "broken.png"], CHESS)
    with pytest.raises(ValueError, match="sources: expected image files"):
        collect_views([], CHESS)
    with pytest.raises(ValueError, match="every: expected a positive integer"):
        collect_views([tmp_path / "broken.png"], CHESS, every=0)
    with pytest.raises(ValueError, match=r"only 2 usable views of 2 images/frames \(need at least 3"):
        calibrate_views(left_views.found[:2], left_views.board, (640, 480))


def test_video_frames_are_sampled_and_labelled(left_files, tmp_path, reference):
    video = tmp_path / "cam.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10, (640, 480))
    assert writer.isOpened()
    blank = np.full((480, 640, 3), 128, np.uint8)
    for f in left_files[:6]:
        writer.write(cv2.imread(str(f)))
        writer.write(blank)                      # frames without a board, never examined
    writer.release()
    res = calibrate_intrinsics(video, CHESS, every=2)
    assert res.tried == 6 and len(res.used) == 6
    assert res.used[:2] == ("cam.avi frame 0", "cam.avi frame 2")
    assert abs(res.K[0, 0] / reference.K[0, 0] - 1) < 0.03 and res.rms < 0.5
    views = collect_views(video, CHESS, max_frames=3)
    assert views.tried == ("cam.avi frame 0", "cam.avi frame 4", "cam.avi frame 8")


def test_cli_writes_and_updates_calibration_toml(left_files, chess_dir, tmp_path):
    out = tmp_path / "calibration.toml"
    runner = CliRunner()
    files = [str(f) for f in left_files[::3]]                       # 5 views
    r = runner.invoke(main, ["calibrate", "intrinsics", *files, "--board", CHESS,
                             "--camera", "left", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "RMS reprojection error" in r.output and "fx = " in r.output and "+-" in r.output
    assert "warning: only 5 views" in r.output and "camera 'left': added" in r.output
    r = runner.invoke(main, ["calibrate", "import", str(chess_dir / "left_intrinsics.yml"),
                             "--out", str(out), "--name", "reference"])
    assert r.exit_code == 0, r.output
    r = runner.invoke(main, ["calibrate", "intrinsics", *files[:3], "--board", CHESS,
                             "--camera", "left", "--out", str(out), "--fix-k3"])
    assert r.exit_code == 0, r.output
    assert "camera 'left': replaced" in r.output
    rig = Rig.load(out)
    assert rig.names == ("left", "reference") and rig["left"].dist[4] == 0


def test_cli_errors_are_one_line(left_files, tmp_path):
    runner = CliRunner()
    out = tmp_path / "calibration.toml"
    r = runner.invoke(main, ["calibrate", "intrinsics", str(left_files[0]), "--board",
                             "checkerboard:9x6", "--camera", "c", "--out", str(out)])
    assert r.exit_code == 1 and "Error: board: expected 'checkerboard:COLSxROWS" in r.output
    assert isinstance(r.exception, SystemExit)
    noise = tmp_path / "noise.png"
    cv2.imwrite(str(noise), np.random.default_rng(0).integers(0, 256, (120, 160), dtype=np.uint8))
    r = runner.invoke(main, ["calibrate", "intrinsics", str(noise), "--board", CHESS,
                             "--camera", "c", "--out", str(out)])
    assert r.exit_code == 1 and "not found in any image: found 0 of 1 images/frames tried" in r.output
    r = runner.invoke(main, ["calibrate", "intrinsics", str(noise), "--board", CHESS,
                             "--camera", "c", "--size", "big"])
    assert r.exit_code == 2 and "expected WIDTHxHEIGHT" in r.output
    assert not out.exists()


def test_charuco_views_of_a_known_camera_give_its_intrinsics():
    """A ChArUco board rendered by OpenCV, seen by a known pinhole camera from 12 poses: the flat
    image warped by the board-to-image homography K [r1 r2 t] (at 4x, then averaged down, so
    that edges are area-sampled): the calibration recovers K."""
    board = parse_board("charuco:7x5:0.04:0.03:DICT_4X4_50")
    ppm = 2500.0
    w, h = int(7 * 0.04 * ppm), int(5 * 0.04 * ppm)
    flat = board.opencv_board().generateImage((w, h), marginSize=0, borderBits=1)
    flat = cv2.copyMakeBorder(flat, 60, 60, 60, 60, cv2.BORDER_CONSTANT, value=255)
    # board point (x, y) metres -> flat pixel-centre coordinates (x * ppm - 0.5 + 60, ...)
    S = np.array([[ppm, 0, 59.5], [0, ppm, 59.5], [0, 0, 1]])
    up = np.array([[4.0, 0, 1.5], [0, 4.0, 1.5], [0, 0, 1]])     # pixel centres, 4x image
    K = np.array([[700.0, 0, 330.0], [0, 700.0, 235.0], [0, 0, 1]])
    rng = np.random.default_rng(0)
    images = []
    for _ in range(12):
        R = cv2.Rodrigues(rng.uniform(-0.5, 0.5, 3))[0]        # the printed side faces the camera
        t = rng.uniform([-0.08, -0.06, 0.45], [0.08, 0.06, 0.7]) - R @ [0.14, 0.10, 0.0]
        H = up @ K @ np.column_stack([R[:, 0], R[:, 1], t]) @ np.linalg.inv(S)
        big = cv2.warpPerspective(flat, H, (2560, 1920), flags=cv2.INTER_LINEAR, borderValue=128)
        images.append(cv2.resize(big, (640, 480), interpolation=cv2.INTER_AREA))
    res = calibrate_intrinsics(images, board)
    assert len(res.used) == 12, res.rejected
    got = res.K[[0, 1, 0, 1], [0, 1, 2, 2]]
    assert np.all(np.abs(got[:2] / 700.0 - 1) < 0.005), got       # measured 0.01 %
    assert np.all(np.abs(got[2:] - [330.0, 235.0]) < 2.0), got     # measured 1.5 px
    assert res.rms < 0.15
