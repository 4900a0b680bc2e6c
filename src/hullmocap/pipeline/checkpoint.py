"""Checkpoints of a run for ``hullmocap run --resume``: the state of every stage written
explicitly as TOML and npz files in ``.OUT.partial/`` (docs/formats.md, "Checkpoints of a
run", section 15), never as pickles, so that a checkpoint names no module or class of the code.

Files (``CHECKPOINT_FORMAT`` 1):

- ``checkpoint.toml``: the format version, the run's effective configuration, the frames done,
  the warnings so far, the list of result chunks, the name of the state file and, per stage
  (``[pipeline]``, ``[tracker]``, ``[recovery]``, ``[fitter]``), each carried attribute as a
  value of the tagged layout below;
- ``checkpoint-state-NNNNN.npz``: the arrays the layout refers to (uncompressed; the
  background models are most of it);
- ``checkpoint-results-NNNNN.npz``: the per-frame results of the frames since the previous
  checkpoint, stacked per field (:func:`results_arrays`).

The layout of a value: a TOML bool, integer, float or string stands for itself; every other
value is an inline table of one key naming its kind: ``{ none = true }``, ``{ array = "k" }``
(the npz array ``k``), ``{ scalar = "k" }`` (a numpy scalar, the 0-d npz array ``k``),
``{ nan = "k" }`` (a NaN float, its bits in the 0-d array ``k``), ``{ list = [...] }``,
``{ tuple = [...] }``, ``{ dict = { ... } }`` (string keys),
``{ items = [[key, value], ...] }`` (other keys); written and read by
:func:`hullmocap.fileio.encode_state_value` / :func:`~hullmocap.fileio.decode_state_value`. Each stage's object says which of its
attributes it carries (``checkpoint_state`` / ``from_checkpoint_state``), so the files hold
data only and a checkpoint resumes after a module is moved or renamed (tested).

Writes are atomic and ordered (the chunk and the state file first, ``checkpoint.toml`` last),
so an interruption while checkpointing leaves the previous checkpoint whole.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from hullmocap.fileio import (
    InlineTable,
    atomic_write_bytes,
    decode_state_value,
    encode_state_value,
    load_npz,
    npz_bytes,
    read_toml,
    write_toml,
)

#: the version of the checkpoint files this hullmocap writes and reads
CHECKPOINT_FORMAT = 1
CHECKPOINT = "checkpoint.toml"
#: the checkpoint file of hullmocap before CHECKPOINT_FORMAT 1 (a pickle: refused, never read)
OLD_CHECKPOINT = "checkpoint.pkl"
_OWN_FILE = re.compile(r"^checkpoint(\.toml|-(state|results)-\d{5}\.npz)$")


class CheckpointError(ValueError):
    """A checkpoint that cannot be resumed from; the message names the folder and says to
    run again without --resume."""


def results_arrays(fits, features, hull_voxels) -> dict[str, np.ndarray]:
    """The per-frame results of some frames stacked per field: ``fit.<field>`` (frames, ...)
    for each FrameFit field, ``features.<field>`` for each FrameFeatures field, and
    ``hull_voxels`` (frames,) int64; ``count.fits``, ``count.features`` (0-d int64)."""
    from dataclasses import fields

    from hullmocap.fit.fitter import FrameFit
    from hullmocap.tracking.tracker import FrameFeatures

    out = {"count.fits": np.int64(len(fits)), "count.features": np.int64(len(features)),
           "hull_voxels": np.asarray(hull_voxels, np.int64).reshape(-1)}
    for prefix, cls, items in (("fit", FrameFit, fits), ("features", FrameFeatures, features)):
        for f in fields(cls):
            values = [getattr(x, f.name) for x in items]
            if f.name in ("flags", "torso_voxels"):
                out[f"{prefix}.{f.name}"] = np.asarray(values, np.int64).reshape(-1)
                continue
            if values and len({(v.dtype, v.shape) for v in values}) > 1:
                raise RuntimeError(f"checkpoint: {prefix}.{f.name} differs in dtype or shape between frames")
            out[f"{prefix}.{f.name}"] = np.stack(values) if values else np.zeros(0)
    return out


def results_from_arrays(arrays) -> tuple[list, list, list[int]]:
    """(fits, features, hull_voxels) back from :func:`results_arrays`'s arrays."""
    from dataclasses import fields

    from hullmocap.fit.fitter import FrameFit
    from hullmocap.tracking.tracker import FrameFeatures

    lists = []
    for prefix, cls, count in (("fit", FrameFit, "count.fits"), ("features", FrameFeatures, "count.features")):
        n = int(arrays[count])
        names = [f.name for f in fields(cls)]
        items = []
        for i in range(n):
            kw = {name: (int(arrays[f"{prefix}.{name}"][i]) if name in ("flags", "torso_voxels")
                         else arrays[f"{prefix}.{name}"][i].copy()) for name in names}
            items.append(cls(**kw))
        lists.append(items)
    return lists[0], lists[1], [int(v) for v in arrays["hull_voxels"]]


