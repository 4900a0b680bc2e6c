"""``hullmocap bench``: the timing table's structure on a tiny set-up (no timed assertion:
speed is measured by running the command, not asserted in the suite)."""

from __future__ import annotations

import math

from hullmocap.bench import PAPER_TABLE_1, bench_setup, format_bench


def test_bench_setup_reports_every_stage_and_baseline():
    r = bench_setup(4, (320, 240), 32, frames=6)
    assert set(r["ours_ms"]) == {"silhouettes", "hull", "tracking", "fit"}
    assert set(r["baseline_ms"]) == set(r["ours_ms"])
    assert all(v > 0 and math.isfinite(v) for v in r["ours_ms"].values())
    assert r["fps"] == 1000.0 / r["ours_total_ms"]
    text = format_bench({"setups": [r], "fit_table_ms": {"paper": {k: 1.0 for k in PAPER_TABLE_1},
                                                         "improved": {k: 1.0 for k in PAPER_TABLE_1}}})
    assert "MOG2" in text and "naive carve" in text and "Powell" in text and "frames/s" in text
