"""Floor alignment (hullmocap.calibrate.floor_align, `hullmocap calibrate align`): synthetic rigs whose
world was moved to camera 1's frame come back Z up with the floor at z = 0."""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from hullmocap.calibrate.floor_align import align_floor_from_board, align_floor_from_cameras
from hullmocap.calibrate.rig import FLOOR_FROM_BOARD, transform_rig
from hullmocap.camera.model import Camera, Rig
from hullmocap.cli.main import main
from hullmocap.synth.board import BoardSynthConfig, render_board_capture
from hullmocap.synth.cameras import ring_rig

#: one frame, the board on the floor, 640x480
FLOOR = BoardSynthConfig(size=(640, 480), frames=1, floor_frames=1, seed=2)


def _camera_frame(rig: Rig, i: int = 0) -> Rig:
    """``rig`` with its world moved to camera i's frame (as anipose and Pose2Sim write it)."""
    E = np.eye(4)
    E[:3, :3], E[:3, 3] = rig[i].R_cam_world, rig[i].t_cam_world
    return transform_rig(rig, E)


def _same_up_to_heading(a: Rig, b: Rig, atol=1e-9, atol_deg=1e-7):
    """a and b differ by a rotation about the vertical and a horizontal shift only."""
    E = [np.eye(4), np.eye(4)]
    for M, rig in zip(E, (a, b)):
        M[:3, :3], M[:3, 3] = rig[0].R_cam_world, rig[0].t_cam_world
    a_from_b = np.linalg.inv(E[0]) @ E[1]
    ang = np.degrees(np.arcsin(min(1.0, np.linalg.norm(a_from_b[2, :2]))))   # z axis tilt
    assert ang < atol_deg and abs(a_from_b[2, 3]) < atol, (ang, a_from_b[2, 3])
    np.testing.assert_allclose(transform_rig(b, a_from_b).centers, a.centers, atol=atol)


def _rot_deg(a: Camera, b: Camera) -> float:
    return float(np.degrees(np.linalg.norm(cv2.Rodrigues(a.R_cam_world @ b.R_cam_world.T)[0])))


@pytest.fixture(scope="module")
def floor_views():
    from hullmocap.calibrate import boards
    cap = render_board_capture(FLOOR)
    board = boards.parse_board(FLOOR.board)
    dets = {n: boards.detect(board, cap.images[c][0]) for c, n in enumerate(cap.rig.names)}
    truth = transform_rig(cap.rig, FLOOR_FROM_BOARD @ np.linalg.inv(cap.world_from_board[0]))
    return cap, board, dets, truth


# -- from the cameras -------------------------------------------------------------------------

@pytest.mark.parametrize("n", [3, 4, 8])
def test_ring_in_camera_frame_comes_back_z_up(n):
    truth = ring_rig(n, (320, 240), (-1, -1, 0), (1, 1, 2.1), distance=4.5, height=1.6, layout="ring")
    res = align_floor_from_cameras(_camera_frame(truth, 1), camera_height=1.6)
    assert res.method == "cameras" and "one height" in res.assumption and not res.warnings
    np.testing.assert_allclose(res.rig.centers[:, 2], 1.6, atol=1e-9)
    _same_up_to_heading(res.rig, truth)
    # origin below the centroid, x along cam0's image right made horizontal
    np.testing.assert_allclose(res.rig.centers[:, :2].mean(axis=0), 0, atol=1e-9)
    x = res.rig[0].R_cam_world[0]
    assert x[2] == pytest.approx(0, abs=1e-9) and x[0] > 0.99
    assert res.checks["height_max_m"] < 1e-9 and res.checks["roll_max_deg"] < 1e-6
    # cameras looking down at the centre tilt their up vectors toward it; on a ring that
    # mostly cancels (the front pair stands closer together, so not quite)
    assert res.checks["tilt_deg"] < 5.0


def test_uneven_heights_and_tilted_cameras_are_warned_about():
    truth = ring_rig(4, (320, 240), (-1, -1, 0), (1, 1, 2.1), distance=4.5, height=1.6, layout="ring")
    raised = transform_rig(truth, np.eye(4))
    cams = list(raised)
    c = cams[2]
    cams[2] = Camera(c.name, c.K, c.dist, c.size, c.R_cam_world,
                     c.t_cam_world - c.R_cam_world @ np.array([0, 0, 0.6]))   # 0.6 m higher
    res = align_floor_from_cameras(_camera_frame(Rig(tuple(cams))), camera_height=1.6)
    assert any("not at one height" in w and "cam2" in w for w in res.warnings), res.warnings
    assert res.checks["height_max_m"] > 0.1


def test_too_few_or_collinear_cameras_refused():
    truth = ring_rig(4, (320, 240), (-1, -1, 0), (1, 1, 2.1), distance=4.5, height=1.6, layout="ring")
    with pytest.raises(ValueError, match="at least 3 cameras.*board"):
        align_floor_from_cameras(truth.subset(["cam0", "cam1"]), camera_height=1.6)
    line = Rig(tuple(Camera.look_at(f"c{i}", [i, -4.0, 1.6], [i, 0, 1.0], (320, 240), fx=300)
                     for i in range(3)))
    with pytest.raises(ValueError, match="one line"):
        align_floor_from_cameras(line, camera_height=1.6)
    for bad in (0, -1.0, float("nan"), "2", True):
        with pytest.raises(ValueError, match="camera_height"):
            align_floor_from_cameras(truth, camera_height=bad)


# -- from a board on the floor ----------------------------------------------------------------

