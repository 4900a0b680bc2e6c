"""``hullmocap calibrate``: camera intrinsics from board images or videos, and imports of other
tools' calibrations, into calibration.toml (docs/calibration.md). Thin: parses, calls
:mod:`hullmocap.calibrate.intrinsics` / :mod:`hullmocap.camera.importers`, prints."""

from __future__ import annotations

import sys
from pathlib import Path

import click
import cv2

from hullmocap.calibrate.boards import DEFAULT_MAX_BLUR_PX

_OUT_HELP = "calibration.toml to write or update (other cameras in it are kept)."


def _size(text: str | None) -> tuple[int, int] | None:
    if text is None:
        return None
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise click.BadParameter(f"expected WIDTHxHEIGHT such as 1920x1080, got {text!r}",
                                 param_hint="--size") from None
    if w <= 0 or h <= 0:
        raise click.BadParameter(f"expected positive WIDTHxHEIGHT, got {text!r}", param_hint="--size")
    return w, h


def _fail(exc: BaseException) -> click.ClickException:
    if isinstance(exc, cv2.error):
        text = str(exc).strip().splitlines()
        return click.ClickException(f"OpenCV failed: {text[-1] if text else exc}")
    return click.ClickException(str(exc))


def _update(out: Path, cameras, keep_pose: bool) -> list[str]:
    """Write ``cameras`` into ``out`` (atomically), replacing cameras of the same name and keeping
    the others in their order; returns notes for the user."""
    from hullmocap.camera.model import Camera, Rig

    notes = []
    existing = list(Rig.load(out).cameras) if out.exists() else []
    names = [c.name for c in existing]
    for cam in cameras:
        if cam.name in names:
            i = names.index(cam.name)
            old = existing[i]
            if keep_pose and (old.rvec.any() or old.t_cam_world.any()):
                cam = Camera.from_rvec(cam.name, cam.K, cam.dist, cam.size, old.rvec, old.t_cam_world)
                notes.append(f"kept the pose of camera {cam.name!r} from {out}; its intrinsics "
                             "changed, so calibrate the rig again")
            existing[i] = cam
            notes.append(f"camera {cam.name!r}: replaced in {out}")
        else:
            existing.append(cam)
            names.append(cam.name)
            notes.append(f"camera {cam.name!r}: added to {out}")
    Rig(tuple(existing)).dump(out)
    return notes


@click.group()
def calibrate() -> None:
    """Calibrate cameras, or import calibrations from other tools (docs/calibration.md)."""


@calibrate.command("intrinsics")
@click.argument("sources", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--board", "-b", required=True,
              help="checkerboard:COLSxROWS:SQUARE_M (inner corners) or "
                   "charuco:COLSxROWS:SQUARE_M:MARKER_M:DICT (squares); metres.")
@click.option("--camera", "-c", "camera_name", required=True,
              help="Camera name in calibration.toml (names its videos/<name>.mp4).")
@click.option("--out", "-o", type=click.Path(dir_okay=False, path_type=Path),
              default=Path("calibration.toml"), show_default=True, help=_OUT_HELP)
@click.option("--size", "-s", default=None,
              help="Expected image size WIDTHxHEIGHT; images of another size are refused.")
@click.option("--every", type=int, default=None,
              help="Videos: examine every N-th frame. [about 200 frames per video]")
@click.option("--max-views", type=int, default=40, show_default=True,
              help="Use at most this many views, chosen for coverage and pose.")
@click.option("--max-blur", type=float, default=DEFAULT_MAX_BLUR_PX, show_default=True,
              help="Refuse views whose board edges are wider than this, pixels.")
@click.option("--fix-k3", is_flag=True, help="Hold k3 at 0 (few views, or a narrow lens).")
@click.option("--fix-aspect", is_flag=True, help="Hold fx = fy.")
@click.option("--zero-tangent", is_flag=True, help="Hold p1 = p2 = 0.")
def intrinsics(sources, board, camera_name, out, size, every, max_views, max_blur, fix_k3,
               fix_aspect, zero_tangent) -> None:
    """Calibrate one camera's intrinsics from SOURCES: images, folders of images or videos of a
    calibration board. Writes the camera into calibration.toml (identity pose for a new one)."""
    from hullmocap.calibrate.boards import parse_board
    from hullmocap.calibrate.intrinsics import calibrate_intrinsics

    try:
        parsed = parse_board(board)
        with click.progressbar(length=1, label=f"finding {parsed.spec}", file=sys.stderr) as bar:
            def progress(done, total):
                bar.length = total or done
                bar.update(done - bar.pos)
            result = calibrate_intrinsics(list(sources), parsed, size=_size(size), every=every,
                                          max_views=max_views, max_blur_px=max_blur,
                                          fix_k3=fix_k3, fix_aspect_ratio=fix_aspect,
                                          zero_tangent=zero_tangent, progress=progress)
        notes = _update(out, [result.camera(camera_name)], keep_pose=True)
    except (ValueError, FileNotFoundError, cv2.error) as exc:
        raise _fail(exc) from None
    click.echo(f"camera {camera_name}: {result.summary()}")
    for n in notes:
        click.echo(n)


