"""The ``hullmocap`` command line: thin subcommands that parse arguments and call the library."""

from __future__ import annotations

import logging
import sys
from dataclasses import replace
from pathlib import Path

import click

from hullmocap import __version__

from .calibrate import calibrate
from .report import report
from .run import bench, check, demo, evaluate, refit_command, run


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise click.BadParameter(f"expected WIDTHxHEIGHT such as 320x240, got {text!r}") from None
    return w, h


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="hullmocap")
@click.option("-v", "--verbose", is_flag=True, help="Log more detail.")
def main(verbose: bool) -> None:
    """hullmocap: marker-free multi-camera motion capture from visual hulls, on a CPU."""
    logging.basicConfig(level=logging.INFO if verbose else logging.WARNING,
                        format="%(levelname)s: %(message)s")


@main.command()
@click.argument("out", type=click.Path(file_okay=False, path_type=Path))
@click.option("--motion", "-m", default=None,
              help="Built-in motion (init, wave, squat, step, turn, reach), a .bvh file, or "
                   "'board': a calibration board moving through the volume. [wave]")
@click.option("--cameras", "-c", type=int, default=None, help="Number of ring cameras. [4]")
@click.option("--size", "-s", default=None, help="Image size WIDTHxHEIGHT. [320x240]")
@click.option("--frames", "-f", type=int, default=None, help="Frames to render. [90]")
@click.option("--seed", type=int, default=None, help="Random seed (textures, noise). [0]")
@click.option("--format", "fmt", type=click.Choice(["png", "mp4"]), default=None,
              help="Image folders or MP4 videos. [png]")
@click.option("--fps", type=float, default=None, help="Frames per second. [30]")
@click.option("--keep-translation", is_flag=True, default=None,
              help="BVH: keep the walk's path (frames leaving the volume are dropped).")
@click.option("--joint-map", type=click.Path(dir_okay=False, exists=True, path_type=Path),
              help="BVH: TOML file of keypoint = \"JointName\" lines (docs/synth.md).")
@click.option("--height", "body_height", type=float, default=None, help="Body height, metres. [1.74]")
@click.option("--body", "body_file", type=click.Path(dir_okay=False, exists=True, path_type=Path),
              help="A body.toml with the proportions to render (overrides --height).")
@click.option("--distortion", "distortion_k1", type=float, default=None,
              help="Radial lens distortion k1 of every camera, e.g. -0.1. [0]")
@click.option("--drift", "illumination_drift", type=float, default=None,
              help="Relative amplitude of a slow illumination change, e.g. 0.1. [0]")
@click.option("--config", "config_file", type=click.Path(dir_okay=False, exists=True, path_type=Path),
              help="A synth.toml (e.g. another capture's truth/synth.toml); flags override it.")
@click.option("--overwrite", is_flag=True, help="Replace OUT if it exists.")
def synth(out: Path, config_file: Path | None, overwrite: bool, joint_map: Path | None,
          body_file: Path | None, size, **flags) -> None:
    """Write a synthetic capture folder OUT with its ground truth in OUT/truth/
    (docs/synth.md). ``--motion board`` writes a board capture for ``calibrate rig`` instead."""
    from hullmocap.fileio import read_toml
    from hullmocap.skeleton.body import BodyDims
    from hullmocap.synth.config import SynthConfig
    from hullmocap.synth.generate import generate_capture

    if flags["motion"] == "board" or (flags["motion"] is None and config_file is not None
                                      and "corners" in read_toml(config_file)):
        _synth_board(out, config_file, overwrite, size, joint_map=joint_map, body=body_file,
                     **flags)
        return
    try:
        config = SynthConfig.load(config_file) if config_file else SynthConfig()
        changes = {("format" if k == "fmt" else k): v for k, v in flags.items() if v is not None}
        if size is not None:
            changes["size"] = _size(size)
        if body_file is not None:
            BodyDims.load(body_file)            # errors name the file
            changes["body"] = read_toml(body_file)
        if joint_map is not None:
            changes["joint_map"] = {k: str(v) for k, v in read_toml(joint_map).items()}
        if "motion" in changes and changes["motion"].lower().endswith(".bvh"):
            changes["motion"] = str(Path(changes["motion"]).resolve())
        config = replace(config, **changes)
        with click.progressbar(length=1, label=f"rendering {out}", file=sys.stderr) as bar:
            def progress(done, total):
                bar.length = total
                bar.update(done - bar.pos)
            summary = generate_capture(out, config, overwrite=overwrite, progress=progress)
    except (ValueError, FileNotFoundError, FileExistsError) as exc:
        raise click.ClickException(str(exc)) from None
    F, C = summary["frames"], summary["cameras"]
    click.echo(f"wrote {out}: {F} frames x {C} cameras at {config.size[0]}x{config.size[1]}, "
               f"{summary['bytes'] / 1e6:.1f} MB; rendering {F / summary['render_s']:.1f} frames/s, "
               f"{summary['total_s']:.1f} s in all")


