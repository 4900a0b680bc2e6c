"""What shows a fit, kept in step with it after a refit: report.html redrawn, eval.json
re-scored, and the pictures that cannot be redrawn removed (docs/run.md, ``hullmocap fit``).

The fit itself is :func:`hullmocap.pipeline.offline.refit`; :func:`refit_results` is the whole
operation ``hullmocap fit`` runs: the refit, then :func:`refresh_after_refit`.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

from hullmocap.evaluation.evaluate import evaluate_results
from hullmocap.fileio import atomic_write_text
from hullmocap.pipeline.offline import Refit, refit

from .report import write_report


def refit_results(out: str | os.PathLike, fit=None, capture: str | os.PathLike | None = None,
                  report: bool = True) -> Refit:
    """Fit the skeleton again in the results folder ``out`` (:func:`refit`: ``fit`` a FitConfig,
    None for the folder's own; ``capture`` the capture folder it was made from, None for the one
    run.json names) and bring report.html and eval.json in step with the new fit
    (:func:`refresh_after_refit`): nothing left in ``out`` shows the previous fit."""
    return refresh_after_refit(out, refit(out, fit, capture=capture), report=report)


def refresh_after_refit(out: str | os.PathLike, result: Refit, report: bool = True) -> Refit:
    """After :func:`~hullmocap.pipeline.offline.refit` of the results folder ``out``: redraw
    report.html (if there was one and ``report``; overlays from ``result.capture``), re-score
    eval.json against that capture's truth, and remove what still shows the previous fit and
    cannot be redrawn; the reasons go to ``result.notes``. Returns ``result``."""
    out, capture = Path(out), result.capture
    videos: list[Path] = []
    had_report = (out / "report.html").is_file()
    if had_report and report:
        try:
            drawn = write_report(out, capture, video=result.config.report_video)
            result.report, videos = drawn.path, drawn.videos
            if capture is None:
                result.notes.append("report.html redrawn without overlays: the capture folder is not "
                                    "known or not there (--capture CAPTURE draws them)")
        except Exception as exc:                    # noqa: BLE001 - the refit itself is complete
            result.notes.append(f"report.html not redrawn ({exc})")
    if had_report and result.report is None:
        (out / "report.html").unlink(missing_ok=True)
        shutil.rmtree(out / "pictures", ignore_errors=True)
        result.notes.append("report.html removed: it showed the previous fit (hullmocap report "
                            "OUT --capture CAPTURE draws it again)")
    stale = [name for name in ("overlay.mp4", "overlays") if out / name not in videos]
    if (out / "eval.json").is_file() and not _rescore(out, capture, result):
        stale.append("eval.json")
    for name in stale:
        path = out / name
        if path.exists():
            if path.is_dir():
                shutil.rmtree(path)
            else:
                path.unlink()
            result.notes.append(f"{name} removed: it showed the previous fit")
    return result


def _rescore(out: Path, capture: Path | None, result: Refit) -> bool:
    """Score eval.json again against ``capture``'s truth; False where it cannot be."""
    if capture is None:
        return False
    try:
        m = evaluate_results(out, capture)
    except (FileNotFoundError, ValueError, KeyError) as exc:
        result.notes.append(f"eval.json not re-scored ({exc})")
        return False
    atomic_write_text(out / "eval.json", json.dumps(m, indent=2) + "\n")
    return True
