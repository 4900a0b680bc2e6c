"""Rig extrinsics from a board seen by several cameras: accuracy against synthetic truth and
against OpenCV's stereoCalibrate on the shared chessboards, bad input, pictures, CLI."""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import cv2
import numpy as np
import pytest
from scipy.optimize._numdiff import approx_derivative

from conftest import shared_path
from hullmocap.calibrate import boards
from hullmocap.calibrate.bundle import BundleProblem
from hullmocap.calibrate.rig import (
    FLOOR_FROM_BOARD,
    RigCalibrationError,
    calibrate_rig,
    draw_rig_view,
    transform_rig,
    write_rig_views,
)
from hullmocap.camera.model import Camera, Rig
from hullmocap.synth.board import BoardSynthConfig, board_poses, render_board_capture

#: 4-camera ring, 640x480 (at 320x240 the corners' detection error alone moves the cameras by
#: 3-10 mm: docs/calibration.md), 20 frames of which 4 with the board on the floor
RING = BoardSynthConfig(size=(640, 480), frames=20, seed=1)


@pytest.fixture(scope="session")
def ring():
    """The rendered ring capture, its board and detections (frames with the board in view)."""
    cap = render_board_capture(RING)
    board = boards.parse_board(RING.board)
    dets = {name: {f: boards.detect(board, cap.images[c][f]) for f in range(RING.frames)
                   if cap.in_view[c, f]} for c, name in enumerate(cap.rig.names)}
    truth = transform_rig(cap.rig, FLOOR_FROM_BOARD @ np.linalg.inv(cap.world_from_board[0]))
    return SimpleNamespace(cap=cap, board=board, dets=dets, truth=truth,
                           floors=list(cap.floor_frames))


def _errors(rig: Rig, truth: Rig):
    """Per camera: centre error (mm), rotation error (degrees)."""
    dc = np.linalg.norm(rig.centers - truth.centers, axis=1) * 1000
    da = [np.degrees(np.linalg.norm(cv2.Rodrigues(a.R_cam_world @ b.R_cam_world.T)[0]))
          for a, b in zip(rig, truth)]
    return dc, np.array(da)


def _ideal(config: BoardSynthConfig, sigma=0.0, seed=0, angle_deg=70.0):
    """Projected corners (+ Gaussian noise) of every board facing a camera within angle_deg."""
    rig = config.rig()
    poses = board_poses(config, rig)
    rng = np.random.default_rng(seed)
    obj = config.object_points
    dets = {}
    for cam in rig:
        dets[cam.name] = {}
        for f, T in enumerate(poses):
            X = obj @ T[:3, :3].T + T[:3, 3]
            to = cam.center - X.mean(axis=0)
            if (-T[:3, 2]) @ to / np.linalg.norm(to) > np.cos(np.radians(angle_deg)):
                dets[cam.name][f] = cam.project(X) + rng.normal(0, sigma, (len(X), 2))
    return rig, poses, obj, dets


# -- accuracy ---------------------------------------------------------------------------------

def test_ring_with_true_intrinsics_within_5_mm_and_0_2_degrees(ring):
    res = calibrate_rig(ring.dets, ring.board, ring.cap.rig, floor_frame=ring.floors)
    dc, da = _errors(res.rig, ring.truth)
    assert dc.max() < 5.0 and da.max() < 0.2, (dc, da)
    assert max(res.rms_px.values()) < 0.3
    assert all(v >= 8 for v in res.views.values()) and not res.dropped
    for f in ring.floors:                             # the floor boards come back on the floor
        T = res.world_from_board[f]
        X = ring.cap.object_points @ T[:3, :3].T + T[:3, 3]
        assert np.abs(X[:, 2]).max() < 0.003