@calibrate.command("import")
@click.argument("file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--out", "-o", type=click.Path(dir_okay=False, path_type=Path),
              default=Path("calibration.toml"), show_default=True, help=_OUT_HELP)
@click.option("--units", "-u", default="m", show_default=True,
              help="Units of the file's translations: m, cm, mm, or board:SQUARE_M for a "
                   "calibration in board squares (anipose).")
@click.option("--size", "-s", default=None,
              help="Image size WIDTHxHEIGHT, for files that do not record it.")
@click.option("--name", "names", default=None,
              help="New camera names, comma-separated, one per camera in file order.")
@click.option("--extrinsics", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="OpenCV stereo: the file with R and T (camera 2 from camera 1).")
def import_(file, out, units, size, names, extrinsics) -> None:
    """Import FILE: an anipose/aniposelib/Pose2Sim calibration.toml, OpenCV YAML/XML intrinsics
    (e.g. left_intrinsics.yml) or a Middlebury _par.txt, into calibration.toml in metres."""
    from hullmocap.camera.importers import import_calibration

    try:
        names = None if names is None else [n.strip() for n in names.split(",")]
        rig = import_calibration(file, units, size=_size(size), extrinsics=extrinsics, names=names)
        notes = _update(out, list(rig), keep_pose=False)
    except (ValueError, FileNotFoundError, cv2.error) as exc:
        raise _fail(exc) from None
    click.echo(f"imported {len(rig)} camera{'s' if len(rig) != 1 else ''} from {file}:")
    for c in rig:
        click.echo(f"  {c.name}: {c.width}x{c.height}, fx {c.K[0, 0]:.2f}, fy {c.K[1, 1]:.2f}, "
                   f"cx {c.K[0, 2]:.2f}, cy {c.K[1, 2]:.2f}, centre {[round(v, 4) for v in c.center.tolist()]} m")
    for n in notes:
        click.echo(n)
    from hullmocap.calibrate.floor_align import camera_world
    cam = camera_world(rig)
    if cam is not None and len(rig) > 1:
        click.echo(f"note: the world of {file} is camera {cam}'s frame (y down, not Z up on the "
                   f"floor); align it: hullmocap calibrate align {out} --board BOARD --image "
                   f"{cam}=FLOOR_IMAGE, or --camera-height H (docs/calibration.md, \"Floor "
                   "alignment\")", err=True)


@calibrate.command("rig")
@click.argument("videos_dir", type=click.Path(file_okay=False, path_type=Path))
@click.option("--board", "-b", required=True,
              help="checkerboard:COLSxROWS:SQUARE_M (inner corners) or "
                   "charuco:COLSxROWS:SQUARE_M:MARKER_M:DICT (squares); metres.")
@click.option("--out", "-o", type=click.Path(dir_okay=False, path_type=Path),
              default=Path("calibration.toml"), show_default=True, help=_OUT_HELP)
@click.option("--intrinsics", "-i", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="calibration.toml with every camera's intrinsics (calibrate intrinsics); its "
                   "cameras name the videos. Without it they are estimated from the board views.")
@click.option("--floor-frame", "-f", "floor_frames", type=int, multiple=True,
              help="A frame where the board lies on the floor, printed side up: the world's origin "
                   "(its corner 0), x axis and floor (z = 0, Z up). Repeat for boards laid in "
                   "several places (floor plane through all). Without it: the first camera's frame.")
@click.option("--every", type=int, default=1, show_default=True, help="Examine every N-th frame.")
@click.option("--refine-intrinsics/--fixed-intrinsics", default=None,
              help="Adjust fx, fy, cx, cy, k1, k2 with the rig. [refined without --intrinsics]")
@click.option("--views", "views_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Folder for a picture per camera with the world axes and the other cameras. "
                   "[OUT's folder/<OUT name>_views]")
