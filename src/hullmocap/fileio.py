"""File helpers shared by every reader and writer: TOML with clear errors, atomic writes, and
objects' state written as data (TOML layout and npz arrays; the checkpoints of a run)."""

from __future__ import annotations

import io
import json
import math
import os
import shutil
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib


def read_toml(path: str | os.PathLike) -> dict[str, Any]:
    """Parse a TOML file; raise FileNotFoundError / ValueError naming the file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from exc


def toml_text(data: dict[str, Any]) -> str:
    """Serialize ``data`` (plain dicts, lists, str, int, float, bool) as TOML text.

    Written by hand (rather than with tomli-w) so that arrays stay on one line, as in the
    documented formats (``size = [320, 240]``, ``matrix = [[fx, 0, cx], ...]``): these files
    are read and edited by people. Keys holding dicts become ``[tables]`` after the scalars;
    an :class:`InlineTable` is written inline (``offsets = { cam0 = 0 }``).
    """
    lines: list[str] = []
    _toml_table(data, (), lines)
    return "\n".join(lines).lstrip("\n") + "\n"


def _toml_table(table: dict[str, Any], path: tuple[str, ...], lines: list[str]) -> None:
    scalars = {k: v for k, v in table.items() if not isinstance(v, dict) or _is_inline(v)}
    subtables = {k: v for k, v in table.items() if k not in scalars}
    if path and (scalars or not subtables):
        lines.append("")
        lines.append("[" + ".".join(_toml_key(p) for p in path) + "]")
    for k, v in scalars.items():
        lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
    for k, v in subtables.items():
        _toml_table(v, path + (k,), lines)


def _is_inline(d: dict) -> bool:
    return isinstance(d, InlineTable)


class InlineTable(dict):
    """A dict that :func:`toml_text` writes as an inline table ``{ a = 1, b = 2 }``."""


def _toml_key(key: str) -> str:
    if key and all(c.isalnum() or c in "-_" for c in key) and key.isascii():
        return key
    return json.dumps(key, ensure_ascii=False)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    if hasattr(v, "item"):   # numpy scalars
        return _toml_value(v.item())
    raise TypeError(f"cannot write {type(v).__name__} {v!r} to TOML")


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename.

    A reader never sees a half-written file; an interrupted write leaves the old file intact.
    The file gets the permissions of a plain ``open(path, "w")`` (0666 less the umask), not
    the temporary file's private 0600.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _umask() -> int:
    """The process's umask (reading it means setting it; put straight back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextmanager
