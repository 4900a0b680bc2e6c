"""End to end on whole clips: the captures made from each shared BVH file at its full length
(the tests and eval_fit.py use their first 90 frames: 10 init, 15 blend, 65 of the clip).

    python benchmarks/eval_long.py [--files NAME ...] [--cache DIR] [--set key=value ...] [--track key=value ...]

Renders each clip (4 cameras 320x240, ``axes`` layout, 64^3 voxels; about a minute per file
here), runs the whole pipeline (silhouettes, hull, trackers, improved fit) and prints the
MPJPE, the trackers' mean 3D error per feature, and the MPJPE per quarter of the clip (where
it goes wrong). ``--set`` changes FitConfig fields (``--set hands_in_reach=false``), ``--track``
TrackingConfig fields (``--track audit=true``);
``--spine bent`` renders the file's spine bending, ``--clavicles file`` the files' own
neck-to-shoulder directions (docs/synth.md). ``--cache`` keeps the
rendered captures between runs (npz files of their images, read without pickle; the scene
and the rig are built again from the clip's SynthConfig).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from hullmocap.fit.fitter import FitConfig, stack_fits
from hullmocap.pipeline.frame import process_frames
from hullmocap.skeleton.joints import FEATURE_JOINTS
from hullmocap.synth.config import SynthConfig
from hullmocap.synth.fitdata import capture_grid
from hullmocap.synth.generate import build_scene
from hullmocap.synth.inmemory import RenderedCapture
from hullmocap.tracking.tracker import TrackingConfig

SHARED_BVH = Path(__file__).resolve().parents[2] / "shared" / "data" / "bvh"
MOST_FRAMES = 2000


class CachedCapture:
    """What :func:`main` uses of a :class:`RenderedCapture`, its images read from a cache file."""

    def __init__(self, config: SynthConfig, arrays):
        self.config = config
        self.scene = build_scene(config)
        self.rig = self.scene.rig
        self.backgrounds = list(arrays["backgrounds"])                  # per camera (N, H, W, 3)
        self.images = [list(cams) for cams in arrays["images"]]         # per frame, per camera
        self.frame_indices = arrays["frame_indices"]


def capture(path: Path, spine: str, cache: Path | None, clavicles: str = "rest"):
    config = SynthConfig(motion=str(path), frames=MOST_FRAMES, size=(320, 240), cameras=4,
                         camera_layout="axes", spine=spine, clavicles=clavicles)
    key = cache / f"{path.stem}_{spine}_{clavicles}.npz" if cache else None
    if key and key.exists():
        with np.load(key, allow_pickle=False) as z:
            return CachedCapture(config, z)
    rec = RenderedCapture(config, MOST_FRAMES)
    if key:
        key.parent.mkdir(parents=True, exist_ok=True)
        np.savez(key, backgrounds=np.stack(rec.backgrounds), images=np.array(rec.images),
                 frame_indices=rec.frame_indices)
    return rec


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--files", nargs="*", default=None, help="BVH file names in ../shared/data/bvh")
    ap.add_argument("--cache", type=Path, default=None)
    ap.add_argument("--spine", choices=("rigid", "bent"), default="rigid")
    ap.add_argument("--clavicles", choices=("rest", "file"), default="rest",
                    help="the synthetic clavicles (docs/synth.md); 'file': the files' own clavicles")
    ap.add_argument("--set", nargs="*", default=[], help="FitConfig fields, key=value (JSON values)")
    ap.add_argument("--track", nargs="*", default=[], help="TrackingConfig fields, key=value (JSON values)")
    args = ap.parse_args()
    fit = FitConfig(**{k: json.loads(v) for k, v in (s.split("=", 1) for s in args.set)})
    tracking = TrackingConfig(**{k: json.loads(v) for k, v in (s.split("=", 1) for s in args.track)})
    if args.cache:
        args.cache.mkdir(parents=True, exist_ok=True)
    files = [SHARED_BVH / f for f in args.files] if args.files else sorted(SHARED_BVH.glob("*.bvh"))
    print(f"{'capture':32s} {'frames':>6s} {'MPJPE':>6s}  quarters            features' mean error (mm)")
    for path in files:
        rec = capture(path, args.spine, args.cache, args.clavicles)
        t = time.perf_counter()
        res = process_frames(rec.rig, rec.backgrounds, (rec.images[i] for i in range(len(rec.images))),
                             capture_grid(rec.config), ("cam0", "cam1"), fit=fit, tracking=tracking)
        truth = rec.scene.joints[rec.frame_indices]
        err = np.linalg.norm(stack_fits(res.fits)["positions"] - truth[:, :15], axis=-1).mean(axis=1) * 1000
        xyz = np.stack([f.xyz for f in res.features])
        feat = np.nanmean(np.linalg.norm(xyz - truth[:, list(FEATURE_JOINTS)], axis=-1), axis=0) * 1000
        quarters = " ".join(f"{q.mean():4.0f}" for q in np.array_split(err, 4))
        print(f"{path.name[:32]:32s} {len(err):6d} {err.mean():6.1f}  {quarters}  "
              f"{' '.join(f'{v:4.0f}' for v in feat)}  ({time.perf_counter() - t:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
