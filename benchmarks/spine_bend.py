"""Can the hull tell how the spine bends? The bend at the chest, true against what the hull's
two torso halves say.

    python benchmarks/spine_bend.py [--frames 400] [--files NAME ...]

Each shared BVH file is rendered with its spine bending (``spine = "bent"``, docs/synth.md:
pelvis -> chest -> neck, two halves of ``neck_pelvis``; 4 cameras 320x240 ``axes`` layout,
64^3 voxels, the hull of the true masks). Every other frame, the hull voxels in the torso
cylinder the fit uses (``radii.torso`` x ``torso_margin`` around the true pelvis-neck chord)
are split at the chest, and each half's direction is estimated two ways: its eigenvector
nearest the chord (a PCA per half, as the fit's PCA of the whole torso) and the line through
the halves' centroids. Printed per file, degrees: the true bend (median, largest), the
estimated bend, each half's direction error and the bend's error; the same over the frames
bent more than 15 degrees. docs/fitting.md ("Spine bending") quotes one run.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from hullmocap.fit.fitter import FitConfig, Occupancy
from hullmocap.skeleton.joints import JOINT_INDEX as JI
from hullmocap.synth.bones import SYNTH_JOINTS
from hullmocap.synth.config import SynthConfig
from hullmocap.synth.fitdata import fit_inputs

SHARED_BVH = Path(__file__).resolve().parents[2] / "shared" / "data" / "bvh"
CHEST = SYNTH_JOINTS.index("chest")


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _degrees(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(a @ b, -1.0, 1.0))))


def _axis_near(points: np.ndarray, up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(the eigenvector of ``points`` (N, 3) nearest ``up`` (3,), signed along it; centroid)."""
    centre = points.mean(axis=0)
    _, vecs = np.linalg.eigh(np.cov((points - centre).T))
    k = int(np.argmax(np.abs(vecs.T @ up)))
    return vecs[:, k] * np.sign(vecs[:, k] @ up), centre


def bend_rows(path: Path, frames: int) -> np.ndarray:
    """Per sampled frame: true bend, PCA bend, upper and lower direction errors, centroid bend
    (degrees), shape (N, 5)."""
    d = fit_inputs(SynthConfig(motion=str(path), frames=frames, camera_layout="axes", spine="bent"))
    joints = d.scene.joints
    radius = d.scene.dims.radii.torso * FitConfig().torso_margin
    length = d.scene.dims.segments.neck_pelvis
    rows = []
    for f in range(d.init_frame, len(joints), 2):
        neck, pelvis, chest = joints[f, JI["neck"]], joints[f, JI["pelvis"]], joints[f, CHEST]
        upper, lower, chord = _unit(neck - chest), _unit(chest - pelvis), _unit(neck - pelvis)
        occ = Occupancy(d.grid, d.hulls[f])
        pts = occ.points_in_box(np.minimum(neck, pelvis) - radius, np.maximum(neck, pelvis) + radius)
        rel = pts - neck
        along = -(rel @ chord)
        perp = rel + along[:, None] * chord
        keep = (along >= 0) & (along <= length) & (np.einsum("ij,ij->i", perp, perp) <= radius * radius)
        pts, along = pts[keep], along[keep]
        u_up, c_up = _axis_near(pts[along <= length / 2], chord)
        u_low, c_low = _axis_near(pts[along > length / 2], chord)
        rows.append((_degrees(upper, lower), _degrees(u_up, u_low), _degrees(u_up, upper),
                     _degrees(u_low, lower), _degrees(_unit(neck - c_up), _unit(c_up - c_low))))
    return np.array(rows)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=400)
    ap.add_argument("--files", nargs="*", default=None)
    args = ap.parse_args()
    files = [SHARED_BVH / f for f in args.files] if args.files else sorted(SHARED_BVH.glob("*.bvh"))
    print("degrees: true bend median / max | PCA per half: bend, upper err, lower err, |bend err| "
          "(medians) | centroids: bend | frames bent > 15: true, PCA bend")
    for path in files:
        r = bend_rows(path, args.frames)
        med = np.median(r, axis=0)
        big = r[:, 0] > 15
        tail = (f"{big.sum():4d} frames: {np.median(r[big, 0]):5.1f} {np.median(r[big, 1]):5.1f}"
                if big.any() else "   none")
        print(f"{path.name[:28]:28s} {med[0]:5.1f} / {r[:, 0].max():5.1f} | {med[1]:5.1f} {med[2]:5.1f} "
              f"{med[3]:5.1f} {np.median(np.abs(r[:, 1] - r[:, 0])):5.1f} | {med[4]:5.1f} | {tail}")


if __name__ == "__main__":
    main()