def atomic_folder(out: str | os.PathLike, overwrite: bool = False):
    """Build a folder atomically: yields a temporary folder beside ``out``, which replaces
    ``out`` only when the ``with`` block completes; on any exception (Ctrl-C included) it is
    removed and an existing ``out`` stays as it was. An existing ``out`` is a
    ``FileExistsError`` unless ``overwrite``."""
    out = Path(out)
    if out.exists() and not overwrite:
        raise FileExistsError(f"{out}: already exists (pass overwrite=True / --overwrite to replace it)")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
    os.chmod(tmp, 0o777 & ~_umask())          # mkdtemp's folder is private (0700)
    try:
        yield tmp
        replace_folder(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def replace_folder(new: str | os.PathLike, out: str | os.PathLike) -> None:
    """Move the completed folder ``new`` to ``out`` (same file system), replacing an existing
    ``out``: it is renamed aside first, so ``out`` is at every moment either the old folder or
    the new one (for a moment neither), never a mixture."""
    new, out = Path(new), Path(out)
    if out.exists():
        old = out.with_name(f".{out.name}.old-{os.getpid()}")
        os.replace(out, old)
        os.replace(new, out)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(new, out)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Text (UTF-8) version of :func:`atomic_write_bytes`."""
    atomic_write_bytes(path, text.encode("utf-8"))


def write_toml(path: str | os.PathLike, data: dict[str, Any], header: str = "") -> None:
    """Write ``data`` as TOML atomically, with an optional ``# comment`` header."""
    head = "".join(f"# {line}\n" if line else "#\n" for line in header.splitlines())
    atomic_write_text(path, head + toml_text(data))


def check_format_version(data: dict, supported: int, source: str) -> None:
    """Refuse a file whose ``format_version`` is not an integer <= ``supported`` (absent is fine:
    hand-written files may omit it)."""
    if "format_version" not in data:
        return
    v = data["format_version"]
    if isinstance(v, bool) or not isinstance(v, int) or v < 1:
        raise ValueError(f"{source}: format_version must be an integer >= 1, got {v!r}")
    if v > supported:
        raise ValueError(f"{source}: format_version {v} is newer than this hullmocap reads "
                         f"(up to {supported}); upgrade hullmocap")


# -- state as data (checkpoints) ------------------------------------------------------------
def encode_state_value(value: Any, arrays: dict[str, np.ndarray], key: str) -> Any:
    """The TOML layout of ``value``, data only: a TOML bool, integer, float or string stands for
    itself; every other value is an inline table of one key naming its kind (``none``,
    ``array`` / ``scalar`` / ``nan`` naming an array of ``arrays``, ``list``, ``tuple``,
    ``dict`` (string keys), ``items`` (other keys); docs/formats.md section 15). Arrays and numpy scalars go
    to ``arrays`` under names starting with ``key``. TypeError naming ``key`` for a value of
    another kind (an object: its stage must say what of it to carry)."""
    if isinstance(value, np.generic):          # before float: numpy's float64 is a float
        arrays[key] = np.asarray(value)
        return InlineTable(scalar=key)
    if isinstance(value, (bool, str)):
        return value
    if isinstance(value, int):
        if not -2 ** 63 <= value < 2 ** 63:
            raise TypeError(f"checkpoint {key}: integer {value} out of the 64-bit range")
        return value
    if isinstance(value, float):
        if math.isnan(value):                   # a NaN's bits are kept: as a 0-d array
            arrays[key] = np.array(value)
            return InlineTable(nan=key)
        return value
    if value is None:
        return InlineTable(none=True)
    if isinstance(value, np.ndarray):
        if value.dtype.hasobject:
            raise TypeError(f"checkpoint {key}: an array of Python objects")
        arrays[key] = value
        return InlineTable(array=key)
    if isinstance(value, (list, tuple)):
        items = [encode_state_value(v, arrays, f"{key}.{i}") for i, v in enumerate(value)]
        return InlineTable(list=items) if isinstance(value, list) else InlineTable(tuple=items)
    if isinstance(value, dict):
        if all(isinstance(k, str) for k in value):
            return InlineTable(dict=InlineTable({k: encode_state_value(v, arrays, f"{key}.{k}") for k, v in value.items()}))
        return InlineTable(items=[[encode_state_value(k, arrays, f"{key}.k{i}"), encode_state_value(v, arrays, f"{key}.{i}")]
                                  for i, (k, v) in enumerate(value.items())])
    raise TypeError(f"checkpoint {key}: cannot write a {type(value).__name__}")


def decode_state_value(node: Any, arrays) -> Any:
    """The value of a layout written by :func:`encode_state_value`; ``arrays`` the npz file's arrays."""
    if isinstance(node, (bool, int, float, str)):
        return node
    if not isinstance(node, dict) or len(node) != 1:
        raise ValueError(f"not a checkpoint value: {node!r}")
    (kind, v), = node.items()
    if kind == "none":
        return None
    if kind == "array":
        return np.array(arrays[v])
    if kind == "scalar":
        return np.asarray(arrays[v])[()]
    if kind == "nan":
        return float(np.asarray(arrays[v], np.float64)[()])
    if kind == "list":
        return [decode_state_value(x, arrays) for x in v]
    if kind == "tuple":
        return tuple(decode_state_value(x, arrays) for x in v)
    if kind == "dict":
        return {k: decode_state_value(x, arrays) for k, x in v.items()}
    if kind == "items":
        return {decode_state_value(k, arrays): decode_state_value(x, arrays) for k, x in v}
    raise ValueError(f"not a checkpoint value: {node!r}")


def check_state_fields(obj, carried, rebuilt) -> None:
    """Refuse (RuntimeError) to checkpoint ``obj`` when it has an attribute that is neither in
    ``carried`` (written) nor in ``rebuilt`` (caches and per-frame scratch, rebuilt on
    resume): a new attribute must be given a place in the checkpoint."""
    unknown = sorted(set(vars(obj)) - set(carried) - set(rebuilt))
    if unknown:
        raise RuntimeError(f"{type(obj).__name__}: attributes {unknown} are not in its checkpoint "
                           "state (checkpoint_state); add them as carried or rebuilt")


def npz_bytes(arrays: dict[str, np.ndarray], compress: bool = False) -> bytes:
    """An npz file's bytes of ``arrays`` (no object arrays: readable without pickle)."""
    buf = io.BytesIO()
    (np.savez_compressed if compress else np.savez)(buf, **arrays)
    return buf.getvalue()


def load_npz(path: Path) -> dict[str, np.ndarray]:
    """Every array of the npz file ``path`` (read without pickle)."""
    with np.load(path, allow_pickle=False) as npz:
        return {k: npz[k] for k in npz.files}
