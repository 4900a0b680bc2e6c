"""Tests of hullmocap.capture.folder and hullmocap.capture.sources on tiny captures written here."""

from __future__ import annotations

import re
import tracemalloc
import warnings
from pathlib import Path

import cv2
import numpy as np
import pytest

from hullmocap.camera.model import Camera, Rig
from hullmocap.capture.folder import (
    DEFAULT_VOLUME_MAX,
    DEFAULT_VOLUME_MIN,
    DEFAULT_VOXELS,
    IMAGE_FOLDER_FPS,
    Capture,
    CaptureConfig,
)
from hullmocap.capture.sources import ImageFolderSource, VideoFileSource, open_source

SIZE = (32, 24)  # width, height


def pattern(cam: int, frame: int, size=SIZE, kind: int = 0) -> np.ndarray:
    """An image that encodes (camera, frame, kind) exactly (for lossless PNG)."""
    w, h = size
    base = np.arange(h * w * 3, dtype=np.int64).reshape(h, w, 3)
    return ((base * 7 + frame * 31 + cam * 97 + kind * 53) % 256).astype(np.uint8)


def flat(frame: int, size=SIZE) -> np.ndarray:
    """A flat image whose value encodes the frame index (survives lossy codecs)."""
    return np.full((size[1], size[0], 3), 20 * frame + 10, np.uint8)


def decode_flat(img: np.ndarray) -> int:
    return int(round((float(img.mean()) - 10) / 20))


def write_folder(folder: Path, images, ext: str = "png") -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for i, img in enumerate(images):
        assert cv2.imwrite(str(folder / f"{i:06d}.{ext}"), img)


def write_video(path: Path, images, fps: float = 25.0, fourcc: str = "MJPG") -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    h, w = images[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), fps, (w, h))
    assert writer.isOpened()
    for img in images:
        writer.write(img)
    writer.release()


def make_capture(root: Path, counts=(6, 6), sizes=None, kind: str = "png", n_background=3,
                 capture_toml: str | None = None) -> Path:
    """A capture with len(counts) cameras cam0, cam1, ... counts[c] frames each."""
    names = [f"cam{c}" for c in range(len(counts))]
    sizes = sizes or [SIZE] * len(counts)
    cams = []
    for c, name in enumerate(names):
        a = 2 * np.pi * c / len(names)
        eye = [4 * np.sin(a), 4 * np.cos(a), 1.5]
        cams.append(Camera.look_at(name, eye, [0, 0, 1], SIZE, fx=30.0))
    root.mkdir(parents=True, exist_ok=True)
    Rig(tuple(cams)).dump(root / "calibration.toml")
    for c, (name, n, size) in enumerate(zip(names, counts, sizes)):
        if kind == "png":
            write_folder(root / "videos" / name, [pattern(c, f, size) for f in range(n)])
        else:
            write_video(root / "videos" / f"{name}.{kind}", [flat(f, size) for f in range(n)],
                        fourcc="mp4v" if kind == "mp4" else "MJPG")
        write_folder(root / "background" / name,
                     [pattern(c, f, SIZE, kind=1) for f in range(n_background)])
    if capture_toml is not None:
        (root / "capture.toml").write_text(capture_toml)
    return root


@pytest.fixture(scope="session")
def png_capture(tmp_path_factory) -> Path:
    return make_capture(tmp_path_factory.mktemp("png") / "capture", counts=(6, 6, 6))


@pytest.fixture(scope="session")
def avi_capture(tmp_path_factory) -> Path:
    return make_capture(tmp_path_factory.mktemp("avi") / "capture", counts=(7, 7), kind="avi")


# -- opening and reading -----------------------------------------------------------------------

