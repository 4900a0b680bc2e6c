"""Run-length encoding of bool masks and voxel hulls: the ``HMRL`` byte format, version 1.

Camera PCs send their partial visual hulls ``(X, Y, Z)`` to the server in it (as in Theobalt
et al. 2002); per-frame silhouettes ``(H, W)`` and hulls are saved in it (docs/formats.md
section 11).

Layout, every integer little-endian, ``n`` = ndim, ``B`` = body length in bytes::

    offset    size  field
    0         4     magic b"HMRL"
    4         1     format version, u8 = 1
    5         1     ndim, u8, 1 to 4
    6         2     flags, u16 = 0 (reserved; a reader refuses any other value)
    8         4*n   shape, u32 per axis, C order (slowest axis first)
    8+4n      4     number of runs R, u32, 1 <= R <= (voxels + 1)
    12+4n     B     R run lengths, unsigned LEB128 varints
    12+4n+B   4     CRC-32 (zlib.crc32) of bytes [0, 12+4n+B), u32

The runs cover the array flattened in C order (for a grid, flat index ``(i*Y + j)*Z + k``)
and alternate False, True, False, ... The first run (False) may be 0; every later run is >= 1;
the runs sum to the number of voxels: one array has exactly one encoding. A varint holds 7 bits
per byte, least significant group first, the high bit set on all bytes but the last; it is
minimal (a multi-byte varint never ends in 0x00), at most 5 bytes, < 2**32. Arrays of more than
2**31 voxels are refused; a zero-length axis gives one run of 0. ``[0, 0, 1, 1, 1, 0]``::

    48 4d 52 4c  01  01  00 00  06 00 00 00  03 00 00 00  02 03 01  4e 93 f7 62
    magic        v1  1-D flags  shape (6,)   R = 3        runs      CRC-32

Hand-written because the format is ours (the paper's RLE plus a header and a checksum): no
library writes it. zlib gives the CRC only. numpy, no JIT, no extra dependency: numba loops,
measured against it, do not pay (docs/hull.md, "Why these settings").
"""

from __future__ import annotations

import math
import struct
import zlib
from typing import Sequence

import numpy as np

MAGIC = b"HMRL"
VERSION = 1
MAX_NDIM = 4
MAX_VOXELS = 2**31
_FIXED = struct.Struct("<4sBBH")      # magic, version, ndim, flags
_U32 = struct.Struct("<I")

Buffer = bytes | bytearray | memoryview


def encode(mask: np.ndarray) -> bytes:
    """Encode a bool array as an ``HMRL`` v1 buffer.

    Parameters
    ----------
    mask : ndarray of bool, 1 to 4 dimensions, e.g. a hull (X, Y, Z) or a silhouette (H, W)
        Any memory layout (runs follow C order); at most 2**31 voxels, every axis < 2**32.

    Returns
    -------
    bytes
        The encoding (canonical: the same array always gives the same bytes).
    """
    arr = np.asarray(mask)
    if arr.dtype != np.bool_:
        raise ValueError(f"rle: mask: expected a bool array, got dtype {arr.dtype}")
    if not 1 <= arr.ndim <= MAX_NDIM:
        raise ValueError(f"rle: mask: expected 1 to 4 dimensions, got {arr.ndim} (shape {arr.shape})")
    if max(arr.shape) >= 2**32:
        raise ValueError(f"rle: mask: every axis must be < 2**32, got shape {arr.shape}")
    if arr.size > MAX_VOXELS:
        raise ValueError(f"rle: mask: at most 2**31 voxels, got {arr.size} (shape {arr.shape})")
    runs = _runs(arr.reshape(-1))
    data = (_FIXED.pack(MAGIC, VERSION, arr.ndim, 0) + struct.pack(f"<{arr.ndim}I", *arr.shape)
            + _U32.pack(runs.size) + _varints(runs))
    return data + _U32.pack(zlib.crc32(data))