def test_ring_with_joint_intrinsics(ring):
    """Intrinsics estimated per camera and refined with everything else, at 640x480 and 20
    frames: focal within 0.5 %, principal point within 2 px, rotations within 0.2 degrees;
    centres within 15 mm only. That is the data's limit, not the adjustment's: a camera moved
    back along its axis with its focal length scaled alike (a dolly zoom) changes the images of
    boards at one depth not at all, and the boards span only +-0.7 m of the 4.5 m; with
    corners found to 0.06-0.14 px the focal length is known to about 0.12 % (1 sigma), that is
    5-6 mm along each camera's axis (the covariance of the adjustment predicts it, exact
    corners give the exact rig, and the result does not depend on the start or the loss). The
    5 mm target is asserted at 1280x960 below."""
    res = calibrate_rig(ring.dets, ring.board, None, image_sizes={n: RING.size for n in ring.cap.rig.names},
                        floor_frame=ring.floors)
    dc, da = _errors(res.rig, ring.truth)
    for cam, true in zip(res.rig, ring.truth):
        assert cam.K[0, 0] / true.K[0, 0] - 1 == pytest.approx(0, abs=0.005)
        assert cam.K[1, 1] / true.K[1, 1] - 1 == pytest.approx(0, abs=0.005)
        assert np.abs(cam.K[:2, 2] - true.K[:2, 2]).max() < 2.0
    assert da.max() < 0.2 and dc.max() < 15.0, (dc, da)


@pytest.mark.slow
def test_ring_with_joint_intrinsics_at_1280x960_within_5_mm():
    """The target accuracy (docs/calibration.md) with intrinsics estimated jointly: 1280x960,
    30 frames (4 on the floor): focal within 0.5 %, principal point within 2 px, centres within 5 mm, rotations
    within 0.2 degrees (measured, seeds 1-4: centres <= 1.3 mm, focal <= 0.03 %, principal
    point <= 0.5 px, rotations <= 0.023 degrees). About a minute: rendering and detection at
    this size dominate."""
    config = BoardSynthConfig(size=(1280, 960), frames=30, seed=1)
    cap = render_board_capture(config)
    board = boards.parse_board(config.board)
    dets = {name: {f: boards.detect(board, cap.images[c][f]) for f in range(config.frames)
                   if cap.in_view[c, f]} for c, name in enumerate(cap.rig.names)}
    truth = transform_rig(cap.rig, FLOOR_FROM_BOARD @ np.linalg.inv(cap.world_from_board[0]))
    res = calibrate_rig(dets, board, None, image_sizes={n: config.size for n in cap.rig.names},
                        floor_frame=list(cap.floor_frames))
    dc, da = _errors(res.rig, truth)
    for cam, true in zip(res.rig, truth):
        assert abs(cam.K[0, 0] / true.K[0, 0] - 1) < 0.005
        assert abs(cam.K[1, 1] / true.K[1, 1] - 1) < 0.005
        assert np.abs(cam.K[:2, 2] - true.K[:2, 2]).max() < 2.0
    assert dc.max() < 5.0 and da.max() < 0.2, (dc, da)


