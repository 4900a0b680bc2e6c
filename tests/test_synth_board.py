"""Synthetic board captures: poses, exact corner geometry in the rendered images, files."""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest

from hullmocap.calibrate.boards import detect, parse_board
from hullmocap.camera.model import Rig
from hullmocap.synth.board import (
    BoardSynthConfig,
    board_poses,
    generate_board_capture,
    neighbour_pairs,
    render_board_capture,
)

SMALL = BoardSynthConfig(size=(320, 240), frames=8, seed=3)


@pytest.fixture(scope="session")
def small_capture():
    return render_board_capture(SMALL)


def _corner_errors(cap, config):
    """Pixel errors (n, 2) of OpenCV's corners (SB + cornerSubPix) against the true corners in
    every view of a held board (not the floor frames) that has the whole board in view; and
    the number of such views."""
    errs, n = [], 0
    for c in range(len(cap.rig)):
        for f in range(config.floor_frames, config.frames):
            if not cap.in_view[c, f]:
                continue
            n += 1
            gray = cv2.cvtColor(cap.images[c][f], cv2.COLOR_BGR2GRAY)
            ok, corners = cv2.findChessboardCornersSB(gray, config.corners, flags=cv2.CALIB_CB_ACCURACY)
            if not ok:
                continue
            corners = cv2.cornerSubPix(gray, corners, (3, 3), (-1, -1),
                                       (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 50, 1e-4))
            p = corners.reshape(-1, 2)
            truth = cap.uv[c, f]
            if np.abs(p[::-1] - truth).mean() < np.abs(p - truth).mean():
                p = p[::-1]                      # OpenCV may number from the other end
            errs.append(p - truth)
    return errs, n


def test_config_board_matches_the_board_string():
    board = parse_board(SMALL.board)
    assert SMALL.board == "checkerboard:8x5:0.12"
    np.testing.assert_array_equal(board.object_points, SMALL.object_points)


def test_config_refuses_bad_values():
    for bad in (dict(frames=0), dict(corners=(1, 5)), dict(square=-0.1), dict(floor_frames=9),
                dict(size=(10, 10)), dict(supersample=0), dict(frames=2.5)):
        with pytest.raises(ValueError, match=r"synth \w+: expected"):
            BoardSynthConfig(**{**dict(frames=8), **bad})


def test_poses_floor_boards_lie_on_the_floor_printed_side_up():
    rig = SMALL.rig()
    poses = board_poses(SMALL, rig)
    obj = SMALL.object_points
    for f in range(SMALL.floor_frames):
        X = obj @ poses[f, :3, :3].T + poses[f, :3, 3]
        np.testing.assert_allclose(X[:, 2], 0.0, atol=1e-12)
        np.testing.assert_allclose(poses[f, :3, 2], [0, 0, -1], atol=1e-12)   # z into the floor
    for f in range(SMALL.floor_frames, SMALL.frames):           # held boards: inside the volume
        X = obj @ poses[f, :3, :3].T + poses[f, :3, 3]
        assert np.all(X[:, 2] > 0.2) and np.all(np.abs(X[:, :2]) < 1.5)
        np.testing.assert_allclose(poses[f, :3, :3].T @ poses[f, :3, :3], np.eye(3), atol=1e-12)
        assert np.linalg.det(poses[f, :3, :3]) == pytest.approx(1.0)


def test_every_frame_faces_a_pair_of_neighbouring_cameras(small_capture):
    cap = small_capture
    pairs = neighbour_pairs(cap.rig)
    assert pairs[0] == (0, 1) and len(pairs) == 4
    for f in range(SMALL.floor_frames, SMALL.frames):
        a, b = pairs[f % len(pairs)]
        assert cap.in_view[a, f] and cap.in_view[b, f], f


def test_rendered_corners_are_where_the_geometry_puts_them(small_capture):
    """OpenCV's corners in the noisy, blurred 320x240 frames lie within 0.15 px RMS of the true
    projections, without bias (area sampling puts edges and corners in the right place)."""
    errs, n = _corner_errors(small_capture, SMALL)
    assert len(errs) >= 0.8 * n and n >= 8
    e = np.concatenate(errs)
    assert np.sqrt((e ** 2).sum(1).mean()) < 0.15
    assert np.abs(e.mean(axis=0)).max() < 0.02


def test_noise_free_render_is_unbiased_to_a_hundredth_of_a_pixel():
    config = replace(SMALL, noise_sigma=0.0, blur_sigma_px=1.0, supersample=8)
    errs, _ = _corner_errors(render_board_capture(config), config)
    e = np.concatenate(errs)
    assert np.abs(e.mean(axis=0)).max() < 0.01
    assert np.sqrt((e ** 2).sum(1).mean()) < 0.12        # the detector on 8 px squares


def test_corner_0_is_where_hullmocap_boards_puts_it(small_capture):
    """boards.detect numbers the corners from the dark cell; the renderer's corner 0 is there."""
    board = parse_board(SMALL.board)
    cap, checked = small_capture, 0
    for c in range(len(cap.rig)):
        for f in range(SMALL.floor_frames, SMALL.frames):
            det = detect(board, cap.images[c][f]) if cap.in_view[c, f] else None
            if det is not None:
                assert np.abs(det.corners - cap.uv[c, f][det.ids]).max() < 1.0
                checked += 1
    assert checked >= 2