def rig(videos_dir, board, out, intrinsics, floor_frames, every, refine_intrinsics, views_dir) -> None:
    """Calibrate the whole rig from VIDEOS_DIR: a synchronized video (<cam>.mp4) or image folder
    (<cam>/) per camera of a board seen by several cameras at once. Writes every camera, with
    its pose, into calibration.toml (docs/calibration.md, "Calibrating the rig")."""
    from hullmocap.calibrate.boards import parse_board
    from hullmocap.calibrate.rig import (
        calibrate_rig,
        detect_in_folder,
        picture_frames,
        write_rig_views,
    )
    from hullmocap.camera.model import Rig

    try:
        parsed = parse_board(board)
        cams = Rig.load(intrinsics) if intrinsics is not None else None
        with click.progressbar(length=1, label=f"finding {parsed.spec}", file=sys.stderr) as bar:
            def progress(done, total):
                bar.length = total
                bar.update(done - bar.pos)
            found = detect_in_folder(videos_dir, parsed, names=None if cams is None else cams.names,
                                     every=every, include=floor_frames, progress=progress)
        result = calibrate_rig(found.detections, parsed, cams, image_sizes=found.sizes,
                               refine_intrinsics=refine_intrinsics,
                               floor_frame=list(floor_frames) or None)
        notes = _update(out, list(result.rig), keep_pose=False)
        views_dir = views_dir or out.parent / f"{out.stem}_views"
        frames = picture_frames(result, list(floor_frames) or None)
        pictures = write_rig_views(result.rig, {n: found.read(n, f) for n, f in frames.items()},
                                   views_dir)
    except (ValueError, FileNotFoundError, cv2.error) as exc:
        raise _fail(exc) from None
    click.echo(result.summary())
    for n in notes:
        click.echo(n)
    click.echo(f"pictures: {len(pictures)} in {views_dir}")


@calibrate.command("align")
@click.argument("calibration", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--board", "-b", default=None,
              help="The board lying on the floor, printed side up (a board string, as for rig).")
@click.option("--image", "-i", "images", multiple=True, metavar="CAMERA=IMAGE",
              help="An image of the floor board from CAMERA (repeat for more cameras; all "
                   "taken at one moment).")
@click.option("--camera-height", type=float, default=None,
              help="Without a board: the cameras' mean height above the floor, metres; assumes "
                   "cameras at one height above a level floor.")
@click.option("--out", "-o", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Where to write the aligned calibration. [CALIBRATION, in place]")
def align(calibration, board, images, camera_height, out) -> None:
    """Re-align CALIBRATION to Z up with the floor at z = 0 (docs/calibration.md, "Floor
    alignment"): from a board lying on the floor seen in --image views, or from the cameras'
    geometry (--camera-height). For imports whose world is the first camera's frame."""
    from hullmocap.calibrate.boards import detect_explained, parse_board
    from hullmocap.calibrate.floor_align import align_floor_from_board, align_floor_from_cameras
    from hullmocap.camera.model import Rig

    if (board is not None or images) and camera_height is not None:
        raise click.ClickException("give either --board with --image (a board on the floor) or "
                                   "--camera-height (the cameras' geometry), not both")
    if camera_height is None and (board is None or not images):
        raise click.ClickException("the floor: give --board with --image CAMERA=IMAGE (a board "
                                   "lying on the floor), or --camera-height H (cameras at one "
                                   "height H above the floor)")
    try:
        rig = Rig.load(calibration)
        if camera_height is not None:
            res = align_floor_from_cameras(rig, camera_height)
        else:
            parsed = parse_board(board)
            dets = {}
            for item in images:
                name, sep, path = item.partition("=")
                if not sep or not name or not path:
                    raise ValueError(f"--image: expected CAMERA=IMAGE, got {item!r}")
                if name not in rig.names:
                    raise ValueError(f"--image {item}: no camera {name!r} in {calibration} "
                                     f"({', '.join(rig.names)})")
                img = cv2.imread(path, cv2.IMREAD_COLOR)
                if img is None:
                    raise FileNotFoundError(f"--image {item}: cannot read the image {path}")
                if (img.shape[1], img.shape[0]) != rig[name].size:
                    raise ValueError(f"--image {item}: {img.shape[1]}x{img.shape[0]} image, but "
                                     f"camera {name} is {rig[name].width}x{rig[name].height}")
                det, why = detect_explained(parsed, img)
                if det is None:
                    raise ValueError(f"--image {item}: {why} ({parsed.spec})")
                dets[name] = det
            res = align_floor_from_board(rig, dets, parsed)
        out = out or calibration
        res.rig.dump(out)
    except (ValueError, FileNotFoundError, cv2.error) as exc:
        raise _fail(exc) from None
    click.echo(res.summary())
    click.echo(f"wrote {out}: {len(res.rig)} cameras, heights "
               + ", ".join(f"{c.name} {c.center[2]:.3f}" for c in res.rig))