def decode(buf: Buffer) -> np.ndarray:
    """Decode an ``HMRL`` buffer; ValueError ("rle: ...") on any malformed input.

    Parameters
    ----------
    buf : bytes, bytearray or memoryview (contiguous)

    Returns
    -------
    ndarray of bool, shape :func:`decoded_shape` (e.g. (X, Y, Z)), C-contiguous, writable
    """
    mv, shape, n, nruns, hdr = _header(buf)
    _check_crc(mv, hdr, nruns)
    runs = _unvarints(np.frombuffer(mv, np.uint8, len(mv) - hdr - 4, hdr), nruns, n)
    values = np.arange(nruns) % 2 == 1                 # False, True, False, ...
    return np.repeat(values, runs).reshape(shape)


def decoded_shape(buf: Buffer) -> tuple[int, ...]:
    """The shape, a tuple of 1 to 4 ints (e.g. (X, Y, Z)), in the header of ``buf``; the header
    is validated, the body and the CRC are not read."""
    return _header(buf)[1]


def intersect(buffers: Sequence[Buffer]) -> np.ndarray:
    """The logical AND of the arrays encoded in ``buffers`` (e.g. the cameras' partial hulls).

    Parameters
    ----------
    buffers : sequence of bytes-like, at least one, all of the same decoded shape

    Returns
    -------
    ndarray of bool, the common shape (e.g. (X, Y, Z)), C-contiguous
    """
    if isinstance(buffers, (bytes, bytearray, memoryview)):
        raise ValueError("rle: buffers: expected a sequence of buffers, got a single buffer")
    bufs = list(buffers)
    if not bufs:
        raise ValueError("rle: buffers: expected at least one buffer, got an empty sequence")
    shapes = [_indexed(decoded_shape, b, i) for i, b in enumerate(bufs)]
    for i, shape in enumerate(shapes):
        if shape != shapes[0]:
            raise ValueError(f"rle: buffers[{i}]: shape {shape} differs from {shapes[0]} of buffers[0]")
    out = _indexed(decode, bufs[0], 0)
    for i, b in enumerate(bufs[1:], 1):
        out &= _indexed(decode, b, i)
    return out


def intersect_encoded(buffers: Sequence[Buffer]) -> bytes:
    """:func:`intersect`, encoded again (what the server sends on)."""
    return encode(intersect(buffers))


def _indexed(fn, buf, i):
    try:
        return fn(buf)
    except ValueError as exc:
        raise ValueError(f"rle: buffers[{i}]: {str(exc).removeprefix('rle: ')}") from exc


def _runs(flat: np.ndarray) -> np.ndarray:
    """Run lengths (R,) int64 of ``flat`` (N,) bool: False first, later runs >= 1."""
    if flat.size == 0:
        return np.zeros(1, np.int64)
    u8 = flat.view(np.uint8)
    edges = np.flatnonzero(u8[1:] != u8[:-1]) + 1
    lead = [0, 0] if flat[0] else [0]              # a leading True run needs a 0 False run
    return np.diff(np.concatenate((lead, edges, [flat.size])))


def _varints(values: np.ndarray) -> bytes:
    """Unsigned LEB128 of ``values`` (R,) int64, each < 2**32, concatenated."""
    if values.max() < 0x80:
        return values.astype(np.uint8).tobytes()
    nbytes = 1 + (values >= 1 << 7) + (values >= 1 << 14) + (values >= 1 << 21) + (values >= 1 << 28)
    start = np.cumsum(nbytes) - nbytes
    out = np.empty(int(nbytes.sum()), np.uint8)
    out[start] = (values & 0x7F) | np.where(nbytes > 1, 0x80, 0)
    for k in range(1, 5):
        sel = np.flatnonzero(nbytes > k)
        v = values[sel]
        out[start[sel] + k] = ((v >> (7 * k)) & 0x7F) | np.where(nbytes[sel] > k + 1, 0x80, 0)
    return out.tobytes()


