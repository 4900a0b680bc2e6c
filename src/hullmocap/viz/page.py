"""The HTML of ``report.html`` (:mod:`hullmocap.viz.report` writes it): the sections made from
a run's numbers, tables, embedded figures (base64 ``data:`` URIs) and the page around them, with
its style sheet and its one inline script (which says whether the browser plays the embedded
video). Nothing here reads or writes files."""

from __future__ import annotations

import base64
import datetime as _dt
import html

import numpy as np

from hullmocap import __version__
from hullmocap.skeleton.joints import JOINT_NAMES

from .results_folder import Results


def summary_section(results: Results, capture) -> str:
    """The 'Run' section: frames, init frame, speed, re-initializations, warnings (run.json)."""
    run = results.run or {}
    rows = [("results folder", str(results.path)),
            ("capture", str(capture.path) if capture is not None else "not given"),
            ("frames fitted", f"{results.n_frames} (capture frames {int(results.frames[0])}.."
                              f"{int(results.frames[-1])})" if results.n_frames else "0"),
            ("frames per second (video)", f"{results.fps:g}")]
    if "init_frame" in run:
        rows.append(("initialization pose at frame", str(run["init_frame"])))
    if "fps" in run:
        rows.append(("processing speed", f"{run['fps']:.2f} frames/s"))
    for key, label in (("reinitialized", "tracker re-initializations"),
                       ("empty_hull_frames", "frames with an empty hull")):
        if key in run:
            rows.append((label, str(run[key])))
    if capture is not None:
        rows.append(("cameras", ", ".join(capture.rig.names)))
    body = table(("", ""), rows, header=False)
    warnings = run.get("warnings") or []
    if warnings:
        body += "<p><b>Warnings of the run:</b></p><ul>" + "".join(
            f"<li>{html.escape(str(w))}</li>" for w in warnings) + "</ul>"
    return section("Run", body)


def metrics_section(summary, ev: dict | None) -> str:
    """MPJPE and per-joint errors (with the model floor), flexion, features, silhouettes and
    hull from ``hullmocap eval``'s dict ``ev``; only ``summary``'s MPJPE where ``ev`` is None."""
    ev = ev or {}
    mpjpe = ev.get("mpjpe_mm", summary.mpjpe_mm)
    head = (f'<p class="big">MPJPE <b id="mpjpe">{mpjpe:.1f} mm</b> over {summary.frames} '
            f"frames and {len(JOINT_NAMES)} joints (largest single error {summary.max_mm:.1f} mm"
            + (f"; the model floor, the best this skeleton can do, {ev['model_floor_mm']:.1f} mm"
               if "model_floor_mm" in ev else "")
            + (f"; {summary.missing} joint-frames without a position" if summary.missing else "")
            + ")</p>")
    per = ev.get("mpjpe_per_joint_mm") or dict(zip(JOINT_NAMES, summary.per_joint_mm))
    floor = ev.get("model_floor_per_joint_mm", {})
    tables = [table(("joint", "mean error (mm)", "model floor (mm)"),
                     [(n, _num(per.get(n)), _num(floor.get(n))) for n in JOINT_NAMES])]
    flex = ev.get("flexion_error_deg")
    if flex:
        rows = [(n, _num(v)) for n, v in flex.get("per_limb_median", {}).items()]
        rows += [("all limbs", _num(flex.get("median"))),
                 ("where bent 30 degrees or more", _num(flex.get("median_where_bent_30")))]
        tables.append(table(("limb", "median flexion error (degrees)"), rows))
    feats = ev.get("features")
    if feats:
        rows = [(n, _num(v)) for n, v in feats.get("per_feature_median_3d_mm", {}).items()]
        rows += [("all (3D, mm)", _num(feats.get("median_3d_mm"))),
                 ("all (2D, pixels)", _num(feats.get("median_2d_px"), 2))]
        tables.append(table(("feature", "median error (mm)"), rows))
    sil = ev.get("silhouette")
    if sil:
        tables.append(table(("camera", "precision", "recall", "outside the 1-px band: P / R"),
                             [(c, _num(v.get("precision"), 3), _num(v.get("recall"), 3),
                               f"{_num(v.get('precision_outside_band'), 3)} / "
                               f"{_num(v.get('recall_outside_band'), 3)}") for c, v in sil.items()]))
    iou = ev.get("hull_iou")
    if iou:
        tables.append(table(("hull IoU against the true body", ""),
                             [(k, _num(iou.get(k), 3)) for k in ("mean", "median", "min")]))
    extra = ""
    if "reinitialized" in ev:
        extra = f"<p>Tracker re-initializations: {int(ev['reinitialized'])}.</p>"
    return section("Accuracy against the truth",
                    head + '<div class="cols">' + "".join(tables) + "</div>" + extra)


