"""Voxel grid, visual hull carving (against the naive oracle and the true body), partial hulls,
PLY export, and the real Middlebury dino."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from helpers import shared_path
from hullmocap.camera.importers import read_middlebury
from hullmocap.export.ply import write_ply
from hullmocap.hull import rle
from hullmocap.hull.carve import HullCarver, carve_naive, hull_silhouette, intersect_partial_hulls
from hullmocap.hull.grid import VoxelGrid
from hullmocap.synth.truth import body_occupancy

SIZE = dict(size=(320, 240))


def grid_of(rec, voxels: int) -> VoxelGrid:
    return VoxelGrid.from_bounds(rec.config.volume_min, rec.config.volume_max, voxels)


# -- VoxelGrid ----------------------------------------------------------------------------------

def test_grid_covers_the_volume_with_cubic_voxels():
    g = VoxelGrid.from_bounds([-1.25, -1.25, 0.0], [1.25, 1.25, 2.2], 64)
    lo, hi = g.bounds
    assert g.shape == (64, 64, 57) and g.voxel_size == pytest.approx(2.5 / 64)
    assert np.allclose(lo, [-1.25, -1.25, 0.0]) and np.all(hi >= [1.25, 1.25, 2.2] - np.array([0, 0, 1e-12]))
    rng = np.random.default_rng(0)
    ijk = np.stack([rng.integers(0, s, 200) for s in g.shape], axis=1)
    back, inside = g.point_to_index(g.index_to_point(ijk))
    assert inside.all() and np.array_equal(back, ijk)
    assert np.allclose(g.centres()[(3 * 64 + 5) * 57 + 7], g.index_to_point([[3, 5, 7]])[0])
    _, inside = g.point_to_index([[5.0, 0, 1], [0, 0, -0.01], [np.nan, 0, 0]])
    assert not inside.any()


@pytest.mark.parametrize("lo, hi, voxels, message", [
    ([0, 0, 0], [1, -1, 1], 8, "not on y"), ([0, 0, 0], [1, 1, 0], 8, "not on z"),
    ([0, 0, 0], [1, 1, 1], 0, "voxels: expected an integer >= 1"),
    ([0, 0, 0], [1, 1, 1], 2.5, "voxels: expected an integer"),
    ([0, 0, np.nan], [1, 1, 1], 8, "volume min: expected finite"),
])
def test_bad_grids_are_refused(lo, hi, voxels, message):
    with pytest.raises(ValueError, match=message):
        VoxelGrid.from_bounds(lo, hi, voxels)


# -- carving against the oracle -------------------------------------------------------------------

@pytest.mark.parametrize("footprint", [1, 2, 3])
def test_fast_carve_equals_the_naive_carve(rendered, footprint):
    rec = rendered("wave", cameras=4, **SIZE)
    grid = grid_of(rec, 48)
    carver = HullCarver(rec.rig, grid, footprint=footprint)
    for masks in rec.masks[::3]:
        assert np.array_equal(carver.carve(masks), carve_naive(rec.rig, grid, masks, footprint=footprint))


def test_fast_carve_equals_the_naive_carve_with_distortion_and_partial_views(rendered):
    rec = rendered("reach", cameras=5, distortion_k1=-0.2, **SIZE)
    grid = VoxelGrid.from_bounds([-1.8, -1.8, 0.0], [1.8, 1.8, 2.3], 40)   # beyond the views
    for min_views in (0, 3, 5):
        carver = HullCarver(rec.rig, grid, min_views=min_views)
        assert 0 < (carver.n_views == 5).mean() < 1              # some voxels are out of some views
        for masks in rec.masks[::4]:
            fast = carver.carve(masks)
            assert np.array_equal(fast, carve_naive(rec.rig, grid, masks, min_views=min_views))
    assert HullCarver(rec.rig, grid, block=1).carve(rec.masks[2]).sum() > 0


def test_empty_and_full_masks(rendered):
    rec = rendered("wave", cameras=4, **SIZE)
    grid = grid_of(rec, 32)
    carver = HullCarver(rec.rig, grid)
    masks = list(rec.masks[5])
    assert not carver.carve([np.zeros_like(masks[0])] + masks[1:]).any()
    full = carver.carve([np.ones_like(masks[0])] + masks[1:])
    without0 = HullCarver(rec.rig.subset([1, 2, 3]), grid).carve(masks[1:])
    assert np.array_equal(full, without0)              # an all-true mask carves nothing


def test_bad_masks_name_the_camera(rendered):
    rec = rendered("wave", cameras=4, **SIZE)
    carver = HullCarver(rec.rig, grid_of(rec, 16))
    masks = list(rec.masks[0])
    with pytest.raises(ValueError, match="expected one per camera"):
        carver.carve(masks[:3])
    with pytest.raises(ValueError, match=r"masks\[cam2\]: expected shape \(240, 320\)"):
        carver.carve(masks[:2] + [masks[2][:-1]] + masks[3:])
    with pytest.raises(ValueError, match=r"masks\[cam1\]: expected a bool array, got dtype uint8"):
        carver.carve([masks[0], masks[1].astype(np.uint8)] + masks[2:])
    with pytest.raises(ValueError, match="min_views"):
        HullCarver(rec.rig, grid_of(rec, 16), min_views=5)
    with pytest.raises(ValueError, match="footprint"):
        HullCarver(rec.rig, grid_of(rec, 16), footprint=4)


# -- accuracy against the true body -----------------------------------------------------------------

@pytest.mark.parametrize("cameras, voxels", [(4, 64), pytest.param(8, 64, marks=pytest.mark.slow),
                                             pytest.param(4, 128, marks=pytest.mark.slow),
                                             pytest.param(8, 128, marks=pytest.mark.slow)])
def test_hull_of_true_masks_contains_the_true_body(rendered, cameras, voxels):
    rec = rendered("wave", cameras=cameras, **SIZE)
    grid = grid_of(rec, voxels)
    carver = HullCarver(rec.rig, grid)
    covered, union, inter, body_total = 0, 0, 0, 0
    for f, masks in zip(rec.frame_indices, rec.masks):
        hull = carver.carve(masks)
        body = body_occupancy(grid, rec.scene.primitives(int(f)))
        covered += (hull & body).sum()
        body_total += body.sum()
        inter += (hull & body).sum()
        union += (hull | body).sum()
    print(f"\n{cameras} cameras, {voxels}^3: true body covered {covered / body_total:.4f}, "
          f"IoU {inter / union:.3f}")
    assert covered / body_total >= 0.99
    assert inter / union > (0.35 if cameras == 4 else 0.5)


@pytest.mark.slow
def test_partial_hulls_of_camera_pairs_intersect_to_the_full_hull(rendered):
    rec = rendered("step", cameras=8, **SIZE)
    grid = grid_of(rec, 64)
    full = HullCarver(rec.rig, grid)
    pairs = [HullCarver(rec.rig.subset([i, i + 1]), grid, min_views=0) for i in range(0, 8, 2)]
    for masks in rec.masks[::3]:
        partial = [p.carve(masks[i:i + 2]) for p, i in zip(pairs, range(0, 8, 2))]
        sent = [rle.encode(p) for p in partial]          # as camera nodes send them
        assert np.array_equal(intersect_partial_hulls([rle.decode(b) for b in sent], full.in_view),
                              full.carve(masks))
        assert sum(len(b) for b in sent) < 40_000


# -- PLY ----------------------------------------------------------------------------------------------

def _read_ply(path):
    data = path.read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode().splitlines()
    counts = {ln.split()[1]: int(ln.split()[2]) for ln in header if ln.startswith("element")}
    assert header[1] == "format binary_little_endian 1.0"
    verts = np.frombuffer(data, "<f4", counts["vertex"] * 3, end).reshape(-1, 3)
    faces = None
    if "face" in counts:
        rec = np.dtype([("n", "u1"), ("v", "<i4", (4,))])
        faces = np.frombuffer(data, rec, counts["face"], end + verts.nbytes)
        assert end + verts.nbytes + faces.nbytes == len(data)
    return verts, faces


def test_ply_points_and_cubes(tmp_path):
    grid = VoxelGrid((0.0, 0.0, 0.0), 0.1, (4, 4, 4))
    occ = np.zeros(grid.shape, bool)
    occ[1:3, 1:3, 1:3] = True                            # a 2x2x2 block: 24 exposed faces
    occ[0, 0, 0] = True                                  # and a lone voxel: 6 faces
    write_ply(tmp_path / "p.ply", grid, occ, mode="points")
    verts, _ = _read_ply(tmp_path / "p.ply")
    assert np.allclose(np.sort(verts, axis=0), np.sort(grid.points(occ), axis=0), atol=1e-7)
    write_ply(tmp_path / "c.ply", grid, occ, mode="cubes")
    verts, faces = _read_ply(tmp_path / "c.ply")
    assert len(faces) == 24 + 6 and np.all(faces["n"] == 4) and faces["v"].max() == len(verts) - 1
    assert np.allclose(verts.min(axis=0), 0) and np.allclose(verts.max(axis=0), 0.3)
    with pytest.raises(ValueError, match="mode"):
        write_ply(tmp_path / "x.ply", grid, occ, mode="mesh")
    with pytest.raises(ValueError, match="expected shape"):
        write_ply(tmp_path / "x.ply", grid, occ[:3], mode="points")
    assert not (tmp_path / "x.ply").exists()


# -- real data: the Middlebury dino ---------------------------------------------------------------------

DINO_BOX = (np.array([-0.061897, -0.018874, -0.057845]), np.array([0.010897, 0.068227, 0.015495]))


@pytest.fixture(scope="module")
def dino():
    folder = shared_path("middlebury_dino")
    rig = read_middlebury(folder / "dinoSR_par.txt")
    good = [ln.strip().removesuffix(".png")
            for ln in (folder / "dinoSR_good_silhouette_images.txt").read_text().splitlines() if ln.strip()]
    rig = rig.subset(good)
    masks = []
    for cam in rig:          # the data set's recipe: threshold 0.19, dilate 10 px, erode 7 px
        img = cv2.imread(str(folder / f"{cam.name}.png")).astype(np.float32) / 255
        m = (img.max(axis=2) > 0.19).astype(np.uint8)
        m = cv2.dilate(m, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (21, 21)))
        m = cv2.erode(m, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (15, 15)))
        masks.append(m.astype(bool))
    return rig, masks


def test_middlebury_projection_matrices_match_the_file(dino):
    folder = shared_path("middlebury_dino")
    rows = [ln.split() for ln in (folder / "dinoSR_par.txt").read_text().splitlines()[1:] if ln.strip()]
    rig = read_middlebury(folder / "dinoSR_par.txt")
    for cam, row in zip(rig, rows):
        v = np.array(row[1:], float)
        P = v[:9].reshape(3, 3) @ np.column_stack([v[9:18].reshape(3, 3), v[18:]])
        assert cam.name == row[0].removesuffix(".png")
        assert np.abs(cam.P - P).max() / np.abs(P).max() < 1e-6   # R re-orthonormalized


@pytest.mark.parametrize("voxels", [64, 128])
@pytest.mark.slow
def test_dino_hull_never_carves_into_the_published_box(dino, voxels):
    rig, masks = dino
    lo, hi = DINO_BOX
    grid = VoxelGrid.from_bounds(lo - 0.02, hi + 0.02, voxels)
    hull = HullCarver(rig, grid, min_views=12).carve(masks)
    ijk = np.argwhere(hull)
    hull_lo = np.array(grid.origin) + ijk.min(axis=0) * grid.voxel_size
    hull_hi = np.array(grid.origin) + (ijk.max(axis=0) + 1) * grid.voxel_size
    inside = np.concatenate([hull_lo - lo, hi - hull_hi])         # > 0: the face is inside the box
    print(f"\ndino {voxels}^3 ({grid.voxel_size * 1000:.2f} mm voxels): faces inside the box by "
          f"{np.round(inside * 1000, 2)} mm (x-, y-, z-, x+, y+, z+; negative = outside)")
    assert np.all(inside <= grid.voxel_size)
    ious = []
    for cam, m in zip(rig, masks):
        drawn = hull_silhouette(cam, grid, hull)
        ious.append((drawn & m).sum() / (drawn | m).sum())
    print(f"reprojected hull vs silhouettes: median IoU {np.median(ious):.3f}, min {min(ious):.3f}")
    assert np.median(ious) >= 0.9
