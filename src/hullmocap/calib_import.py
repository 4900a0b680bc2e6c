"""Calibrations in other tools' formats, read into a :class:`~hullmocap.camera.Rig`.

- Middlebury multi-view stereo ``*_par.txt``: a count line, then one line per image,
  ``name k11 .. k33 r11 .. r33 t1 t2 t3`` with ``P = K [R | t]`` mapping world to image
  (camera_from_world, as ours). No distortion; image sizes from the images beside the file.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from .camera import Camera, Rig


def read_middlebury(path: str | os.PathLike, size: tuple[int, int] | None = None) -> Rig:
    """The rig of a Middlebury ``_par.txt``; cameras are named after their image files' stems.

    ``size`` (width, height) for every camera; by default read from each image beside the file.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    lines = [ln.split() for ln in path.read_text().splitlines() if ln.strip()]
    if not lines or len(lines[0]) != 1 or not lines[0][0].isdigit():
        raise ValueError(f"{path}: line 1: expected the number of images, got {' '.join(lines[0]) if lines else 'nothing'}")
    n = int(lines[0][0])
    if len(lines) - 1 != n:
        raise ValueError(f"{path}: says {n} images but has {len(lines) - 1} camera lines")
    cams = []
    for i, words in enumerate(lines[1:], start=2):
        if len(words) != 22:
            raise ValueError(f"{path}: line {i}: expected an image name and 21 numbers, got {len(words)} fields")
        name = words[0]
        try:
            v = np.array([float(w) for w in words[1:]])
        except ValueError:
            raise ValueError(f"{path}: line {i}: not all of the 21 values are numbers") from None
        K, R, t = v[:9].reshape(3, 3), v[9:18].reshape(3, 3), v[18:]
        cam_size = size
        if cam_size is None:
            img = cv2.imread(str(path.parent / name), cv2.IMREAD_UNCHANGED)
            if img is None:
                raise ValueError(f"{path}: line {i}: cannot read {path.parent / name} for its size; pass size=")
            cam_size = (img.shape[1], img.shape[0])
        # the files' rotations are orthonormal to ~1e-9; re-orthonormalize so Camera accepts them
        U, _, Vt = np.linalg.svd(R)
        R = U @ Vt
        cams.append(Camera(Path(name).stem, K, None, cam_size, R, t))
    return Rig(tuple(cams))