def test_floor_board_seen_by_all_cameras(floor_views):
    cap, board, dets, truth = floor_views
    assert all(d is not None for d in dets.values())
    res = align_floor_from_board(_camera_frame(cap.rig, 1), dets, board)
    assert res.method == "board" and res.checks["cameras"] == 4
    assert res.checks["scale"] == pytest.approx(1, abs=0.005) and res.checks["rms_px"] < 0.5
    dc = np.linalg.norm(res.rig.centers - truth.centers, axis=1)
    assert dc.max() < 0.02, dc                      # 20 mm at 4.5 m: one board, 640x480
    assert max(_rot_deg(a, b) for a, b in zip(res.rig, truth)) < 0.3
    assert not res.warnings


def test_floor_board_seen_by_one_camera(floor_views):
    cap, board, dets, truth = floor_views
    res = align_floor_from_board(_camera_frame(cap.rig, 1), {"cam2": dets["cam2"]}, board)
    assert any("cam2 alone" in w for w in res.warnings)
    assert np.isnan(res.checks["scale"])
    dc = np.linalg.norm(res.rig.centers - truth.centers, axis=1)
    assert dc.max() < 0.1 and max(_rot_deg(a, b) for a, b in zip(res.rig, truth)) < 1.0


def test_floor_board_exact_corners_exact_world():
    rig = FLOOR.rig()
    T = render_board_capture(replace(FLOOR, size=(160, 120))).world_from_board[0]
    obj = FLOOR.object_points
    X = obj @ T[:3, :3].T + T[:3, 3]
    dets = {c.name: c.project(X) for c in rig}
    truth = transform_rig(rig, FLOOR_FROM_BOARD @ np.linalg.inv(T))
    res = align_floor_from_board(_camera_frame(rig, 3), dets, obj)
    np.testing.assert_allclose(res.rig.centers, truth.centers, atol=1e-8)
    # the same rig in millimetres sees the same pixels: the board's size gives it away
    mm = Rig(tuple(Camera(c.name, c.K, c.dist, c.size, c.R_cam_world, c.t_cam_world * 1000)
                   for c in rig))
    res = align_floor_from_board(mm, dets, obj)
    assert res.checks["scale"] == pytest.approx(1000) and any("--units" in w for w in res.warnings)


def test_floor_board_bad_input(floor_views):
    cap, board, dets, _ = floor_views
    with pytest.raises(ValueError, match="unknown cameras.*camX"):
        align_floor_from_board(cap.rig, {"camX": dets["cam0"]}, board)
    with pytest.raises(ValueError, match="no camera sees the floor board"):
        align_floor_from_board(cap.rig, {"cam0": None}, board)
    with pytest.raises(ValueError, match="corner pixels"):
        align_floor_from_board(cap.rig, {"cam0": np.zeros((3, 2))}, board)


# -- the command ------------------------------------------------------------------------------

def test_cli_calibrate_align(tmp_path, floor_views):
    cap, board, dets, truth = floor_views
    path = tmp_path / "calibration.toml"
    _camera_frame(cap.rig, 0).dump(path)
    images = []
    for c, n in enumerate(cap.rig.names[:2]):
        images += ["--image", f"{n}={tmp_path / (n + '.png')}"]
        cv2.imwrite(str(tmp_path / f"{n}.png"), cap.images[c][0])
    out = tmp_path / "aligned.toml"
    run = CliRunner().invoke(main, ["calibrate", "align", str(path), "--board", FLOOR.board,
                                    *images, "--out", str(out)])
    assert run.exit_code == 0, run.output
    assert "floor alignment from the board" in run.output and "cam0, cam1" in run.output
    got = Rig.load(out)
    assert np.linalg.norm(got.centers - truth.centers, axis=1).max() < 0.03

    run = CliRunner().invoke(main, ["calibrate", "align", str(path), "--camera-height", "2.2"])
    assert run.exit_code == 0, run.output            # in place
    assert "cameras at one height" in run.output
    np.testing.assert_allclose(Rig.load(path).centers[:, 2], 2.2, atol=1e-6)

    for args, msg in ((["--camera-height", "2", "--board", FLOOR.board, *images], "either"),
                      ([], "--board with --image"),
                      (["--board", FLOOR.board], "--image"),
                      (["--board", FLOOR.board, "--image", "cam9=x.png"], "cam9"),
                      (["--board", FLOOR.board, "--image", f"cam0={tmp_path / 'none.png'}"],
                       "none.png")):
        run = CliRunner().invoke(main, ["calibrate", "align", str(path), *args])
        assert run.exit_code != 0 and msg in run.output, (args, run.output)
        assert "Traceback" not in run.output


def test_import_of_a_camera_frame_rig_says_so_then_align(tmp_path):
    truth = ring_rig(4, (320, 240), (-1, -1, 0), (1, 1, 2.1), distance=4.5, height=2.0, layout="ring")
    _camera_frame(truth, 0).dump(tmp_path / "anipose.toml")       # anipose's layout and world
    out = tmp_path / "calibration.toml"
    run = CliRunner().invoke(main, ["calibrate", "import", str(tmp_path / "anipose.toml"),
                                    "--out", str(out)])
    assert run.exit_code == 0, run.output
    assert "camera cam0's frame" in run.output and "calibrate align" in run.output
    run = CliRunner().invoke(main, ["calibrate", "align", str(out), "--camera-height", "2.0"])
    assert run.exit_code == 0, run.output
    _same_up_to_heading(Rig.load(out), truth, atol=1e-6, atol_deg=1e-5)
    run = CliRunner().invoke(main, ["calibrate", "import", str(out), "--out",
                                    str(tmp_path / "again.toml")])
    assert "frame (y down" not in run.output                       # aligned: no note