def test_image_capture_opens_with_defaults(png_capture):
    cap = Capture.open(png_capture)
    assert cap.camera_names == ("cam0", "cam1", "cam2") == cap.rig.names
    assert cap.frame_range == (0, 6) and cap.n_frames == 6
    assert cap.fps == IMAGE_FOLDER_FPS == 30.0
    assert cap.front_cameras == ("cam0", "cam1")
    assert cap.config == CaptureConfig()
    assert cap.offsets == {"cam0": 0, "cam1": 0, "cam2": 0}
    assert cap.body_path is None and cap.truth_path is None
    assert cap.video_source("cam1").size == SIZE and cap.video_source(1).fps is None


def test_png_frames_round_trip_exactly(png_capture):
    with Capture.open(png_capture) as cap:
        ks = []
        for k, images in cap.frames():
            ks.append(k)
            assert len(images) == 3
            for c, img in enumerate(images):
                assert img.dtype == np.uint8 and img.shape == (24, 32, 3)
                np.testing.assert_array_equal(img, pattern(c, k))
        assert ks == list(range(6))
        assert [k for k, _ in cap.frames(2, 4)] == [2, 3]
        np.testing.assert_array_equal(cap.frame(4)[2], pattern(2, 4))
        np.testing.assert_array_equal(cap.frame(1)[0], pattern(0, 1))


def test_frames_are_lazy_and_in_lockstep(png_capture, monkeypatch):
    loads = []
    original = ImageFolderSource._load

    def spy(self, i):
        loads.append((self.path.name, i))
        return original(self, i)

    monkeypatch.setattr(ImageFolderSource, "_load", spy)
    cap = Capture.open(png_capture)
    loads.clear()
    it = cap.frames()
    assert loads == []  # nothing read before the first next()
    next(it)
    assert loads == [("cam0", 0), ("cam1", 0), ("cam2", 0)]
    next(it)
    assert loads[3:] == [("cam0", 1), ("cam1", 1), ("cam2", 1)]
    it.close()


def test_frame_range_errors(png_capture):
    cap = Capture.open(png_capture)
    with pytest.raises(ValueError, match=r"frame 6 .*\[0, 6\)"):
        cap.frame(6)
    with pytest.raises(ValueError, match=r"\[0, 6\)"):
        cap.frames(0, 7)
    with pytest.raises(ValueError, match="cam9"):
        cap.background_source("cam9")


def test_background(png_capture):
    cap = Capture.open(png_capture)
    bg = list(cap.background("cam2"))
    assert len(bg) == 3
    np.testing.assert_array_equal(bg[1], pattern(2, 1, kind=1))
    all_frames = cap.background_frames(0)
    assert all_frames.shape == (3, 24, 32, 3) and all_frames.dtype == np.uint8
    two = cap.background_frames("cam0", max_frames=2)  # first and last
    np.testing.assert_array_equal(two, all_frames[[0, 2]])
    with pytest.raises(ValueError, match="max_frames"):
        cap.background_frames("cam0", max_frames=0)


def test_video_capture_avi(avi_capture):
    with Capture.open(avi_capture) as cap:
        assert cap.n_frames == 7 and cap.fps == pytest.approx(25.0)
        assert isinstance(cap.video_source(0), VideoFileSource)
        seen = [(k, [decode_flat(img) for img in imgs]) for k, imgs in cap.frames()]
        assert seen == [(k, [k, k]) for k in range(7)]
        assert [decode_flat(i) for i in cap.frame(5)] == [5, 5]
        assert [decode_flat(i) for i in cap.frame(2)] == [2, 2]  # seek backwards
        assert [k for k, _ in cap.frames(3, 5)] == [3, 4]
        assert decode_flat(next(cap.frames(4))[1][1]) == 4


def test_video_capture_mp4(tmp_path):
    root = make_capture(tmp_path / "c", counts=(5, 5), kind="mp4", capture_toml="fps = 50.0\n")
    cap = Capture.open(root)
    assert cap.fps == 50.0  # capture.toml wins over the videos' 25
    assert cap.video_source("cam0").path.name == "cam0.mp4"
    assert [decode_flat(imgs[1]) for _, imgs in cap.frames()] == [0, 1, 2, 3, 4]


