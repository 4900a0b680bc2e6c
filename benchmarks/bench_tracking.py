"""Tracking five features in the front pair plus triangulation, per frame (target <= 1 ms).

    python benchmarks/bench_tracking.py [--motion wave] [--mode paper|all] [--repeats 7] [--profile]

Times the tracker (:class:`hullmocap.tracking.FeatureTracker`) against the baseline, the
straightforward per-frame code it replaced (:class:`hullmocap.tracking_reference.ReferenceTracker`:
whole-image HSV, dilated masks, the rig's checked projection and triangulation), in one run:
the two alternate over ``--repeats`` passes over the capture, each pass's median ms/frame is
kept, and the medians of those are printed with their ratio (the machine may be shared: only
figures from one run compare). Both must give the same features; the benchmark checks it.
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
from hullmocap.tracking import FeatureTracker, TrackingConfig
from hullmocap.tracking_reference import ReferenceTracker


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--motion", default="wave")
    ap.add_argument("--mode", default="paper")
    ap.add_argument("--frames", type=int, default=90)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--profile", action="store_true", help="cProfile the optimized tracker")
    args = ap.parse_args()
    rec = RenderedCapture(SynthConfig(motion=args.motion, frames=args.frames, cameras=4,
                                      size=(320, 240)), sample=args.frames)
    models = fit_rig(rec.rig, rec.backgrounds)
    masks = [segment_frame(models, im) for im in rec.images]
    centre = (np.array(rec.config.volume_min) + np.array(rec.config.volume_max)) / 2

    def run(cls):
        tr = start_tracking(rec.rig, ("cam0", "cam1"), centre, rec.images[0], masks[0],
                            TrackingConfig(mode=args.mode))
        tr.__class__ = cls                      # the same start, then that class's per-frame code
        times, xyz = [], []
        for im, m in zip(rec.images[1:], masks[1:]):
            t = time.perf_counter()
            out = tr.update(im, m)
            times.append(time.perf_counter() - t)
            xyz.append(out.xyz)
        return np.array(times) * 1000, np.array(xyz)

    classes = {"optimized": FeatureTracker, "baseline": ReferenceTracker}
    results = {name: run(cls) for name, cls in classes.items()}      # warm-up, and the check
    if not np.array_equal(results["optimized"][1], results["baseline"][1], equal_nan=True):
        raise SystemExit("the optimized tracker's features differ from the baseline's")
    if args.profile:
        prof = cProfile.Profile()
        prof.runcall(run, FeatureTracker)
        pstats.Stats(prof).sort_stats("tottime").print_stats(20)
    medians = {name: [] for name in classes}
    for _ in range(args.repeats):
        for name, cls in classes.items():
            medians[name].append(np.median(run(cls)[0]))
    print(f"{args.motion}, {args.mode} mode, {len(rec.rig)} cameras {rec.config.size[0]}x"
          f"{rec.config.size[1]}, {args.frames - 1} frames x {args.repeats} repeats "
          "(median over repeats of the per-repeat median ms/frame):")
    for name in classes:
        m = np.array(medians[name])
        print(f"  {name:9s} {np.median(m):.3f} ms/frame  (repeats: {m.min():.3f}-{m.max():.3f})")
    ratio = np.median(medians["baseline"]) / np.median(medians["optimized"])
    print(f"  baseline / optimized = {ratio:.2f}x; target 1 ms/frame: "
          f"{'met' if np.median(medians['optimized']) <= 1.0 else 'NOT met'}")


if __name__ == "__main__":
    main()
