"""``hullmocap bench``: the timing table's structure on a tiny set-up (no timed assertion:
speed is measured by running the command, not asserted in the suite)."""

from __future__ import annotations

import math

from hullmocap.evaluation.bench import PAPER_TABLE_1, bench_setup, format_bench


def test_bench_setup_reports_every_stage_and_baseline():
    r = bench_setup(4, (320, 240), 32, frames=6)
    assert set(r["ours_ms"]) == {"silhouettes", "hull", "tracking", "fit"}
    assert set(r["baseline_ms"]) == set(r["ours_ms"])
    assert all(v > 0 and math.isfinite(v) for v in r["ours_ms"].values())
    assert r["fps"] == 1000.0 / r["ours_total_ms"]
    text = format_bench({"setups": [r], "fit_table_ms": {"paper": {k: 1.0 for k in PAPER_TABLE_1},
                                                         "improved": {k: 1.0 for k in PAPER_TABLE_1}}})
    assert "MOG2" in text and "naive carve" in text and "Powell" in text and "frames/s" in text


def test_fit_baseline_times_both_fits_on_the_same_frames(inputs):
    """The fit's baseline (docs/fitting.md, "Speed"): the generic optimizer and our fit on the
    same frames, both times and both errors (here 3 frames; the figures are printed by
    ``hullmocap bench``)."""
    from hullmocap.evaluation.bench import fit_baseline

    d = inputs("squat")
    b = fit_baseline(d, 3)
    assert b["frames"] == 3 and "Powell" in b["name"]
    assert all(v > 0 and math.isfinite(v) for k, v in b.items() if k not in ("name", "frames"))
    text = format_bench({"setups": [], "fit_table_ms": {"paper": {k: 1.0 for k in PAPER_TABLE_1},
                                                        "improved": {k: 1.0 for k in PAPER_TABLE_1}},
                         "fit_mpjpe_mm": {"paper": 25.0, "improved": 11.0}, "fit_baseline": b})
    assert "MPJPE (mm), fitting alone" in text and f"MPJPE {b['mpjpe_mm']:.1f} mm" in text
