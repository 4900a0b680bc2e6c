"""The fitted motion's files in a results folder: ``joints.npz``, ``motion.bvh``,
``joints.trc`` and ``body.toml`` (docs/formats.md section 14, docs/export.md), from the
fitter's per-frame results."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from hullmocap.fit.fitter import FrameFit, stack_fits
from hullmocap.skeleton import standard as ss
from hullmocap.skeleton import two_layer
from hullmocap.skeleton.body import BodyDims

from .bvh import write_bvh
from .npz import write_joints
from .trc import write_trc


def write_results(out: str | os.PathLike, fits: list[FrameFit], dims: BodyDims, fps: float,
                  extra: dict[str, np.ndarray] | None = None) -> dict[str, Path]:
    """Write the four files of a fitted sequence into the folder ``out`` (created if needed;
    each file atomically). ``fits``: the per-frame results of :mod:`hullmocap.fit.fitter`;
    ``extra``: more arrays for joints.npz (e.g. ``spine``, ``hinges``). Returns the paths."""
    if not fits:
        raise ValueError("fits: no fitted frame to write")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    a = stack_fits(fits)
    rotations = ss.standard_rotations(a["positions"], a["spine"], a["torso"], a["pelvis"],
                                      a["hinges"], dims)
    paths = {"joints": out / "joints.npz", "bvh": out / "motion.bvh", "trc": out / "joints.trc",
             "body": out / "body.toml"}
    more = {"hinges": a["hinges"], "torso": a["torso"], "pelvis_frame": a["pelvis"]}
    poses = [two_layer.from_fit(f, dims) for f in fits]       # the paper's report (section 7.3)
    more.update(layer1_rotations=np.array([q.rotations for q in poses]),
                layer1_translations=np.array([q.translations for q in poses]),
                layer1_lengths=np.array([q.lengths for q in poses]),
                layer1_phi=np.array([q.phi for q in poses]), layer1_rho=np.array([q.rho for q in poses]))
    more.update(extra or {})
    write_joints(paths["joints"], a["positions"], fps, a["phi"], a["rho"], a["score"], a["flags"],
                 rotations=rotations, extra=more)
    write_bvh(paths["bvh"], a["positions"][:, 2], rotations, dims, fps)
    write_trc(paths["trc"], a["positions"], fps)
    dims.dump(paths["body"])
    return paths
