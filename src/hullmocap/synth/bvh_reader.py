"""BVH (Biovision Hierarchy) motion files: reader and forward kinematics.

Hand-written: no well-kept, dependency-free PyPI reader parses robustly *and* gives vectorized
forward kinematics, and the format is small. Everything stays in the **file's** units and axes
(CMU units, centimetres, ...; usually Y up), raw rotations in degrees; conversion to the project
world (Z up, metres, ``docs/conventions.md``) is another module's job.

Semantics (standard BVH, as Blender and bvh-toolbox read it): a joint's local transform is
``Translate(t) @ R``. ``t`` is the joint's OFFSET, except that on each axis with a position
channel (Xposition/Yposition/Zposition) the channel value **replaces** the offset on that axis
(it is not added to it: a root with ``OFFSET 0 103.511 0`` and ``Yposition 103.511`` stands at
y = 103.511); axes without a position channel keep the offset. ``R`` is the product
of elementary rotations in the order the channels are listed (intrinsic:
``Zrotation Xrotation Yrotation`` gives ``R = Rz(a) @ Rx(b) @ Ry(c)``, i.e. scipy's
``from_euler("ZXY", ...)``). World frame = ``parent_world @ local``. End sites are channel-less
joints named ``f"{parent}_End"`` (``_End1``, ``_End2``, ... for further end sites of one parent).
Frame numbers in error messages are 0-based, line numbers 1-based.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hullmocap.validate import as_array, positive

__all__ = ["BvhJoint", "BvhMotion", "read_bvh", "parse_bvh"]

_CHANNELS = {f"{a}{k}".lower(): f"{a}{k}" for a in "XYZ" for k in ("position", "rotation")}


@dataclass(frozen=True, eq=False)
class BvhJoint:
    """One joint or end site of a BVH hierarchy.

    Attributes
    ----------
    name : str
        Name from the file; end sites are ``f"{parent}_End"`` (then ``_End1``, ...).
    parent : int
        Index of the parent in ``BvhMotion.joints``; -1 for a root.
    offset : (3,) float array, file units
        Offset from the parent joint, in the parent's frame.
    channels : tuple of str
        In file order, e.g. ``("Zrotation", "Xrotation", "Yrotation")``; ``()`` for end sites.
    is_end : bool
    """

    name: str
    parent: int
    offset: np.ndarray
    channels: tuple[str, ...]
    is_end: bool


@dataclass(frozen=True, eq=False)
class BvhMotion:
    """A parsed BVH file: hierarchy and raw per-frame channel values.

    Attributes
    ----------
    joints : tuple of BvhJoint
        J joints and end sites in depth-first file order, every parent before its children.
    frame_time : float
        Seconds between frames.
    channels : (F, C) float array
        Raw values: positions in file units, rotations in degrees; columns follow the joints'
        ``channels``, joint after joint.
    source : str
        File path, or ``"<string>"``.
    """

    joints: tuple[BvhJoint, ...]
    frame_time: float
    channels: np.ndarray
    source: str = "<string>"

    def __post_init__(self):
        total = sum(len(j.channels) for j in self.joints)
        ch = as_array(self.channels, f"{self.source}: channels", (None, total)).copy()
        ch.setflags(write=False)
        object.__setattr__(self, "channels", ch)
        object.__setattr__(self, "frame_time", positive(self.frame_time, "frame_time"))

    @property
    def names(self) -> tuple[str, ...]:
        """Joint names in joint order, end sites included."""
        return tuple(j.name for j in self.joints)

    @property
    def n_frames(self) -> int:
        """Number of frames F."""
        return self.channels.shape[0]

    @property
    def fps(self) -> float:
        """Frames per second, ``1 / frame_time``."""
        return 1.0 / self.frame_time

    def index(self, name: str) -> int:
        """Index of the joint called ``name`` (case-insensitive); KeyError listing names if none."""
        for i, j in enumerate(self.joints):
            if j.name.lower() == name.lower():
                return i
        raise KeyError(f"{self.source}: no joint named {name!r}; "
                       f"joints are {', '.join(self.names)}")

    def world_transforms(self, frames=None) -> np.ndarray:
        """World frame of every joint (``world_from_joint``) as 4x4 matrices.

        Parameters
        ----------
        frames : None, int, slice or sequence of int
            Frames to compute; None = all. An int gives F = 1 (the axis is kept).

        Returns
        -------
        (F, J, 4, 4) float array
            Rotation and translation in file units and file axes.
        """
        try:
            idx = np.arange(self.n_frames) if frames is None else \
                np.atleast_1d(np.arange(self.n_frames)[frames]).ravel()
        except (IndexError, TypeError, ValueError) as exc:
            raise ValueError(f"frames: expected None, an int, a slice or indices into "
                             f"{self.n_frames} frames, got {frames!r}") from exc
        vals, n, nj = self.channels[idx], len(idx), len(self.joints)
        rot, pos, c0 = np.empty((n, nj, 3, 3)), np.empty((n, nj, 3)), 0
        for k, j in enumerate(self.joints):
            t = np.tile(j.offset, (n, 1))
            r = np.broadcast_to(np.eye(3), (n, 3, 3))
            for m, ch in enumerate(j.channels):
                axis = "XYZ".index(ch[0])
                if ch.endswith("position"):  # replaces the offset on this axis
                    t[:, axis] = vals[:, c0 + m]
                else:
                    r = r @ _elementary(axis, np.radians(vals[:, c0 + m]))
            pr, pt = (np.eye(3), 0.0) if j.parent < 0 else (rot[:, j.parent], pos[:, j.parent])
            rot[:, k], pos[:, k] = pr @ r, pt + np.einsum("...ij,...j->...i", pr, t)
            c0 += len(j.channels)
        out = np.zeros((n, nj, 4, 4))
        out[..., :3, :3], out[..., :3, 3], out[..., 3, 3] = rot, pos, 1.0
        return out

    def positions(self, frames=None) -> np.ndarray:
        """(F, J, 3) world positions of joints and end sites, file units and axes.

        ``world_transforms(frames)[..., :3, 3]``; ``frames`` as in :meth:`world_transforms`.
        """
        return self.world_transforms(frames)[..., :3, 3]


def _elementary(axis: int, a: np.ndarray) -> np.ndarray:
    """(F, 3, 3) rotations by angles ``a`` (F,) in radians about axis 0 = X, 1 = Y, 2 = Z."""
    c, s = np.cos(a), np.sin(a)
    m = np.zeros((len(a), 3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m[:, axis, axis] = 1.0
    m[:, i, i], m[:, j, j], m[:, i, j], m[:, j, i] = c, c, -s, s
    return m


def read_bvh(path: str | os.PathLike) -> BvhMotion:
    """Read a BVH file (see :func:`parse_bvh`); FileNotFoundError naming it if it does not exist."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such BVH file")
    return parse_bvh(path.read_text(encoding="utf-8", errors="replace"), source=str(path))


