"""Plots of a run (matplotlib, drawn off screen on the Agg canvas; no pyplot, no global state).

- :func:`plot_limb_angles`: rho and phi of the four layer-2 limbs over time, as the paper's
  figures 10 (arms) and 11 (legs), with the true flexion where known and the frame flags below.
- :func:`plot_joint_errors`: per-joint error against the truth over time (synthetic captures).
- :func:`plot_stage_times`: time per frame of each pipeline stage (``run.json``).

Each returns a :class:`matplotlib.figure.Figure`; :func:`figure_png` turns one into PNG bytes.
Angles are shown in degrees, times in milliseconds, errors in millimetres.
"""

from __future__ import annotations

import io
import warnings

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from hullmocap.fit.flags import FLAG_NAMES
from hullmocap.skeleton.joints import JOINT_NAMES, LIMB_NAMES
from hullmocap.validate import as_array

#: line colours of the person's left and right limbs (matplotlib names)
LEFT, RIGHT = "tab:cyan", "tab:orange"
DPI = 100


def figure_png(fig: Figure, dpi: int = DPI) -> bytes:
    """The PNG bytes of ``fig`` rendered on an Agg canvas."""
    FigureCanvasAgg(fig)                      # attach an Agg canvas: no backend, no window
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def _wrapped_degrees(angle: np.ndarray) -> np.ndarray:
    """Radians -> degrees in (-180, 180], with NaN where the angle wraps (no vertical lines)."""
    deg = np.degrees(np.angle(np.exp(1j * angle)))
    jump = np.abs(np.diff(deg)) > 180
    out = deg.copy()
    out[1:][jump] = np.nan
    return out


def plot_limb_angles(frames, phi, rho, *, flags=None, true_phi=None, fps: float | None = None
                     ) -> Figure:
    """rho and phi of every limb over time.

    Parameters
    ----------
    frames : (F,) int, capture frame of each row
    phi, rho : (F, 4) float radians, LIMB_NAMES order (joints.npz)
    flags : (F,) int or None, joints.npz flags, drawn as a raster below the angles
    true_phi : (F, 4) float radians or None, the true flexion (dashed)
    fps : frames per second, for the time axis label

    Returns
    -------
    Figure: columns arms and legs; rows rho, phi (and flags)
    """
    ks = np.asarray(frames)
    F = len(ks)
    phi = as_array(phi, "phi", (F, len(LIMB_NAMES)), finite=False)
    rho = as_array(rho, "rho", (F, len(LIMB_NAMES)), finite=False)
    if true_phi is not None:
        true_phi = as_array(true_phi, "true_phi", (F, len(LIMB_NAMES)), finite=False)
    rows = 3 if flags is not None else 2
    fig = Figure(figsize=(10, 2.6 * 2 + (1.3 if flags is not None else 0)), layout="constrained")
    gs = fig.add_gridspec(rows, 2, height_ratios=[3, 3, 1.2][:rows])
    xlabel = "capture frame" + (f" ({fps:g} frames/s)" if fps else "")
    for col, (part, limbs) in enumerate((("arms", (0, 1)), ("legs", (2, 3)))):
        ax_rho = fig.add_subplot(gs[0, col])
        ax_phi = fig.add_subplot(gs[1, col], sharex=ax_rho)
        for i, colour in zip(limbs, (LEFT, RIGHT)):
            name = LIMB_NAMES[i]
            ax_rho.plot(ks, _wrapped_degrees(rho[:, i]), color=colour, label=name)
            ax_phi.plot(ks, np.degrees(phi[:, i]), color=colour, label=f"{name} fitted")
            if true_phi is not None:
                ax_phi.plot(ks, np.degrees(true_phi[:, i]), color=colour, ls="--", lw=1,
                            label=f"{name} true")
        ax_rho.set_title(f"{part}: rho, the elbow's angle about the limb axis" if part == "arms"
                         else f"{part}: rho, the knee's angle about the limb axis")
        ax_rho.set_ylabel("rho (degrees)")
        ax_phi.set_title(f"{part}: phi, flexion (0 = straight)")
        ax_phi.set_ylabel("phi (degrees)")
        for ax in (ax_rho, ax_phi):
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8, loc="best")
        if flags is None:
            ax_phi.set_xlabel(xlabel)
    if flags is not None:
        fl = np.asarray(flags).astype(np.int64)
        if fl.shape != (F,):
            raise ValueError(f"flags: expected shape ({F},), got {fl.shape}")
        ax = fig.add_subplot(gs[2, :])
        for row, (bit, name) in enumerate(FLAG_NAMES.items()):
            on = ks[(fl & bit) != 0]
            ax.scatter(on, np.full(len(on), row), marker="|", s=60, color="tab:red")
        ax.set_yticks(range(len(FLAG_NAMES)), list(FLAG_NAMES.values()), fontsize=8)
        ax.set_ylim(-0.7, len(FLAG_NAMES) - 0.3)
        if F:
            ax.set_xlim(ks.min() - 0.5, ks.max() + 0.5)
        ax.set_title("frame flags (joints.npz)", fontsize=9)
        ax.set_xlabel(xlabel)
        ax.grid(alpha=0.3, axis="x")
    return fig


