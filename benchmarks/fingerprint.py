"""Fingerprints of the pipeline's results, to show that a change of the code (a refactor, a
faster kernel) leaves every fitted frame equal to the bit.

Runs ``hullmocap run`` in both fit modes on three synthetic captures made here (60 frames of
``wave``, ``squat`` and the shared walk01 BVH file) and on the captures of
``../shared/data/foreign_renders``, and writes one SHA-256 per array of joints.npz and
features.npz and per motion.bvh, joints.trc and body.toml::

    python benchmarks/fingerprint.py --out before.json          # on the old code
    python benchmarks/fingerprint.py --compare before.json      # on the new: exit 1 if any differs

About 2 minutes on two cores (``--quick``: wave and one foreign render only).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from hullmocap.pipeline.config import RunConfig
from hullmocap.pipeline.offline import run_capture
from hullmocap.synth.config import SynthConfig
from hullmocap.synth.generate import generate_capture

SHARED = Path(os.environ.get("HULLMOCAP_SHARED_DATA",
                             Path(__file__).resolve().parents[2] / "shared" / "data"))
SYNTHETIC = ("wave", "squat", "bvhtoolbox_walk01.bvh")
FILES = ("motion.bvh", "joints.trc", "body.toml")


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


def fingerprint(results: Path) -> dict[str, str]:
    """SHA-256 (16 hex digits) of each array of joints.npz and features.npz (its dtype, shape
    and bytes) and of each file of FILES in the results folder."""
    out = {}
    for name in ("joints.npz", "features.npz"):
        with np.load(results / name, allow_pickle=False) as npz:
            for key in sorted(npz.files):
                a = npz[key]
                out[f"{name}:{key}"] = _digest(f"{a.dtype}{a.shape}".encode() + a.tobytes())
    for name in FILES:
        out[name] = _digest((results / name).read_bytes())
    return out


def captures(work: Path, quick: bool) -> dict[str, Path]:
    found = {}
    for motion in SYNTHETIC[:1] if quick else SYNTHETIC:
        path = SHARED / "bvh" / motion if motion.endswith(".bvh") else motion
        if motion.endswith(".bvh") and not Path(path).is_file():
            print(f"skipped {motion}: {path} not found", file=sys.stderr)
            continue
        folder = work / f"synth_{Path(motion).stem}"
        generate_capture(folder, SynthConfig(motion=str(path), frames=60), overwrite=True)
        found[folder.name] = folder
    foreign = SHARED / "foreign_renders"
    if foreign.is_dir():
        for folder in sorted(p for p in foreign.iterdir() if (p / "capture.toml").is_file())[:1 if quick else None]:
            found[folder.name] = folder
    else:
        print(f"skipped the foreign renders: {foreign} not found", file=sys.stderr)
    return found


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, help="write the fingerprints here (JSON)")
    parser.add_argument("--compare", type=Path, help="compare with these fingerprints (JSON)")
    parser.add_argument("--quick", action="store_true", help="wave and one foreign render only")
    args = parser.parse_args()
    prints: dict[str, dict[str, str]] = {}
    with tempfile.TemporaryDirectory(prefix="hullmocap-fingerprint-") as tmp:
        work = Path(tmp)
        for name, folder in captures(work, args.quick).items():
            for mode in ("improved", "paper"):
                config = RunConfig(volumes=False, report=False).with_overrides(fit_mode=mode)
                out = work / f"{name}_{mode}"
                run_capture(folder, out, config)
                prints[f"{name}/{mode}"] = fingerprint(out)
                print(f"{name} {mode}: {len(prints[f'{name}/{mode}'])} fingerprints", file=sys.stderr)
    if args.out:
        args.out.write_text(json.dumps(prints, indent=1, sort_keys=True) + "\n")
    if args.compare:
        old = json.loads(args.compare.read_text())
        differ = [f"{run} {key}" for run in sorted(set(old) & set(prints))
                  for key in sorted(set(old[run]) | set(prints[run]))
                  if old[run].get(key) != prints[run].get(key)]
        missing = sorted(set(old) ^ set(prints))
        for line in differ:
            print(f"differs: {line}")
        for run in missing:
            print(f"only in one of the two: {run}")
        print(f"{len(set(old) & set(prints))} runs compared, {len(differ)} fingerprints differ")
        return 1 if differ or missing else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