def write_checkpoint(partial: Path, config, pipe, warnings_: list[str], chunks: list[dict]) -> list[dict]:
    """Checkpoint the run in the folder ``partial``: the per-frame results since the previous
    checkpoint to a new chunk, the stages' state to a new state file, then checkpoint.toml
    naming both; the previous state file is removed. ``chunks``: [{file, fits, features,
    hull_voxels}] so far; returns it with the new chunk."""
    done = {k: sum(c[k] for c in chunks) for k in ("fits", "features", "hull_voxels")}
    new = {k: getattr(pipe, k)[done[k]:] for k in done}
    n = len(chunks)
    name = f"checkpoint-results-{n:05d}.npz"
    atomic_write_bytes(partial / name, npz_bytes(results_arrays(new["fits"], new["features"],
                                                                new["hull_voxels"])))
    chunks = chunks + [{"file": name, **{k: len(v) for k, v in new.items()}}]
    arrays: dict[str, np.ndarray] = {}
    stages = {stage: {k: encode_state_value(v, arrays, f"{stage}.{k}") for k, v in state.items()}
              for stage, state in pipe.checkpoint_state().items()}
    state_file = f"checkpoint-state-{n:05d}.npz"
    atomic_write_bytes(partial / state_file, npz_bytes(arrays))
    data = {"checkpoint_format": CHECKPOINT_FORMAT, "frames_done": pipe.frames_done,
            "state_file": state_file, "warnings": list(warnings_),
            "chunks": [InlineTable(c) for c in chunks], "config": config.to_toml_dict(), **stages}
    write_toml(partial / CHECKPOINT, data, header="a checkpoint of hullmocap run for --resume "
               "(docs/formats.md, \"Checkpoints of a run\"); written by hullmocap, not to be edited")
    for old in partial.glob("checkpoint-state-*.npz"):
        if old.name != state_file:
            old.unlink(missing_ok=True)
    return chunks


def read_checkpoint(partial: Path):
    """(config, stages' state {stage: {attribute: value}}, warnings, chunks, per-frame
    results (fits, features, hull_voxels)) of the checkpoint in ``partial``: five items; the
    frames done are ``len(features)``, checked against the checkpoint's ``frames_done``.
    CheckpointError, naming the folder and saying to run again without --resume, for a
    checkpoint of an older hullmocap (``checkpoint.pkl``, never opened), a newer format, or
    missing or inconsistent files."""
    from hullmocap.pipeline.config import RunConfig

    def refuse(why: str):
        return CheckpointError(f"{partial}: {why}; run again without --resume to start over")

    if (partial / OLD_CHECKPOINT).exists():
        raise refuse(f"{OLD_CHECKPOINT} is a checkpoint of an older hullmocap, which this one "
                     "does not read")
    try:
        data = read_toml(partial / CHECKPOINT)
    except ValueError as exc:
        raise refuse(str(exc)) from exc
    version = data.get("checkpoint_format")
    if version != CHECKPOINT_FORMAT:
        raise refuse(f"{CHECKPOINT}: checkpoint_format {version!r}, this hullmocap reads "
                     f"{CHECKPOINT_FORMAT}")
    try:
        config = RunConfig.from_toml_dict(data["config"], source=f"{partial / CHECKPOINT} [config]")
        arrays = load_npz(partial / data["state_file"])
        stages = {k: {a: decode_state_value(v, arrays) for a, v in data[k].items()}
                  for k in ("pipeline", "tracker", "recovery", "fitter") if k in data}
        fits, features, voxels = [], [], []
        chunks = [dict(c) for c in data["chunks"]]
        for c in chunks:
            part = results_from_arrays(load_npz(partial / c["file"]))
            for k, got in zip(("fits", "features", "hull_voxels"), part):
                if len(got) != c[k]:
                    raise refuse(f"{c['file']}: {len(got)} {k}, the checkpoint says {c[k]}")
            fits += part[0]
            features += part[1]
            voxels += part[2]
    except (KeyError, OSError, ValueError) as exc:
        if isinstance(exc, CheckpointError):
            raise
        raise refuse(f"the checkpoint is incomplete or damaged ({type(exc).__name__}: {exc})") from exc
    if len(features) != data["frames_done"]:
        raise refuse(f"the result chunks hold {len(features)} frames, the checkpoint says "
                     f"{data['frames_done']}")
    return config, stages, list(data["warnings"]), chunks, (fits, features, voxels)


def remove_checkpoint(partial: Path) -> None:
    """Remove the checkpoint files hullmocap wrote in ``partial`` (and nothing else)."""
    for path in partial.iterdir():
        if path.is_file() and _OWN_FILE.match(path.name):
            path.unlink(missing_ok=True)
