"""``hullmocap run``: the whole pipeline on a capture folder (thin: parses, calls
:func:`hullmocap.runner.run_capture`, prints)."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import click

from .runconfig import RunConfig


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
              help="The frame in the initialization pose. [the first one found]")
@click.option("--voxels", type=int, default=None, help="Voxels along the volume's longest side. [capture.toml's]")
@click.option("--mode", "fit_mode", type=click.Choice(["paper", "improved"]), default=None,
              help="Skeleton fit: the paper's method or the improved one. [improved]")
@click.option("--no-volumes", is_flag=True, help="Do not save silhouettes and hulls (volumes/).")
@click.option("--overwrite", is_flag=True, help="Replace OUT if it exists (only once the run completes).")
def run(capture: Path, out: Path, config_file: Path | None, frames, init_frame, voxels, fit_mode,
        no_volumes: bool, overwrite: bool) -> None:
    """Motion capture of CAPTURE (a capture folder, docs/formats.md) into the results folder OUT:
    silhouettes, visual hulls, initialization, tracking, skeleton fit, exports."""
    from .runner import run_capture

    try:
        config = RunConfig.load(config_file) if config_file else RunConfig()
        config = config.with_overrides(frames=_frames(frames), init_frame=init_frame, voxels=voxels,
                                       fit_mode=fit_mode, volumes=False if no_volumes else None)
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
        summary = run_capture(capture, out, config, overwrite=overwrite, progress=progress)
    except (FileNotFoundError, FileExistsError, ValueError) as exc:
        raise click.ClickException(str(exc)) from None
    finally:
        if bar["bar"] is not None:
            bar["bar"].__exit__(None, None, None)
    s = summary
    click.echo(f"{s.frames} frames ({s.first}..{s.stop - 1}, init pose at {s.init_frame}) in "
               f"{s.wall:.1f} s: {s.frames / s.wall:.1f} frames/s")
    per = ", ".join(f"{k} {v / max(s.frames, 1) * 1000:.1f} ms" for k, v in s.seconds.items())
    click.echo(f"per frame: {per}")
    for w in s.warnings:
        click.echo(f"warning: {w}", err=True)
    click.echo(f"results in {s.out}/ (joints.npz, motion.bvh, joints.trc, features.npz, body.toml, "
               f"config.toml{', volumes/' if config.volumes else ''})")
