"""The ``hullmocap`` command line: thin subcommands that parse arguments and call the library."""

from __future__ import annotations

import logging
import sys
from dataclasses import replace
from pathlib import Path

import click

from . import __version__
from .commands_calibrate import calibrate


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
              help="Built-in motion (init, wave, squat, step, turn, reach) or a .bvh file. [wave]")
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
    """Write a synthetic capture folder OUT with its ground truth in OUT/truth/."""
    from .body import BodyDims
    from .fileio import read_toml
    from .synth.config import SynthConfig
    from .synth.generate import generate_capture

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


main.add_command(calibrate)


if __name__ == "__main__":  # pragma: no cover
    main()