def test_without_floor_frame_the_world_is_the_first_camera(ring):
    res = calibrate_rig(ring.dets, ring.board, ring.cap.rig)
    np.testing.assert_allclose(res.rig[0].R_cam_world, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(res.rig[0].t_cam_world, 0, atol=1e-12)
    assert "cam0" in res.world and "not Z up" in res.world
    E = np.eye(4)
    E[:3, :3], E[:3, 3] = ring.truth[0].R_cam_world, ring.truth[0].t_cam_world
    dc, da = _errors(res.rig, transform_rig(ring.truth, E))
    assert dc.max() < 5.0 and da.max() < 0.2, (dc, da)
    res1 = calibrate_rig(ring.dets, ring.board, ring.cap.rig, reference="cam2")
    np.testing.assert_allclose(res1.rig["cam2"].t_cam_world, 0, atol=1e-12)


def test_exact_corners_give_the_exact_rig():
    config = replace(RING, size=(320, 240))
    rig, poses, obj, dets = _ideal(config)
    res = calibrate_rig(dets, obj, rig, floor_frame=0)
    truth = transform_rig(rig, FLOOR_FROM_BOARD @ np.linalg.inv(poses[0]))
    dc, da = _errors(res.rig, truth)
    assert dc.max() < 1e-6 and da.max() < 1e-7
    assert max(res.rms_px.values()) < 1e-6


def test_corrupted_views_are_dropped_and_named():
    """A view at odds with the other cameras' views of the same frame is dropped; where only two
    cameras saw the frame there is no telling which is wrong, and both go."""
    rig, poses, obj, dets = _ideal(replace(RING, size=(320, 240)), sigma=0.1)
    truth = transform_rig(rig, FLOOR_FROM_BOARD @ np.linalg.inv(poses[0]))
    assert all(f in dets[n] for n in rig.names for f in (1, 2))   # floor frames: all 4 see them
    dets["cam2"][1] = dets["cam2"][1][::-1].copy()           # numbered from the other end
    dets["cam1"][2] = dets["cam1"][2] + [12.0, -7.0]         # shifted
    res = calibrate_rig(dets, obj, rig, floor_frame=0)
    assert sorted(d.split(":")[0] for d in res.dropped) == ["camera 'cam1', frame 2",
                                                            "camera 'cam2', frame 1"]
    dc, da = _errors(res.rig, truth)
    assert dc.max() < 10 and da.max() < 0.2
    assert [f for f in (9,) if f in dets["cam1"] and f in dets["cam2"]] == [9]
    dets["cam2"][9] = dets["cam2"][9][::-1].copy()
    res = calibrate_rig(dets, obj, rig, floor_frame=0)
    assert {"camera 'cam1', frame 9", "camera 'cam2', frame 9"} <= {d.split(":")[0] for d in res.dropped}
    dc, da = _errors(res.rig, truth)
    assert dc.max() < 10 and da.max() < 0.2


def test_stereo_pair_matches_opencv_stereo_calibrate():
    """The shared chessboards (9x6, square size unknown: 1 unit; the baseline is 3.33 units,
    about 84 mm, so 1 mm is baseline / 84): with the same intrinsics (OpenCV's calibrateCamera
    per camera) and the same detections, the pair's relative pose agrees with stereoCalibrate's
    within 1 mm and 0.2 degrees (measured: 0.001 mm, under 1e-4 degrees)."""
    folder = shared_path("opencv_chessboards")
    board = boards.parse_board("checkerboard:9x6:1")
    idx = [1, 2, 3, 4, 5, 6, 7, 8, 9, 11, 12, 13, 14]
    dets = {side: {i: boards.detect(board, cv2.imread(str(folder / f"{side}{i:02d}.jpg")))
                   for i in idx} for side in ("left", "right")}
    cams = []
    for side in ("left", "right"):
        found = [d for d in dets[side].values() if d is not None]
        _, K, dist, _, _ = cv2.calibrateCamera([board.object_points[d.ids].astype(np.float32) for d in found],
                                               [d.corners.astype(np.float32) for d in found],
                                               (640, 480), None, None)
        cams.append(Camera(side, K, dist.ravel(), (640, 480), np.eye(3), np.zeros(3)))
    both = [i for i in idx if dets["left"][i] is not None and dets["right"][i] is not None]
    assert len(both) >= 10
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-12)
    _, _, _, _, _, R, T, _, _ = cv2.stereoCalibrate(
        [board.object_points.astype(np.float32)] * len(both),
        [dets["left"][i].corners.astype(np.float32) for i in both],
        [dets["right"][i].corners.astype(np.float32) for i in both],
        cams[0].K.copy(), cams[0].dist.copy(), cams[1].K.copy(), cams[1].dist.copy(), (640, 480),
        flags=cv2.CALIB_FIX_INTRINSIC, criteria=crit)
    T = T.ravel()
    mm = np.linalg.norm(T) / 84.0                      # 1 mm in board units
    res = calibrate_rig(dets, board, cams)
    right = res.rig["right"]
    angle = np.degrees(np.linalg.norm(cv2.Rodrigues(right.R_cam_world @ R.T)[0]))
    assert np.linalg.norm(right.t_cam_world - T) < 1 * mm and angle < 0.2
    assert np.linalg.norm(right.t_cam_world - T) < 0.01 * mm and angle < 1e-3   # the same optimum
    assert max(res.rms_px.values()) < 0.5
    lin = calibrate_rig(dets, board, cams, loss="linear")   # plain least squares: OpenCV's cost
    np.testing.assert_allclose(lin.rig["right"].t_cam_world, T, atol=1e-6 * mm)


