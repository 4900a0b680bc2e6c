"""Skeleton-fit timings, like the paper's Table 1, and a generic-optimizer baseline.

    python benchmarks/bench_fit.py [--motion squat] [--frames 90] [--repeat 3]

On a synthetic capture (4 cameras 320x240, 64^3 voxels, true features and the hull of the true
masks, as tests/test_fit.py), per frame: the torso PCA (covariance and eigenvectors of the
torso voxels), the torso segmentation (hull voxels inside the cylinder around the spine), the
layer-1 fit (everything of a frame but layer 2), one layer-2 segment (the rho search of one
limb) and the whole fit, in paper and improved mode. The paper measured 4, 5.5, 16 and 211 ms
on a 1 GHz Athlon; the issue's target for the whole fit is 1.5 ms per frame.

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

import numpy as np
from scipy import ndimage, optimize
from scipy.spatial.transform import Rotation

from hullmocap.fit import FitConfig, Occupancy, SkeletonFitter, _Turning
from hullmocap.skeleton import LIMB_JOINT_INDEX, limb_reference, limb_samples, place_limb
from hullmocap.synth.config import SynthConfig
from hullmocap.synth.fitdata import fit_inputs


def time_stages(d, mode: str) -> tuple[dict[str, float], float]:
    """Median ms per frame of each Table-1 row, and the whole fit's MPJPE (mm)."""
    i0 = d.init_frame
    cfg = FitConfig(mode=mode)
    fitter = SkeletonFitter(d.scene.dims, d.grid, cfg)
    fitter.start(d.features[i0], d.hulls[i0])
    states, fits = [], []
    t = time.perf_counter()
    for f in range(i0 + 1, len(d.features)):
        states.append(fitter.state.copy())
        fits.append(fitter.fit(d.features[f], d.hulls[f]))
    whole = (time.perf_counter() - t) / len(fits) * 1000
    err = np.linalg.norm(np.array([x.positions for x in fits]) - d.joints[i0 + 1:], axis=-1).mean() * 1000
    seg = d.scene.dims.segments
    rows = {"PCA computation": 0.0, "torso segmentation": 0.0, "layer-1 fitting": 0.0,
            "one layer-2 segment": 0.0}
    n = len(fits)
    for k, f in enumerate(range(i0 + 1, len(d.features))):
        fitter.state = states[k]
        occ = Occupancy(d.grid, d.hulls[f])
        t0 = time.perf_counter()
        _, _, _ = fitter._torso_pca(occ)
        t1 = time.perf_counter()
        # segmentation alone: the cylinder selection of _torso_pca without the PCA
        st = fitter.state
        up0, top = st.torso[:, 2], st.neck
        bottom = top - seg.neck_pelvis * up0
        radius = d.scene.dims.radii.torso * cfg.torso_margin
        pts = occ.points_in_box(np.minimum(top, bottom) - radius, np.maximum(top, bottom) + radius)
        rel = pts - top
        along = rel @ (-up0)
        perp = rel + along[:, None] * up0
        keep = (along >= 0) & (along <= seg.neck_pelvis) & (np.einsum("ij,ij->i", perp, perp) <= radius * radius)
        c = pts[keep].mean(axis=0)
        t2 = time.perf_counter()
        np.linalg.eigh(np.cov((pts[keep] - c).T))
        t3 = time.perf_counter()
        # one layer-2 segment: the left arm's search at this frame's geometry
        x = fits[k]
        r, m, e = LIMB_JOINT_INDEX[0]
        ref, fb = limb_reference(0, x.torso, x.pelvis)
        ta = time.perf_counter()
        fitter._layer2(0, x.positions[r], d.features[f, 1], *fitter.lengths[0], ref, fb,
                       states[k].rho[0], occ, None)
        tb = time.perf_counter()
        rows["torso segmentation"] += (t2 - t1) * 1000
        rows["PCA computation"] += (t3 - t2) * 1000
        rows["one layer-2 segment"] += (tb - ta) * 1000
        del t0
    for key in rows:
        rows[key] /= n
    # layer 1: the whole fit with every limb given its rho (no search), less the torso PCA
    fitter.start(d.features[i0], d.hulls[i0])
    t = time.perf_counter()
    for k, f in enumerate(range(i0 + 1, len(d.features))):
        fitter.fit(d.features[f], d.hulls[f], rho=fits[k].rho)
    given = (time.perf_counter() - t) / n * 1000
    rows["layer-1 fitting"] = max(given - rows["PCA computation"] - rows["torso segmentation"], 0.0)
    rows["whole fit (both layers, four limbs)"] = whole
    return rows, err