def test_body_and_truth_paths(tmp_path):
    root = make_capture(tmp_path / "c", counts=(2, 2))
    (root / "body.toml").write_text("height = 1.75\n")
    (root / "truth").mkdir()
    cap = Capture.open(root)
    assert cap.body_path == root / "body.toml" and cap.truth_path == root / "truth"


# -- capture.toml ------------------------------------------------------------------------------

FULL_TOML = """
fps = 24
front_cameras = ["cam2", "cam0"]
[volume]
min = [-1, -2, 0]
max = [1.5, 2, 2.5]
voxels = 48
[sync]
offsets = { cam0 = 0, cam1 = 0, cam2 = 0 }
"""


def test_capture_toml_parsed(tmp_path):
    root = make_capture(tmp_path / "c", counts=(4, 4, 4), capture_toml=FULL_TOML)
    cap = Capture.open(root)
    cfg = cap.config
    assert cfg.fps == 24.0 and isinstance(cfg.fps, float) and cap.fps == 24.0
    assert cfg.front_cameras == ("cam2", "cam0") == cap.front_cameras
    assert cfg.volume_min == (-1.0, -2.0, 0.0) and cfg.volume_max == (1.5, 2.0, 2.5)
    assert cfg.voxels == 48 and cfg.sync_offsets == {"cam0": 0, "cam1": 0, "cam2": 0}
    # round trip through dump
    cfg.dump(tmp_path / "again.toml")
    assert CaptureConfig.load(tmp_path / "again.toml") == cfg


def test_config_defaults_in_one_place():
    cfg = CaptureConfig()
    assert cfg.fps is None and cfg.front_cameras is None and cfg.sync_offsets == {}
    assert cfg.volume_min == DEFAULT_VOLUME_MIN == (-1.25, -1.25, 0.0)
    assert cfg.volume_max == DEFAULT_VOLUME_MAX == (1.25, 1.25, 2.2)
    assert cfg.voxels == DEFAULT_VOXELS == 64
    assert CaptureConfig.from_dict({}) == cfg
    with pytest.raises(AttributeError):
        cfg.voxels = 3  # frozen
    with pytest.raises(TypeError):
        cfg.sync_offsets["cam0"] = 1  # read-only


def test_unknown_keys_warn(tmp_path):
    root = make_capture(tmp_path / "c", counts=(3, 3),
                        capture_toml="fsp = 30\n[volume]\nvoxel = 32\n")
    with pytest.warns(UserWarning) as record:
        cap = Capture.open(root)
    messages = [str(w.message) for w in record]
    assert any("capture.toml" in m and "'fsp'" in m for m in messages)
    assert any("'volume.voxel'" in m for m in messages)
    assert cap.config == CaptureConfig()


@pytest.mark.parametrize("text, key", [
    ("fps = -1", "fps"),
    ("fps = 'fast'", "fps"),
    ("front_cameras = ['cam0']", "front_cameras"),
    ("front_cameras = ['cam0', 'cam0']", "front_cameras"),
    ("front_cameras = ['cam0', 'cam7']", "front_cameras.*cam7"),
    ("[volume]\nmin = [1, 2]", "volume.min"),
    ("[volume]\nmax = [1, 2, 'x']", "volume.max"),
    ("[volume]\nmin = [0, 0, 0]\nmax = [1, 1, 0]", "volume: expected min < max"),
    ("[volume]\nvoxels = 1", "volume.voxels"),
    ("[volume]\nvoxels = 32.0", "volume.voxels"),
    ("volume = 3", "volume: expected a table"),
    ("[sync]\noffsets = { cam0 = 1.5 }", "sync.offsets"),
    ("[sync]\noffsets = { cam5 = 1 }", "sync.offsets.*cam5"),
    ("[sync]\noffsets = 2", "sync.offsets"),
])
def test_bad_capture_toml_raises_naming_key(tmp_path, text, key):
    root = make_capture(tmp_path / "c", counts=(3, 3), n_background=1,
                        capture_toml=text + "\n")
    with pytest.raises(ValueError, match=key) as info:
        Capture.open(root)
    assert "capture.toml" in str(info.value)