# -- the adjustment's Jacobian ----------------------------------------------------------------

@pytest.mark.parametrize("refine", [False, True])
def test_analytic_jacobian_equals_finite_differences(refine):
    rng = np.random.default_rng(0)
    obj = BoardSynthConfig(corners=(4, 3), square=0.1).object_points
    cams = [Camera("a", [[300, 0, 160], [0, 310, 120], [0, 0, 1]],
                   [0.1, -0.05, 0.001, 0.002, 0.01, 0.02, 0.01, 0.003, 0.001, 0.002, 0.003, 0.001],
                   (320, 240), np.eye(3), np.zeros(3)),
            Camera("b", [[320, 0, 150], [0, 320, 110], [0, 0, 1]], [-0.1, 0.02, 0, 0, 0],
                   (320, 240), np.eye(3), np.zeros(3)),
            Camera("c", [[320, 0, 150], [0, 320, 110], [0, 0, 1]], None, (320, 240), np.eye(3),
                   np.zeros(3))]
    obs = {(c, f): (rng.choice(len(obj), 8, replace=False), rng.uniform(0, 300, (8, 2)))
           for c in range(3) for f in range(4)}
    prob = BundleProblem(cams, 1, [0, 1, 2, 3], obs, obj, refine)
    T_cam = {c: np.eye(4) for c in range(3)}
    T_board = {}
    for c in range(3):
        T_cam[c][:3, :3] = cv2.Rodrigues(rng.normal(0, 0.5, 3))[0]
        T_cam[c][:3, 3] = rng.normal(0, 0.2, 3)
    for f in range(4):
        T_board[f] = np.eye(4)
        T_board[f][:3, :3] = cv2.Rodrigues(rng.normal(0, 1, 3))[0]
        T_board[f][:3, 3] = [*rng.normal(0, 0.2, 2), 3.0]
    x = prob.pack(T_cam, T_board)
    J = prob.jacobian(x).toarray()
    Jn = approx_derivative(prob.residuals, x, method="3-point")
    assert np.abs(J - Jn).max() < 1e-6 * np.abs(Jn).max()


# -- bad input --------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def ideal():
    return _ideal(replace(RING, size=(320, 240), frames=12), sigma=0.05)


def test_no_board_at_all_is_one_clear_message(ideal):
    rig, _, obj, dets = ideal
    empty = {n: [None] * 12 for n in rig.names}
    with pytest.raises(RigCalibrationError, match=r"no board detected in any frame of any "
                                                  r"camera \(frames examined: cam0 12, cam1 12"):
        calibrate_rig(empty, obj, rig)


def test_board_found_in_only_one_camera(ideal):
    rig, _, obj, dets = ideal
    only = {n: (dets[n] if n == "cam1" else {}) for n in rig.names}
    with pytest.raises(RigCalibrationError, match=r"found only in camera 'cam1' \(frames "
                                                  r"[0-9, -]+\); no usable detection in cam0, cam2, cam3"):
        calibrate_rig(only, obj, rig)


def test_a_camera_that_never_sees_the_board_is_named(ideal):
    rig, _, obj, dets = ideal
    d = dict(dets, cam3={})
    with pytest.raises(RigCalibrationError, match=r"no usable board detection in camera cam3 "
                                                  r"\(0 frames\); found in cam0 \(frames"):
        calibrate_rig(d, obj, rig)


def test_disconnected_camera_graph_names_the_groups(ideal):
    rig, _, obj, dets = ideal
    # cam0 and cam1 keep only frames where both see the board, cam2 and cam3 likewise: the
    # pairs never share a frame
    d = {n: dict(v) for n, v in dets.items()}
    for f in range(12):
        if f in d["cam0"] and f in d["cam1"]:
            d["cam2"].pop(f, None)
            d["cam3"].pop(f, None)
        else:
            d["cam0"].pop(f, None)
            d["cam1"].pop(f, None)
    with pytest.raises(RigCalibrationError, match=r"camera graph is disconnected: 2 groups .* "
                                                  r"\{cam0, cam1\} and \{cam2, cam3\}"):
        calibrate_rig(d, obj, rig)


