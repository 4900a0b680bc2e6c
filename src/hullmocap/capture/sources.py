"""Frame sources: a video file or a numbered image folder, read one frame at a time.

:func:`open_source` resolves ``<dir>/<cam>`` to a video ``<dir>/<cam>.mp4`` (``.avi``, ``.mov``,
``.mkv``), one image ``<dir>/<cam>.png`` (a one-frame source) or an image folder ``<dir>/<cam>/``
of ``000000.png``, ``000001.png``, ... Frames are ``(H, W, 3)`` uint8 BGR (greyscale converted);
nothing is cached, so memory stays flat however long the video.

Image folders: image files (.png .jpg .jpeg .bmp .tif .tiff, any case; not hidden) ordered by
the integer ending their name, other files ignored; numbering starts at 0 (or 1, as ffmpeg's
``%06d``) without gaps. Source frame ``i`` is the ``i``-th image.

Opening an image folder decodes its first image and checks every other one **without decoding
it** (docs/formats.md, section 3): an empty file is refused; a PNG's signature, IHDR
width and height and closing IEND chunk and a JPEG's frame header (SOF0/SOF1/SOF2 height and
width) are read and the size compared with the first image's. A file that looks like neither
(garbage under a .png name, a truncated PNG, an unusual JPEG coding) is decoded then, once.
Only PNG and JPEG headers are verified: a non-empty .bmp/.tif/.tiff is trusted until it is
read. Every problem is reported at open, naming file, frame and expected and found size.
"""

from __future__ import annotations

import glob
import os
import re
import struct
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

VIDEO_EXTENSIONS = (".mp4", ".avi", ".mov", ".mkv")
IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
_NUMBER = re.compile(r"(\d+)$")
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_IEND = b"\x00\x00\x00\x00IEND\xaeB`\x82"  # the last chunk of every PNG, 12 bytes
_JPEG_SOF = (0xC0, 0xC1, 0xC2)  # baseline, extended sequential, progressive (Huffman)
_MAX_LISTED = 10  # problems of one image folder listed in full


class FrameSource:
    """Base of the frame sources (context managers); :func:`open_source` opens one.

    ``path``: video file or image folder; ``n_frames`` (a video's announced count, checked while
    reading); ``size`` = ``(width, height)`` pixels, from the first frame at open; ``fps``: the
    video's, None for images."""

    fps: float | None = None

    def read(self, index: int) -> np.ndarray:
        """Frame ``index`` (random access): ``(H, W, 3)`` uint8 BGR."""
        return next(self.iter_frames(self._index(index), index + 1))

    def iter_frames(self, start: int = 0, stop: int | None = None) -> Iterator[np.ndarray]:
        """Generator of frames ``start .. stop-1`` (``stop`` None: to the end), in order; raises
        ValueError naming path and frame if one fails to decode or a video ends early."""
        start = _integer(start, f"{self.path}: start")
        stop = self.n_frames if stop is None else _integer(stop, f"{self.path}: stop")
        if not 0 <= start <= stop <= self.n_frames:
            raise ValueError(f"{self.path}: frames [{start}, {stop}) not in [0, {self.n_frames}]")
        return self._iter(start, stop)

    def close(self) -> None:
        """Release what the source holds open; it can still be read afterwards."""

    def __enter__(self) -> "FrameSource":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _index(self, index: int) -> int:
        if not 0 <= (index := _integer(index, f"{self.path}: frame index")) < self.n_frames:
            raise ValueError(f"{self.path}: frame {index} out of range [0, {self.n_frames})")
        return index

    def _checked(self, frame: np.ndarray | None, where: str) -> np.ndarray:
        if frame is None:
            raise ValueError(f"{where}: cannot decode")
        got = (frame.shape[1], frame.shape[0])
        if hasattr(self, "size") and got != self.size:
            raise ValueError(f"{where}: frame size {got[0]}x{got[1]}, expected "
                             f"{self.size[0]}x{self.size[1]} as the first frame")
        return frame


