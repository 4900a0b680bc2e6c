"""Tests for hullmocap.hull.rle: the HMRL v1 run-length format of masks and hulls.

Round trips, the exact bytes of documented examples (so the format cannot drift silently),
canonical encoding, every decode error on a hand-written buffer, and hypothesis properties:
arbitrary arrays round-trip, intersect is the AND, and no corrupt or hostile buffer makes
decode do anything but raise ValueError or return a valid array whose re-encoding is the buffer.
"""

from __future__ import annotations

import re
import struct
import time
import zlib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import array_shapes, arrays

from hullmocap.hull import rle
from hullmocap.hull.rle import decode, decoded_shape, encode, intersect, intersect_encoded


def ellipsoid(n: int = 64) -> np.ndarray:
    """A human-sized blob (n, n, n) bool: a 0.5 x 0.3 x 1.7 m ellipsoid in a 2 m cube."""
    c = (np.arange(n) + 0.5) / n * 2 - 1
    x, y, z = np.meshgrid(c, c, c, indexing="ij")
    return (x / 0.25) ** 2 + (y / 0.15) ** 2 + (z / 0.85) ** 2 <= 1


def build(shape, runs_body: bytes, nruns: int, *, magic=b"HMRL", version=1, ndim=None,
          flags=0, crc=True) -> bytes:
    """A buffer from its fields, with a correct CRC unless ``crc`` is False."""
    ndim = len(shape) if ndim is None else ndim
    data = (struct.pack("<4sBBH", magic, version, ndim, flags)
            + struct.pack(f"<{len(shape)}I", *shape) + struct.pack("<I", nruns) + runs_body)
    return data + struct.pack("<I", zlib.crc32(data) if crc else zlib.crc32(data) ^ 1)


def check_decoded(buf: bytes):
    """decode(buf) -> array or None (ValueError). Any other exception fails the test; an
    accepted buffer must be intact (CRC matches) and canonical (re-encodes to itself)."""
    try:
        out = decode(buf)
    except ValueError as exc:
        assert str(exc).startswith("rle: ")
        return None
    assert isinstance(out, np.ndarray) and out.dtype == bool and out.flags.c_contiguous
    assert out.shape == decoded_shape(buf)
    assert zlib.crc32(buf[:-4]) == struct.unpack("<I", buf[-4:])[0]
    assert encode(out) == bytes(buf)
    return out


# ---- documented byte-level examples -------------------------------------------------------

def test_exact_bytes_of_the_documented_example():
    buf = encode(np.array([0, 0, 1, 1, 1, 0], bool))
    expected = bytes.fromhex(
        "48 4d 52 4c"      # magic "HMRL"
        "01"               # version 1
        "01"               # ndim 1
        "00 00"            # flags 0
        "06 00 00 00"      # shape (6,)
        "03 00 00 00"      # 3 runs
        "02 03 01"         # runs: 2 False, 3 True, 1 False
        "4e 93 f7 62")     # CRC-32 of the 19 bytes before, little-endian
    assert buf == expected
    assert zlib.crc32(expected[:-4]) == 0x62F7934E


def test_exact_bytes_leading_true_and_multibyte_varint():
    m = np.zeros((128, 128, 128), bool)
    m[0, 0, 0] = m[-1, -1, -1] = True
    buf = encode(m)
    assert buf[:24] == bytes.fromhex("484d524c 01 03 0000 80000000 80000000 80000000 04000000")
    # runs 0 (leading False), 1, 2097150 = 0x1FFFFE -> fe ff 7f (LEB128), 1
    assert buf[24:-4] == bytes.fromhex("00 01 fe ff 7f 01")
    assert len(buf) == 34
    assert np.array_equal(decode(buf), m)


def test_varint_boundaries():
    values = np.array([0, 1, 127, 128, 16383, 16384, 2**21 - 1, 2**21, 2**28 - 1, 2**28,
                       2**31, 2**32 - 1], np.int64)
    body = rle._varints(values)
    assert rle._varints(np.array([127, 128, 300, 2**32 - 1])) == bytes.fromhex(
        "7f 8001 ac02 ffffffff0f")
    back = rle._unvarints(np.frombuffer(body, np.uint8), values.size, int(values.sum()))
    assert back.tolist() == values.tolist()


def test_long_runs_round_trip():
    m = np.zeros(2**21 + 3 * 2**14 + 500, bool)
    for lo, hi in [(127, 255), (300, 300 + 16384), (40000, 40000 + 2**21)]:
        m[lo:hi] = True
    assert np.array_equal(decode(encode(m)), m)