def test_a_camera_alone_in_its_frames_is_named(ideal):
    rig, _, obj, dets = ideal
    d = {n: dict(v) for n, v in dets.items()}
    d["cam2"] = {f + 100: uv for f, uv in d["cam2"].items()}   # never at the same time
    with pytest.raises(RigCalibrationError, match=r"disconnected.*\{cam2\}.*cam2 never saw the "
                                                  r"board in a frame where another camera saw it"):
        calibrate_rig(d, obj, rig)


def test_floor_frame_without_a_detection(ideal):
    rig, _, obj, dets = ideal
    with pytest.raises(RigCalibrationError, match=r"floor frame 50: no camera detected the board "
                                                  r"there .* frames with detections: 0-11"):
        calibrate_rig(dets, obj, rig, floor_frame=50)


def test_detections_from_images_of_another_size(ideal):
    rig, _, obj, dets = ideal
    d = {n: dict(v) for n, v in dets.items()}
    f0 = next(iter(d["cam1"]))
    d["cam1"][f0] = SimpleNamespace(corners=d["cam1"][f0], ids=np.arange(len(obj)),
                                    image_size=(640, 480))
    with pytest.raises(RigCalibrationError, match=rf"camera 'cam1': its intrinsics are for "
                                                  rf"320x240 images, but the board was detected "
                                                  rf"in 640x480 in frames {f0}"):
        calibrate_rig(d, obj, rig)
    small = Rig(tuple(Camera(c.name, c.K, c.dist, (160, 120), c.R_cam_world, c.t_cam_world)
                      for c in rig))
    with pytest.raises(RigCalibrationError, match=r"corners outside its 160x120 image"):
        calibrate_rig(dets, obj, small)


def test_malformed_arguments_are_named(ideal):
    rig, _, obj, dets = ideal
    cases = [
        (dict(detections=[1, 2]), r"detections: expected a mapping"),
        (dict(detections={"cam0": dets["cam0"]}), r"detections: expected one entry per camera .* missing cam1"),
        (dict(detections=dict(dets, cam9={})), r"not among the cameras: cam9"),
        (dict(detections=dict(dets, cam0={0: np.zeros((40, 3))})), r"camera 'cam0', frame 0: corners: expected shape"),
        (dict(detections=dict(dets, cam0={-1: None})), r"frame keys must be integers >= 0"),
        (dict(detections=dict(dets, cam0={0: SimpleNamespace(corners=np.zeros((2, 2)), ids=[0, 99])})),
         r"ids: expected distinct board point indices in \[0, 40\)"),
        (dict(floor_frame=[1, 1]), r"floor_frame: a frame listed twice"),
        (dict(floor_frame=1.5), r"floor_frame: expected a frame number"),
        (dict(reference="cam7"), r"reference: 'cam7' is not a camera"),
        (dict(board=np.zeros((3, 3))), r"board.object_points: expected at least 4 points"),
        (dict(board=np.random.default_rng(0).normal(size=(10, 3))), r"expected a planar board"),
        (dict(cameras="cam0"), r"cameras: expected a Rig"),
    ]
    for kwargs, pattern in cases:
        args = dict(detections=dets, board=obj, cameras=rig)
        args.update(kwargs)
        with pytest.raises(ValueError, match=pattern):
            calibrate_rig(args.pop("detections"), args.pop("board"), args.pop("cameras"), **args)


def test_too_few_views_to_estimate_intrinsics(ideal):
    rig, _, obj, dets = ideal
    d = {n: dict(list(v.items())[:2]) for n, v in dets.items()}
    with pytest.raises(RigCalibrationError, match=r"camera 'cam0': 2 views of the board, too few "
                                                  r"to estimate its intrinsics"):
        calibrate_rig(d, obj, image_sizes={n: (320, 240) for n in rig.names})
    with pytest.raises(ValueError, match=r"image_sizes: no image size for camera 'cam0'"):
        calibrate_rig(dets, obj)


# -- re-expressing and drawing ----------------------------------------------------------------