class ScipyBaseline:
    """Powell over (torso rotation vector relative to t-1, four rho), per frame."""

    def __init__(self, d, mode="improved"):
        self.d = d
        self.fitter = SkeletonFitter(d.scene.dims, d.grid, FitConfig(mode=mode))
        self.torso_pattern = np.random.default_rng(0).uniform(size=(96, 3))

    def run(self) -> tuple[float, float]:
        d, fitter = self.d, self.fitter
        i0 = d.init_frame
        fitter.start(d.features[i0], d.hulls[i0])
        out = []
        t = time.perf_counter()
        for f in range(i0 + 1, len(d.features)):
            smooth = ndimage.gaussian_filter(d.hulls[f].astype(np.float32), 1.0)
            prev = fitter.state.copy()
            feats = d.features[f]

            def pose(params):
                fitter.state = prev.copy()
                frame = Rotation.from_rotvec(params[:3]).as_matrix() @ prev.torso
                axis_point = prev.neck - 0.5 * d.scene.dims.segments.neck_pelvis * prev.torso[:, 2]
                return fitter.fit(feats, d.hulls[f], torso=(frame, axis_point), rho=params[3:])

            def cost(params):
                x = pose(params)
                pts = [self._torso_points(x)]
                for limb, (r, m, e) in enumerate(LIMB_JOINT_INDEX):
                    ref, fb = limb_reference(limb, x.torso, x.pelvis)
                    lp = place_limb(x.positions[r], x.positions[e], x.rho[limb], *fitter.lengths[limb], ref, fb)
                    pts.append(limb_samples(lp, fitter.radii[limb], fitter.pattern))
                return -self._inside(np.concatenate(pts), smooth)

            x0 = np.concatenate([np.zeros(3), prev.rho])
            res = optimize.minimize(cost, x0, method="Powell", options={"xtol": 1e-3, "ftol": 1e-4, "maxfev": 600})
            out.append(pose(res.x).positions)
        dt = (time.perf_counter() - t) / len(out) * 1000
        err = np.linalg.norm(np.array(out) - d.joints[i0 + 1:], axis=-1).mean() * 1000
        return dt, err

    def _torso_points(self, x):
        dims = self.d.scene.dims
        u = self.torso_pattern
        ang = u[:, 0] * 2 * np.pi
        r = np.sqrt(u[:, 1]) * dims.radii.torso
        s = u[:, 2] * dims.segments.neck_pelvis
        neck = x.positions[1]
        fr = x.torso
        return neck - s[:, None] * fr[:, 2] + (r * np.cos(ang))[:, None] * fr[:, 0] + (r * np.sin(ang))[:, None] * fr[:, 1]

    def _inside(self, pts, smooth):
        g = self.d.grid
        ijk = (pts - np.asarray(g.origin)) / g.voxel_size - 0.5
        return float(ndimage.map_coordinates(smooth, ijk.T, order=1, mode="constant").mean())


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
    paper = {"PCA computation": 4.0, "torso segmentation": 5.5, "layer-1 fitting": 16.0,
             "one layer-2 segment": 211.0, "whole fit (both layers, four limbs)": 16 + 5.5 + 4 + 4 * 211.0}
    results = {}
    for mode in ("paper", "improved"):
        runs = [time_stages(d, mode) for _ in range(args.repeat)]
        results[mode] = ({k: statistics.median(r[0][k] for r in runs) for k in runs[0][0]}, runs[0][1])
    print(f"{'ms per frame':38s} {'paper (2002)':>12s} {'paper mode':>11s} {'improved':>9s}")
    for key in paper:
        print(f"{key:38s} {paper[key]:12.1f} {results['paper'][0][key]:11.3f} {results['improved'][0][key]:9.3f}")
    print(f"{'MPJPE (mm)':38s} {'':12s} {results['paper'][1]:11.1f} {results['improved'][1]:9.1f}")
    short = fit_inputs(SynthConfig(motion=args.motion, frames=min(args.frames, args.baseline_frames + 10),
                                   camera_layout="axes"))
    base_ms, base_err = ScipyBaseline(short).run()
    ours = results["improved"][0]["whole fit (both layers, four limbs)"]
    print(f"\nbaseline scipy.optimize (Powell, 7 parameters, {len(short.features) - short.init_frame - 1} frames): "
          f"{base_ms:.1f} ms/frame, MPJPE {base_err:.1f} mm; ours (improved) {ours:.3f} ms/frame: "
          f"{base_ms / ours:.0f}x faster; target 1.5 ms/frame")


if __name__ == "__main__":
    main()
