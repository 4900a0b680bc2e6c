"""``hullmocap run``: the whole pipeline on a capture folder (thin: parses, calls
:func:`hullmocap.pipeline.offline.run_capture`, prints)."""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import click

from hullmocap.pipeline.config import RunConfig


def _frames(text: str | None):
    if text is None:
        return None
    try:
        a, b = text.split(":")
        return int(a), int(b)
    except ValueError:
        raise click.BadParameter(f"expected START:STOP such as 0:300, got {text!r}") from None


@click.command("run")
@click.argument("capture", type=click.Path(file_okay=False, path_type=Path))
@click.argument("out", type=click.Path(file_okay=False, path_type=Path))
@click.option("--config", "config_file", type=click.Path(dir_okay=False, exists=True, path_type=Path),
              help="A config.toml (e.g. another run's OUT/config.toml); flags override it.")
@click.option("--frames", default=None, help="Capture frames START:STOP to process. [all]")
@click.option("--init-frame", type=int, default=None,
              help="The frame in the initialization pose; the run warns of what speaks against it. "
                   "[the first frame of the first hold found]")
@click.option("--voxels", type=int, default=None, help="Voxels along the volume's longest side. [capture.toml's]")
@click.option("--mode", "fit_mode", type=click.Choice(["paper", "improved"]), default=None,
              help="Skeleton fit: the paper's method or the improved one. [improved]")
@click.option("--no-volumes", is_flag=True, help="Do not save silhouettes and hulls (volumes/).")
@click.option("--no-report", is_flag=True, help="Do not write report.html and its pictures.")
@click.option("--no-video", is_flag=True, help="Write the report without the overlay video.")
@click.option("--overwrite", is_flag=True, help="Replace OUT if it exists (only once the run completes).")
@click.option("--resume", is_flag=True,
              help="Continue an interrupted run from its last checkpoint (.OUT.partial/).")
@click.option("--quiet", "-q", is_flag=True, help="No progress bar (warnings and errors still print).")
def run(capture: Path, out: Path, config_file: Path | None, frames, init_frame, voxels, fit_mode,
        no_volumes: bool, no_report: bool, no_video: bool, overwrite: bool, resume: bool,
        quiet: bool) -> None:
    """Motion capture of CAPTURE (a capture folder, docs/formats.md) into the results folder OUT:
    silhouettes, visual hulls, initialization, tracking, skeleton fit, exports."""
    from hullmocap.pipeline.offline import run_capture

    try:
        config = RunConfig.load(config_file) if config_file else RunConfig()
        config = config.with_overrides(frames=_frames(frames), init_frame=init_frame, voxels=voxels,
                                       fit_mode=fit_mode, volumes=False if no_volumes else None,
                                       report=False if no_report else None,
                                       report_video=False if no_video else None)
    except ValueError as exc:
        raise click.ClickException(str(exc)) from None
    bar = {"bar": None, "t0": time.perf_counter()}

    def progress(done: int, total: int) -> None:
        if bar["bar"] is None:
            bar["bar"] = click.progressbar(length=total, label="frames", file=sys.stderr,
                                           item_show_func=lambda x: x)
            bar["bar"].__enter__()
        fps = done / max(time.perf_counter() - bar["t0"], 1e-9)
        bar["bar"].update(1, current_item=f"{fps:.1f} frames/s")

    try:
        summary = run_capture(capture, out, config, overwrite=overwrite,
                              progress=None if quiet else progress, resume=resume)
    except (FileNotFoundError, FileExistsError, ValueError) as exc:
        raise click.ClickException(str(exc)) from None
    finally:
        if bar["bar"] is not None:
            bar["bar"].__exit__(None, None, None)
    if config.report:
        _write_report(out, capture, config.report_video)
    s = summary
    click.echo(f"{s.frames} frames ({s.first}..{s.stop - 1}, init pose at {s.init_frame}) in "
               f"{s.wall:.1f} s: {s.frames / s.wall:.1f} frames/s")
    per = ", ".join(f"{k} {v / max(s.frames, 1) * 1000:.1f} ms" for k, v in s.seconds.items())
    click.echo(f"per frame: {per}")
    for w in s.warnings:
        click.echo(f"warning: {w}", err=True)
    extra = (", volumes/" if config.volumes else "") + (", report.html" if config.report else "")
    click.echo(f"results in {s.out}/ (joints.npz, motion.bvh, joints.trc, features.npz, body.toml, "
               f"config.toml{extra})")