def test_transform_rig_round_trip(ideal):
    rig = ideal[0]
    rng = np.random.default_rng(2)
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(rng.normal(size=3))[0]
    T[:3, 3] = rng.normal(size=3)
    moved = transform_rig(rig, T)
    np.testing.assert_allclose(moved.centers, rig.centers @ T[:3, :3].T + T[:3, 3], atol=1e-12)
    back = transform_rig(moved, np.linalg.inv(T))
    np.testing.assert_allclose(back.centers, rig.centers, atol=1e-12)
    X = rng.normal(size=(5, 3))
    np.testing.assert_allclose(moved.project(X @ T[:3, :3].T + T[:3, 3]), rig.project(X), atol=1e-9)


def test_rig_pictures_show_the_axes_and_the_other_cameras(tmp_path, ring):
    rig = ring.truth
    image = ring.cap.images[0][0]
    drawn = draw_rig_view(rig, "cam0", image)
    assert drawn.shape == image.shape and not np.array_equal(drawn, image)
    changed = np.abs(drawn.astype(int) - image).sum(axis=2) > 0
    o = rig["cam0"].project(np.zeros((1, 3)))[0]                 # the world origin is drawn
    v, u = int(round(o[1])), int(round(o[0]))
    assert changed[v - 2:v + 3, u - 2:u + 3].any()
    x_tip = rig["cam0"].project(np.array([[0.5, 0, 0]]))[0]     # the x axis in red
    px = drawn[int(round(x_tip[1])) - 3:int(round(x_tip[1])) + 4, int(round(x_tip[0])) - 3:int(round(x_tip[0])) + 4]
    assert (px[..., 2].astype(int) - px[..., :2].max(axis=-1) > 100).any()
    for other in ("cam1", "cam2", "cam3"):                        # the cameras in view are circled
        uv = rig["cam0"].project(rig[other].center[None])[0]
        if np.all((uv > 8) & (uv < np.array(rig["cam0"].size) - 8)):
            v, u = int(round(uv[1])), int(round(uv[0]))
            assert changed[v - 8:v + 9, u - 8:u + 9].any(), other
    paths = write_rig_views(rig, {"cam0": image, "cam2": ring.cap.images[2][0]}, tmp_path / "views")
    assert [p.name for p in paths] == ["cam0.png", "cam2.png"]
    assert np.array_equal(cv2.imread(str(paths[0])), drawn)
    with pytest.raises(ValueError, match=r"image: expected shape \(480, 640, 3\)"):
        draw_rig_view(rig, "cam0", image[:100])


# -- the command line -------------------------------------------------------------------------

@pytest.fixture(scope="module")
def board_folder(tmp_path_factory):
    from hullmocap.synth.board import generate_board_capture
    out = tmp_path_factory.mktemp("rig") / "boards"
    cap = generate_board_capture(out, BoardSynthConfig(size=(320, 240), frames=9,
                                                       floor_frames=1, seed=5))
    return out, cap


