"""``hullmocap report``: the pictures and ``report.html`` of a results folder (thin: parses,
calls :func:`hullmocap.viz.write_report`, prints)."""

from __future__ import annotations

from pathlib import Path

import click


def _names(values: tuple[str, ...]) -> list[str] | None:
    names = [n.strip() for v in values for n in v.split(",") if n.strip()]
    return names or None


@click.command("report")
@click.argument("out", type=click.Path(file_okay=False, path_type=Path))
@click.option("--capture", "capture", type=click.Path(file_okay=False, path_type=Path),
              default=None, help="The capture folder OUT was made from: overlays, and the "
                                 "comparison with its truth/ where it has one.")
@click.option("--video/--no-video", default=True, show_default=True,
              help="Write OUT/overlay.mp4 (H.264) of every fitted frame (needs --capture).")
@click.option("--cameras", multiple=True, metavar="NAMES",
              help="Cameras of the overlays, comma-separated or repeated. [all]")
@click.option("--per-camera", is_flag=True, help="Also one video per camera in OUT/overlays/.")
@click.option("--strip", type=click.IntRange(min=0), default=6, show_default=True,
              help="Overlay frames in the report's frame strip.")
@click.option("--views", type=click.IntRange(min=0), default=3, show_default=True,
              help="3D views of hull and skeleton, spread over the frames.")
@click.option("--view-frame", "view_frames", type=int, multiple=True,
              help="Capture frame of a 3D view (repeatable; replaces --views).")
def report(out: Path, capture: Path | None, video: bool, cameras: tuple[str, ...],
           per_camera: bool, strip: int, views: int, view_frames: tuple[int, ...]) -> None:
    """Write OUT/report.html, one self-contained page about the run in the results folder OUT
    (metrics, plots, overlay frames, 3D views, timings), and its pictures (docs/report.md)."""
    from hullmocap.viz import write_report

    try:
        result = write_report(out, capture, video=video, cameras=_names(cameras),
                              per_camera=per_camera, strip=strip, views=views,
                              view_frames=list(view_frames) or None)
    except (FileNotFoundError, ValueError) as exc:
        raise click.ClickException(str(exc)) from None
    if result.metrics is not None:
        click.echo(f"MPJPE {result.metrics['mpjpe_mm']:.1f} mm against the truth")
    for note in result.notes:
        click.echo(f"note: {note}", err=True)
    click.echo(f"wrote {result.path} ({len(result.pictures)} pictures"
               + (f", {', '.join(str(v) for v in result.videos)}" if result.videos else "") + ")")
