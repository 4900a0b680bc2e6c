"""H.264 MP4 files that play in a browser, written and probed through PyAV.

Browsers play H.264 in MP4 only with 4:2:0 chroma (``yuv420p``), which needs even frame sizes;
the index (``moov``) goes before the data (``+faststart``) so that playback starts before the
whole file has arrived. OpenCV's own ``VideoWriter`` cannot write this (its wheels carry no
H.264 encoder); PyAV's wheels carry FFmpeg with libx264.

The file is written beside its final path under a temporary name and renamed when closed, so a
reader never sees half a video and an error leaves no file behind.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

from hullmocap.validate import positive


def _av():
    try:
        import av
    except ImportError as exc:  # pragma: no cover - av is a dependency
        raise ImportError("writing MP4 videos needs PyAV: pip install av") from exc
    return av


class VideoWriter:
    """Write frames ``(H, W, 3)`` uint8 BGR to an H.264 MP4 (yuv420p) at ``fps``.

    Use as a context manager; the file appears at ``path`` on a clean exit only. Every frame
    must have the size of the first; an odd width or height is padded by one black column or
    row (right, bottom). ``crf`` is libx264's quality (lower: better and larger; 23 default);
    ``preset`` its speed (``veryfast``: docs/report.md, "Why these settings").

    >>> with VideoWriter("out.mp4", fps=30) as w:      # doctest: +SKIP
    ...     w.write(image)
    """

    def __init__(self, path: str | os.PathLike, fps: float, crf: int = 23, preset: str = "veryfast"):
        self.path = Path(path)
        if self.path.suffix.lower() != ".mp4":
            raise ValueError(f"path: expected a .mp4 file name, got {self.path}")
        self.fps = positive(fps, "fps")
        if isinstance(crf, bool) or not isinstance(crf, (int, np.integer)) or not 0 <= crf <= 51:
            raise ValueError(f"crf: expected an integer in [0, 51], got {crf!r}")
        self.crf, self.preset = int(crf), preset
        self.frames = 0
        self._size: tuple[int, int] | None = None
        self._container = self._stream = self._tmp = None

    def __enter__(self) -> "VideoWriter":
        av = _av()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.stem}.", suffix=".mp4", dir=self.path.parent)
        os.close(fd)
        self._tmp = Path(tmp)
        self._container = av.open(str(self._tmp), mode="w", format="mp4",
                                  options={"movflags": "+faststart"})
        return self

    def write(self, image: np.ndarray) -> None:
        """Append one frame, ``image`` (H, W, 3) uint8 BGR."""
        if self._container is None:
            raise ValueError(f"{self.path}: write() outside the writer's with block")
        img = np.asarray(image)
        if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
            raise ValueError(f"{self.path}: frame {self.frames}: expected an (H, W, 3) uint8 "
                             f"BGR image, got {img.dtype} {img.shape}")
        h, w = img.shape[:2]
        if self._size is None:
            self._size = (w, h)
            self._stream = self._open_stream(w + w % 2, h + h % 2)
        elif self._size != (w, h):
            raise ValueError(f"{self.path}: frame {self.frames}: size {w}x{h} differs from the "
                             f"first frame's {self._size[0]}x{self._size[1]}")
        if w % 2 or h % 2:
            img = np.pad(img, ((0, h % 2), (0, w % 2), (0, 0)))
        av = _av()
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(img), format="bgr24")
        frame.pts = self.frames
        for packet in self._stream.encode(frame):
            self._container.mux(packet)
        self.frames += 1

    def _open_stream(self, w: int, h: int):
        rate = Fraction(self.fps).limit_denominator(1001)
        stream = self._container.add_stream("libx264", rate=rate)
        stream.width, stream.height, stream.pix_fmt = w, h, "yuv420p"
        stream.time_base = 1 / rate
        stream.options = {"crf": str(self.crf), "preset": self.preset}
        return stream

    def __exit__(self, exc_type, exc, tb) -> None:
        container, self._container = self._container, None
        try:
            if exc_type is None:
                if self._stream is None:
                    raise ValueError(f"{self.path}: no frames written")
                for packet in self._stream.encode():
                    container.mux(packet)
            container.close()
            if exc_type is None:
                umask = os.umask(0)
                os.umask(umask)
                os.chmod(self._tmp, 0o666 & ~umask)       # mkstemp made it 0600
                os.replace(self._tmp, self.path)
        except BaseException:
            self._tmp.unlink(missing_ok=True)
            raise
        if exc_type is not None:
            self._tmp.unlink(missing_ok=True)


@dataclass(frozen=True)
class VideoInfo:
    """What :func:`probe_video` found: ``codec`` (FFmpeg's name, e.g. ``"h264"``),
    ``profile``, ``pix_fmt``, ``width`` and ``height`` pixels, ``frames`` decoded, ``fps``,
    ``format`` (container names, e.g. ``"mov,mp4,m4a,3gp,3g2,mj2"``)."""

    codec: str
    profile: str | None
    pix_fmt: str
    width: int
    height: int
    frames: int
    fps: float
    format: str


def probe_video(path: str | os.PathLike) -> VideoInfo:
    """Open ``path`` and decode every frame of its first video stream (PyAV)."""
    av = _av()
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such video")
    try:
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            n = sum(1 for _ in container.decode(stream))
            ctx = stream.codec_context
            return VideoInfo(ctx.name, ctx.profile, str(ctx.pix_fmt), ctx.width, ctx.height, n,
                             float(stream.average_rate or 0), container.format.name)
    except (av.FFmpegError, IndexError) as exc:
        raise ValueError(f"{path}: not a readable video: {exc}") from None