def test_bad_config_lists_all_problems(tmp_path):
    path = tmp_path / "capture.toml"
    path.write_text("fps = 0\n[volume]\nvoxels = 0\n")
    with pytest.raises(ValueError, match=r"capture.toml: fps: .*; volume.voxels"):
        CaptureConfig.load(path)


# -- sync offsets ------------------------------------------------------------------------------

def test_sync_offsets_overlap(tmp_path):
    toml = "[sync]\noffsets = { cam0 = 0, cam1 = -3, cam2 = 1 }\n"
    root = make_capture(tmp_path / "c", counts=(8, 6, 7), capture_toml=toml)
    cap = Capture.open(root)
    # first = max(0, 0, 3, -1) = 3; stop = min(8 - 0, 6 + 3, 7 - 1) = 6
    assert cap.frame_range == (3, 6) and cap.n_frames == 3
    offsets = (0, -3, 1)
    seen = []
    for k, images in cap.frames():
        seen.append(k)
        for c, img in enumerate(images):
            np.testing.assert_array_equal(img, pattern(c, k + offsets[c]))
    assert seen == [3, 4, 5]
    np.testing.assert_array_equal(cap.frame(4)[1], pattern(1, 1))
    with pytest.raises(ValueError, match="frame 2"):
        cap.frame(2)


def test_sync_offsets_without_overlap(tmp_path):
    toml = "[sync]\noffsets = { cam1 = 5 }\n"
    root = make_capture(tmp_path / "c", counts=(4, 4), capture_toml=toml)
    with pytest.raises(ValueError, match=r"no frame common.*cam0: 4, cam1: 4"):
        Capture.open(root)


# -- errors ------------------------------------------------------------------------------------

