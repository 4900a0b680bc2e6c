"""End to end on a fixed suite of randomized synthetic captures (hullmocap.synth.randomize):
other bodies, skin tones, clothes, init-pose variants, camera rings and light.

    python benchmarks/randomized.py [--captures 24] [--frames 90] [--mode improved paper] [--json FILE]

Capture ``i`` is ``random_config(i, motion)`` with the motions taken in turn from the built-in
ones and every BVH file of ../shared/data/bvh (turns among them). Each is rendered in memory
and run through the whole pipeline (silhouettes, hull, GVD initialization, trackers,
estimated body, fit); prints per capture the MPJPE (mm, the frames after the init hold) and
the longest run of frames whose hip line is more than 30 degrees off the truth's about Z, then
mean, 90th percentile and worst against the targets (improved: worst <= 60 mm, mean <= 30 mm,
no hip-yaw run over 10 frames). About 15 s per capture on two cores.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

from hullmocap.fit.fitter import FitConfig, stack_fits
from hullmocap.pipeline.frame import process_frames
from hullmocap.skeleton.joints import JOINT_INDEX as JI
from hullmocap.synth.fitdata import capture_grid
from hullmocap.synth.inmemory import RenderedCapture
from hullmocap.synth.randomize import random_config

SHARED = Path(os.environ.get("HULLMOCAP_SHARED_DATA",
                             Path(__file__).resolve().parents[2] / "shared" / "data"))
BUILT_IN = ("wave", "squat", "step", "turn", "reach")
#: the targets: worst and mean MPJPE (mm), and the longest hip-yaw run beyond 30 degrees (frames)
WORST_MM, MEAN_MM, YAW_DEG, YAW_FRAMES = 60.0, 30.0, 30.0, 10


def suite(n: int) -> list[tuple[int, str]]:
    """(seed, motion) of the suite's ``n`` captures."""
    bvh = sorted(str(p) for p in (SHARED / "bvh").glob("*.bvh")) if (SHARED / "bvh").is_dir() else []
    motions = list(BUILT_IN) + bvh
    return [(i, motions[i % len(motions)]) for i in range(n)]


def hip_yaw_run(positions: np.ndarray, truth: np.ndarray, limit_deg: float = YAW_DEG) -> int:
    """The longest run of frames whose hip line (left to right hip, (F, 15, 3) joints) points
    more than ``limit_deg`` away from the truth's about the vertical."""
    def yaw(p):
        d = p[:, JI["r_hip"]] - p[:, JI["l_hip"]]
        return np.arctan2(d[:, 1], d[:, 0])
    off = np.abs(np.degrees(np.angle(np.exp(1j * (yaw(positions) - yaw(truth))))))
    edges = np.diff(np.r_[0, (off > limit_deg).astype(int), 0])
    return int((np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)).max(initial=0))


def run_one(seed: int, motion: str, frames: int, modes) -> dict:
    config = random_config(seed, motion, frames)
    rec = RenderedCapture(config, frames)
    out = {"seed": seed, "motion": Path(motion).stem, "cameras": config.cameras,
           "size": list(config.size), "height": round(rec.scene.dims.height, 3)}
    truth = rec.scene.joints[rec.frame_indices][:, :15]
    held = len(rec.scene.init_frames)
    for mode in modes:
        try:
            res = process_frames(rec.rig, rec.backgrounds, iter(rec.images), capture_grid(rec.config),
                                 ("cam0", "cam1"), fit=FitConfig(mode=mode), fps=config.fps)
        except ValueError as exc:                 # the init pose not found, and the like
            out[mode] = {"error": str(exc).splitlines()[0][:160]}
            continue
        pos = stack_fits(res.fits)["positions"]
        err = np.linalg.norm(pos[held:] - truth[held:len(pos)], axis=-1) * 1000
        out[mode] = {"mpjpe_mm": float(err.mean()), "hip_yaw_run": hip_yaw_run(pos[held:], truth[held:len(pos)])}
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--captures", type=int, default=24)
    parser.add_argument("--frames", type=int, default=90)
    parser.add_argument("--mode", nargs="*", default=["improved", "paper"])
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    rows = []
    for seed, motion in suite(args.captures):
        row = run_one(seed, motion, args.frames, args.mode)
        rows.append(row)
        cells = [f"{m} " + (f"{row[m]['mpjpe_mm']:6.1f} mm, hip yaw run {row[m]['hip_yaw_run']:3d}"
                            if "error" not in row[m] else f"refused: {row[m]['error']}") for m in args.mode]
        print(f"{seed:3d} {row['motion'][:22]:22s} {row['cameras']} cams {row['size'][0]}x{row['size'][1]} "
              f"{row['height']:.2f} m   " + "   ".join(cells), flush=True)
    for mode in args.mode:
        ok = [r[mode] for r in rows if "error" not in r[mode]]
        refused = len(rows) - len(ok)
        if not ok:
            print(f"{mode}: every capture refused")
            continue
        e = np.array([r["mpjpe_mm"] for r in ok])
        yaw = max(r["hip_yaw_run"] for r in ok)
        line = (f"{mode}: mean {e.mean():.1f} mm, 90th percentile {np.percentile(e, 90):.1f}, worst "
                f"{e.max():.1f} over {len(ok)} (refused {refused}); longest hip-yaw run {yaw} frames")
        if mode == "improved":
            met = refused == 0 and e.max() <= WORST_MM and e.mean() <= MEAN_MM and yaw <= YAW_FRAMES
            line += (f"; targets (worst <= {WORST_MM:.0f}, mean <= {MEAN_MM:.0f}, hip yaw <= "
                     f"{YAW_FRAMES} frames): {'met' if met else 'not met'}")
        print(line)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
