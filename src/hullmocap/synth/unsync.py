"""Unsynchronized copies of a synchronized synthetic capture (for testing ``hullmocap sync``):
each camera's image sequence cut at a known start, so that its frame offset is known exactly."""

from __future__ import annotations

import os
import shutil
from pathlib import Path


def unsynced_copy(base: str | os.PathLike, out: str | os.PathLike, offsets: dict[str, int],
                  lengths: dict[str, int], ref_start: int) -> Path:
    """Copy capture ``base`` (image folders) to ``out`` with camera c's video made of frames
    [ref_start - offsets[c], + lengths[c]) of the synchronized one, renumbered from 0: capture
    frame k (the reference's video frame k, base frame ref_start + k) is then c's video frame
    k + offsets[c]. Images are hard links where the file system allows. ``out`` must not exist;
    ValueError when a camera's frames fall outside ``base``'s."""
    base, out = Path(base), Path(out)
    for cam, offset in offsets.items():
        n = len(os.listdir(base / "videos" / cam))
        start = ref_start - offset
        if start < 0 or start + lengths[cam] > n:
            raise ValueError(f"camera {cam}: frames [{start}, {start + lengths[cam]}) are not all "
                             f"in {base / 'videos' / cam} ({n} frames)")
    out.mkdir(parents=True)
    for name in ("calibration.toml", "capture.toml"):
        shutil.copy(base / name, out / name)
    shutil.copytree(base / "background", out / "background", copy_function=_link)
    for cam, offset in offsets.items():
        start = ref_start - offset
        (out / "videos" / cam).mkdir(parents=True)
        for j in range(lengths[cam]):
            _link(base / "videos" / cam / f"{start + j:06d}.png", out / "videos" / cam / f"{j:06d}.png")
    return out


def _link(src: Path, dst: Path) -> None:
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)