def _write_report(out: Path, capture: Path, video: bool = True) -> None:
    """report.html and its pictures in the results folder ``out`` (hullmocap.viz), after the
    run: a failure there is a warning, not a lost run (the results are complete)."""
    from hullmocap.viz.report import write_report

    try:
        write_report(out, capture, video=video)
    except Exception as exc:                     # noqa: BLE001 - the results are complete
        click.echo(f"warning: report.html not written: {exc}", err=True)


@click.command("eval")
@click.argument("out", type=click.Path(file_okay=False, exists=True, path_type=Path))
@click.argument("capture", type=click.Path(file_okay=False, exists=True, path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object (keys: docs/run.md).")
@click.option("--sample", type=int, default=40, help="Frames scored for silhouettes and hull. [40]")
def evaluate(out: Path, capture: Path, as_json: bool, sample: int) -> None:
    """Score the results folder OUT against the ground truth of CAPTURE (CAPTURE/truth/)."""
    import json

    from hullmocap.evaluation.evaluate import evaluate_results

    try:
        m = evaluate_results(out, capture, sample=sample)
    except (FileNotFoundError, ValueError) as exc:
        raise click.ClickException(str(exc)) from None
    if as_json:
        click.echo(json.dumps(m, indent=2, allow_nan=True))
        return
    click.echo(print_metrics(m))


def print_metrics(m: dict) -> str:
    """The eval metrics as a few lines of text."""
    held = m.get("init_frames_left_out", 0)
    floor = f" (model floor {m['model_floor_mm']:.1f} mm)" if "model_floor_mm" in m else ""
    flex = m["flexion_error_deg"]
    lines = [f"{m['frames']} frames, fit mode {m['mode']}"
             + (f" ({held} frames of the init hold left out)" if held else ""),
             f"MPJPE {m['mpjpe_mm']:.1f} mm{floor}; per joint: "
             + ", ".join(f"{k} {v:.0f}" for k, v in m["mpjpe_per_joint_mm"].items()),
             f"jitter (acceleration error) {m['jitter_mm']:.2f} mm/frame^2",
             f"flexion error median {flex['median']:.1f} deg "
             f"({flex['median_where_bent_30']:.1f} where bent 30 deg or more)"
             + ("; elbows only (the truth has no ankles)"
                if math.isnan(flex["per_limb_median"].get("l_leg", 0.0)) else "")]
    if "features" in m:
        f = m["features"]
        lines.append(f"features: median 3D {f['median_3d_mm']:.1f} mm, 2D {f['median_2d_px']:.2f} px; "
                     f"re-initializations {m['reinitialized']}")
    if "silhouette" in m:
        lines.append("silhouettes precision/recall (outside the 1-px band): " + ", ".join(
            f"{c} {s['precision_outside_band']:.4f}/{s['recall_outside_band']:.4f}" for c, s in m["silhouette"].items()))
    if "hull_iou" in m:
        lines.append(f"hull IoU with the true body: median {m['hull_iou']['median']:.3f}")
    return "\n".join(lines)


@click.command("demo")
@click.argument("out", type=click.Path(file_okay=False, path_type=Path), default=Path("hullmocap-demo"))
@click.option("--motion", "-m", default="wave", help="Built-in motion or a .bvh file. [wave]")
@click.option("--frames", "-f", type=int, default=60, help="Frames to synthesize. [60]")
@click.option("--overwrite", is_flag=True, help="Replace OUT if it exists.")
def demo(out: Path, motion: str, frames: int, overwrite: bool) -> None:
    """Synthesize a capture, run the pipeline on it, and score it against its truth:
    OUT/capture, OUT/results (with eval.json and, if available, report.html)."""
    import json

    from hullmocap.evaluation.evaluate import evaluate_results
    from hullmocap.fileio import atomic_write_text
    from hullmocap.pipeline.offline import run_capture
    from hullmocap.synth.config import SynthConfig
    from hullmocap.synth.generate import generate_capture

    t0 = time.perf_counter()
    if out.exists() and not overwrite:
        raise click.ClickException(f"{out}: already exists (--overwrite replaces it)")
    try:
        config = SynthConfig(motion=motion, frames=frames, camera_layout="axes")
        click.echo(f"synthesizing {frames} frames of {motion} (4 cameras, 320x240) ...")
        generate_capture(out / "capture", config, overwrite=True)
        click.echo("running hullmocap run ...")
        summary = run_capture(out / "capture", out / "results", overwrite=True)
        _write_report(out / "results", out / "capture")
        m = evaluate_results(out / "results", out / "capture")
    except (FileNotFoundError, ValueError) as exc:
        raise click.ClickException(str(exc)) from None
    atomic_write_text(out / "results" / "eval.json", json.dumps(m, indent=2) + "\n")
    click.echo(print_metrics(m))
    click.echo(f"pipeline {summary.frames / summary.wall:.1f} frames/s; demo in "
               f"{time.perf_counter() - t0:.1f} s")
    report = out / "results" / "report.html"
    click.echo(f"results: {out / 'results'}/ (motion.bvh opens in Blender"
               + (f"; open {report} in a browser" if report.is_file() else "") + ")")


@click.command("fit")
@click.argument("out", type=click.Path(file_okay=False, exists=True, path_type=Path))
@click.option("--config", "config_file", type=click.Path(dir_okay=False, exists=True, path_type=Path),
              help="A config.toml whose [fit] table to use (the other tables are ignored).")
@click.option("--mode", "fit_mode", type=click.Choice(["paper", "improved"]), default=None,
              help="Skeleton fit mode.")
@click.option("--capture", "capture", type=click.Path(file_okay=False, exists=True, path_type=Path),
              default=None, help="The capture folder OUT was made from, for the report's overlays "
                                 "and eval.json. [the one run.json names]")
@click.option("--report/--no-report", default=True, show_default=True,
              help="Redraw OUT/report.html if there is one (--no-report removes it: it would show "
                   "the previous fit).")
def refit_command(out: Path, config_file: Path | None, fit_mode: str | None, capture: Path | None,
                  report: bool) -> None:
    """Fit the skeleton again in the results folder OUT from its saved features and volumes,
    with other fit settings (rewrites joints.npz, motion.bvh, joints.trc, body.toml,
    config.toml, and redraws report.html)."""
    from dataclasses import replace

    from hullmocap.fit.fitter import IMPROVEMENTS
    from hullmocap.viz.refresh import refit_results

    try:
        fit = RunConfig.load(config_file).fit if config_file else RunConfig.load(out / "config.toml").fit
        if fit_mode is not None:
            fit = replace(fit, mode=fit_mode, **dict.fromkeys(IMPROVEMENTS))
        t0 = time.perf_counter()
        result = refit_results(out, fit, capture=capture, report=report)
    except (FileNotFoundError, ValueError) as exc:
        raise click.ClickException(str(exc)) from None
    for note in result.notes:
        click.echo(f"note: {note}", err=True)
    click.echo(f"refitted {out} (fit mode {result.config.fit.mode}) in {time.perf_counter() - t0:.1f} s"
               + (f"; open {result.report} in a browser" if result.report else ""))


@click.command("check")
@click.argument("capture", type=click.Path(file_okay=False, path_type=Path))
@click.option("--config", "config_path", type=click.Path(dir_okay=False, exists=True, path_type=Path),
              help="The config.toml the run will use (its init_search, background_frames).")
def check(capture: Path, config_path: Path | None) -> None:
    """Validate the capture folder CAPTURE in seconds before a long run (calibration, videos,
    frame counts and sizes, the volume seen by every camera, camera layout, backgrounds, the
    initialization pose) and say what to fix. Exit status 1 on any error."""
    from hullmocap.capture.check import check_capture, format_findings

    try:
        config = RunConfig.load(config_path) if config_path else RunConfig()
    except ValueError as exc:
        raise click.ClickException(str(exc)) from None
    findings = check_capture(capture, init_search=config.init_search,
                             background_frames=config.background_frames,
                             silhouette=config.silhouette, init_pose=config.tracking.init)
    click.echo(format_findings(findings, capture))
    if any(f.level == "error" for f in findings):
        raise SystemExit(1)


@click.command("bench")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--quick", is_flag=True, help="Only the 4-camera 320x240 set-up.")
def bench(as_json: bool, quick: bool) -> None:
    """Time every stage on synthetic captures against baselines, in one process, with the
    paper's Table 1 beside ours (docs/run.md). About a minute; --quick about 15 s."""
    import json

    from hullmocap.evaluation.bench import format_bench, run_bench

    r = run_bench(quick=quick)
    click.echo(json.dumps(r, indent=2) if as_json else format_bench(r))
