"""Calibrations in other tools' formats, read into a :class:`~hullmocap.camera.model.Rig`.

:func:`import_calibration` picks the reader by file type:

- ``.toml``: calibration.toml of anipose / aniposelib / Pose2Sim (or ours), through
  :meth:`hullmocap.camera.model.Rig.load`.
- ``.yml .yaml .xml .json``: OpenCV ``FileStorage`` intrinsics (:func:`read_opencv`): one camera
  (``camera_matrix`` / ``distortion_coefficients``, as OpenCV's calibration sample writes, or
  ``cameraMatrix``, ``K``, ...) or a stereo pair (``M1 D1 M2 D2``, with ``R T`` of camera 2 from
  camera 1 in the same or a second file, as OpenCV's stereo sample writes).
- ``_par.txt``: Middlebury multi-view stereo (:func:`read_middlebury`): a count line, then one
  line per image, ``name k11 .. k33 r11 .. r33 t1 t2 t3`` with ``P = K [R | t]`` mapping world
  to image (camera_from_world, as ours). No distortion; image sizes from the images beside the
  file.

Units: every translation is multiplied by ``units_scale`` (:func:`parse_units`: ``m``, ``cm``,
``mm`` or ``board:SQUARE_M`` for a calibration in board squares). The world is taken as the
file has it: a rig whose world is camera 1's frame is not re-aligned to Z up here.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any, Sequence

import cv2
import numpy as np

from hullmocap.validate import image_size

from .model import Camera, Rig

__all__ = ["import_calibration", "read_opencv", "read_middlebury", "parse_units"]

OPENCV_EXTENSIONS = (".yml", ".yaml", ".xml", ".json")
_K_KEYS = ("camera_matrix", "cameraMatrix", "Camera_Matrix", "CameraMatrix", "K", "M",
           "intrinsic", "intrinsics", "intrinsic_matrix", "mtx")
_D_KEYS = ("distortion_coefficients", "dist_coeffs", "distCoeffs", "Distortion_Coefficients",
           "DistortionCoefficients", "distortion", "dist", "D")
_PAIR_KEYS = (("M1", "D1", "M2", "D2"), ("K1", "D1", "K2", "D2"),
              ("cameraMatrix1", "distCoeffs1", "cameraMatrix2", "distCoeffs2"),
              ("camera_matrix_1", "distortion_coefficients_1", "camera_matrix_2",
               "distortion_coefficients_2"))
_SIZE_KEYS = ("image_size", "imageSize", "ImageSize", "size", "resolution", "img_size")
_WH_KEYS = (("image_width", "image_height"), ("imageWidth", "imageHeight"), ("width", "height"))
_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}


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
                raise ValueError(f"{path}: line {i}: cannot read {path.parent / name} for its size; "
                                 "pass size (--size WxH)")
            cam_size = (img.shape[1], img.shape[0])
        # the dino's rotations are orthonormal to 1.4e-6 only; the nearest rotation is used, so
        # P = K [R | t] agrees with the file's to about 1e-6 (relative), not better
        U, _, Vt = np.linalg.svd(R)
        R = U @ Vt
        cams.append(Camera(Path(name).stem, K, None, cam_size, R, t))
    return Rig(tuple(cams))


def parse_units(units: str | float) -> float:
    """Metres per unit of a calibration's translations: ``"m"`` 1, ``"cm"`` 0.01, ``"mm"`` 0.001,
    ``"board:SQUARE_M"`` the board's square size in metres (anipose's board units), or a
    positive number as is."""
    if isinstance(units, (int, float)) and not isinstance(units, bool):
        if not (np.isfinite(units) and units > 0):
            raise ValueError(f"units: expected a positive scale, got {units!r}")
        return float(units)
    if isinstance(units, str):
        u = units.strip().lower()
        if u in _UNITS:
            return _UNITS[u]
        m = re.fullmatch(r"board\s*:\s*([0-9.eE+-]+)", u)
        if m:
            try:
                v = float(m.group(1))
            except ValueError:
                v = float("nan")
            if np.isfinite(v) and 0 < v <= 1:
                return v
            raise ValueError(f"units: board:SQUARE_M takes the square size in metres (0 < "
                             f"SQUARE_M <= 1, e.g. board:0.025), got {units!r}")
    raise ValueError(f"units: expected m, cm, mm or board:SQUARE_M (e.g. board:0.025), got {units!r}")


def import_calibration(path: str | os.PathLike, units: str | float = "m", *,
                       size: tuple[int, int] | None = None, names: Sequence[str] | None = None,
                       extrinsics: str | os.PathLike | None = None) -> Rig:
    """Read another tool's calibration into a :class:`Rig`, choosing the reader by file type.

    Parameters
    ----------
    path : path
        ``.toml`` (anipose, aniposelib, Pose2Sim, ours), ``.yml .yaml .xml .json`` (OpenCV
        FileStorage intrinsics, :func:`read_opencv`), or a Middlebury ``_par.txt``.
    units : str or float
        Units of the file's translations (:func:`parse_units`); they are converted to metres.
    size : (width, height), optional
        Image size, for files that do not record it (OpenCV's stereo sample, Middlebury without
        its images); checked against the file where it does.
    names : sequence of str, optional
        New camera names, one per camera, in file order.
    extrinsics : path, optional
        OpenCV only: a second file holding ``R`` and ``T`` (camera 2 from camera 1).

    Floor alignment (a world that is camera 1's frame turned to Z up on the floor) is not done
    here; ``docs/calibration.md`` says what is and is not offered.

    Raises
    ------
    FileNotFoundError
        ``path`` (or ``extrinsics``) does not exist.
    ValueError
        An unknown file type, or a file that does not hold a calibration (naming file and key).
    """
    path = Path(path)
    scale = parse_units(units)
    ext = path.suffix.lower()
    if extrinsics is not None and ext not in OPENCV_EXTENSIONS:
        raise ValueError(f"extrinsics: only for OpenCV files ({' '.join(OPENCV_EXTENSIONS)}), "
                         f"not {path.name}")
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    if ext == ".toml":
        rig = Rig.load(path, units_scale=scale)
        if size is not None:
            size = image_size(size, "size")
            wrong = [f"{c.name} {c.width}x{c.height}" for c in rig if c.size != size]
            if wrong:
                raise ValueError(f"{path}: size {size[0]}x{size[1]} given, but the file says "
                                 + ", ".join(wrong))
    elif ext in OPENCV_EXTENSIONS:
        rig = read_opencv(path, size=size, extrinsics=extrinsics, units_scale=scale)
    elif path.name.lower().endswith("_par.txt") or ext == ".txt":
        rig = _scaled(read_middlebury(path, size=size), scale)
    else:
        raise ValueError(f"{path}: unknown calibration file type {ext or '(none)'!r}: expected "
                         ".toml (anipose, aniposelib, Pose2Sim), .yml/.yaml/.xml/.json (OpenCV) or "
                         "a Middlebury _par.txt")
    return _renamed(rig, names, path) if names is not None else rig


def _scaled(rig: Rig, scale: float) -> Rig:
    if scale == 1.0:
        return rig
    return Rig(tuple(Camera.from_rvec(c.name, c.K, c.dist, c.size, c.rvec, c.t_cam_world * scale)
                     for c in rig))


def _renamed(rig: Rig, names, path) -> Rig:
    if isinstance(names, str):
        names = [n.strip() for n in names.split(",")]
    names = list(names)
    if len(names) != len(rig):
        raise ValueError(f"names: {path} holds {len(rig)} cameras ({', '.join(rig.names)}), got "
                         f"{len(names)} names ({', '.join(map(str, names))})")
    return Rig(tuple(Camera.from_rvec(n, c.K, c.dist, c.size, c.rvec, c.t_cam_world)
                     for n, c in zip(names, rig)))


# ---------------------------------------------------------------- OpenCV FileStorage

def _open_storage(path: Path) -> dict[str, Any]:
    """The top-level entries of an OpenCV FileStorage file as numpy arrays / numbers / str."""
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    if path.stat().st_size == 0:
        raise ValueError(f"{path}: empty file")
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError) as exc:       # OpenCV 5 raises SystemError from cv2.error
        cause = exc.__cause__ if exc.__cause__ is not None else exc
        detail = str(cause).strip().splitlines()[-1] if str(cause).strip() else type(cause).__name__
        detail = detail.split("error: ")[-1]
        raise ValueError(f"{path}: not an OpenCV YAML/XML/JSON file ({detail})") from None
    try:
        if not fs.isOpened():
            raise ValueError(f"{path}: OpenCV cannot read it as YAML, XML or JSON")
        root = fs.root()
        if not root.isMap():
            raise ValueError(f"{path}: expected a map of named entries at the top level")
        return {k: _node(root.getNode(k)) for k in root.keys()}
    except cv2.error as exc:
        raise ValueError(f"{path}: cannot read ({str(exc).strip().splitlines()[-1]})") from None
    finally:
        fs.release()


def _node(n):
    if n.isInt():
        return int(n.real())
    if n.isReal():
        return float(n.real())
    if n.isString():
        return n.string()
    if n.isSeq():
        return [_node(n.at(i)) for i in range(n.size())]
    if n.isMap():
        try:
            m = n.mat()
        except cv2.error:
            m = None
        if m is not None:
            return np.asarray(m, dtype=np.float64)
        return {k: _node(n.getNode(k)) for k in n.keys()}
    return None


def _matrix(d, key, path, shape_ok, expected) -> np.ndarray:
    try:
        a = np.asarray(d[key], dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{path}: key {key!r}: expected {expected}, got {d[key]!r:.80}") from None
    if not shape_ok(a):
        raise ValueError(f"{path}: key {key!r}: expected {expected}, got shape {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"{path}: key {key!r}: non-finite values")
    return a


def _first(d, keys):
    return next((k for k in keys if k in d), None)


def _size_from(d, path, size) -> tuple[int, int] | None:
    found = None
    for wk, hk in _WH_KEYS:
        if wk in d and hk in d:
            found, where = (d[wk], d[hk]), f"keys {wk!r}, {hk!r}"
            break
    else:
        k = _first(d, _SIZE_KEYS)
        if k is not None:
            found, where = np.ravel(np.asarray(d[k], dtype=float)).tolist(), f"key {k!r}"
    if found is not None:
        try:
            found = image_size(found, f"{path}: {where}")
        except ValueError:
            raise ValueError(f"{path}: {where}: expected the image width and height in "
                             f"pixels, got {found!r}") from None
    if size is not None:
        size = image_size(size, "size")
        if found is not None and found != size:
            raise ValueError(f"{path}: size {size[0]}x{size[1]} given, but the file says "
                             f"{found[0]}x{found[1]} ({where})")
        return size
    return found


def read_opencv(path: str | os.PathLike, *, size: tuple[int, int] | None = None,
                names: Sequence[str] | None = None, extrinsics: str | os.PathLike | None = None,
                units_scale: float = 1.0) -> Rig:
    """A rig from an OpenCV FileStorage file (YAML, XML or JSON) of intrinsics.

    One camera: a camera matrix under ``camera_matrix`` (or ``cameraMatrix``, ``K``, ``M``, ...)
    and distortion under ``distortion_coefficients`` (or ``distCoeffs``, ``D``, ...; absent means
    none), identity pose, named after the file (``left_intrinsics``). A stereo pair: ``M1 D1
    M2 D2`` (or ``K1 ..``, ``cameraMatrix1 ..``), cameras ``<stem>_1`` and ``<stem>_2``;
    camera 1 at the identity, camera 2 at ``R`` (3x3 or a rotation vector) and ``T`` from this
    file or from ``extrinsics`` (``x_2 = R x_1 + T``, OpenCV's ``stereoCalibrate``), translations
    times ``units_scale``. Image size from ``image_width`` / ``image_height`` (or
    ``image_size``, ``imageSize``, ...) or ``size``; a file without one needs ``size``.
    """
    path = Path(path)
    d = _open_storage(path)
    if extrinsics is not None:
        ext = _open_storage(Path(extrinsics))
        if "R" not in ext or "T" not in ext:
            raise ValueError(f"{extrinsics}: expected keys 'R' and 'T' (camera 2 from camera 1), "
                             f"found {', '.join(ext) or 'none'}")
        d = {**d, "R": ext["R"], "T": ext["T"]}
    cam_size = _size_from(d, path, size)
    k3 = lambda a: a.shape == (3, 3)  # noqa: E731
    dn = lambda a: a.size in (0, 4, 5, 8, 12, 14)  # noqa: E731
    pair = next((keys for keys in _PAIR_KEYS if keys[0] in d and keys[2] in d), None)
    if pair is not None:
        Ks = [_matrix(d, pair[i], path, k3, "a 3x3 camera matrix") for i in (0, 2)]
        Ds = [_matrix(d, pair[i], path, dn, "4, 5, 8, 12 or 14 distortion coefficients").ravel()
              if pair[i] in d else None for i in (1, 3)]
        if "R" in d and "T" in d:
            R = _matrix(d, "R", path, lambda a: a.shape == (3, 3) or a.size == 3,
                        "a 3x3 rotation or a rotation vector")
            rvec = cv2.Rodrigues(R)[0].ravel() if R.shape == (3, 3) else R.ravel()
            T = _matrix(d, "T", path, lambda a: a.size == 3, "3 numbers").ravel() * units_scale
        elif "R" in d or "T" in d:
            raise ValueError(f"{path}: has {'R' if 'R' in d else 'T'} but not "
                             f"{'T' if 'R' in d else 'R'}: camera 2's pose needs both")
        else:
            raise ValueError(f"{path}: a stereo pair ({pair[0]}, {pair[2]}) without R and T: pass "
                             "the extrinsics file (--extrinsics extrinsics.yml)")
        poses = [(np.zeros(3), np.zeros(3)), (rvec, T)]
        default = [f"{path.stem}_1", f"{path.stem}_2"]
        mats = list(zip(Ks, Ds))
        labels = [pair[0], pair[2]]
    else:
        kk = _first(d, _K_KEYS)
        if kk is None:
            raise ValueError(f"{path}: no camera matrix: looked for the keys "
                             f"{', '.join(_K_KEYS)} and the pairs M1/M2, K1/K2, cameraMatrix1/2; "
                             f"the file has {', '.join(d) or 'no keys'}")
        K = _matrix(d, kk, path, k3, "a 3x3 camera matrix")
        dk = _first(d, _D_KEYS)
        D = (_matrix(d, dk, path, dn, "4, 5, 8, 12 or 14 distortion coefficients").ravel()
             if dk is not None else None)
        mats, poses, default, labels = [(K, D)], [(np.zeros(3), np.zeros(3))], [path.stem], [kk]
    if cam_size is None:
        raise ValueError(f"{path}: no image size in the file (looked for image_width and "
                         f"image_height, {', '.join(_SIZE_KEYS)}): pass size (--size WxH)")
    cams = []
    for (K, D), (rvec, t), name, label in zip(mats, poses, default, labels):
        try:
            cams.append(Camera.from_rvec(name, K, D, cam_size, rvec, t))
        except ValueError as exc:
            raise ValueError(f"{path}: key {label!r}: {exc}") from None
    rig = Rig(tuple(cams))
    return _renamed(rig, names, path) if names is not None else rig