# ---- round trips and canonical form ------------------------------------------------------

@pytest.mark.parametrize("shape", [(1,), (7,), (5, 3), (4, 1, 6), (2, 3, 4, 5), (64, 64, 64)])
def test_round_trip_constant_and_single(shape):
    for m in (np.zeros(shape, bool), np.ones(shape, bool)):
        assert np.array_equal(decode(encode(m)), m)
    one = np.zeros(shape, bool)
    one[tuple(s // 2 for s in shape)] = True
    assert np.array_equal(decode(encode(one)), one)
    runs_field = 8 + 4 * len(shape)                 # offset of the u32 number of runs
    assert struct.unpack_from("<I", encode(np.zeros(shape, bool)), runs_field) == (1,)
    assert struct.unpack_from("<I", encode(np.ones(shape, bool)), runs_field) == (2,)


def test_round_trip_checkerboard_random_and_blob():
    rng = np.random.default_rng(0)
    shapes = [(7, 8, 9), (13,), (3, 17), (2, 5, 3, 7), (31, 1, 29)]
    for shape in shapes:
        cb = np.indices(shape).sum(axis=0) % 2 == 0
        assert np.array_equal(decode(encode(cb)), cb)
        for p in (0.02, 0.5, 0.98):
            m = rng.random(shape) < p
            out = decode(encode(m))
            assert out.dtype == bool and out.flags.c_contiguous and out.flags.writeable
            assert np.array_equal(out, m)
    blob = ellipsoid(64)
    assert np.array_equal(decode(encode(blob)), blob)


def test_zero_length_axis_is_one_zero_run():
    m = np.zeros((0, 3), bool)
    buf = encode(m)
    assert buf[-9:-4] == bytes.fromhex("01000000 00")
    assert decode(buf).shape == (0, 3)


def test_canonical_and_layout_independent():
    blob = ellipsoid(64)
    buf = encode(blob)
    assert encode(blob.copy()) == buf
    assert encode(np.asfortranarray(blob)) == buf
    assert encode(blob[:, ::-1][:, ::-1]) == buf
    wide = np.zeros((64, 64, 128), bool)
    wide[:, :, ::2] = blob
    assert encode(wide[:, :, ::2]) == buf
    assert len(buf) < 8 * 1024, len(buf)
    assert decoded_shape(buf) == (64, 64, 64)


def test_accepts_bytearray_and_memoryview():
    m = ellipsoid(16)
    buf = encode(m)
    assert np.array_equal(decode(bytearray(buf)), m)
    assert np.array_equal(decode(memoryview(buf)), m)
    assert np.array_equal(decode(memoryview(b"xx" + buf)[2:]), m)
    with pytest.raises(ValueError, match="rle: expected a contiguous bytes-like"):
        decode(memoryview(buf + buf)[::2])
    with pytest.raises(ValueError, match="got int"):
        decode(123)


def test_fast_enough():
    """Vectorized: a Python loop over 64^3 voxels would take far longer than these bounds."""
    for n, limit in ((64, 0.005), (128, 0.03)):
        m = ellipsoid(n)
        buf = encode(m)
        best = min(_timed(lambda: decode(encode(m))) for _ in range(5))
        assert best < limit, f"{n}^3 encode + decode took {best * 1e3:.2f} ms"
        assert np.array_equal(decode(buf), m)


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


# ---- encode input errors -------------------------------------------------------------------

def test_encode_errors():
    with pytest.raises(ValueError, match="rle: mask: expected a bool array, got dtype uint8"):
        encode(np.zeros((4, 4), np.uint8))
    with pytest.raises(ValueError, match="expected 1 to 4 dimensions, got 0"):
        encode(np.array(True))
    with pytest.raises(ValueError, match="expected 1 to 4 dimensions, got 5"):
        encode(np.zeros((1, 1, 1, 1, 2), bool))
    with pytest.raises(ValueError, match=r"at most 2\*\*31 voxels"):
        encode(np.broadcast_to(np.zeros(1, bool), (2**31 + 1,)))   # zero strides: no memory
    with pytest.raises(ValueError, match=r"every axis must be < 2\*\*32"):
        encode(np.broadcast_to(np.zeros((1, 0), bool), (2**32, 0)))


# ---- decode errors on hand-written buffers -------------------------------------------------

GOOD = build((6,), b"\x02\x03\x01", 3)


def test_build_helper_matches_encoder():
    assert GOOD == encode(np.array([0, 0, 1, 1, 1, 0], bool))


@pytest.mark.parametrize("buf, message", [
    (b"", "truncated header: 0 bytes"),
    (b"HM", "truncated header: 2 bytes"),
    (b"HMRL\x01\x01", "truncated header: 6 bytes"),
    (GOOD[:15], "truncated header: 15 bytes, a 1-D header needs 16"),
    (b"HMRX" + GOOD[4:], "bad magic b'HMRX'"),
    (b"\x89PNG\r\n\x1a\n", "bad magic"),
    (build((6,), b"\x02\x03\x01", 3, version=2), "unknown format version 2"),
    (build((6,), b"\x02\x03\x01", 3, version=0), "unknown format version 0"),
    (build((), b"\x00", 1, ndim=0), "ndim 0 in the header, expected 1 to 4"),
    (build((1,) * 5, b"\x00\x01", 2, ndim=5), "ndim 5"),
    (build((6,), b"\x02\x03\x01", 3, flags=1), "flags 0x0001 in the header, expected 0"),
    (build((2**16, 2**16, 2), b"\x00", 1), "holds 8589934592 voxels, more than 2**31"),
    (build((2**32 - 1,) * 4, b"\x00", 1), "more than 2"),
    (build((6,), b"", 0), "declares 0 runs"),
    (build((6,), b"\x02\x03\x01", 8), "declares 8 runs; shape (6,) allows 1 to 7"),
    (GOOD[:17], "truncated body: the header declares 3 runs"),
    (GOOD[:18], "truncated body"),
    (GOOD[:19], "truncated trailer: 0 of the 4 CRC-32 bytes"),
    (GOOD[:21], "truncated trailer: 2 of the 4"),
    (build((6,), b"\x02\x03\x01", 3, crc=False), "CRC-32 mismatch: stored 0x62f7934f, computed 0x62f7934e"),
    (GOOD[:17] + b"\x04" + GOOD[18:], "CRC-32 mismatch"),
    (GOOD + b"\x00", "CRC-32 mismatch"),
    (build((6,), b"\x02\x03\x81", 3), "unterminated varint"),
    (build((6,), b"", 1), "too few runs: the body holds 0, the header declares 1"),
    (build((6,), b"\x80\x80\x80\x80\x80\x06", 1), "varint of run 0 is longer than 5 bytes"),
    (build((6,), b"\x02\x83\x00\x01", 3), "varint of run 1 is not minimal"),
    (build((6,), b"\x02\x03\x01\x00", 3), "too many runs: the body holds 4, the header declares 3"),
    (build((6,), b"\x02\x03\x01", 2), "too many runs: the body holds 3, the header declares 2"),
    (build((6,), b"\x02\x04", 3), "too few runs: the body holds 2, the header declares 3"),
    (build((6,), b"\x02\x03\x02", 3), "the runs sum to 7 voxels, the shape holds 6"),
    (build((6,), b"\x02\x03", 2), "the runs sum to 5 voxels"),
    (build((6,), b"\x02\x00\x04", 3), "run 1 has length 0 (only the first may be 0)"),
    (build((6,), b"\x00\x03\x03\x00", 4), "run 3 has length 0"),
    (build((6,), b"\x02\xff\xff\xff\xff\x0f", 2), "run 1 is longer than the 6 voxels"),
    (build((6,), b"\x87\x01", 1), "run 0 is longer than the 6 voxels"),
])
def test_decode_errors(buf, message):
    with pytest.raises(ValueError, match=re.escape(message)) as exc:
        decode(buf)
    assert str(exc.value).startswith("rle: ")


def test_huge_declared_shape_is_refused_by_the_header_alone():
    buf = build((2**31, 2), b"\x00", 1)
    with pytest.raises(ValueError, match="more than"):
        decoded_shape(buf)
    assert decoded_shape(build((2**31,), b"\x00", 1)) == (2**31,)   # the limit itself is allowed


def test_decoded_shape_reads_only_the_header():
    assert decoded_shape(GOOD) == (6,)
    assert decoded_shape(GOOD[:16]) == (6,)
    with pytest.raises(ValueError, match="bad magic"):
        decoded_shape(b"XXXX" + GOOD[4:])


# ---- intersect -----------------------------------------------------------------------------

def test_intersect_and_errors():
    rng = np.random.default_rng(1)
    masks = [rng.random((5, 6, 7)) < 0.7 for _ in range(4)]
    bufs = [encode(m) for m in masks]
    expected = np.logical_and.reduce(masks)
    assert np.array_equal(intersect(bufs), expected)
    assert np.array_equal(intersect(tuple(bufs[:1])), masks[0])
    assert intersect_encoded(bufs) == encode(expected)
    with pytest.raises(ValueError, match="at least one buffer, got an empty sequence"):
        intersect([])
    with pytest.raises(ValueError, match="single buffer"):
        intersect(bufs[0])
    other = encode(np.zeros((5, 7, 6), bool))
    with pytest.raises(ValueError, match=r"rle: buffers\[2\]: shape \(5, 7, 6\) differs from \(5, 6, 7\)"):
        intersect([bufs[0], bufs[1], other, bufs[3]])
    with pytest.raises(ValueError, match=r"rle: buffers\[1\]: bad magic"):
        intersect([bufs[0], b"nope" + bufs[1][4:]])
    with pytest.raises(ValueError, match=r"rle: buffers\[3\]: CRC-32 mismatch"):
        intersect(bufs[:3] + [bufs[3][:-1] + bytes([bufs[3][-1] ^ 0xFF])])


# ---- hypothesis properties -----------------------------------------------------------------

bool_arrays = arrays(np.bool_, array_shapes(min_dims=1, max_dims=4, min_side=0, max_side=20))
FAST = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FAST
@given(bool_arrays)
def test_property_round_trip(m):
    buf = encode(m)
    out = decode(buf)
    assert out.shape == m.shape and np.array_equal(out, m)
    assert check_decoded(buf) is not None


@st.composite
def same_shape_arrays(draw):
    shape = draw(array_shapes(min_dims=1, max_dims=4, min_side=1, max_side=12))
    k = draw(st.integers(1, 5))
    return [draw(arrays(np.bool_, shape)) for _ in range(k)]


@FAST
@given(same_shape_arrays())
def test_property_intersect_is_and(masks):
    bufs = [encode(m) for m in masks]
    expected = np.logical_and.reduce(masks)
    assert np.array_equal(intersect(bufs), expected)
    assert intersect_encoded(bufs) == encode(expected)


@FAST
@given(st.one_of(st.binary(max_size=80), st.binary(max_size=60).map(lambda b: b"HMRL" + b),
                 st.binary(max_size=60).map(lambda b: b"HMRL\x01" + b)))
def test_property_arbitrary_bytes(buf):
    check_decoded(buf)


@st.composite
def hostile_buffers(draw):
    """Header fields and runs that are often, but not always, consistent; a correct CRC."""
    dims = draw(st.lists(st.integers(0, 6), min_size=1, max_size=4))
    ndim = draw(st.sampled_from([len(dims)] * 6 + [0, 5, len(dims) % 4 + 1]))
    flags = draw(st.sampled_from([0] * 6 + [1, 0x8000]))
    runs = draw(st.lists(st.integers(0, 200), max_size=8))
    if runs and draw(st.booleans()):             # make the runs sum to the voxel count
        runs[-1] = max(0, int(np.prod(dims)) - sum(runs[:-1]))
    if draw(st.booleans()):
        body = rle._varints(np.array(runs, np.int64)) if runs else b""
        nruns = max(0, len(runs) + draw(st.sampled_from([0] * 4 + [-1, 1])))
    else:
        body, nruns = draw(st.binary(max_size=12)), draw(st.integers(0, 12))
    return build(tuple(dims), body, nruns, ndim=ndim, flags=flags)


@settings(max_examples=400, deadline=None)
@given(hostile_buffers())
def test_property_hostile_fields_with_valid_crc(buf):
    """Every structural check, not only the CRC: an accepted buffer must be canonical."""
    check_decoded(buf)


@FAST
@given(bool_arrays, st.data())
def test_property_corrupted_encodings(m, data):
    buf = encode(m)
    cut = data.draw(st.integers(0, len(buf) - 1), label="cut")
    with pytest.raises(ValueError, match="rle: truncated"):
        decode(buf[:cut])
    i = data.draw(st.integers(0, len(buf) - 1), label="flip at")
    x = data.draw(st.integers(1, 255), label="xor")
    flipped = buf[:i] + bytes([buf[i] ^ x]) + buf[i + 1:]
    with pytest.raises(ValueError, match="rle: "):           # CRC-32 catches any 1-byte error
        decode(flipped)
    j = data.draw(st.integers(0, len(buf)), label="insert at")
    extra = data.draw(st.binary(min_size=1, max_size=8), label="inserted")
    check_decoded(buf[:j] + extra + buf[j:])
    k = data.draw(st.integers(0, len(buf) - 1), label="delete at")
    check_decoded(buf[:k] + buf[k + 1:])
