"""``hullmocap bench``: the timing table's structure on a tiny set-up, and its times against a
clock of the test's own (no assertion on speed: speed is measured by running the command, not
asserted in the suite)."""

from __future__ import annotations

import math
import time

import pytest

from hullmocap.evaluation.bench import PAPER_TABLE_1, bench_setup, format_bench


def test_bench_setup_reports_every_stage_and_baseline(monkeypatch):
    """The stage times and frames/s against a clock of the test's own: every frame's
    silhouettes are made to take at least ``DELAY`` longer, and each call of
    ``FramePipeline.push`` (which holds the stages) is timed from outside."""
    from hullmocap.pipeline import frame

    delay = 0.015
    real_segment, real_push = frame.segment_frame, frame.FramePipeline.push
    pushes = []

    def slow_segment(*args, **kwargs):
        time.sleep(delay)
        return real_segment(*args, **kwargs)

    def timed_push(self, *args, **kwargs):
        t = time.perf_counter()
        real_push(self, *args, **kwargs)
        pushes.append(time.perf_counter() - t)

    monkeypatch.setattr(frame, "segment_frame", slow_segment)
    monkeypatch.setattr(frame.FramePipeline, "push", timed_push)
    r = bench_setup(4, (320, 240), 32, frames=6)
    assert set(r["ours_ms"]) == {"silhouettes", "hull", "tracking", "fit"}
    assert set(r["baseline_ms"]) == set(r["ours_ms"])
    assert all(v > 0 and math.isfinite(v) for v in r["ours_ms"].values())
    n = r["frames"]
    assert n == 5                                  # the frames after the initialization frame
    pushed = sum(pushes[-n:])                      # seconds of the timed frames, from outside
    # the silhouettes took the delay and at most the whole push
    assert delay * 1000 <= r["ours_ms"]["silhouettes"] <= pushed / n * 1000
    # the stages lie inside push: at least n / pushed frames/s; the delay: at most 1 / delay
    assert n / pushed <= r["fps"] <= 1.0 / delay
    assert r["ours_total_ms"] == pytest.approx(sum(r["ours_ms"].values()))
    text = format_bench({"setups": [r], "fit_table_ms": {"paper": {k: 1.0 for k in PAPER_TABLE_1},
                                                         "improved": {k: 1.0 for k in PAPER_TABLE_1}}})
    assert "MOG2" in text and "naive carve" in text and "Powell" in text and "frames/s" in text


@pytest.mark.slow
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