def test_cli_calibrates_the_rig_and_draws_the_pictures(board_folder, monkeypatch, tmp_path):
    from click.testing import CliRunner

    from hullmocap.cli.main import main

    folder, cap = board_folder
    out = tmp_path / "calibration.toml"
    r = CliRunner().invoke(main, ["calibrate", "rig", str(folder / "videos"), "--board",
                                  "checkerboard:8x5:0.12", "--intrinsics",
                                  str(folder / "truth" / "calibration.toml"), "--floor-frame", "0",
                                  "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "world: the board on the floor in frame 0" in r.output and "cam2:" in r.output
    rig = Rig.load(out)
    truth = transform_rig(cap.rig, FLOOR_FROM_BOARD @ np.linalg.inv(cap.world_from_board[0]))
    dc, da = _errors(rig, truth)
    assert rig.names == ("cam0", "cam1", "cam2", "cam3") and dc.max() < 20 and da.max() < 0.3, (dc, da)
    assert sorted(p.name for p in (tmp_path / "calibration_views").iterdir()) == \
        ["cam0.png", "cam1.png", "cam2.png", "cam3.png"]


def test_cli_errors_are_one_clear_line(board_folder, monkeypatch, tmp_path):
    from click.testing import CliRunner

    from hullmocap.cli.main import main

    folder, _ = board_folder
    out = tmp_path / "calibration.toml"
    r = CliRunner().invoke(main, ["calibrate", "rig", str(folder / "videos"), "--board",
                                  "checkerboard:9x6:0.1", "--every", "4", "--out", str(out)])
    assert r.exit_code == 1 and "Traceback" not in r.output
    assert "no board detected in any frame of any camera (frames examined: cam0 3, cam1 3" in r.output
    assert not out.exists()
    r = CliRunner().invoke(main, ["calibrate", "rig", str(tmp_path / "nowhere"), "--board",
                                  "checkerboard:8x5:0.12"])
    assert r.exit_code == 1 and "nowhere: no such folder" in r.output


def test_detect_in_folder_uses_the_frames_common_to_all_cameras(board_folder, tmp_path, caplog):
    import shutil

    from hullmocap.calibrate.rig import detect_in_folder

    folder, cap = board_folder
    videos = tmp_path / "videos"
    shutil.copytree(folder / "videos", videos)
    (videos / "cam3" / "000008.png").unlink()
    board = boards.parse_board("checkerboard:8x5:0.12")
    with caplog.at_level("WARNING"):
        found = detect_in_folder(videos, board, every=3, include=[4], detect=boards.detect)
    assert "cam0 9, cam1 9, cam2 9, cam3 8" in caplog.text and "first 8" in caplog.text
    assert found.names == ("cam0", "cam1", "cam2", "cam3") and found.frames == (0, 3, 4, 6)
    assert all(sorted(d) == [0, 3, 4, 6] for d in found.detections.values())
    assert found.sizes["cam1"] == (320, 240)
    assert np.array_equal(found.read("cam2", 6), cap.images[2][6])
    with pytest.raises(ValueError, match=r"frame 8: not in the videos \(they have 8 frames"):
        detect_in_folder(videos, board, include=[8], detect=boards.detect)
    with pytest.raises(FileNotFoundError, match=r"expected videos or image folders of at least 2"):
        detect_in_folder(videos / "cam0", board)


# -- symmetric boards -------------------------------------------------------------------------

def test_symmetric_board_views_are_renumbered_to_agree():
    """A 7x5 board (COLS + ROWS even) looks the same turned half round: numbered as the
    detector does (corner 0 nearer the image's top-left), cameras on opposite sides of the
    floor board disagree. Resolved, the rig comes out as with an asymmetric board; not
    resolved, those views are lost as outliers."""
    config = replace(RING, size=(320, 240), corners=(7, 5))
    rig, poses, obj, dets = _ideal(config, sigma=0.05)
    truth = transform_rig(rig, FLOOR_FROM_BOARD @ np.linalg.inv(poses[0]))
    flipped = 0
    for name in dets:                                  # the detector's numbering
        for f, uv in dets[name].items():
            if uv[-1].sum() < uv[0].sum():
                dets[name][f] = uv[::-1].copy()
                flipped += 1
    assert flipped >= 4
    board = boards.parse_board("checkerboard:7x5:0.12")
    assert board.symmetric
    res = calibrate_rig(dets, board, rig, floor_frame=[0, 1, 2, 3])
    assert len(res.renumbered) >= 2 and not res.dropped
    assert "renumbered" in res.summary()
    # which end of the floor board is corner 0 (the world's origin) is the first camera's
    # choice: compare with the truth in the world of either end
    F = np.diag([-1.0, -1.0, 1.0, 1.0])
    F[:2, 3] = (obj[0] + obj[-1])[:2]
    turned = transform_rig(rig, FLOOR_FROM_BOARD @ np.linalg.inv(poses[0] @ F))
    dc = min((np.linalg.norm(res.rig.centers - t.centers, axis=1) for t in (truth, turned)),
             key=lambda d: d.max())
    assert dc.max() < 0.01, dc
    unresolved = calibrate_rig(dets, board, rig, floor_frame=[0, 1, 2, 3], symmetric=False)
    assert unresolved.dropped and not unresolved.renumbered
    skewed = obj.copy()
    skewed[-1, 0] += 0.03
    with pytest.raises(ValueError, match="not a grid symmetric"):
        calibrate_rig(dets, skewed, rig, symmetric=True)