def plot_joint_errors(frames, errors) -> Figure:
    """Per-joint error over time.

    Parameters
    ----------
    frames : (F,) int, capture frame of each row
    errors : (F, 15) float metres, :func:`hullmocap.viz.metrics.joint_errors` (NaN: missing)

    Returns
    -------
    Figure: top, the mean (MPJPE) and the largest joint error per frame; below, every joint's
    error as a heat map (joints by frame, millimetres)
    """
    ks = np.asarray(frames)
    e = as_array(errors, "errors", (len(ks), len(JOINT_NAMES)), finite=False) * 1000.0
    fig = Figure(figsize=(10, 6.5), layout="constrained")
    gs = fig.add_gridspec(2, 1, height_ratios=[1, 1.6])
    ax = fig.add_subplot(gs[0])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)   # frames without any error
        mean = np.nanmean(e, axis=1)
        worst = np.nanmax(e, axis=1)
    ax.plot(ks, mean, color="tab:blue", label="mean over joints (MPJPE of the frame)")
    ax.plot(ks, worst, color="tab:red", lw=1, label="largest joint error")
    ax.set_ylabel("error (mm)")
    ax.set_title("joint position error against the truth")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_ylim(bottom=0)
    hm = fig.add_subplot(gs[1], sharex=ax)
    lo, hi = (ks.min() - 0.5, ks.max() + 0.5) if len(ks) else (0, 1)
    im = hm.imshow(e.T, aspect="auto", interpolation="nearest", cmap="viridis",
                   extent=(lo, hi, len(JOINT_NAMES) - 0.5, -0.5), vmin=0)
    hm.set_yticks(range(len(JOINT_NAMES)), JOINT_NAMES, fontsize=8)
    hm.set_xlabel("capture frame")
    hm.set_title("error per joint (mm)", fontsize=10)
    fig.colorbar(im, ax=hm, label="mm")
    return fig


def plot_stage_times(run: dict) -> Figure:
    """Time per frame of each stage from a ``run.json`` dict (``seconds``, ``frames``): a bar
    per stage in milliseconds, the whole run's wall time per frame beside them."""
    seconds, frames = run.get("seconds"), run.get("frames")
    if not isinstance(seconds, dict) or not seconds or not isinstance(frames, int) or frames < 1:
        raise ValueError(f"run: expected run.json's 'seconds' (a table of stages) and 'frames' "
                         f"(>= 1), got seconds={seconds!r}, frames={frames!r}")
    names = list(seconds)
    ms = np.array([float(seconds[n]) for n in names]) / frames * 1000.0
    fig = Figure(figsize=(7, 0.45 * len(names) + 1.2), layout="constrained")
    ax = fig.add_subplot()
    colours = ["tab:gray" if n == "wall" else "tab:blue" for n in names]
    y = np.arange(len(names))
    ax.barh(y, ms, color=colours)
    ax.set_yticks(y, [f"{n} (whole run)" if n == "wall" else n for n in names])
    ax.invert_yaxis()
    for yi, v in zip(y, ms):
        ax.text(v, yi, f" {v:.2f}", va="center", fontsize=8)
    ax.set_xlabel("milliseconds per frame")
    ax.set_title(f"time per stage ({frames} frames)")
    ax.set_xlim(0, ms.max() * 1.2 if ms.max() > 0 else 1)
    ax.grid(alpha=0.3, axis="x")
    return fig
