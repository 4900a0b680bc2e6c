"""How robust is tracking through ``reach`` (hands crossing in front of the torso, then near the
head)? Runs the paper-mode tracker over reach captures of several seeds (textures and sensor
noise) and scores each as tests/test_tracking.py does: the longest identity swap (limit 5
frames) and the frames until each feature is back within 30 mm after an occlusion (limit 10);
also the head's and hands' mean 3D error per phase of the motion (where it goes wrong).

    python benchmarks/reach_seeds.py [--seeds 0-9] [--cache DIR] [--mode paper|all] [--set KEY=VALUE ...]

``--cache`` keeps rendered captures and silhouettes between runs (npz files, read without
pickle; the rig is built again from the seed's SynthConfig); ``--set`` changes a
``TrackingConfig`` field (e.g. ``--set split_hands=false``: an ablation in one command).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from hullmocap.evaluation.evaluate import swap_and_recovery
from hullmocap.skeleton.joints import FEATURE_JOINTS
from hullmocap.tracking.start import InitPoseRecovery, stack, start_tracking, track_sequence
from hullmocap.tracking.tracker import TrackingConfig

FRAMES = 130
# reach's phases (tracked frames, 1-based, at 130 frames): the hands cross in front of the
# torso, are at and behind the head, leave it, and are back in the init pose
PHASES = {"crossing": (30, 57), "head": (58, 82), "exit": (83, 100), "back": (101, 129)}


def capture(seed: int, cache: Path | None):
    """(rig, images, masks, centre, truth (F, 5, 3), visible (F, C, 5)) of a reach capture."""
    from hullmocap.silhouette.model import fit_rig, segment_frame
    from hullmocap.synth.config import SynthConfig
    from hullmocap.synth.generate import build_scene
    from hullmocap.synth.inmemory import RenderedCapture
    config = SynthConfig(motion="reach", frames=FRAMES, seed=seed, cameras=4, size=(320, 240))
    centre = (np.array(config.volume_min) + np.array(config.volume_max)) / 2
    path = cache / f"reach_{seed}.npz" if cache else None
    if path and path.exists():
        with np.load(path, allow_pickle=False) as z:
            images = [list(cams) for cams in z["images"]]
            masks = [list(cams) for cams in z["masks"]]
            return build_scene(config).rig, images, masks, centre, z["truth"], z["visible"]
    rec = RenderedCapture(config, FRAMES)
    models = fit_rig(rec.rig, rec.backgrounds)
    masks = [segment_frame(models, im) for im in rec.images]
    truth = rec.scene.joints[rec.frame_indices][:, list(FEATURE_JOINTS)]
    if path:
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, images=np.array(rec.images), masks=np.array(masks), truth=truth,
                 visible=rec.visible)
    return rec.rig, rec.images, masks, centre, truth, rec.visible


def score(out, truth, visible):
    """Longest identity swap (frames), recovery after each occlusion (frames; 99: never),
    median 3D error (m): the test's definitions (hullmocap.evaluation.evaluate.swap_and_recovery); and the
    mean 3D error (m) of head and hands per phase of :data:`PHASES` (where it goes wrong)."""
    longest, recovery = swap_and_recovery(out["xyz"], out["predicted"], truth, visible[:, :2].all(axis=1))
    err = np.linalg.norm(out["xyz"] - truth, axis=2)
    phases = {name: float(err[a - 1:b, :3].mean()) for name, (a, b) in PHASES.items()}
    return longest, recovery, float(np.median(err)), phases


def run(seed: int, cache: Path | None, config: TrackingConfig):
    rig, images, masks, centre, truth, visible = capture(seed, cache)
    tracker = start_tracking(rig, ("cam0", "cam1"), centre, images[0], masks[0], config)
    recovery = InitPoseRecovery(tracker, rig, ("cam0", "cam1"), centre, masks[0])   # as the pipeline
    out = stack(track_sequence(tracker, zip(images[1:], masks[1:]), recovery))
    return score(out, truth[1:], visible[1:])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0-9", help="a range a-b or a comma list")
    ap.add_argument("--cache", type=Path, default=None)
    ap.add_argument("--mode", default="paper")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a TrackingConfig field (repeatable)")
    args = ap.parse_args()
    overrides = {}
    for item in args.set:
        key, _, value = item.partition("=")
        kind = type(getattr(TrackingConfig(), key))
        overrides[key] = value.lower() in ("1", "true", "yes") if kind is bool else kind(value)
    if "-" in args.seeds:
        lo, hi = (int(v) for v in args.seeds.split("-"))
        seeds = list(range(lo, hi + 1))
    else:
        seeds = [int(v) for v in args.seeds.split(",")]
    passed, totals = 0, dict.fromkeys(PHASES, 0.0)
    for seed in seeds:
        longest, recovery, med, phases = run(seed, args.cache, TrackingConfig(mode=args.mode, **overrides))
        ok = longest <= 5 and bool(recovery) and max(recovery) <= 10
        passed += ok
        for name, e in phases.items():
            totals[name] += e / len(seeds)
        print(f"seed {seed}: longest swap {longest} frames, recovery {recovery} frames, "
              f"median 3D {med * 1000:.1f} mm, head+hands mean per phase (mm) "
              + " ".join(f"{n} {e * 1000:.0f}" for n, e in phases.items())
              + f": {'pass' if ok else 'FAIL'}", flush=True)
    print(f"{passed} of {len(seeds)} seeds pass (swap <= 5 frames, recovery <= 10 frames); "
          "head+hands mean per phase over the seeds (mm): "
          + " ".join(f"{n} {e * 1000:.0f}" for n, e in totals.items()))


if __name__ == "__main__":
    main()
