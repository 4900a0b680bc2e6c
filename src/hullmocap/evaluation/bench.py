"""``hullmocap bench``: every stage timed on synthetic captures in one process, ours against
baselines, with the paper's Table 1 beside ours (docs/run.md, "hullmocap bench").

Per set-up (4 cameras 320x240 64^3, 8 cameras 640x480 128^3): silhouettes, hull (partial
hulls of camera pairs, intersected, as ``hullmocap run`` does), tracking and fit per frame, and the whole pipeline's frames per second, decoding excluded (the frames are
rendered into memory first), against: OpenCV's MOG2 for the silhouettes, the naive carve that
projects every voxel every frame for the hull, the previous per-frame tracker
(:class:`hullmocap.tracking.reference.ReferenceTracker`) for tracking, and a generic
optimizer (scipy.optimize.minimize, Powell, over the same model's free parameters) for the
fit. Each figure is printed beside its baseline from the same run, as a ratio: the machines
are shared and noisy, so compare ratios, not absolutes.
"""

from __future__ import annotations

import time
from dataclasses import replace

import cv2
import numpy as np
from scipy import ndimage, optimize
from scipy.spatial.transform import Rotation

from hullmocap.fit.fitter import FitConfig, GivenInputs, Occupancy, SkeletonFitter
from hullmocap.skeleton.model import LIMB_JOINT_INDEX, limb_reference, limb_samples, place_limb

#: the paper's Table 1 (1 GHz Athlon, 64^3 voxels, 64 cylinder samples), ms
PAPER_TABLE_1 = {"PCA computation": 4.0, "torso segmentation": 5.5, "layer-1 fitting": 16.0,
                 "one layer-2 segment": 211.0}
#: the paper's online system (segmentation, hull, tracking, rendering), frames per second
PAPER_ONLINE_FPS = "6-7"
#: the goals for the whole offline pipeline, frames per second (docs/run.md)
GOALS_FPS = {(4, (320, 240), 64): 150.0, (8, (640, 480), 128): 20.0}


def fit_table(d, mode: str) -> tuple[dict[str, float], float]:
    """Mean ms per frame of each Table-1 row, and the whole fit's MPJPE (mm)."""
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
    rows = {"PCA computation": 0.0, "torso segmentation": 0.0, "layer-1 fitting": 0.0,
            "one layer-2 segment": 0.0}
    n = len(fits)
    for k, f in enumerate(range(i0 + 1, len(d.features))):
        fitter.state = states[k]
        occ = Occupancy(d.grid, d.hulls[f])
        # the fitter's own two steps of 7.1: the cylinder's voxels, then their principal frame
        t1 = time.perf_counter()
        pts = fitter.torso_voxels(occ)
        t2 = time.perf_counter()
        if len(pts) >= cfg.min_torso_voxels:
            fitter.torso_frame(pts)
        t3 = time.perf_counter()
        # one layer-2 segment: the left arm's search at this frame's geometry
        x = fits[k]
        r, m, e = LIMB_JOINT_INDEX[0]
        ref, fb = limb_reference(0, x.torso, x.pelvis)
        ta = time.perf_counter()
        fitter.layer2(0, x.positions[r], d.features[f, 1], *fitter.lengths[0], ref, fb,
                       states[k].rho[0], occ, None)
        tb = time.perf_counter()
        rows["torso segmentation"] += (t2 - t1) * 1000
        rows["PCA computation"] += (t3 - t2) * 1000
        rows["one layer-2 segment"] += (tb - ta) * 1000
    for key in rows:
        rows[key] /= n
    # layer 1: the whole fit with every limb given its rho (no search), less the torso PCA
    fitter.start(d.features[i0], d.hulls[i0])
    t = time.perf_counter()
    for k, f in enumerate(range(i0 + 1, len(d.features))):
        fitter.fit_given(d.features[f], d.hulls[f], GivenInputs(rho=fits[k].rho))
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
                return fitter.fit_given(feats, d.hulls[f], GivenInputs(torso=(frame, axis_point), rho=params[3:]))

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




def _ms(fn, items) -> float:
    """Mean milliseconds of ``fn(item)`` over ``items``: as ours, a stage's total time over the
    frames (a median would leave out what a baseline does only in some frames, the tracker's
    periodic skin audit; docs/run.md, "Why these settings")."""
    items = list(items)
    t = time.perf_counter()
    for it in items:
        fn(it)
    return 1000 * (time.perf_counter() - t) / max(len(items), 1)