def _synth_board(out: Path, config_file: Path | None, overwrite: bool, size, **flags) -> None:
    """``hullmocap synth --motion board``: a board capture (hullmocap.synth.board)."""
    from hullmocap.synth.board import BoardSynthConfig, generate_board_capture

    usable = {"cameras", "frames", "seed", "distortion_k1"}
    flag_names = {"fmt": "--format", "fps": "--fps", "keep_translation": "--keep-translation",
                  "joint_map": "--joint-map", "body_height": "--height", "body": "--body",
                  "illumination_drift": "--drift"}
    unused = [flag_names[k] for k, v in flags.items() if k in flag_names and v is not None
              and not (k == "fmt" and v == "png")]
    if unused:
        raise click.ClickException(f"--motion board: {', '.join(unused)} not used for board "
                                   "captures (its options: --cameras, --size, --frames, --seed, "
                                   "--distortion, --config, --overwrite)")
    try:
        config = BoardSynthConfig.load(config_file) if config_file else BoardSynthConfig()
        changes = {k: v for k, v in flags.items() if k in usable and v is not None}
        if size is not None:
            changes["size"] = _size(size)
        config = replace(config, **changes)
        if config.floor_frames > config.frames:
            config = replace(config, floor_frames=config.frames)
        with click.progressbar(length=config.frames, label=f"rendering {out}",
                               file=sys.stderr) as bar:
            cap = generate_board_capture(out, config, overwrite=overwrite,
                                         progress=lambda done, total: bar.update(done - bar.pos))
    except (ValueError, FileNotFoundError, FileExistsError) as exc:
        raise click.ClickException(str(exc)) from None
    floors = " ".join(f"--floor-frame {f}" for f in cap.floor_frames)
    click.echo(f"wrote {out}: board {config.board}, {config.frames} frames x {len(cap.rig)} "
               f"cameras at {config.size[0]}x{config.size[1]}; the board lies on the floor in "
               f"frames {', '.join(map(str, cap.floor_frames)) or 'none'}; true rig in "
               f"{out / 'truth' / 'calibration.toml'}")
    click.echo(f"calibrate it with: hullmocap calibrate rig {out / 'videos'} --board "
               f"{config.board} --out {out / 'calibration.toml'}{' ' + floors if floors else ''}")


main.add_command(calibrate)
main.add_command(run)
main.add_command(report)
main.add_command(evaluate)
main.add_command(demo)
main.add_command(refit_command)
main.add_command(check)
main.add_command(bench)


@main.command("sync")
@click.argument("capture", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--max-lag", type=int, default=30, show_default=True,
              help="Offsets searched: up to this many frames either side of the reference camera.")
@click.option("--frames", type=int, default=None,
              help="Use only the first N frames of each video. [all]")
@click.option("--no-refine", is_flag=True,
              help="Motion energy only: no silhouette-consistency stage (no calibration needed).")
@click.option("--write", is_flag=True,
              help="Write the offsets to CAPTURE/capture.toml [sync] offsets.")
@click.option("--force", is_flag=True, help="With --write: also write offsets of low confidence.")
def sync_command(capture: Path, max_lag: int, frames: int | None, no_refine: bool, write: bool,
                 force: bool) -> None:
    """Estimate the frame offset of each camera of CAPTURE from the silhouettes' motion
    (docs/sync.md). Capture frame k is video frame k + offset; the first camera is the
    reference (offset 0)."""
    from hullmocap.capture.sync import SyncConfig, estimate_offsets, write_offsets

    def one_line(exc: Exception) -> str:
        return "; ".join(part.strip(" -") for part in str(exc).splitlines() if part.strip())

    try:
        with click.progressbar(length=1, label="silhouettes", file=sys.stderr) as bar:
            def progress(done, total):
                bar.length = total
                bar.update(done - bar.pos)
            result = estimate_offsets(capture, max_lag=max_lag, frames=frames,
                                      config=SyncConfig(refine=not no_refine), progress=progress)
    except (ValueError, FileNotFoundError) as exc:
        raise click.ClickException(one_line(exc)) from None
    how = "silhouette consistency" if result.refined else "motion energy only"
    click.echo(f"{'camera':<12} {'offset':>6}  confidence   ({how}; capture frame k = video "
               f"frame k + offset)")
    for cam in result.cameras:
        conf = "reference" if cam == result.reference else f"{result.confidence[cam]:.2f}"
        flag = "  LOW" if cam in result.low_confidence else ""
        click.echo(f"{cam:<12} {result.offsets[cam]:>+6d}  {conf}{flag}")
    for note in result.notes:
        click.echo(f"note: {note}", err=True)
    low = result.low_confidence
    if low:
        click.echo(f"warning: low confidence (below {result.threshold:.2f}) for "
                   f"{', '.join(low)}: check these offsets (docs/sync.md)", err=True)
    if write:
        if low and not force:
            raise click.ClickException(
                f"offsets not written: low confidence for {', '.join(low)} (below "
                f"{result.threshold:.2f}); pass --force to write them anyway")
        try:
            path = write_offsets(capture, result.offsets)
        except (ValueError, FileNotFoundError) as exc:
            raise click.ClickException(one_line(exc)) from None
        click.echo(f"wrote [sync] offsets to {path}")


if __name__ == "__main__":  # pragma: no cover
    main()