class ImageFolderSource(FrameSource):
    """Numbered images in a folder, or one image file (a one-frame source)."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self._files = _numbered_images(self.path) if self.path.is_dir() else [self.path]
        self.n_frames = len(self._files)
        self.size = tuple(self._load(0).shape[1::-1])
        problems = [p for i in range(1, self.n_frames)
                    if (p := _image_problem(self._files[i], f"{self._files[i]} (frame {i})",
                                            self.size))]
        if problems:
            more = len(problems) - _MAX_LISTED
            raise ValueError(f"{self.path}: {len(problems)} of {self.n_frames} images will not "
                             f"decode or differ in size: " + "; ".join(problems[:_MAX_LISTED])
                             + (f"; ... and {more} more" if more > 0 else ""))

    def _load(self, i: int) -> np.ndarray:
        return self._checked(_decode(self._files[i]), f"{self._files[i]} (frame {i})")

    def _iter(self, start: int, stop: int) -> Iterator[np.ndarray]:
        return (self._load(i) for i in range(start, stop))


class VideoFileSource(FrameSource):
    """A video file read through ``cv2.VideoCapture``. Each :meth:`iter_frames` opens its own
    reader (one seek, then sequential reads), so iterations and :meth:`read` do not disturb each
    other; :meth:`read` keeps one reader open until :meth:`close`."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"{self.path}: no such video file")
        cap = self._open()
        try:
            ok, first = cap.read()
            if not ok or first is None:
                raise ValueError(f"{self.path}: cannot decode the first frame")
            self.size = (first.shape[1], first.shape[0])
            fps = cap.get(cv2.CAP_PROP_FPS)  # 0 or NaN when the container has none
            self.fps = float(fps) if np.isfinite(fps) and fps > 0 else None
            self.n_frames = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
            if self.n_frames <= 0:  # a container without a count: count by decoding
                self.n_frames = 1 + sum(1 for _ in iter(cap.grab, False))
        finally:
            cap.release()
        self._cap, self._next = None, 0  # read()'s reader and the frame it reads next

    def _open(self) -> cv2.VideoCapture:
        cap = cv2.VideoCapture(str(self.path))
        if not cap.isOpened():
            cap.release()
            raise ValueError(f"{self.path}: cannot decode (not a video OpenCV can open)")
        return cap

    def _grab(self, cap: cv2.VideoCapture, i: int) -> np.ndarray:
        ok, frame = cap.read()
        if not ok or frame is None:
            raise ValueError(f"{self.path}: cannot decode frame {i} (the video announces "
                             f"{self.n_frames} frames)")
        return self._checked(frame, f"{self.path} frame {i}")

    def read(self, index: int) -> np.ndarray:
        index = self._index(index)
        if self._cap is None:
            self._cap, self._next = self._open(), 0
        if index != self._next:
            self._cap.set(cv2.CAP_PROP_POS_FRAMES, index)
        self._next = -1  # position unknown if decoding fails
        frame, self._next = self._grab(self._cap, index), index + 1
        return frame

    def _iter(self, start: int, stop: int) -> Iterator[np.ndarray]:
        cap = self._open()
        try:
            cap.set(cv2.CAP_PROP_POS_FRAMES, start)
            for i in range(start, stop):
                yield self._grab(cap, i)
        finally:
            cap.release()

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None


def open_source(path: str | os.PathLike) -> FrameSource:
    """Open ``path`` exactly, or ``path`` + a video/image extension, or the folder ``path/``.

    Raises FileNotFoundError listing what was looked for when none exists; ValueError when
    several exist (ambiguous), a folder's numbering has a gap, or the first frame will not
    decode (naming the file)."""
    path = Path(path)
    exts = VIDEO_EXTENSIONS + IMAGE_EXTENSIONS
    found = sorted(p for p in path.parent.glob(glob.escape(path.name) + ".*")
                   if p.is_file() and p.stem == path.name and p.suffix.lower() in exts)
    found = [path] if path.is_file() else found + ([path] if path.is_dir() else [])
    if not found:
        raise FileNotFoundError(f"{path}: no video or images: looked for {path}.{{"
                                + "|".join(e[1:] for e in exts) + f"}} and the folder {path}/")
    if len(found) > 1:
        raise ValueError(f"{path}: ambiguous, several sources: " + ", ".join(map(str, found)))
    images = found[0].is_dir() or found[0].suffix.lower() in IMAGE_EXTENSIONS
    return (ImageFolderSource if images else VideoFileSource)(found[0])


def _numbered_images(folder: Path) -> list[Path]:
    numbered: dict[int, Path] = {}
    for p in folder.iterdir():
        if p.name.startswith(".") or p.suffix.lower() not in IMAGE_EXTENSIONS or not p.is_file():
            continue
        if (m := _NUMBER.search(p.stem)) is None:
            raise ValueError(f"{folder}: image {p.name} has no frame number ending its name")
        if (n := int(m.group(1))) in numbered:
            raise ValueError(f"{folder}: frame {n} twice: {numbered[n].name} and {p.name}")
        numbered[n] = p
    if not numbered:
        raise ValueError(f"{folder}: no image files ({' '.join(IMAGE_EXTENSIONS)})")
    first, last = min(numbered), max(numbered)
    gaps = [0] if first > 1 else [n for n in range(first, last) if n not in numbered]
    if gaps:
        raise ValueError(f"{folder}: gap in the numbering, frame {gaps[0]} is missing "
                         f"({len(numbered)} images numbered {first}..{last}; expected 0 or 1..)")
    return [numbered[n] for n in range(first, last + 1)]


