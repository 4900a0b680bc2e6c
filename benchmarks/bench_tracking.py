"""Tracking five features in the front pair plus triangulation, per frame (target <= 1 ms).

    python benchmarks/bench_tracking.py [--motion wave] [--mode paper|all] [--repeats 7] [--profile]
                                        [--no-head-fix] [--no-audit]

Times the tracker (:class:`hullmocap.tracking.tracker.FeatureTracker`) against the baseline, the
straightforward per-frame code (the ``"reference"`` backend, :class:`hullmocap.tracking.reference.ReferenceTracker`:
whole-image HSV, OpenCV's CamShift chain per feature, dilated masks, the rig's checked
projection and triangulation), in one run: both trackers step through the same frames side by
side (the order alternating), ``--repeats`` passes; printed are the median wall and CPU ms per
frame of each and the median of the per-frame ratios (the machine may be shared: only figures
from one run compare). Both must give the same features (to 1e-9 m); the benchmark checks it.
Silhouettes are computed before the timing (they belong to the silhouette stage's budget).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time

import numpy as np

from hullmocap.silhouette.model import fit_rig, segment_frame
from hullmocap.synth.config import SynthConfig
from hullmocap.synth.inmemory import RenderedCapture
from hullmocap.tracking.start import start_tracking
from hullmocap.tracking.tracker import TrackingConfig


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--motion", default="wave")
    ap.add_argument("--mode", default="paper")
    ap.add_argument("--frames", type=int, default=90)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--profile", action="store_true", help="cProfile the optimized tracker")
    ap.add_argument("--no-head-fix", action="store_true", help="without the head check (head_fix)")
    ap.add_argument("--no-audit", action="store_true", help="without the skin audit (audit)")
    args = ap.parse_args()
    rec = RenderedCapture(SynthConfig(motion=args.motion, frames=args.frames, cameras=4,
                                      size=(320, 240)), sample=args.frames)
    models = fit_rig(rec.rig, rec.backgrounds)
    masks = [segment_frame(models, im) for im in rec.images]
    centre = (np.array(rec.config.volume_min) + np.array(rec.config.volume_max)) / 2

    def start(backend="camshift"):
        return start_tracking(rec.rig, ("cam0", "cam1"), centre, rec.images[0], masks[0],
                              TrackingConfig(mode=args.mode, head_fix=not args.no_head_fix,
                                             audit=not args.no_audit), backend=backend)

    names = ("optimized", "baseline")
    backends = ("camshift", "reference")

    def run():
        """One pass over the capture with both trackers, frame by frame (the order alternating),
        so that both see the same machine load: wall and CPU ms per frame (2, F), features."""
        trackers = [start(b) for b in backends]          # the same start, each its per-frame code
        wall, cpu, xyz = np.zeros((2, len(masks) - 1)), np.zeros((2, len(masks) - 1)), [[], []]
        for f, (im, m) in enumerate(zip(rec.images[1:], masks[1:])):
            for k in ((0, 1) if f % 2 == 0 else (1, 0)):
                c0, t0 = time.thread_time(), time.perf_counter()
                out = trackers[k].update(im, m)
                wall[k, f], cpu[k, f] = time.perf_counter() - t0, time.thread_time() - c0
                xyz[k].append(out.xyz)
        return wall * 1000, cpu * 1000, np.array(xyz)

    _, _, xyz = run()                                               # warm-up, and the check
    if not np.allclose(xyz[0], xyz[1], rtol=0, atol=1e-9, equal_nan=True):
        raise SystemExit("the optimized tracker's features differ from the baseline's")
    if args.profile:
        prof = cProfile.Profile()
        tr = start()
        prof.runcall(lambda: [tr.update(im, m) for im, m in zip(rec.images[1:], masks[1:])])
        pstats.Stats(prof).sort_stats("tottime").print_stats(20)
    walls, cpus = zip(*[run()[:2] for _ in range(args.repeats)])
    wall, cpu = np.concatenate(walls, axis=1), np.concatenate(cpus, axis=1)   # (2, repeats * F)
    print(f"{args.motion}, {args.mode} mode, {len(rec.rig)} cameras {rec.config.size[0]}x"
          f"{rec.config.size[1]}: {wall.shape[1]} frames ({args.repeats} passes), "
          "ms per frame, median [25-75 %], mean:")
    for k, name in enumerate(names):
        q = np.percentile(wall[k], [50, 25, 75])
        print(f"  {name:9s} wall {q[0]:.3f} [{q[1]:.3f}-{q[2]:.3f}] mean {wall[k].mean():.3f}   "
              f"cpu {np.median(cpu[k]):.3f} mean {cpu[k].mean():.3f}")
    ratio = np.median(wall[1] / wall[0])
    # the mean decides: the skin audit runs in some frames only (about 2 ms each)
    print(f"  baseline / optimized, median of per-frame ratios: wall {ratio:.2f}x, cpu "
          f"{np.median(cpu[1] / cpu[0]):.2f}x; target 1 ms/frame (mean): "
          f"{'met' if wall[0].mean() <= 1.0 else 'NOT met'}")


if __name__ == "__main__":
    main()