def bench_setup(cameras: int, size: tuple[int, int], voxels: int, frames: int = 30,
                baselines: bool = True) -> dict:
    """Timings (ms per frame, all cameras) of one set-up: ours per stage and in all, the
    baselines, and the whole pipeline's frames per second (decoding excluded)."""
    from hullmocap.hull.carve import carve_naive
    from hullmocap.hull.grid import VoxelGrid
    from hullmocap.pipeline.frame import STAGES, FramePipeline
    from hullmocap.synth.config import SynthConfig
    from hullmocap.synth.inmemory import RenderedCapture
    from hullmocap.tracking.start import start_tracking

    cfg = SynthConfig(motion="wave", frames=frames, cameras=cameras, size=size, camera_layout="axes",
                      init_frames=min(10, frames // 2))
    rec = RenderedCapture(cfg, sample=frames)
    grid = VoxelGrid.from_bounds(cfg.volume_min, cfg.volume_max, voxels)
    front = ("cam0", "cam1")
    warm = FramePipeline(rec.rig, rec.backgrounds, grid, front, dims=rec.scene.dims, hull_groups="pairs")
    for images in rec.images[:3]:                  # compile the kernels, build the tables
        warm.push(images)
    pipe = FramePipeline(rec.rig, rec.backgrounds, grid, front, dims=rec.scene.dims, hull_groups="pairs")
    pipe.share_carvers(warm)
    masks, hulls = [], []
    pipe.push(rec.images[0])                       # initialization: not a per-frame cost
    pipe.seconds = dict.fromkeys(STAGES, 0.0)
    for images in rec.images[1:]:
        pipe.push(images, keep=lambda i, m, h: (masks.append(m), hulls.append(h)))
    n = len(rec.images) - 1
    ours = {k: 1000 * v / n for k, v in pipe.seconds.items()}
    total = sum(ours.values())
    out = {"cameras": cameras, "size": list(size), "voxels": voxels, "frames": n,
           "ours_ms": ours, "ours_total_ms": total, "fps": 1000.0 / total}
    if not baselines:
        return out
    base = {}
    mog = []
    for bg in rec.backgrounds:
        m = cv2.createBackgroundSubtractorMOG2(history=len(bg), detectShadows=True)
        for img in bg:
            m.apply(img, learningRate=-1)
        mog.append(m)
    base["silhouettes"] = ("OpenCV MOG2", _ms(lambda ims: [m.apply(im, learningRate=0) for m, im in zip(mog, ims)],
                                              rec.images[1:]))
    few = list(range(1, min(4, len(rec.images))))
    base["hull"] = ("naive carve", _ms(lambda i: carve_naive(rec.rig, grid, masks[i - 1]), few))
    centre = (np.array(cfg.volume_min) + np.array(cfg.volume_max)) / 2
    m0 = warm.models
    from hullmocap.silhouette.model import segment_frame
    ref = start_tracking(rec.rig, front, centre, rec.images[0], segment_frame(m0, rec.images[0]),
                         backend="reference")
    seq = list(zip(rec.images[1:], masks))
    base["tracking"] = ("per-frame reference tracker", _ms(lambda x: ref.update(*x), seq))
    feats = [f.xyz for f in pipe.features]
    base["fit"] = ("scipy.optimize Powell", _scipy_fit_ms(rec, grid, feats, hulls, min(8, n)))
    out["baseline_ms"] = {k: v[1] for k, v in base.items()}
    out["baseline_names"] = {k: v[0] for k, v in base.items()}
    return out


def _scipy_fit_ms(rec, grid, feats, hulls, count: int) -> float:
    """Per-frame ms of the generic-optimizer fit on the first ``count`` frames after init."""
    class _D:                                   # the shape ScipyBaseline reads
        pass
    d = _D()
    d.scene, d.grid, d.init_frame = rec.scene, grid, 0
    d.features = np.array(feats[:count + 1])
    d.hulls = np.array([hulls[0]] + hulls[:count])
    d.joints = rec.scene.joints[rec.frame_indices[:count + 1], :15]
    ms, _ = ScipyBaseline(d).run()
    return ms


def run_bench(quick: bool = False) -> dict:
    """Both set-ups (only the small one with ``quick``) and the fit table (paper mode and
    improved, on the small set-up's fit inputs)."""
    from hullmocap.synth.config import SynthConfig
    from hullmocap.synth.fitdata import fit_inputs

    setups = [(4, (320, 240), 64, 30)] + ([] if quick else [(8, (640, 480), 128, 12)])
    results = {"setups": [bench_setup(c, s, v, f) for c, s, v, f in setups]}
    d = fit_inputs(SynthConfig(motion="squat", frames=40, camera_layout="axes"))
    tables = {mode: fit_table(d, mode) for mode in ("paper", "improved")}
    results["fit_table_ms"] = {mode: t[0] for mode, t in tables.items()}
    results["fit_mpjpe_mm"] = {mode: t[1] for mode, t in tables.items()}
    results["fit_baseline"] = fit_baseline(d, 6 if quick else 15)
    results["paper_table_1_ms"] = dict(PAPER_TABLE_1)
    return results


def fit_baseline(d, frames: int) -> dict:
    """The generic optimizer (:class:`ScipyBaseline`) and our improved fit on the same first
    ``frames`` frames after the init pose of fit inputs ``d`` (fitting alone): ms per frame and
    MPJPE (mm) of each."""
    short = replace(d, joints=d.joints[:d.init_frame + frames + 1],
                    features=d.features[:d.init_frame + frames + 1], hulls=d.hulls[:d.init_frame + frames + 1])
    ms, err = ScipyBaseline(short).run()
    ours_ms, ours_err = fit_table(short, "improved")
    return {"name": "scipy.optimize Powell", "frames": frames, "ms": ms, "mpjpe_mm": err,
            "ours_ms": ours_ms["whole fit (both layers, four limbs)"], "ours_mpjpe_mm": ours_err}


def format_bench(r: dict) -> str:
    lines = []
    for s in r["setups"]:
        key = (s["cameras"], tuple(s["size"]), s["voxels"])
        goal = GOALS_FPS.get(key)
        lines.append(f"{s['cameras']} cameras {s['size'][0]}x{s['size'][1]}, {s['voxels']}^3 voxels "
                     f"({s['frames']} frames of wave), ms per frame:")
        lines.append(f"  {'stage':12s} {'ours':>9s} {'baseline':>10s} {'ratio':>8s}  baseline")
        for k, v in s["ours_ms"].items():
            b = s.get("baseline_ms", {}).get(k)
            ratio = f"{b / v:7.1f}x" if b else ""
            bs = f"{b:10.2f}" if b else ""
            lines.append(f"  {k:12s} {v:9.3f} {bs:>10s} {ratio:>8s}  {s.get('baseline_names', {}).get(k, '')}")
        lines.append(f"  whole pipeline (decoding excluded): {s['ours_total_ms']:.2f} ms, {s['fps']:.0f} frames/s"
                     + (f"; goal {goal:.0f} frames/s: {'met' if s['fps'] >= goal else 'NOT met'}" if goal else ""))
    lines.append(f"\nfit, ms per frame (the paper's Table 1: 1 GHz Athlon; its online system "
                 f"{PAPER_ONLINE_FPS} frames/s without fitting):")
    lines.append(f"  {'':38s} {'paper 2002':>10s} {'paper mode':>11s} {'improved':>9s}")
    t = r["fit_table_ms"]
    paper = dict(PAPER_TABLE_1)
    paper["whole fit (both layers, four limbs)"] = (sum(PAPER_TABLE_1.values())
                                                    + 3 * PAPER_TABLE_1["one layer-2 segment"])
    for k in t["paper"]:
        lines.append(f"  {k:38s} {paper.get(k, float('nan')):10.1f} {t['paper'][k]:11.3f} {t['improved'][k]:9.3f}")
    if "fit_mpjpe_mm" in r:
        m = r["fit_mpjpe_mm"]
        lines.append(f"  {'MPJPE (mm), fitting alone':38s} {'':10s} {m['paper']:11.1f} {m['improved']:9.1f}")
    b = r.get("fit_baseline")
    if b:
        lines.append(f"  baseline {b['name']} over the same model's free parameters, first {b['frames']} "
                     f"frames: {b['ms']:.1f} ms/frame, MPJPE {b['mpjpe_mm']:.1f} mm; ours (improved) "
                     f"{b['ours_ms']:.3f} ms/frame, MPJPE {b['ours_mpjpe_mm']:.1f} mm: "
                     f"{b['ms'] / b['ours_ms']:.0f}x faster; target 1.5 ms/frame")
    return "\n".join(lines)