def parse_bvh(text: str, source: str = "<string>") -> BvhMotion:
    """Parse BVH text: any whitespace, CRLF or LF line ends, several end sites per joint.

    Raises
    ------
    ValueError
        Naming ``source``, the line (and frame) and what was expected: empty text, missing braces,
        unknown channel, non-numeric value, wrong number of values in a frame, truncated data.
    """
    lines, toks, motion = text.splitlines(), [], None
    for ln, line in enumerate(lines, 1):
        words = line.split()
        if words and words[0].upper() == "MOTION":
            motion = ln
            break
        toks.extend((w, ln) for w in words)
    joints = _hierarchy(toks, source, (motion, "MOTION") if motion else (len(lines), "end of file"))
    if motion is None:
        raise ValueError(f"{source}: line {len(lines)}: expected MOTION, got end of file")
    total = sum(len(j.channels) for j in joints)
    body = [(ln, t.split()) for ln, t in enumerate(lines[motion:], motion + 1) if t.strip()]
    header = []
    for (ln, words), key in zip(body[:2] + [(len(lines), [])] * 2, ("Frames", "Frame Time")):
        head, _, value = " ".join(words).partition(":")
        if head.strip().lower() != key.lower() or not value.strip():
            got = " ".join(words) or "end of file"
            raise ValueError(f"{source}: line {ln}: expected '{key}: <number>', got {got!r}")
        header.append(_number(value.strip(), ln, source, key))
    (n, frame_time), rows = header, body[2:]
    if n < 0 or n != int(n) or frame_time <= 0:
        raise ValueError(f"{source}: line {body[0][0]}: expected a whole Frames >= 0 and a "
                         f"Frame Time > 0, got {n} and {frame_time}")
    if len(rows) != n and total:
        where = len(lines) if len(rows) < n else rows[int(n)][0]
        raise ValueError(f"{source}: line {where}: {'truncated' if len(rows) < n else 'extra'} "
                         f"motion data: expected {int(n)} frames (header), found {len(rows)}")
    data = np.zeros((int(n), total))
    for f, (ln, words) in enumerate(rows):
        if len(words) != total:
            raise ValueError(f"{source}: line {ln} (frame {f}): expected {total} values, "
                             f"got {len(words)}")
        try:
            data[f] = np.array(words, dtype=np.float64)
        except ValueError:
            data[f] = np.nan
        if not np.all(np.isfinite(data[f])):  # find and name the bad value
            data[f] = [_number(w, ln, source, f"frame {f}") for w in words]
    return BvhMotion(joints=joints, frame_time=frame_time, channels=data, source=source)


