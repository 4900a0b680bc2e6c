"""Render rate of the synthetic generator, against the every-pixel oracle in the same run.

    python benchmarks/bench_synth.py [--frames 120] [--cameras 4] [--size 320x240] [--out DIR]

Prints frames/s (all cameras of a frame together) for rendering with culling, for the
every-pixel oracle (``cull=False``), and for a whole capture written to disk (PNG), with the
capture's size. Not part of the test suite: these machines are shared and noisy, so only the
ratio measured in one run means much.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from hullmocap.synth.config import SynthConfig
from hullmocap.synth.generate import build_scene, generate_capture
from hullmocap.synth.render import Renderer


def rate(renderer: Renderer, scene, frames: range, cull: bool) -> float:
    t = time.perf_counter()
    for f in frames:
        renderer.render(scene.primitives(f), f, cull=cull)
    return len(frames) / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=120)
    ap.add_argument("--cameras", type=int, default=4)
    ap.add_argument("--size", default="320x240")
    ap.add_argument("--motion", default="wave")
    ap.add_argument("--out", type=Path, default=None, help="keep the capture here")
    args = ap.parse_args()
    size = tuple(int(v) for v in args.size.split("x"))
    cfg = SynthConfig(motion=args.motion, frames=args.frames, cameras=args.cameras, size=size)
    scene = build_scene(cfg)
    renderer = Renderer(scene.rig, scene.room, cfg.seed, cfg.noise_sigma, cfg.blur_sigma_px)
    sample = range(0, len(scene.motion), max(1, len(scene.motion) // 30))
    culled = rate(renderer, scene, sample, cull=True)
    oracle = rate(renderer, scene, sample, cull=False)
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or Path(tmp) / "capture"
        summary = generate_capture(out, cfg, overwrite=True)
    F = summary["frames"]
    print(f"{args.cameras} cameras {args.size}, motion {args.motion}, {F} frames")
    print(f"  render (culled)          {culled:7.1f} frames/s")
    print(f"  render (every pixel)     {oracle:7.1f} frames/s   (culling speed-up x{culled / oracle:.1f})")
    print(f"  whole capture to disk    {F / summary['total_s']:7.1f} frames/s   "
          f"({summary['total_s']:.1f} s, render part {F / summary['render_s']:.1f} frames/s)")
    print(f"  size on disk             {summary['bytes'] / 1e6:7.1f} MB "
          f"({summary['bytes'] / F / 1e3:.0f} kB per frame)")


if __name__ == "__main__":
    main()