def test_the_back_of_the_board_shows_no_pattern():
    config = replace(SMALL, frames=SMALL.floor_frames + 4)
    cap = render_board_capture(config)
    pairs = neighbour_pairs(cap.rig)
    found = 0
    for f in range(config.floor_frames, config.frames):
        a, b = pairs[f % len(pairs)]
        behind = [c for c in range(len(cap.rig)) if c not in (a, b)]
        for c in behind:
            gray = cv2.cvtColor(cap.images[c][f], cv2.COLOR_BGR2GRAY)
            found += cv2.findChessboardCornersSB(gray, config.corners)[0]
    assert found == 0


def test_same_seed_same_bytes_other_seed_other_poses():
    a = render_board_capture(replace(SMALL, frames=5))
    b = render_board_capture(replace(SMALL, frames=5))
    c = render_board_capture(replace(SMALL, frames=5, seed=4))
    assert all(np.array_equal(x, y) for xs, ys in zip(a.images, b.images) for x, y in zip(xs, ys))
    assert not np.allclose(a.world_from_board[4], c.world_from_board[4])


def test_generate_board_capture_writes_images_and_truth(tmp_path):
    config = replace(SMALL, frames=5, size=(160, 120))
    out = tmp_path / "boards"
    cap = generate_board_capture(out, config)
    for name in cap.rig.names:
        files = sorted((out / "videos" / name).glob("*.png"))
        assert [f.name for f in files] == [f"{i:06d}.png" for i in range(5)]
        img = cv2.imread(str(files[4]))
        assert np.array_equal(img, cap.images[cap.rig.index(name)][4])
    assert Rig.load(out / "truth" / "calibration.toml") == cap.rig
    with np.load(out / "truth" / "board.npz") as t:
        np.testing.assert_array_equal(t["world_from_board"], cap.world_from_board)
        np.testing.assert_array_equal(t["floor_frames"], [0, 1, 2, 3])
        assert t["uv"].shape == (4, 5, 40, 2) and list(t["names"]) == list(cap.rig.names)
    assert (out / "truth" / "board_synth.toml").is_file()
    with pytest.raises(FileExistsError, match="already exists"):
        generate_board_capture(out, config)
    generate_board_capture(out, config, overwrite=True)
    assert not list(tmp_path.glob(".boards*"))


@pytest.mark.slow
def test_cli_synth_motion_board_then_calibrate_rig(tmp_path):
    """`hullmocap synth OUT --motion board` writes the capture; the command it prints calibrates
    the rig; its board_synth.toml renders the same capture again; options of person captures
    are refused by name."""
    import shlex

    from click.testing import CliRunner

    from hullmocap.cli.main import main

    out = tmp_path / "board"
    run = CliRunner().invoke(main, ["synth", str(out), "--motion", "board", "--frames", "8",
                                    "--size", "320x240", "--seed", "3"])
    assert run.exit_code == 0, run.output
    config = replace(SMALL, frames=8)
    truth = Rig.load(out / "truth" / "calibration.toml")
    for got, want in zip(truth, config.rig()):
        np.testing.assert_allclose(got.P, want.P, rtol=1e-9)
    assert sorted(p.name for p in (out / "videos").iterdir()) == list(truth.names)
    assert all(len(list((out / "videos" / n).iterdir())) == 8 for n in truth.names)
    assert BoardSynthConfig.load(out / "truth" / "board_synth.toml") == config

    line = next(ln for ln in run.stdout.splitlines() if "calibrate rig" in ln)
    args = shlex.split(line.split("hullmocap ", 1)[1])
    assert "--floor-frame" in args and config.board in args
    run = CliRunner().invoke(main, args + ["--intrinsics", str(out / "truth" / "calibration.toml")])
    assert run.exit_code == 0, run.output
    from hullmocap.calibrate.rig import FLOOR_FROM_BOARD, transform_rig
    world_from_board = np.load(out / "truth" / "board.npz")["world_from_board"]
    truth = transform_rig(truth, FLOOR_FROM_BOARD @ np.linalg.inv(world_from_board[0]))
    rig = Rig.load(out / "calibration.toml")            # world: the floor board of frame 0
    assert np.linalg.norm(rig.centers - truth.centers, axis=1).max() < 0.03   # 320x240, 8 frames

    again = tmp_path / "again"
    run = CliRunner().invoke(main, ["synth", str(again), "--config",
                                    str(out / "truth" / "board_synth.toml"), "--frames", "5"])
    assert run.exit_code == 0, run.output
    for f in range(5):
        assert ((again / "videos" / "cam1" / f"{f:06d}.png").read_bytes()
                == (out / "videos" / "cam1" / f"{f:06d}.png").read_bytes())

    run = CliRunner().invoke(main, ["synth", str(tmp_path / "x"), "--motion", "board", "--fps", "20"])
    assert run.exit_code == 1 and "--fps not used for board captures" in run.output
    assert not (tmp_path / "x").exists()
