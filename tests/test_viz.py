"""hullmocap.viz: overlay videos (H.264 that a browser plays), plots, 3D views, report.html
(checked in a real headless browser where one is installed; CI installs Debian's chromium)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from hullmocap.capture.folder import Capture
from hullmocap.hull.grid import VoxelGrid
from hullmocap.skeleton.joints import JOINT_NAMES
from hullmocap.viz import (
    Results,
    VideoWriter,
    joint_errors,
    overlay_frames,
    overlay_panel,
    plot_joint_errors,
    plot_limb_angles,
    plot_stage_times,
    plot_view3d,
    probe_video,
    summarize_errors,
    surface_voxels,
    tile,
    write_overlay_video,
    write_report,
)
from hullmocap.viz.draw import HULL_BGR, draw_outline, draw_skeleton
from hullmocap.viz.plots import figure_png

PNG = b"\x89PNG\r\n\x1a\n"


# --- one synthetic capture and its run, for the whole module ---------------------------------

@pytest.fixture(scope="module")
def run_dirs(tmp_path_factory):
    """(capture, results): a 30-frame synthetic 'wave' capture (4 cameras on the axes,
    320x240) and its ``hullmocap run`` results folder."""
    from hullmocap.pipeline.config import RunConfig
    from hullmocap.pipeline.offline import run_capture
    from hullmocap.synth.config import SynthConfig
    from hullmocap.synth.generate import generate_capture

    root = tmp_path_factory.mktemp("viz")
    cap, out = root / "capture", root / "results"
    generate_capture(cap, SynthConfig(motion="wave", frames=30, camera_layout="axes"))
    run_capture(cap, out, RunConfig(report=False))   # the tests write the report themselves
    return cap, out


@pytest.fixture(scope="module")
def report_dir(run_dirs, tmp_path_factory):
    """A copy of the results with a full report written into it (video, strip, 3D views)."""
    cap, out = run_dirs
    dst = tmp_path_factory.mktemp("report") / "results"
    shutil.copytree(out, dst)
    rep = write_report(dst, cap, strip=3, views=2)
    return cap, dst, rep


# --- video --------------------------------------------------------------------------------

def _pattern(i: int, h: int = 61, w: int = 81) -> np.ndarray:
    img = np.zeros((h, w, 3), np.uint8)
    img[:, :, 1] = 60
    img[10:40, 5 + 8 * i:25 + 8 * i] = (250, 250, 250)
    return img


def test_video_is_h264_yuv420p_with_even_size_and_all_frames(tmp_path):
    path = tmp_path / "v.mp4"
    with VideoWriter(path, fps=25) as w:
        for i in range(6):
            w.write(_pattern(i))
    info = probe_video(path)
    assert (info.codec, info.pix_fmt) == ("h264", "yuv420p")
    assert "mp4" in info.format
    assert (info.width, info.height, info.frames) == (82, 62, 6)     # odd size padded to even
    assert info.fps == pytest.approx(25)
    # an independent decoder (OpenCV's FFmpeg) reads the same frames, close to what was written
    cap = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        frames.append(img)
    cap.release()
    assert len(frames) == 6
    for i, img in enumerate(frames):
        assert img.shape == (62, 82, 3)
        assert np.abs(img[:61, :81].astype(int) - _pattern(i)).mean() < 6
    assert [p.name for p in tmp_path.iterdir()] == ["v.mp4"]         # no temporary left


def test_video_writer_errors_leave_no_file(tmp_path):
    with pytest.raises(ValueError, match="mp4"):
        VideoWriter(tmp_path / "v.avi", fps=30)
    with pytest.raises(ValueError, match="fps"):
        VideoWriter(tmp_path / "v.mp4", fps=0)
    with pytest.raises(ValueError, match="differs from the first"):
        with VideoWriter(tmp_path / "v.mp4", fps=30) as w:
            w.write(_pattern(0))
            w.write(_pattern(0, h=40))
    with pytest.raises(ValueError, match="uint8"):
        with VideoWriter(tmp_path / "v.mp4", fps=30) as w:
            w.write(np.zeros((10, 10, 3), np.float32))
    with pytest.raises(ValueError, match="no frames"):
        with VideoWriter(tmp_path / "v.mp4", fps=30):
            pass
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(FileNotFoundError):
        probe_video(tmp_path / "none.mp4")
    (tmp_path / "bad.mp4").write_bytes(b"not a video")
    with pytest.raises(ValueError, match="bad.mp4"):
        probe_video(tmp_path / "bad.mp4")


# --- drawing ------------------------------------------------------------------------------

def test_outline_follows_the_mask_at_any_scale():
    mask = np.zeros((20, 30), bool)
    mask[5:15, 10:20] = True
    for s in (1, 3):
        img = draw_outline(np.zeros((20 * s, 30 * s, 3), np.uint8), mask, (0, 0, 255), 1, s)
        ys, xs = np.nonzero(img[:, :, 2] > 128)
        # the drawn square's corners are the boundary pixels' centres, scaled
        lo, hi = (np.array([10, 5]) + 0.5) * s - 0.5, (np.array([19, 14]) + 0.5) * s - 0.5
        assert xs.min() == pytest.approx(lo[0], abs=1) and xs.max() == pytest.approx(hi[0], abs=1)
        assert ys.min() == pytest.approx(lo[1], abs=1) and ys.max() == pytest.approx(hi[1], abs=1)
        assert img[int(10 * s), int(15 * s), 2] == 0                 # the inside is not filled
    with pytest.raises(ValueError, match="mask"):
        draw_outline(np.zeros((20, 30, 3), np.uint8), mask.astype(np.uint8))
    with pytest.raises(ValueError, match="image"):
        draw_outline(np.zeros((20, 30), np.uint8), mask)


def test_skeleton_skips_missing_joints_and_checks_shape():
    uv = np.tile([[50.0, 50.0]], (15, 1)) + np.arange(15)[:, None] * [4.0, 0.0]
    uv[JOINT_NAMES.index("l_hand")] = np.nan
    img = draw_skeleton(np.zeros((100, 120, 3), np.uint8), uv)
    assert img.any()
    with pytest.raises(ValueError, match="uv"):
        draw_skeleton(np.zeros((100, 120, 3), np.uint8), uv[:14])


def test_tile():
    panels = [np.full((4, 6, 3), i, np.uint8) for i in range(1, 6)]
    grid = tile(panels)
    assert grid.shape == (8, 18, 3)                                   # 3 columns, 2 rows
    assert grid[0, 0, 0] == 1 and grid[4, 12, 0] == 0 and grid[4, 6, 0] == 5
    with pytest.raises(ValueError, match="panels"):
        tile([panels[0], np.zeros((5, 6, 3), np.uint8)])
    with pytest.raises(ValueError):
        tile([])


# --- results, overlays --------------------------------------------------------------------

def test_results_folder_errors(run_dirs, tmp_path):
    cap, out = run_dirs
    with pytest.raises(FileNotFoundError, match="no such results folder"):
        Results.open(tmp_path / "none")
    bad = tmp_path / "bad"
    shutil.copytree(out, bad)
    (bad / "joints.npz").write_bytes(b"junk")
    with pytest.raises(ValueError, match="joints.npz"):
        Results.open(bad)
    r = Results.open(out)
    assert r.n_frames == 30 and r.has_volumes and r.fps == 30
    with pytest.raises(ValueError, match="frame 99 was not fitted"):
        r.row(99)
    with pytest.raises(ValueError, match="camX"):
        next(overlay_frames(r, Capture.open(cap), [0], cameras=["camX"]))


def test_hull_outline_matches_the_silhouette(run_dirs):
    """The reprojected hull lies on the silhouette's outline: projection, enlargement and pixel
    origin agree. Median distance measured <= 2.4 image pixels (the hull's voxel disks reach
    a little beyond the silhouette); a shift of 2 camera pixels gives 3.8."""
    cap, out = run_dirs
    r = Results.open(out)
    with Capture.open(cap) as c:
        images = c.frame(12)
        for ci, cam in enumerate(c.rig):
            mask = r.mask(cam.name, 12, cam.size)
            panel = overlay_panel(images[ci], cam, grid=r.grid, hull=r.hull(12), scale=2)
            assert panel.shape == (480, 640, 3)
            hull_px = np.all(np.abs(panel.astype(int) - HULL_BGR) < 40, axis=2)
            assert hull_px.sum() > 100
            edge = cv2.resize(mask.astype(np.uint8), (640, 480), interpolation=cv2.INTER_NEAREST)
            edge = cv2.morphologyEx(edge, cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8))
            dist = cv2.distanceTransform((edge == 0).astype(np.uint8), cv2.DIST_L2, 3)
            assert np.median(dist[hull_px]) < 3.5, cam.name


def test_overlay_video_of_the_run(run_dirs, tmp_path):
    cap, out = run_dirs
    r = Results.open(out)
    with Capture.open(cap) as c:
        path = write_overlay_video(tmp_path / "o.mp4", r, c, frames=range(3, 8))
        one = write_overlay_video(tmp_path / "cam1.mp4", r, c, frames=[0, 29], cameras=["cam1"],
                                  scale=1)
    info = probe_video(path)
    assert (info.codec, info.pix_fmt, info.frames) == ("h264", "yuv420p", 5)
    assert (info.width, info.height) == (1280, 960)                   # 2x2 cameras, enlarged 2x
    assert info.fps == pytest.approx(30)
    info1 = probe_video(one)
    assert (info1.width, info1.height, info1.frames) == (320, 240, 2)


# --- plots, 3D views, metrics -------------------------------------------------------------

def test_metrics():
    truth = np.zeros((10, 15, 3))
    pos = np.zeros((3, 15, 3))
    pos[:, :, 0] = 0.01                                                # 10 mm everywhere
    pos[1, 4, 0] = 0.05
    pos[2, 7] = np.nan
    e = joint_errors(pos, np.array([2, 5, 9]), truth)
    assert e.shape == (3, 15) and e[1, 4] == pytest.approx(0.05)
    s = summarize_errors(e)
    assert s.max_mm == pytest.approx(50) and s.missing == 1 and s.frames == 3
    assert s.mpjpe_mm == pytest.approx((43 * 10 + 50) / 44)
    assert s.per_joint_mm[7] == pytest.approx(10)
    with pytest.raises(ValueError, match="frames"):
        joint_errors(pos, np.array([2, 5, 10]), truth)
    assert np.isnan(summarize_errors(np.full((2, 15), np.nan)).mpjpe_mm)


def test_plots_are_pngs_with_their_content(run_dirs):
    _, out = run_dirs
    r = Results.open(out)
    j = r.joints
    fig = plot_limb_angles(r.frames, j.phi, j.rho, flags=j.flags, true_phi=j.phi, fps=30)
    assert len(fig.axes) == 5                                         # rho, phi x arms, legs; flags
    arm_phi = fig.axes[1]
    np.testing.assert_allclose(arm_phi.lines[0].get_ydata(), np.degrees(j.phi[:, 0]))
    assert figure_png(fig).startswith(PNG)
    with pytest.raises(ValueError, match="phi"):
        plot_limb_angles(r.frames, j.phi[:, :3], j.rho)
    err = np.full((30, 15), 0.02)
    fig = plot_joint_errors(r.frames, err)
    np.testing.assert_allclose(fig.axes[0].lines[0].get_ydata(), 20)
    assert figure_png(fig).startswith(PNG)
    fig = plot_stage_times(r.run)
    assert [t.get_text() for t in fig.axes[0].get_yticklabels()][0] == "silhouettes"
    assert figure_png(fig).startswith(PNG)
    with pytest.raises(ValueError, match="run"):
        plot_stage_times({"seconds": {}, "frames": 3})


def test_surface_voxels_and_3d_view():
    occ = np.zeros((8, 8, 8), bool)
    occ[1:7, 1:7, 1:7] = True
    assert surface_voxels(occ).sum() == 6 ** 3 - 4 ** 3
    grid = VoxelGrid((-0.4, -0.4, 0.0), 0.1, (8, 8, 8))
    joints = np.tile([0.0, 0.0, 1.0], (15, 1)) + np.linspace(0, 0.5, 15)[:, None] * [0, 0, 1]
    fig = plot_view3d(grid, occ, joints, truth=joints + 0.01, title="t")
    assert len(fig.axes) == 2
    for ax in fig.axes:
        spans = [np.diff(lim)[0] for lim in (ax.get_xlim(), ax.get_ylim(), ax.get_zlim())]
        assert spans == pytest.approx([spans[0]] * 3)                 # equal scale on all axes
        assert ax.get_zlabel() == "z (m)"
    assert figure_png(fig).startswith(PNG)
    with pytest.raises(ValueError, match="grid"):
        plot_view3d(grid, np.zeros((4, 4, 4), bool))


# --- the report ---------------------------------------------------------------------------

@pytest.mark.slow
def test_report_is_self_contained_with_every_part(report_dir):
    cap, out, rep = report_dir
    from hullmocap.evaluation.evaluate import evaluate_results

    page = rep.path.read_text("utf-8")
    assert rep.path == out / "report.html"
    # nothing loaded from anywhere: every src is a data: URI, no stylesheet links, no http
    srcs = re.findall(r'\bsrc="([^"]*)"', page)
    assert srcs and all(s.startswith("data:") for s in srcs)
    assert "<link" not in page and not re.search(r'(src|href)="https?:', page)
    assert page.count('src="data:image/png;base64,') == 3 + 2          # 3 plots, 2 3D views
    assert page.count('src="data:image/jpeg;base64,') == 3            # the frame strip
    assert page.count('src="data:video/mp4;base64,') == 1
    ev = evaluate_results(out, cap)
    assert f"{ev['mpjpe_mm']:.1f} mm" in page and rep.metrics["mpjpe_mm"] == ev["mpjpe_mm"]
    for text in ("Timing", "silhouettes", "hull IoU", "l_elbow", "Overlays", "3D views"):
        assert text in page
    names = {p.name for p in rep.pictures}
    assert {"limb_angles.png", "joint_errors.png", "stage_times.png", "view3d_000000.png",
            "view3d_000029.png", "overlay_000000.jpg", "overlay_000014.jpg"} <= names
    assert all(p.is_file() for p in rep.pictures)
    info = probe_video(out / "overlay.mp4")
    assert (info.codec, info.pix_fmt, info.frames) == ("h264", "yuv420p", 30)


def test_report_without_capture_and_stale_pictures(run_dirs, tmp_path):
    _, out = run_dirs
    dst = tmp_path / "results"
    shutil.copytree(out, dst)
    (dst / "pictures").mkdir()
    (dst / "pictures" / "view3d_000007.png").write_bytes(b"old")
    rep = write_report(dst, None, views=1, view_frames=[3])
    assert rep.metrics is None and not rep.videos
    assert any("--capture" in n for n in rep.notes)
    assert not (dst / "pictures" / "view3d_000007.png").exists()      # not made again: removed
    assert (dst / "pictures" / "view3d_000003.png").is_file()
    page = rep.path.read_text("utf-8")
    assert "Overlays" not in page and "Accuracy" not in page and "Timing" in page
    with pytest.raises(ValueError, match="frame 99"):
        write_report(dst, None, view_frames=[99])
    with pytest.raises(ValueError, match="strip"):
        write_report(dst, None, strip=-1)


def test_report_command(run_dirs, tmp_path):
    from hullmocap.cli.main import main

    cap, out = run_dirs
    dst = tmp_path / "results"
    shutil.copytree(out, dst)
    res = CliRunner().invoke(main, ["report", str(dst), "--capture", str(cap), "--no-video",
                                    "--strip", "1", "--views", "0", "--cameras", "cam0,cam2"])
    assert res.exit_code == 0, res.output
    assert "MPJPE" in res.output and "report.html" in res.output
    assert not (dst / "overlay.mp4").exists()
    res = CliRunner().invoke(main, ["report", str(dst), "--capture", str(cap), "--cameras", "camX"])
    assert res.exit_code != 0 and "camX" in res.output
    res = CliRunner().invoke(main, ["report", str(tmp_path / "none")])
    assert res.exit_code != 0 and "no such results folder" in res.output


def _chromium() -> str:
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    msg = "no chromium installed (Debian: apt-get install chromium); .ci/run installs it"
    if os.environ.get("CI") == "true":
        pytest.fail(msg)
    pytest.skip(msg)


def _headless(browser: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([browser, "--headless", "--disable-gpu", "--no-sandbox",
                           "--hide-scrollbars", "--mute-audio", *args],
                          capture_output=True, text=True, timeout=120)


def test_report_renders_in_a_headless_browser(report_dir, tmp_path):
    """Debian's chromium renders report.html (screenshot not blank, the plots' pixels there),
    runs its script and plays the embedded H.264 video (the page reports its size)."""
    browser = _chromium()
    _, out, _ = report_dir
    url = (out / "report.html").resolve().as_uri()
    shot = tmp_path / "shot.png"
    res = _headless(browser, "--window-size=1280,2400", f"--screenshot={shot}",
                    "--virtual-time-budget=8000", url)
    assert shot.is_file(), res.stderr[-2000:]
    img = cv2.imread(str(shot))
    assert img is not None and img.shape[:2] == (2400, 1280)
    assert img.std() > 20                                             # not a blank page
    assert (np.abs(np.diff(img.astype(int), axis=0)).sum(axis=2) > 60).mean() > 0.005
    dom = _headless(browser, "--virtual-time-budget=8000", "--dump-dom", url).stdout
    assert "Accuracy against the truth" in dom and 'id="mpjpe"' in dom
    status = re.search(r'id="video-status"[^>]*data-state="(\w+)"[^>]*>([^<]*)<', dom)
    assert status, "the page's script did not run"
    assert status.group(1) == "ok" and "1280x960" in status.group(2), status.group(2)