def _num(v, digits: int = 1) -> str:
    if v is None or not isinstance(v, (int, float, np.floating)) or not np.isfinite(v):
        return "n/a"
    return f"{float(v):.{digits}f}"


def timing_section(run: dict | None) -> str:
    """The 'Timing' table of run.json's seconds per stage (and of a refit's fitting, where
    ``hullmocap fit`` recorded one); '' without them."""
    if not run or not isinstance(run.get("seconds"), dict):
        return ""
    frames = run.get("frames") or 0
    seconds = {k: float(v) for k, v in run["seconds"].items()}
    stages = {k: v for k, v in seconds.items() if k != "wall"}
    total = sum(stages.values())
    rows = [(k, f"{v:.3f}", f"{v / frames * 1000:.2f}" if frames else "n/a",
             f"{100 * v / total:.0f} %" if total > 0 else "n/a") for k, v in stages.items()]
    if "wall" in seconds:
        w = seconds["wall"]
        rows.append(("whole run (wall, with decoding and writing)", f"{w:.3f}",
                     f"{w / frames * 1000:.2f}" if frames else "n/a", ""))
    refit = run.get("refit")
    if isinstance(refit, dict) and "fit_seconds" in refit:
        r = float(refit["fit_seconds"])
        rows.append((f"fit again by hullmocap fit ({refit.get('fit_mode', '?')} mode): the "
                     "joints shown", f"{r:.3f}", f"{r / frames * 1000:.2f}" if frames else "n/a", ""))
    return section("Timing", table(("stage", "seconds", "ms per frame", "share of stages"), rows))


def section(title: str, body: str) -> str:
    """A titled ``<section>`` around HTML ``body``."""
    return f"<section><h2>{html.escape(title)}</h2>{body}</section>\n"


def figure(data: bytes, mime: str, caption: str, cls: str = "") -> str:
    """An ``<img>`` of the image bytes ``data`` (type ``mime``) embedded as a data URI."""
    src = f"data:{mime};base64," + base64.b64encode(data).decode("ascii")
    c = f' class="{cls}"' if cls else ""
    return (f'<figure{c}><img src="{src}" alt="{html.escape(caption)}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")


def table(head: tuple, rows: list[tuple], header: bool = True) -> str:
    """An HTML table of ``rows`` (every cell escaped)."""
    th = "<tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in head) + "</tr>" if header else ""
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>"
                   for r in rows)
    return f"<table>{th}{body}</table>"


_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:2em auto;
max-width:1300px;padding:0 1em;color:#222;background:#fff}
h1{font-size:1.6em;margin-bottom:.2em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em}
table{border-collapse:collapse;margin:.5em 1.5em .5em 0}td,th{border:1px solid #ddd;
padding:.25em .6em;text-align:left}th{background:#f3f3f3}
figure{margin:1em 0}figure img,figure video{max-width:100%;height:auto;border:1px solid #ddd}
figcaption{font-size:.9em;color:#555}.strip{display:grid;gap:.5em;
grid-template-columns:repeat(auto-fill,minmax(380px,1fr))}.strip figure{margin:0}
.cols{display:flex;flex-wrap:wrap;align-items:flex-start}.big{font-size:1.2em}
.notes{background:#fff8e0;border:1px solid #e8d9a0;padding:.5em 1em}.legend{color:#444}
"""

_SCRIPT = """
(function(){var v=document.getElementById('overlay-video'),s=document.getElementById('video-status');
if(!v||!s)return;v.addEventListener('loadeddata',function(){s.textContent='playable, '+
v.videoWidth+'x'+v.videoHeight+', '+v.duration.toFixed(2)+' s';s.dataset.state='ok';});
v.addEventListener('error',function(){s.textContent='this browser cannot play it (H.264 MP4): '+
'open overlay.mp4 in a video player';s.dataset.state='error';});})();
"""


def page(results: Results, notes: list[str], sections: list[str]) -> str:
    """The whole document: title, the notes (what was left out), the sections, the script."""
    when = _dt.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M")
    note_html = ("<div class=notes><ul>" + "".join(f"<li>{html.escape(n)}</li>" for n in notes)
                 + "</ul></div>") if notes else ""
    title = f"hullmocap report: {results.path.name}"
    return (f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>{html.escape(title)}</title><style>{_CSS}</style></head>\n<body>"
            f"<h1>{html.escape(title)}</h1><p>hullmocap {html.escape(__version__)}, {when}. "
            f"How to read this page: docs/report.md.</p>{note_html}\n"
            + "".join(sections) + f"<script>{_SCRIPT}</script></body></html>\n")
