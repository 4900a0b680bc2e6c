"""Skeleton-fit timings, like the paper's Table 1, and a generic-optimizer baseline.

    python benchmarks/bench_fit.py [--motion squat] [--frames 90] [--repeat 3]

On a synthetic capture (4 cameras 320x240, 64^3 voxels, true features and the hull of the true
masks, as tests/test_fit.py), per frame: the torso PCA (covariance and eigenvectors of the
torso voxels), the torso segmentation (hull voxels inside the cylinder around the spine), the
layer-1 fit (everything of a frame but layer 2), one layer-2 segment (the rho search of one
limb) and the whole fit, in paper and improved mode. The paper measured 4, 5.5, 16 and 211 ms
on a 1 GHz Athlon; the target for the whole fit is 1.5 ms per frame (docs/fitting.md, "Speed").

The baseline, in the same run: scipy.optimize.minimize (Powell) fitting the same model's free
parameters per frame (torso rotation, 3, and the four rho, starting from the previous frame)
to the same features and hull, by maximizing the share of torso and limb cylinder samples
inside a smoothed hull (trilinear interpolation of the Gaussian-blurred occupancy). Both
times and both MPJPEs are printed. Timings are medians over ``--repeat`` runs.
"""

from __future__ import annotations

import argparse
import statistics
import time

from hullmocap.evaluation.bench import PAPER_TABLE_1, fit_baseline, fit_table
from hullmocap.synth.config import SynthConfig
from hullmocap.synth.fitdata import fit_inputs


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--motion", default="squat")
    ap.add_argument("--frames", type=int, default=90)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--baseline-frames", type=int, default=30)
    args = ap.parse_args()
    t = time.perf_counter()
    d = fit_inputs(SynthConfig(motion=args.motion, frames=args.frames, camera_layout="axes"))
    print(f"{args.motion}: {len(d.features)} frames, 4 cameras 320x240, {d.grid.shape} voxels, "
          f"inputs built in {time.perf_counter() - t:.1f} s\n")
    paper = dict(PAPER_TABLE_1, **{"whole fit (both layers, four limbs)": 16 + 5.5 + 4 + 4 * 211.0})
    results = {}
    for mode in ("paper", "improved"):
        runs = [fit_table(d, mode) for _ in range(args.repeat)]
        results[mode] = ({k: statistics.median(r[0][k] for r in runs) for k in runs[0][0]}, runs[0][1])
    print(f"{'ms per frame':38s} {'paper (2002)':>12s} {'paper mode':>11s} {'improved':>9s}")
    for key in paper:
        print(f"{key:38s} {paper[key]:12.1f} {results['paper'][0][key]:11.3f} {results['improved'][0][key]:9.3f}")
    print(f"{'MPJPE (mm)':38s} {'':12s} {results['paper'][1]:11.1f} {results['improved'][1]:9.1f}")
    b = fit_baseline(d, args.baseline_frames)
    print(f"\nbaseline {b['name']} (7 parameters), the first {b['frames']} frames: {b['ms']:.1f} ms/frame, "
          f"MPJPE {b['mpjpe_mm']:.1f} mm; ours (improved) on the same frames {b['ours_ms']:.3f} ms/frame, "
          f"MPJPE {b['ours_mpjpe_mm']:.1f} mm: {b['ms'] / b['ours_ms']:.0f}x faster; target 1.5 ms/frame")

if __name__ == "__main__":
    main()
