"""Sweep of `hullmocap sync` on unsynchronized copies of synthetic captures (docs/sync.md).

    python benchmarks/bench_sync.py [--motions reach wave step bvh] [--seeds 4] [--work DIR]
                                    [--size 160x120]

For every motion (the built-in ``reach``, ``wave``, ``step`` and a capture from each BVH file
in the shared data's ``bvh/`` folder) one synchronized capture of 180 frames is rendered
(4 ring cameras, 160x120, as tests/test_sync.py uses), then for each seed an unsynchronized
copy is cut from it: camera 0 (the reference) is 90 frames from frame 30, every other camera
gets an offset drawn uniformly from [-30, 30] and a length from [60, 120] (shortened where the
clip ends); seed s draws the same offsets for every motion. ``estimate_offsets`` (default
settings, ``max_lag`` 30) is run on the copy and each non-reference camera is counted as exact
or wrong, with its confidence.

Prints a line per case and a summary table in the layout of docs/sync.md. The renders are kept
in ``--work`` (default: a temporary folder) and reused when it is given again.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from hullmocap.capture.sync import estimate_offsets
from hullmocap.synth.config import SynthConfig
from hullmocap.synth.generate import generate_capture
from hullmocap.synth.unsync import unsynced_copy

FRAMES = 180       # frames of each synchronized capture
REF_START = 30     # the reference camera's video starts at this frame of it
REF_LENGTH = 90
MAX_LAG = 30
CAMS = ("cam0", "cam1", "cam2", "cam3")
SHARED_BVH = Path(os.environ.get("HULLMOCAP_SHARED_DATA",
                                 Path(__file__).resolve().parents[2] / "shared" / "data")) / "bvh"


def synced(work: Path, motion: str, size=(160, 120)) -> Path:
    """The synchronized capture of ``motion`` (a built-in name or a .bvh path), rendered once."""
    suffix = "" if tuple(size) == (160, 120) else f"_{size[0]}x{size[1]}"
    out = work / (Path(motion).stem + suffix)
    if not (out / "capture.toml").exists():
        generate_capture(out, SynthConfig(motion=motion, frames=FRAMES, cameras=4,
                                          size=tuple(size), background_frames=10,
                                          camera_layout="ring"))
    return out


def unsynced(base: Path, out: Path, offsets: dict[str, int], lengths: dict[str, int]) -> Path:
    """Camera c's video of the copy is frames [REF_START - offsets[c], + lengths[c]) of the
    synchronized capture, so its offset is exactly offsets[c] (hullmocap.synth.unsync)."""
    if out.exists():
        shutil.rmtree(out)
    return unsynced_copy(base, out, offsets, lengths, REF_START)


def draw(rng: np.random.Generator, n_base: int) -> tuple[dict[str, int], dict[str, int]]:
    """Offsets in [-MAX_LAG, MAX_LAG] and lengths in [60, 120] (cut to the clip's end)."""
    offsets, lengths = {CAMS[0]: 0}, {CAMS[0]: REF_LENGTH}
    for cam in CAMS[1:]:
        offsets[cam] = int(rng.integers(-MAX_LAG, MAX_LAG + 1))
        start = REF_START - offsets[cam]
        lengths[cam] = int(min(rng.integers(60, 121), n_base - start))
    return offsets, lengths


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--motions", nargs="+", default=["reach", "wave", "step", "bvh"],
                    help="built-in motions, .bvh paths, or 'bvh' for every shared BVH file")
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--work", type=Path, default=None,
                    help="folder for the renders (kept and reused); default a temporary one")
    ap.add_argument("--size", default="160x120", help="image size WIDTHxHEIGHT")
    args = ap.parse_args()
    size = tuple(int(v) for v in args.size.lower().split("x"))
    motions = []
    for m in args.motions:
        motions += sorted(str(p) for p in SHARED_BVH.glob("*.bvh")) if m == "bvh" else [m]
    work = args.work or Path(tempfile.mkdtemp(prefix="bench_sync_"))
    work.mkdir(parents=True, exist_ok=True)

    rows = {}
    for motion in motions:
        name = Path(motion).stem
        base = synced(work, motion, size)
        n_base = len(os.listdir(base / "videos" / CAMS[0]))
        exact = confident = wrong = 0
        wrong_conf, exact_low = [], []
        for seed in range(args.seeds):
            offsets, lengths = draw(np.random.default_rng(seed), n_base)
            copy = unsynced(base, work / "copy", offsets, lengths)
            t = time.perf_counter()
            res = estimate_offsets(copy, max_lag=MAX_LAG)
            dt = time.perf_counter() - t
            cells = []
            for cam in CAMS[1:]:
                ok = res.offsets[cam] == offsets[cam]
                conf = res.confidence[cam]
                if ok:
                    exact += 1
                    confident += conf >= res.threshold
                    if conf < res.threshold:
                        exact_low.append(conf)
                else:
                    wrong += 1
                    wrong_conf.append(conf)
                cells.append(f"{cam} {offsets[cam]:+3d}->{res.offsets[cam]:+3d} "
                             f"{'ok ' if ok else 'BAD'} {conf:.2f}")
            rep = max(res.periodicity.values())
            print(f"{name:<28} seed {seed}  " + "  ".join(cells) +
                  f"  (periodicity {rep:.2f}, explained {res.explained:.2f}, {dt:.1f} s)",
                  flush=True)
        n = 3 * args.seeds
        rows[name] = (n, exact, confident, wrong, max(wrong_conf, default=None), exact_low)

    print(f"\n| motion (4 cameras, {size[0]}x{size[1]}) | offsets exact | of which conf >= 0.7 "
          "| wrong: largest confidence |")
    print("|---|---|---|---|")
    for name, (n, exact, confident, wrong, worst, _) in rows.items():
        worst_s = "none wrong" if worst is None else f"{wrong} wrong, largest {worst:.2f}"
        print(f"| `{name}` | {exact}/{n} | {confident}/{exact} | {worst_s} |")


if __name__ == "__main__":
    main()