def _decode(file: Path) -> np.ndarray | None:
    """The image as ``(H, W, 3)`` uint8 BGR (grey, alpha, 16-bit converted); None if it will not
    decode. ``np.fromfile`` + ``imdecode``, so that non-ASCII paths work."""
    data = np.fromfile(file, dtype=np.uint8)
    return cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None


def _image_problem(file: Path, where: str, size: tuple[int, int]) -> str | None:
    """Why ``file`` cannot be a frame of ``size`` = (width, height), or None; cheap (see the
    module docstring): headers only, except for files that look like no PNG or JPEG."""
    try:
        with open(file, "rb") as f:
            head = f.read(32)
            if not head:
                return f"{where}: empty file (0 bytes)"
            if head.startswith(_PNG_SIGNATURE):
                got = _png_size(f, head)
            elif head.startswith(b"\xff\xd8\xff"):
                got = _jpeg_size(f)
            elif file.suffix.lower() in (".bmp", ".tif", ".tiff"):
                return None  # not verified before it is read
            else:
                got = None
    except OSError as exc:
        return f"{where}: cannot read ({exc.strerror or exc})"
    if got is None:  # not conclusive from the header: decode this one
        if (img := _decode(file)) is None:
            return f"{where}: cannot decode"
        got = (img.shape[1], img.shape[0])
    if got != tuple(size):
        return (f"{where}: frame size {got[0]}x{got[1]}, expected {size[0]}x{size[1]} as the "
                f"first frame")
    return None


def image_header_size(f, head: bytes) -> tuple[int, int] | None:
    """(width, height) of an open PNG or JPEG file ``f`` from its header, whose first 32 bytes
    are ``head``; None for other files or when the header does not tell."""
    if head.startswith(_PNG_SIGNATURE):
        return _png_size(f, head)
    if head.startswith(b"\xff\xd8\xff"):
        return _jpeg_size(f)
    return None


def _png_size(f, head: bytes) -> tuple[int, int] | None:
    """(width, height) from the IHDR chunk (bytes 16-24, big-endian); None unless the header is
    well-formed and the file ends with the IEND chunk (else it may be truncated)."""
    if len(head) < 24 or head[12:16] != b"IHDR":
        return None
    width, height = struct.unpack(">II", head[16:24])
    f.seek(-len(_PNG_IEND), os.SEEK_END)
    return (width, height) if width and height and f.read() == _PNG_IEND else None


def _jpeg_size(f) -> tuple[int, int] | None:
    """(width, height) from the first SOF0/1/2 segment, walking the markers from byte 2 and
    seeking over segments; None at another SOFn, a scan before any frame header, or bad data."""
    f.seek(2)
    while True:
        marker = f.read(2)
        while marker[:1] == b"\xff" and marker[1:] == b"\xff":  # fill bytes
            marker = b"\xff" + f.read(1)
        if len(marker) < 2 or marker[0] != 0xFF:
            return None
        kind = marker[1]
        if kind == 0x01 or 0xD0 <= kind <= 0xD7:  # TEM, RSTn: no length
            continue
        if kind in (0xD8, 0xD9, 0xDA) or len(seg := f.read(2)) < 2:  # SOI, EOI, SOS
            return None
        length = struct.unpack(">H", seg)[0]
        if kind in _JPEG_SOF:
            body = f.read(5)  # precision, height, width
            if length < 7 or len(body) < 5:
                return None
            height, width = struct.unpack(">HH", body[1:])
            return (width, height) if width and height else None
        if 0xC0 <= kind <= 0xCF and kind not in (0xC4, 0xC8, 0xCC):
            return None  # another coding (lossless, arithmetic): leave it to the decoder
        if length < 2:
            return None
        f.seek(length - 2, os.SEEK_CUR)


def is_integer(value) -> bool:
    """True for a Python or numpy integer, False for bool and everything else."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _integer(value, what: str) -> int:
    if not is_integer(value):
        raise ValueError(f"{what} must be an integer, got {value!r}")
    return int(value)
