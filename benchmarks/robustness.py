"""End to end under other capture conditions: camera count, sensor noise, illumination drift,
lens blur and distortion, camera distance and height, resolution.

    python benchmarks/robustness.py [--only NAME ...] [--motions wave step ...] [--frames 90]

Each condition renders the motions (4 cameras 320x240 ``axes`` layout unless the condition
changes it; the shared walk01 BVH by default besides wave and step), runs the whole pipeline
(silhouettes, hull, trackers, improved fit) and prints the MPJPE in mm per motion, or the
error that stopped it (a capture whose init pose is not found says so). About 10 s per
capture here. The tables of docs/fitting.md ("Capture conditions") and the figures of docs/hull.md
("Why these settings") come from this script.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from hullmocap.fit.fitter import stack_fits
from hullmocap.pipeline.frame import process_frames
from hullmocap.silhouette.model import SilhouetteConfig
from hullmocap.synth.config import SynthConfig
from hullmocap.synth.fitdata import capture_grid
from hullmocap.synth.inmemory import RenderedCapture

SHARED_BVH = Path(__file__).resolve().parents[2] / "shared" / "data" / "bvh"

#: name -> (SynthConfig fields, SilhouetteConfig fields)
CONDITIONS = {
    "base": ({}, {}),
    "3 cameras": ({"cameras": 3}, {}),
    "5 cameras": ({"cameras": 5}, {}),
    "6 cameras": ({"cameras": 6}, {}),
    "8 cameras": ({"cameras": 8}, {}),
    "noise 4": ({"noise_sigma": 4.0}, {}),
    "noise 6": ({"noise_sigma": 6.0}, {}),
    "noise 8": ({"noise_sigma": 8.0}, {}),
    "drift 20 %": ({"illumination_drift": 0.2, "drift_period_s": 3.0}, {}),
    "drift 40 %": ({"illumination_drift": 0.4, "drift_period_s": 6.0}, {}),
    "blur 1.5 px": ({"blur_sigma_px": 1.5}, {}),
    "distortion k1 -0.1": ({"distortion_k1": -0.1}, {}),
    "cameras 6 m away": ({"camera_distance": 6.0}, {}),
    "cameras 2.4 m high": ({"camera_height": 2.4}, {}),
    "160x120": ({"size": (160, 120)}, {}),
    "160x120, no opening": ({"size": (160, 120)}, {"open_radius": 0}),
}


def run(motion: str, frames: int, synth: dict, silhouette: dict) -> str:
    try:
        rec = RenderedCapture(SynthConfig(motion=motion, frames=frames, **synth), frames)
        res = process_frames(rec.rig, rec.backgrounds, (rec.images[i] for i in range(len(rec.images))),
                             capture_grid(rec.config), ("cam0", "cam1"),
                             silhouette=SilhouetteConfig(**silhouette))
    except ValueError as e:                   # NotInitPose and the like: the reason
        return f"{type(e).__name__}: {e}"
    truth = rec.scene.joints[rec.frame_indices][:, :15]
    return f"{np.linalg.norm(stack_fits(res.fits)['positions'] - truth, axis=-1).mean() * 1000:.1f}"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", nargs="*", default=None, help=f"conditions, of: {', '.join(CONDITIONS)}")
    ap.add_argument("--motions", nargs="*", default=None,
                    help="built-in motions or BVH paths (default wave, step and the shared walk01)")
    ap.add_argument("--frames", type=int, default=90)
    args = ap.parse_args()
    motions = args.motions or ["wave", "step", str(SHARED_BVH / "bvhtoolbox_walk01.bvh")]
    names = args.only or list(CONDITIONS)
    unknown = [n for n in names if n not in CONDITIONS]
    if unknown:
        ap.error(f"unknown conditions {unknown}; known: {', '.join(CONDITIONS)}")
    print(f"{'condition':22s} " + " | ".join(Path(m).stem[:12] for m in motions) + "   (MPJPE mm)")
    for name in names:
        synth, silhouette = CONDITIONS[name]
        print(f"{name:22s} " + " | ".join(run(m, args.frames, synth, silhouette) for m in motions), flush=True)


if __name__ == "__main__":
    main()
