"""Tracking five features in the front pair plus triangulation, per frame (target <= 1 ms).

    python benchmarks/bench_tracking.py [--motion wave] [--mode paper|all] [--profile]

Silhouettes are computed before the timing (they belong to the silhouette stage's budget).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time

import numpy as np

from hullmocap.features import start_tracking
from hullmocap.silhouette import fit_rig, segment_frame
from hullmocap.synth.config import SynthConfig
from hullmocap.synth.inmemory import RenderedCapture
from hullmocap.tracking import TrackingConfig


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--motion", default="wave")
    ap.add_argument("--mode", default="paper")
    ap.add_argument("--frames", type=int, default=90)
    ap.add_argument("--profile", action="store_true")
    args = ap.parse_args()
    rec = RenderedCapture(SynthConfig(motion=args.motion, frames=args.frames, cameras=4,
                                      size=(320, 240)), sample=args.frames)
    models = fit_rig(rec.rig, rec.backgrounds)
    masks = [segment_frame(models, im) for im in rec.images]
    centre = (np.array(rec.config.volume_min) + np.array(rec.config.volume_max)) / 2

    def run():
        tr = start_tracking(rec.rig, ("cam0", "cam1"), centre, rec.images[0], masks[0],
                            TrackingConfig(mode=args.mode))
        times = []
        for im, m in zip(rec.images[1:], masks[1:]):
            t = time.perf_counter()
            tr.update(im, m)
            times.append(time.perf_counter() - t)
        return np.array(times) * 1000

    run()
    if args.profile:
        cProfile.runctx("run()", globals(), {"run": run}, "/tmp/track.prof")
        pstats.Stats("/tmp/track.prof").sort_stats("cumulative").print_stats(25)
    t = run()
    print(f"{args.motion}, {args.mode} mode: tracking + triangulation {np.median(t):.2f} ms/frame "
          f"median, {t.mean():.2f} mean, {t.max():.2f} max (target 1 ms)")


if __name__ == "__main__":
    main()