def _unvarints(body: np.ndarray, nruns: int, n: int) -> np.ndarray:
    """Run lengths (R,) int64 from ``body`` (B,) uint8, every rule of the format checked."""
    if body.size and body[-1] & 0x80:
        raise ValueError("rle: unterminated varint at the end of the body")
    if body.size == 0 or body.max() < 0x80:        # fast path: every run is one byte
        count, runs = body.size, body
    else:
        ends = np.flatnonzero(body < 0x80)         # the last byte of each varint
        starts = np.concatenate(([0], ends[:-1] + 1))
        lens = ends - starts + 1
        if lens.max() > 5:
            raise ValueError(f"rle: varint of run {np.argmax(lens > 5)} is longer than 5 bytes")
        bad = (lens > 1) & (body[ends] == 0)
        if bad.any():
            raise ValueError(f"rle: varint of run {np.argmax(bad)} is not minimal (ends in 0x00)")
        count = ends.size
        if count == nruns:
            shift = 7 * (np.arange(body.size) - np.repeat(starts, lens))
            runs = np.add.reduceat((body & 0x7F).astype(np.int64) << shift, starts)
    if count != nruns:
        many = "many" if count > nruns else "few"
        raise ValueError(f"rle: too {many} runs: the body holds {count}, the header declares {nruns}")
    if runs.max() > n:
        raise ValueError(f"rle: run {np.argmax(runs > n)} is longer than the {n} voxels of the shape")
    if runs.size > 1 and not runs[1:].all():
        raise ValueError(f"rle: run {np.argmin(runs[1:]) + 1} has length 0 (only the first may be 0)")
    total = int(runs.sum(dtype=np.int64))
    if total != n:
        raise ValueError(f"rle: the runs sum to {total} voxels, the shape holds {n}")
    return runs


def _header(buf: Buffer):
    """(memoryview, shape, voxels, runs R, header length) of ``buf``, validated."""
    try:
        mv = memoryview(buf).cast("B")
    except TypeError as exc:
        raise ValueError(f"rle: expected a contiguous bytes-like buffer, got {type(buf).__name__}") from exc
    size = len(mv)
    if bytes(mv[:4]) != MAGIC:
        if MAGIC.startswith(bytes(mv)):
            raise ValueError(f"rle: truncated header: {size} bytes")
        raise ValueError(f"rle: bad magic {bytes(mv[:4])!r}, expected {MAGIC!r}")
    if size < _FIXED.size:
        raise ValueError(f"rle: truncated header: {size} bytes")
    _, version, ndim, flags = _FIXED.unpack_from(mv)
    if version != VERSION:
        raise ValueError(f"rle: unknown format version {version} (this reader knows {VERSION})")
    if not 1 <= ndim <= MAX_NDIM:
        raise ValueError(f"rle: ndim {ndim} in the header, expected 1 to {MAX_NDIM}")
    if flags != 0:
        raise ValueError(f"rle: flags 0x{flags:04x} in the header, expected 0 (reserved)")
    hdr = _FIXED.size + 4 * ndim + 4
    if size < hdr:
        raise ValueError(f"rle: truncated header: {size} bytes, a {ndim}-D header needs {hdr}")
    shape = struct.unpack_from(f"<{ndim}I", mv, _FIXED.size)
    n = math.prod(shape)
    if n > MAX_VOXELS:
        raise ValueError(f"rle: declared shape {shape} holds {n} voxels, more than 2**31")
    (nruns,) = _U32.unpack_from(mv, hdr - 4)
    if not 1 <= nruns <= n + 1:
        raise ValueError(f"rle: the header declares {nruns} runs; shape {shape} allows 1 to {n + 1}")
    return mv, shape, n, nruns, hdr


def _check_crc(mv: memoryview, hdr: int, nruns: int) -> None:
    """Raise ValueError unless the trailer holds the CRC-32 of the rest; name truncation."""
    size = len(mv)
    if size >= hdr + 4:
        stored, computed = _U32.unpack_from(mv, size - 4)[0], zlib.crc32(mv[:-4])
        if stored == computed:
            return
    rest = np.frombuffer(mv, np.uint8, size - hdr, hdr)
    ends = np.flatnonzero(rest < 0x80)
    if ends.size < nruns:
        raise ValueError(f"rle: truncated body: the header declares {nruns} runs, the "
                         f"{rest.size} bytes after the header hold at most {ends.size}")
    got = size - hdr - int(ends[nruns - 1]) - 1
    if got < 4:
        raise ValueError(f"rle: truncated trailer: {got} of the 4 CRC-32 bytes present")
    raise ValueError(f"rle: CRC-32 mismatch: stored 0x{stored:08x}, computed 0x{computed:08x} "
                     "(the buffer is corrupt)")