def test_missing_capture_and_calibration(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such capture folder"):
        Capture.open(tmp_path / "nowhere")
    root = make_capture(tmp_path / "c", counts=(2, 2))
    (root / "calibration.toml").unlink()
    with pytest.raises(FileNotFoundError, match="calibration.toml"):
        Capture.open(root)


def test_missing_video_for_one_camera(tmp_path):
    root = make_capture(tmp_path / "c", counts=(3, 3, 3))
    (root / "videos" / "cam1").rename(root / "videos" / "camX")
    with pytest.raises(FileNotFoundError) as info:
        Capture.open(root)
    msg = str(info.value)
    assert "camera cam1" in msg and str(root / "videos" / "cam1") in msg and "mp4|avi" in msg
    assert "holds: cam0, cam2, camX" in msg  # what the folder holds instead
    assert "camera cam0" not in msg and "camera cam2" not in msg


def test_missing_background(tmp_path):
    root = make_capture(tmp_path / "c", counts=(3, 3))
    for p in (root / "background" / "cam0").iterdir():
        p.unlink()
    (root / "background" / "cam0").rmdir()
    with pytest.raises(FileNotFoundError, match=r"camera cam0: .*background"):
        Capture.open(root)


def test_wrong_frame_size(tmp_path):
    root = make_capture(tmp_path / "c", counts=(3, 3), sizes=[SIZE, (30, 24)])
    with pytest.raises(ValueError) as info:
        Capture.open(root)
    msg = str(info.value)
    assert "camera cam1" in msg and str(root / "videos" / "cam1") in msg
    assert "30x24" in msg and "expected 32x24" in msg


def test_wrong_background_size(tmp_path):
    root = make_capture(tmp_path / "c", counts=(3, 3))
    write_folder(root / "background" / "cam1", [np.zeros((20, 32, 3), np.uint8)] * 3)
    with pytest.raises(ValueError, match=r"camera cam1: .*background.*32x20, expected 32x24"):
        Capture.open(root)


def test_mismatched_counts(tmp_path):
    root = make_capture(tmp_path / "c", counts=(6, 5, 6))
    with pytest.raises(ValueError, match=r"cam0: 6, cam1: 5, cam2: 6"):
        Capture.open(root)


def test_several_problems_reported_at_once(tmp_path):
    root = make_capture(tmp_path / "c", counts=(3, 3), sizes=[(30, 24), SIZE])
    (root / "background" / "cam1").rename(root / "background" / "old")
    with pytest.raises(ValueError) as info:
        Capture.open(root)
    msg = str(info.value)
    assert "2 problems" in msg and "30x24" in msg and "camera cam1" in msg


def test_corrupt_video(tmp_path):
    root = make_capture(tmp_path / "c", counts=(3, 3))
    folder = root / "videos" / "cam0"
    for p in folder.iterdir():
        p.unlink()
    folder.rmdir()
    bad = root / "videos" / "cam0.mp4"
    bad.write_bytes(np.random.default_rng(0).integers(0, 256, 5000, dtype=np.uint8).tobytes())
    with pytest.raises(ValueError, match="cannot decode") as info:
        Capture.open(root)
    assert str(bad) in str(info.value)
    with pytest.raises(ValueError, match="cannot decode"):
        open_source(bad)


def test_gap_in_numbering(tmp_path):
    root = make_capture(tmp_path / "c", counts=(5, 5))
    (root / "videos" / "cam1" / "000003.png").unlink()
    with pytest.raises(ValueError) as info:
        Capture.open(root)
    msg = str(info.value)
    assert str(root / "videos" / "cam1") in msg and "frame 3 is missing" in msg


def test_ambiguous_video_and_folder(tmp_path):
    root = make_capture(tmp_path / "c", counts=(3, 3))
    write_video(root / "videos" / "cam0.avi", [flat(i) for i in range(3)])
    with pytest.raises(ValueError, match="ambiguous") as info:
        Capture.open(root)
    assert "cam0.avi" in str(info.value) and str(root / "videos" / "cam0") in str(info.value)


def _bad_frame(root: Path, how: str, cam: str = "cam1", frame: int = 5) -> Path:
    """Spoil one later frame of a camera's PNG folder (the first frame stays good)."""
    path = root / "videos" / cam / f"{frame:06d}.png"
    if how == "garbage":
        path.write_bytes(np.random.default_rng(1).integers(0, 256, 3000, np.uint8).tobytes())
    elif how == "empty":
        path.write_bytes(b"")
    elif how == "truncated":
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    elif how == "size":
        assert cv2.imwrite(str(path), pattern(1, frame, (30, 24)))
    return path


@pytest.mark.parametrize("how, what", [
    ("garbage", "cannot decode"), ("empty", r"empty file \(0 bytes\)"),
    ("truncated", "cannot decode"),
    ("size", "frame size 30x24, expected 32x24 as the first frame"),
])
def test_later_bad_frame_refused_at_open(tmp_path, how, what):
    root = make_capture(tmp_path / "c", counts=(8, 8))
    bad = _bad_frame(root, how)
    with pytest.raises(ValueError) as info:
        Capture.open(root)
    msg = str(info.value)
    assert re.search(re.escape(f"camera cam1: {root / 'videos' / 'cam1'}: 1 of 8 images ")
                     + ".*" + re.escape(f"{bad} (frame 5): ") + what, msg), msg
    with pytest.raises(ValueError, match=re.escape(f"{bad} (frame 5)")):
        open_source(root / "videos" / "cam1")


def test_bad_frames_reported_with_other_problems(tmp_path):
    root = make_capture(tmp_path / "c", counts=(8, 8))
    _bad_frame(root, "garbage", "cam0", 3)
    _bad_frame(root, "size", "cam1", 7)
    (root / "background" / "cam1").rename(root / "background" / "old")
    with pytest.raises(ValueError) as info:
        Capture.open(root)
    msg = str(info.value)
    assert "3 problems" in msg and "000003.png (frame 3): cannot decode" in msg
    assert "000007.png (frame 7): frame size 30x24" in msg and "background" in msg


@pytest.mark.parametrize("progressive", [False, True])  # SOF0, SOF2
def test_wrong_size_jpeg_refused_at_open(tmp_path, progressive):
    params = [cv2.IMWRITE_JPEG_PROGRESSIVE, int(progressive)]
    folder = tmp_path / "seq"
    folder.mkdir()
    for i in range(6):
        size = (32, 20) if i == 4 else SIZE
        assert cv2.imwrite(str(folder / f"{i:06d}.jpg"), pattern(0, i, size), params)
    marker = b"\xff\xc2" if progressive else b"\xff\xc0"
    assert marker in (folder / "000004.jpg").read_bytes()
    with pytest.raises(ValueError, match=re.escape(
            f"{folder / '000004.jpg'} (frame 4): frame size 32x20, expected 32x24")):
        open_source(folder)
    (folder / "000004.jpg").write_bytes(b"\xff\xd8\xff\xe0" + bytes(100))  # no frame header
    with pytest.raises(ValueError, match=r"000004.jpg \(frame 4\): cannot decode"):
        open_source(folder)


def test_open_checks_headers_without_decoding(tmp_path, monkeypatch):
    # good files of every kind the header check reads: only the first image is decoded
    folder = tmp_path / "seq"
    folder.mkdir()
    img = pattern(0, 0)
    images = [img, cv2.cvtColor(img, cv2.COLOR_BGR2GRAY), cv2.cvtColor(img, cv2.COLOR_BGR2BGRA),
              img.astype(np.uint16) * 257, img, img, img]
    exts = ["png", "png", "png", "png", "jpg", "jpeg", "bmp"]
    for i, (im, ext) in enumerate(zip(images, exts)):
        assert cv2.imwrite(str(folder / f"{i:06d}.{ext}"), im)
    assert cv2.imwrite(str(folder / "000007.jpg"), img, [cv2.IMWRITE_JPEG_PROGRESSIVE, 1])
    calls = []
    real = cv2.imdecode
    monkeypatch.setattr(cv2, "imdecode", lambda *a: calls.append(1) or real(*a))
    src = open_source(folder)
    assert src.n_frames == 8 and src.size == SIZE and len(calls) == 1
    assert all(f.shape == (24, 32, 3) for f in src.iter_frames())


def test_only_png_and_jpeg_headers_are_verified(tmp_path):
    folder = tmp_path / "seq"
    write_folder(folder, [pattern(0, i) for i in range(3)], ext="bmp")
    (folder / "000002.bmp").write_bytes(b"not a bitmap")  # trusted until read
    src = open_source(folder)
    with pytest.raises(ValueError, match=r"000002.bmp \(frame 2\): cannot decode"):
        src.read(2)
    (folder / "000001.bmp").write_bytes(b"")
    with pytest.raises(ValueError, match=r"000001.bmp \(frame 1\): empty file"):
        open_source(folder)


def test_many_bad_frames_listed_briefly(tmp_path):
    folder = tmp_path / "seq"
    write_folder(folder, [pattern(0, i) for i in range(30)])
    for i in range(3, 30):
        (folder / f"{i:06d}.png").write_bytes(b"")
    with pytest.raises(ValueError) as info:
        open_source(folder)
    msg = str(info.value)
    assert msg.startswith(f"{folder}: 27 of 30 images will not decode or differ in size: ")
    assert "(frame 12): empty" in msg and "(frame 13)" not in msg and msg.endswith("17 more")


# -- capture/sources.py ----------------------------------------------------------------------------------

def test_image_folder_source_details(tmp_path):
    folder = tmp_path / "seq"
    folder.mkdir()
    grey = [np.full((24, 32), 10 * i, np.uint8) for i in range(11)]
    for i, img in enumerate(grey):  # unpadded names: numeric order, not text order
        cv2.imwrite(str(folder / f"{i}.png"), img)
    (folder / "notes.txt").write_text("ignored")
    (folder / ".DS_Store").write_bytes(b"\0")
    with open_source(tmp_path / "seq") as src:
        assert src.n_frames == 11 and src.size == (32, 24) and src.fps is None
        img = src.read(10)
        assert img.shape == (24, 32, 3) and (img == 100).all()  # grey -> BGR
        assert [int(f[0, 0, 0]) for f in src.iter_frames(8)] == [80, 90, 100]
        with pytest.raises(ValueError, match="frame 11"):
            src.read(11)
        with pytest.raises(ValueError, match=r"\[2, 12\)"):
            src.iter_frames(2, 12)


def test_image_folder_numbered_from_one_and_duplicates(tmp_path):
    write_folder(tmp_path / "a", [pattern(0, i) for i in range(3)])
    for i in (2, 1, 0):
        (tmp_path / "a" / f"{i:06d}.png").rename(tmp_path / "a" / f"{i + 1:06d}.png")
    src = open_source(tmp_path / "a")
    assert src.n_frames == 3
    np.testing.assert_array_equal(src.read(0), pattern(0, 0))
    cv2.imwrite(str(tmp_path / "a" / "1.jpg"), pattern(0, 0))
    with pytest.raises(ValueError, match="frame 1 twice"):
        open_source(tmp_path / "a")
    write_folder(tmp_path / "b", [pattern(0, i) for i in range(4)])
    for i in (0, 1):
        (tmp_path / "b" / f"{i:06d}.png").unlink()
    with pytest.raises(ValueError, match="frame 0 is missing"):
        open_source(tmp_path / "b")


def test_open_source_resolution(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"cam0.*mp4.*avi.*folder"):
        open_source(tmp_path / "cam0")
    write_video(tmp_path / "cam0.AVI", [flat(i) for i in range(4)])
    src = open_source(tmp_path / "cam0")
    assert src.path == tmp_path / "cam0.AVI" and src.n_frames == 4
    assert open_source(tmp_path / "cam0.AVI").n_frames == 4  # exact path
    cv2.imwrite(str(tmp_path / "bg.png"), pattern(0, 0))
    single = open_source(tmp_path / "bg")
    assert single.n_frames == 1
    np.testing.assert_array_equal(single.read(0), pattern(0, 0))
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="no image files"):
        open_source(tmp_path / "empty")


