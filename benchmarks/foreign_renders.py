"""End to end on captures our generator did not make: ``../shared/data/foreign_renders``.

    python benchmarks/foreign_renders.py [--only walk01 ...] [--json FILE]

Runs ``hullmocap run`` in both fit modes on each capture there and scores it with ``hullmocap
eval`` (the init hold left out): the init frame found (the hold is frames 0..11), MPJPE
improved and paper, and the targets (improved <= 45 mm on every capture, <= 30 mm mean).
About 2 minutes on two cores. A capture that is refused (no init pose found) prints the reason.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from hullmocap.evaluation.evaluate import evaluate_results
from hullmocap.pipeline.config import RunConfig
from hullmocap.pipeline.offline import run_capture

SHARED = Path(os.environ.get("HULLMOCAP_SHARED_DATA",
                             Path(__file__).resolve().parents[2] / "shared" / "data"))
FOREIGN = SHARED / "foreign_renders"
#: the targets: improved mode on every capture and their mean, mm
EACH_MM, MEAN_MM = 45.0, 30.0


def run_one(folder: Path, work: Path, mode: str) -> dict:
    """One capture in one fit mode: the init frame, MPJPE and warnings, or the error."""
    out = work / f"{folder.name}_{mode}"
    config = RunConfig(volumes=False, report=False).with_overrides(fit_mode=mode)
    try:
        summary = run_capture(folder, out, config)
    except (ValueError, RuntimeError) as exc:
        return {"error": str(exc).splitlines()[0]}
    m = evaluate_results(out, folder)
    return {"init_frame": summary.init_frame, "mpjpe_mm": m["mpjpe_mm"],
            "per_joint_mm": m["mpjpe_per_joint_mm"], "warnings": summary.warnings}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", nargs="*", help="these captures only (folder names)")
    parser.add_argument("--json", type=Path, help="write the figures here")
    args = parser.parse_args()
    if not FOREIGN.is_dir():
        print(f"{FOREIGN}: not found (set HULLMOCAP_SHARED_DATA)", file=sys.stderr)
        return 2
    folders = sorted(p for p in FOREIGN.iterdir() if (p / "capture.toml").is_file())
    if args.only:
        folders = [p for p in folders if p.name in args.only]
    table: dict[str, dict] = {}
    with tempfile.TemporaryDirectory(prefix="hullmocap-foreign-") as tmp:
        for folder in folders:
            table[folder.name] = {mode: run_one(folder, Path(tmp), mode) for mode in ("improved", "paper")}
            row = table[folder.name]
            cells = [f"{mode} " + (f"{r['mpjpe_mm']:6.1f} mm (init {r['init_frame']})" if "error" not in r
                                   else f"refused: {r['error']}") for mode, r in row.items()]
            print(f"{folder.name:16s} " + "   ".join(cells), flush=True)
    imp = [r["improved"]["mpjpe_mm"] for r in table.values() if "error" not in r["improved"]]
    pap = [r["paper"]["mpjpe_mm"] for r in table.values() if "error" not in r["paper"]]
    refused = sum("error" in r["improved"] for r in table.values())
    if imp:
        print(f"improved: mean {np.mean(imp):.1f} mm, worst {max(imp):.1f} mm over {len(imp)} "
              f"(targets: each <= {EACH_MM:.0f}, mean <= {MEAN_MM:.0f}; refused {refused})")
    if pap:
        print(f"paper:    mean {np.mean(pap):.1f} mm, worst {max(pap):.1f} mm over {len(pap)}")
    if args.json:
        args.json.write_text(json.dumps(table, indent=1) + "\n")
    met = refused == 0 and imp and max(imp) <= EACH_MM and np.mean(imp) <= MEAN_MM
    print("targets met" if met else "targets not met")
    return 0


if __name__ == "__main__":
    sys.exit(main())
