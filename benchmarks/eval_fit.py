"""Skeleton-fit accuracy, paper mode against improved mode and each improvement switched off
(or, for those off by default, on).

    python benchmarks/eval_fit.py [--frames 90] [--motions wave squat ...] [--spine bent] [--clavicles file]

Fitting alone (true features, the hull of the true masks, true body; 4 cameras 320x240 with
spread viewing axes, 64^3 voxels) and the model floor (perfect inputs, hullmocap.fit.model_floor), MPJPE
in mm, on the built-in motions and on captures made from each BVH file in ../shared/data/bvh.
The tables of docs/fitting.md come from this script.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np

from hullmocap.fit.fitter import (
    IMPROVED_DEFAULTS,
    IMPROVEMENTS,
    FitConfig,
    fit_sequence,
    stack_fits,
)
from hullmocap.fit.model_floor import model_floor
from hullmocap.skeleton.joints import JOINT_NAMES
from hullmocap.synth.config import SynthConfig
from hullmocap.synth.fitdata import fit_inputs

SHARED_BVH = Path(__file__).resolve().parents[2] / "shared" / "data" / "bvh"


def mpjpe(d, config: FitConfig) -> np.ndarray:
    i = d.init_frame
    fits = fit_sequence(d.scene.dims, d.grid, d.features[i:], d.hulls[i:], config)
    return np.linalg.norm(stack_fits(fits)["positions"] - d.joints[i:], axis=-1)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=90)
    ap.add_argument("--motions", nargs="*", default=None)
    ap.add_argument("--spine", choices=("rigid", "bent"), default="rigid",
                    help="BVH captures: the file's spine bending rendered (docs/synth.md)")
    ap.add_argument("--clavicles", choices=("rest", "file"), default="rest",
                    help="BVH captures: the synthetic clavicles (docs/synth.md); 'file': the files' own clavicles")
    args = ap.parse_args()
    motions = args.motions or (["wave", "squat", "step", "turn", "reach"]
                               + sorted(str(p) for p in SHARED_BVH.glob("*.bvh")))
    configs = {"paper": FitConfig(mode="paper"), "improved": FitConfig()}
    for name in IMPROVED_DEFAULTS:
        configs[f"-{name}"] = replace(FitConfig(), **{name: False})
    for name in (k for k in IMPROVEMENTS if k not in IMPROVED_DEFAULTS):     # the ones off
        configs[f"+{name}"] = replace(FitConfig(), **{name: True})
    print("fitting alone, MPJPE mm | model floor paper / improved")
    print(f"{'motion':30s}" + "".join(f"{k:>21s}" for k in configs) + f"{'floor p/i':>14s}")
    per_joint = {"paper": [], "improved": []}
    for m in motions:
        d = fit_inputs(SynthConfig(motion=m, frames=args.frames, camera_layout="axes", spine=args.spine,
                                   clavicles=args.clavicles))
        errs = {k: mpjpe(d, c) for k, c in configs.items()}
        for k in per_joint:
            per_joint[k].append(errs[k].mean(0))
        floors = [model_floor(d.joints, d.scene.dims, configs[k], d.init_frame).mean() * 1000
                  for k in ("paper", "improved")]
        print(f"{Path(m).name[:30]:30s}" + "".join(f"{e.mean() * 1000:21.1f}" for e in errs.values())
              + f"{floors[0]:8.1f} / {floors[1]:.1f}")
    print("\nper joint, mean over the motions (mm): paper / improved")
    p, i = np.mean(per_joint["paper"], 0) * 1000, np.mean(per_joint["improved"], 0) * 1000
    print(", ".join(f"{n} {a:.0f}/{b:.0f}" for n, a, b in zip(JOINT_NAMES, p, i)))


if __name__ == "__main__":
    main()