def test_video_ending_before_its_count(tmp_path):
    write_video(tmp_path / "v.avi", [flat(i) for i in range(4)])
    src = open_source(tmp_path / "v.avi")
    src.n_frames = 6  # as if the container announced more frames than it holds
    with pytest.raises(ValueError, match=r"v.avi: cannot decode frame 4"):
        list(src.iter_frames())
    with pytest.raises(ValueError, match="frame 5"):
        src.read(5)
    assert decode_flat(src.read(1)) == 1  # recovers after a failed read
    src.close()


def test_memory_stays_flat(tmp_path):
    size = (160, 120)
    root = tmp_path / "long"
    cams = [Camera.look_at(f"cam{c}", [4 * c - 2, 4, 1.5], [0, 0, 1], size, fx=100.0)
            for c in range(2)]
    root.mkdir()
    Rig(tuple(cams)).dump(root / "calibration.toml")
    for c in range(2):
        write_folder(root / "videos" / f"cam{c}", [pattern(c, f, size) for f in range(40)])
        write_folder(root / "background" / f"cam{c}", [pattern(c, 0, size)])
    cap = Capture.open(root)
    frame_set = 2 * size[0] * size[1] * 3  # bytes of one capture frame (both cameras)
    tracemalloc.start()
    try:
        total = 0
        for k, images in cap.frames():
            total += int(images[0][0, 0, 0])
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert cap.n_frames == 40
    assert peak < 4 * frame_set, f"peak {peak} bytes for 40 frames of {frame_set} bytes"


def test_no_warnings_on_clean_capture(png_capture):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Capture.open(png_capture)