def _number(word: str, ln: int, source: str, what: str) -> float:
    try:
        v = float(word)
    except ValueError:
        v = math.nan
    if not math.isfinite(v):
        raise ValueError(f"{source}: line {ln}: expected a finite number in {what}, got {word!r}")
    return v


def _hierarchy(toks: list[tuple[str, int]], source: str, stop: tuple[int, str]
               ) -> tuple[BvhJoint, ...]:
    """Parse HIERARCHY (token, line) pairs into joints; ``stop``: (line, what follows them)."""
    joints: list[dict] = []
    pos = 0

    def peek() -> str:
        return toks[pos][0].upper() if pos < len(toks) else ""

    def take(expected: str, word: str | None = None) -> tuple[str, int]:
        nonlocal pos
        tok, ln = toks[pos] if pos < len(toks) else (None, max(stop[0], 1))
        if tok is None or (word and tok.upper() != word):
            got = stop[1] if tok is None else repr(tok)
            raise ValueError(f"{source}: line {ln}: expected {expected}, got {got}")
        pos += 1
        return tok, ln

    def node(parent: int, name: str, end: bool) -> None:
        take(f"'{{' opening {name}", "{")
        take(f"OFFSET in {name}", "OFFSET")
        offset = [_number(*take(f"3 OFFSET values in {name}"), source, f"OFFSET of {name}")
                  for _ in range(3)]
        chans = []
        if not end and peek() == "CHANNELS":
            take("CHANNELS")
            count, ln = take(f"a channel count in {name}")
            if not count.isdigit():
                raise ValueError(f"{source}: line {ln}: expected a channel count in {name}, "
                                 f"got {count!r}")
            for _ in range(int(count)):
                tok, ln = take(f"{count} channel names in {name}")
                if tok.lower() not in _CHANNELS:
                    raise ValueError(f"{source}: line {ln}: unknown channel {tok!r} in {name}, "
                                     f"expected one of {', '.join(_CHANNELS.values())}")
                chans.append(_CHANNELS[tok.lower()])
        me = len(joints)
        joints.append(dict(name=name, parent=parent, offset=offset, channels=tuple(chans), end=end))
        while not end and peek() in ("JOINT", "END"):
            if take("JOINT or End")[0].upper() == "JOINT":
                node(me, take(f"a joint name in {name}")[0], False)
            else:
                take("'Site' after 'End'", "SITE")
                node(me, f"End Site of {name}", True)
        take(f"'}}' closing {name}" if end else f"JOINT, End Site or '}}' closing {name}", "}")

    take("HIERARCHY", "HIERARCHY")
    while not joints or peek() == "ROOT":
        take("ROOT", "ROOT")
        node(-1, take("a root name")[0], False)
    if pos < len(toks):
        take("ROOT or MOTION after the hierarchy", "MOTION")
    names = [j["name"].lower() for j in joints if not j["end"]]
    if len(set(names)) < len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise ValueError(f"{source}: joint names appear twice (case-insensitive): {', '.join(dup)}")
    seen, out = set(names), []
    for j in joints:
        k = 0
        while j["end"] and (name := f"{joints[j['parent']]['name']}_End{k or ''}").lower() in seen:
            k += 1
        if j["end"]:
            j["name"] = name
            seen.add(name.lower())
        off = np.array(j["offset"], dtype=np.float64)
        off.setflags(write=False)
        out.append(BvhJoint(j["name"], j["parent"], off, j["channels"], j["end"]))
    return tuple(out)
