"""Silhouettes + visual hull per frame, ours against baselines, in one run.

    python benchmarks/bench_hull.py [--frames 20] [--quick]

Two set-ups: 4 cameras at 320x240 with 64^3 voxels, and 8 cameras at 640x480 with 128^3.
Per set-up it prints ms per frame (all cameras) for:
- ours: background subtraction with shadow removal, and the lookup-table hull carve;
- OpenCV's MOG2 (``detectShadows=True``) for segmentation, with its precision/recall;
- the naive numpy carve that projects every voxel every frame (no lookup tables);
- Open3D's ``VoxelGrid.carve_silhouette`` where Open3D is installed (optional).
The machines are shared and noisy: compare the ratios measured in one run, not absolutes.
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np

from hullmocap.hull.carve import HullCarver, carve_naive
from hullmocap.hull.grid import VoxelGrid
from hullmocap.silhouette.model import BackgroundModel
from hullmocap.synth.config import SynthConfig
from hullmocap.synth.inmemory import RenderedCapture


def best_ms(fn, repeat: int) -> float:
    """Median of ``repeat`` timings of ``fn()``, milliseconds."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1000 * float(np.median(times))


def pr(pred, truth):
    tp = (pred & truth).sum()
    return tp / max(pred.sum(), 1), tp / max(truth.sum(), 1)


def mog2_models(backgrounds):
    models = []
    for bg in backgrounds:
        m = cv2.createBackgroundSubtractorMOG2(history=len(bg), detectShadows=True)
        for img in bg:
            m.apply(img, learningRate=-1)
        models.append(m)
    return models


def run(cameras: int, size: tuple[int, int], voxels: int, frames: int, naive: bool) -> None:
    cfg = SynthConfig(motion="wave", frames=90, cameras=cameras, size=size)
    rec = RenderedCapture(cfg, sample=frames)
    grid = VoxelGrid.from_bounds(cfg.volume_min, cfg.volume_max, voxels)
    t = time.perf_counter()
    models = [BackgroundModel.fit(bg) for bg in rec.backgrounds]
    carver = HullCarver(rec.rig, grid)
    setup = time.perf_counter() - t
    carver.carve(rec.masks[0])                       # compile
    [m.segment(i) for m, i in zip(models, rec.images[0])]

    def ours_sil(k):
        return [m.segment(i) for m, i in zip(models, rec.images[k])]

    sil_ms = np.mean([best_ms(lambda k=k: ours_sil(k), 3) for k in range(len(rec.images))])
    masks = [ours_sil(k) for k in range(len(rec.images))]
    hull_ms = np.mean([best_ms(lambda k=k: carver.carve(masks[k]), 3) for k in range(len(masks))])
    both_ms = np.mean([best_ms(lambda k=k: carver.carve(ours_sil(k)), 3) for k in range(len(masks))])
    p_r = np.array([pr(m, t) for ms, ts in zip(masks, rec.masks) for m, t in zip(ms, ts)])

    mog = mog2_models(rec.backgrounds)
    mog_ms = np.mean([best_ms(lambda k=k: [m.apply(i, learningRate=0) for m, i in zip(mog, rec.images[k])], 3)
                      for k in range(len(rec.images))])
    mog_masks = [[m.apply(i, learningRate=0) == 255 for m, i in zip(mog, imgs)] for imgs in rec.images]
    mog_pr = np.array([pr(m, t) for ms, ts in zip(mog_masks, rec.masks) for m, t in zip(ms, ts)])

    print(f"\n{cameras} cameras {size[0]}x{size[1]}, {grid.shape} voxels ({voxels}^3), "
          f"{len(rec.images)} frames; set-up (models + lookup tables) {setup:.2f} s")
    print(f"  ours: silhouettes {sil_ms:6.2f} ms  hull {hull_ms:6.2f} ms  together {both_ms:6.2f} ms/frame"
          f"   precision {p_r[:, 0].mean():.4f} recall {p_r[:, 1].mean():.4f}")
    print(f"  MOG2 (detectShadows): {mog_ms:6.2f} ms/frame  (ours x{mog_ms / sil_ms:.1f} faster)"
          f"   precision {mog_pr[:, 0].mean():.4f} recall {mog_pr[:, 1].mean():.4f}")
    if naive:
        naive_ms = best_ms(lambda: carve_naive(rec.rig, grid, masks[0]), 1)
        print(f"  naive projection carve: {naive_ms:8.1f} ms/frame  (lookup tables x{naive_ms / hull_ms:.0f} faster)")
    try:
        import open3d  # noqa: F401
    except ImportError:
        print("  Open3D: not installed (pip install open3d to add its carve_silhouette baseline)")
    else:
        o3d_ms = open3d_carve_ms(rec, grid, masks[0])
        print(f"  Open3D carve_silhouette: {o3d_ms:8.1f} ms/frame  (ours x{o3d_ms / hull_ms:.0f} faster)")


def open3d_carve_ms(rec, grid: VoxelGrid, masks) -> float:
    import open3d as o3d

    lo, hi = grid.bounds
    vg = o3d.geometry.VoxelGrid.create_dense(origin=lo, color=[0, 0, 0], voxel_size=grid.voxel_size,
                                             width=hi[0] - lo[0], height=hi[1] - lo[1], depth=hi[2] - lo[2])
    cams = []
    for cam, m in zip(rec.rig, masks):
        p = o3d.camera.PinholeCameraParameters()
        p.intrinsic = o3d.camera.PinholeCameraIntrinsic(cam.width, cam.height, cam.K)
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = cam.R_cam_world, cam.t_cam_world
        p.extrinsic = T
        cams.append((o3d.geometry.Image(m.astype(np.float32)), p))
    t = time.perf_counter()
    for img, p in cams:
        vg.carve_silhouette(img, p)
    return 1000 * (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=12)
    ap.add_argument("--quick", action="store_true", help="only the small set-up")
    args = ap.parse_args()
    run(4, (320, 240), 64, args.frames, naive=True)
    if not args.quick:
        run(8, (640, 480), 128, args.frames, naive=True)


if __name__ == "__main__":
    main()
