"""Tests for hullmocap.camera.model: projection, undistortion, triangulation, calibration.toml I/O."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest

from hullmocap.camera.model import Camera, Rig

SIZE = (640, 480)


def ring_rig(rng, n_cams=6, radius=3.0, distortion=True, f=500.0) -> Rig:
    """Cameras on a ring around the origin, ~1.5 m high, looking at (0, 0, 1)."""
    cams = []
    for i in range(n_cams):
        a = 2 * np.pi * i / n_cams + rng.uniform(-0.2, 0.2)
        eye = [radius * np.cos(a), radius * np.sin(a), 1.5 + rng.uniform(-0.5, 0.5)]
        dist = None
        if distortion:
            dist = [rng.uniform(-0.2, 0.2), rng.uniform(-0.05, 0.05), rng.uniform(-1e-3, 1e-3),
                    rng.uniform(-1e-3, 1e-3), rng.uniform(-0.01, 0.01)]
        cams.append(Camera.look_at(f"cam{i}", eye, [0, 0, 1], SIZE, f * rng.uniform(0.9, 1.1),
                                   dist=dist))
    return Rig(tuple(cams))


def cube_points(rng, n) -> np.ndarray:
    """Random points in a 2 m cube centred on (0, 0, 1)."""
    return rng.uniform(-1, 1, (n, 3)) + [0, 0, 1]


def pixel_grid(size=SIZE, n=25) -> np.ndarray:
    u, v = np.meshgrid(np.linspace(0, size[0] - 1, n), np.linspace(0, size[1] - 1, n))
    return np.column_stack([u.ravel(), v.ravel()])


# ---- triangulation ------------------------------------------------------------------------------
@pytest.mark.parametrize("distortion", [False, True])
@pytest.mark.parametrize("refine", [False, True])
def test_triangulate_recovers_points_without_noise(distortion, refine):
    rng = np.random.default_rng(0)
    for n_cams in (4, 6, 8):
        rig = ring_rig(rng, n_cams, distortion=distortion)
        X = cube_points(rng, 200)
        uv = rig.project(X)
        assert np.isfinite(uv).all()
        Y = rig.triangulate(uv, refine=refine)
        np.testing.assert_allclose(Y, X, atol=1e-6)


def test_triangulate_with_noise_is_accurate():
    rng = np.random.default_rng(0)
    rig = ring_rig(rng, 4)
    X = cube_points(rng, 500)
    uv = rig.project(X) + rng.normal(0, 0.5, (4, 500, 2))
    err_dlt = np.linalg.norm(rig.triangulate(uv, refine=False) - X, axis=1)
    Y = rig.triangulate(uv)
    err = np.linalg.norm(Y - X, axis=1)
    assert err.mean() < 0.005
    assert err.mean() <= err_dlt.mean() * 1.001
    # refinement minimises the reprojection error: it is never worse than the DLT's
    rms = lambda P: np.sqrt(np.mean(rig.reprojection_error(P, uv) ** 2))  # noqa: E731
    assert rms(Y) <= rms(rig.triangulate(uv, refine=False))


def test_triangulate_nan_and_subsets():
    rng = np.random.default_rng(0)
    rig = ring_rig(rng, 5)
    X = cube_points(rng, 50)
    uv = rig.project(X)
    uv[1:, 0] = np.nan          # point 0: one camera only
    uv[:, 1] = np.nan           # point 1: no camera
    uv[2:, 2] = np.nan          # point 2: exactly two cameras
    uv[0, 3:10] = np.nan        # points 3-9: four cameras
    Y = rig.triangulate(uv)
    assert np.isnan(Y[:2]).all()
    np.testing.assert_allclose(Y[2:], X[2:], atol=1e-6)
    # a subset by names (uv holds only those rows) matches the full rig restricted by NaN
    sub = ["cam3", "cam1", "cam4"]
    Ys = rig.triangulate(uv[[3, 1, 4]], cameras=sub)
    masked = np.full_like(uv, np.nan)
    masked[[3, 1, 4]] = uv[[3, 1, 4]]
    np.testing.assert_allclose(Ys, rig.triangulate(masked), atol=1e-9)
    np.testing.assert_allclose(Ys, rig.subset(sub).triangulate(uv[[3, 1, 4]]), atol=0)
    assert np.isnan(Ys[:3]).all()            # point 2 was seen by cam0 and cam1 only
    np.testing.assert_allclose(Ys[3:], X[3:], atol=1e-6)


def test_triangulate_weights():
    rng = np.random.default_rng(0)
    rig = ring_rig(rng, 4)
    X = cube_points(rng, 20)
    uv = rig.project(X)
    uv[0] += 30.0                            # camera 0 is badly off ...
    w = np.ones((4, 20))
    w[0] = 0.0                               # ... and ignored
    np.testing.assert_allclose(rig.triangulate(uv, weights=w), X, atol=1e-6)
    w[1:, :5] = 0.0                          # points 0-4: only the ignored camera and none else
    assert np.isnan(rig.triangulate(uv, weights=w)[:5]).all()
    with pytest.raises(ValueError, match="weights"):
        rig.triangulate(uv, weights=-w)
    with pytest.raises(ValueError, match="uv"):
        rig.triangulate(uv[:3])


def test_reprojection_error():
    rng = np.random.default_rng(0)
    rig = ring_rig(rng, 3)
    X = cube_points(rng, 10)
    uv = rig.project(X)
    uv[1, 2] += [3.0, 4.0]
    uv[2, 5] = np.nan
    e = rig.reprojection_error(X, uv)
    assert e.shape == (3, 10)
    assert e[1, 2] == pytest.approx(5.0, abs=1e-9)
    assert np.isnan(e[2, 5])
    assert np.nanmax(np.delete(e.ravel(), [1 * 10 + 2])) < 1e-9


# ---- single camera ------------------------------------------------------------------------------
def test_project_matches_opencv_and_behind_is_nan():
    rng = np.random.default_rng(0)
    for n_dist in (0, 4, 5, 8, 12, 14):
        dist = rng.uniform(-0.01, 0.01, n_dist)
        cam = Camera.from_rvec("c", [[600.0, 0, 330], [0, 610, 250], [0, 0, 1]], dist, SIZE,
                               rng.normal(0, 0.5, 3), rng.normal(0, 0.3, 3))
        X = cam.to_world(np.column_stack([rng.uniform(-1, 1, (100, 2)), rng.uniform(1, 5, 100)]))
        ref, _ = cv2.projectPoints(X, cam.rvec, cam.t_cam_world, cam.K, cam.dist)
        np.testing.assert_allclose(cam.project(X), ref.reshape(-1, 2), atol=1e-8)
    behind = cam.to_world([[0.1, 0.1, -2.0], [0.0, 0.0, 0.0], [np.nan, 0, 1]])
    assert np.isnan(cam.project(behind)).all()
    assert cam.project(np.zeros((0, 3))).shape == (0, 2)


@pytest.mark.parametrize("k1", [-0.2, -0.1, 0.1, 0.2])
def test_undistort_inverts_distortion(k1):
    rng = np.random.default_rng(0)
    dist = [k1, rng.uniform(-0.05, 0.05), rng.uniform(-1e-3, 1e-3), rng.uniform(-1e-3, 1e-3), 0]
    cam = Camera.look_at("c", [0, -3, 1], [0, 0, 1], SIZE, 500.0, dist=dist)
    uv = pixel_grid()
    und = cam.undistort_points(uv)
    xy = (und - cam.K[:2, 2]) / cam.K[[0, 1], [0, 1]]
    redist, _ = cv2.projectPoints(np.column_stack([xy, np.ones(len(xy))]), np.zeros(3),
                                  np.zeros(3), cam.K, cam.dist)
    np.testing.assert_allclose(redist.reshape(-1, 2), uv, atol=1e-3)
    # and the other way round: undistort(project(X)) is the pinhole projection
    X = cam.to_world(np.column_stack([xy, np.ones(len(xy))]))
    np.testing.assert_allclose(cam.undistort_points(cam.project(X)), und, atol=1e-3)
    uv[3] = np.nan
    assert np.isnan(cam.undistort_points(uv)[3]).all()
    assert np.isfinite(np.delete(cam.undistort_points(uv), 3, axis=0)).all()


def test_rays_point_at_the_points():
    rng = np.random.default_rng(0)
    cam = ring_rig(rng, 1)[0]
    X = cube_points(rng, 50)
    d = cam.rays(cam.project(X))
    expected = (X - cam.center) / np.linalg.norm(X - cam.center, axis=1, keepdims=True)
    np.testing.assert_allclose(d, expected, atol=1e-9)
    assert np.isnan(cam.rays([[np.nan, 1.0]])).all()


def test_look_at_geometry():
    cam = Camera.look_at("front", eye=[0.5, 4, 1.2], target=[0, 0, 1], size=SIZE, fx=500)
    pp = cam.K[:2, 2]
    np.testing.assert_allclose(pp, [319.5, 239.5])
    np.testing.assert_allclose(cam.project([[0, 0, 1]])[0], pp, atol=1e-9)
    above, minus_x = cam.project([[0, 0, 1.5], [-0.3, 0, 1]])
    assert above[1] < pp[1] - 50
    assert minus_x[0] > pp[0] + 20           # camera faces -Y: world -X is on the image's right
    np.testing.assert_allclose(cam.center, [0.5, 4, 1.2], atol=1e-12)
    np.testing.assert_allclose(cam.P, cam.K @ np.hstack([cam.R_cam_world, cam.t_cam_world[:, None]]))
    np.testing.assert_allclose(cam.to_world(cam.to_camera([[1.0, 2, 3]])), [[1, 2, 3]], atol=1e-12)
    assert (cam.width, cam.height) == SIZE
    with pytest.raises(ValueError, match="parallel"):
        Camera.look_at("top", [0, 0, 5], [0, 0, 0], SIZE, 500)
    with pytest.raises(ValueError, match="coincide"):
        Camera.look_at("c", [1, 1, 1], [1, 1, 1], SIZE, 500)


def test_camera_validation():
    K = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
    ok = dict(name="cam9", K=K, dist=np.zeros(5), size=SIZE, R_cam_world=np.eye(3),
              t_cam_world=np.zeros(3))
    Camera(**ok)
    bad = {
        "K": [K[:2], K * 2, np.where(K == 500, -500.0, K), K + [[0, 1, 0], [0, 0, 0], [0, 0, 0]]],
        "dist": [np.zeros(3), [0, 0, np.nan, 0]],
        "size": [(640, 0), (640.5, 480), "big"],
        "R_cam_world": [np.diag([1.0, 1, -1]), np.eye(3) * 1.01],
        "t_cam_world": [np.zeros(2), [0, np.inf, 0]],
    }
    for key, values in bad.items():
        for value in values:
            with pytest.raises(ValueError, match=rf"cam9.*{key}"):
                Camera(**{**ok, key: value})
    cam = Camera(**ok)
    with pytest.raises(ValueError):
        cam.K[0, 0] = 1.0                    # read-only
    K[0, 0] = 1.0
    assert cam.K[0, 0] == 500.0              # a copy
    # dataclasses.replace keeps the rotation vector only while the rotation is unchanged
    moved = dataclasses.replace(cam, name="cam8", t_cam_world=[0.0, 0, 1])
    assert np.array_equal(moved.rvec, cam.rvec) and moved.center[2] == -1.0
    turned = Camera.look_at("c", [0, -3, 1], [0, 0, 1], SIZE, 500.0)
    turned = dataclasses.replace(cam, R_cam_world=turned.R_cam_world)
    np.testing.assert_allclose(cv2.Rodrigues(turned.rvec)[0], turned.R_cam_world, atol=1e-15)
    assert turned != cam and moved != cam and cam == Camera(**{**ok, "K": cam.K})


def test_rig_container():
    rng = np.random.default_rng(0)
    rig = ring_rig(rng, 3)
    assert rig.names == ("cam0", "cam1", "cam2") and len(rig) == 3
    assert rig["cam1"] is rig[1] and rig.index("cam2") == 2
    assert [c.name for c in rig] == list(rig.names)
    assert rig.subset(["cam2", "cam0"]).names == ("cam2", "cam0")
    assert rig.subset([2, "cam1"]).names == ("cam2", "cam1")
    np.testing.assert_allclose(rig.centers[1], rig[1].center)
    assert rig.project(cube_points(rng, 7)).shape == (3, 7, 2)
    with pytest.raises(KeyError, match="cam7"):
        rig["cam7"]
    with pytest.raises(ValueError, match="cam7"):
        rig.subset(["cam7"])
    with pytest.raises(ValueError, match="duplicate"):
        Rig((rig[0], rig[1], rig[0]))
    with pytest.raises(ValueError, match="cameras"):
        Rig(())


# ---- calibration.toml ---------------------------------------------------------------------------
def test_toml_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(0)
    cams = list(ring_rig(rng, 4))
    cams.append(Camera.from_rvec("wide", cams[0].K, rng.uniform(-0.01, 0.01, 8), (1920, 1080),
                                 rng.normal(0, 1, 3), rng.normal(0, 1, 3)))
    cams.append(Camera(name="nodist", K=cams[1].K, dist=None, size=(64, 48),
                       R_cam_world=cams[1].R_cam_world, t_cam_world=cams[1].t_cam_world))
    rig = Rig(tuple(cams))
    a, b = tmp_path / "a" / "calibration.toml", tmp_path / "b.toml"
    rig.dump(a)
    back = Rig.load(a)
    back.dump(b)
    assert a.read_text() == b.read_text()
    assert back == rig
    for c, d in zip(rig, back):
        assert d.name == c.name and d.size == c.size
        for attr in ("K", "rvec", "R_cam_world", "t_cam_world"):
            assert np.array_equal(getattr(c, attr), getattr(d, attr)), attr
        n = len(c.dist)
        assert np.array_equal(d.dist[:n], c.dist) and not d.dist[n:].any()
    assert len(back["nodist"].dist) == 5 and len(back["wide"].dist) == 8
    assert "calibration.toml v1" in a.read_text().splitlines()[0]
    assert not list(tmp_path.glob("**/*.tmp"))


POSE2SIM = """\
[cam_1]
name = "cam_01"
size = [ 1920.0, 1080.0]
matrix = [ [ 1677.2, 0.0, 959.5], [ 0.0, 1680.1, 539.5], [ 0.0, 0.0, 1.0]]
distortions = [ -0.0467, 0.0838, -0.0012, 0.0009]
rotation = [ 1.6526, 0.6147, -0.5163]
translation = [ 0.3174, 0.7722, 4.5106]
fisheye = false

[cam_2]
size = [ 1920, 1080]
matrix = [ [ 1677.2, 0.0, 959.5], [ 0.0, 1680.1, 539.5], [ 0.0, 0.0, 1.0]]
distortions = [ 0.0, 0.0, 0.0, 0.0]
rotation = [ 1.1, -0.6, 0.4]
translation = [ -0.2, 0.9, 3.9]
fisheye = false
comment = "extra keys are ignored"

[left]
size = [640, 480]
matrix = [[500.0, 0.0, 319.5], [0.0, 500.0, 239.5], [0.0, 0.0, 1.0]]
distortions = [0.01, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
rotation = [0.0, 0.0, 0.0]
translation = [0.0, 0.0, 2000.0]

[metadata]
adjusted = false
error = 0.0
"""


def test_load_pose2sim_style(tmp_path):
    path = tmp_path / "Calib.toml"
    path.write_text(POSE2SIM)
    rig = Rig.load(path)
    assert rig.names == ("cam_01", "cam_2", "left")
    assert rig[0].size == (1920, 1080) and isinstance(rig[0].size[0], int)
    assert rig[0].dist.tolist() == [-0.0467, 0.0838, -0.0012, 0.0009]
    assert len(rig["left"].dist) == 14
    np.testing.assert_array_equal(rig[0].rvec, [1.6526, 0.6147, -0.5163])
    np.testing.assert_array_equal(rig[0].t_cam_world, [0.3174, 0.7722, 4.5106])
    mm = Rig.load(path, units_scale=0.001)
    np.testing.assert_allclose(mm["left"].center, [0, 0, -2.0])
    np.testing.assert_allclose(mm[0].t_cam_world, rig[0].t_cam_world * 0.001)


def _camera_table(**changes) -> str:
    keys = {"name": '"cam0"', "size": "[640, 480]",
            "matrix": "[[500.0, 0.0, 319.5], [0.0, 500.0, 239.5], [0.0, 0.0, 1.0]]",
            "distortions": "[0.0, 0.0, 0.0, 0.0, 0.0]", "rotation": "[0.1, 0.2, 0.3]",
            "translation": "[0.0, 0.0, 3.0]", "fisheye": "false"}
    keys.update(changes)
    return "[cam_0]\n" + "".join(f"{k} = {v}\n" for k, v in keys.items() if v is not None)


@pytest.mark.parametrize("changes, key", [
    ({"matrix": None}, "matrix"),
    ({"matrix": "[[500.0, 0.0, 319.5], [0.0, 500.0, 239.5]]"}, "matrix"),
    ({"matrix": "[[500.0, 0.0, 319.5], [0.0, 500.0, 239.5], [0.0, 0.0, 2.0]]"}, "matrix"),
    ({"translation": "[0.0, nan, 3.0]"}, "translation"),
    ({"translation": None}, "translation"),
    ({"distortions": "[0.1, 0.0, 0.0]"}, "distortions"),
    ({"rotation": "[0.1, 0.2]"}, "rotation"),
    ({"rotation": '"identity"'}, "rotation"),
    ({"size": "[640]"}, "size"),
    ({"size": "[640, -480]"}, "size"),
    ({"fisheye": "true"}, "fisheye"),
])
def test_malformed_files_name_camera_and_key(tmp_path, changes, key):
    path = tmp_path / "calibration.toml"
    path.write_text(_camera_table() + "\n" + _camera_table(**changes).replace("[cam_0]", "[cam_1]"))
    with pytest.raises(ValueError) as info:
        Rig.load(path)
    msg = str(info.value)
    assert str(path) in msg and "[cam_1]" in msg and "cam0" in msg and key in msg, msg
    if key == "fisheye":
        assert "camera cam0: fisheye calibration is not supported yet" in msg


def test_load_errors(tmp_path):
    with pytest.raises(FileNotFoundError):
        Rig.load(tmp_path / "missing.toml")
    path = tmp_path / "calibration.toml"
    path.write_text("[metadata]\nerror = 0.0\n")
    with pytest.raises(ValueError, match="no camera"):
        Rig.load(path)
    path.write_text(_camera_table() + _camera_table().replace("[cam_0]", "[cam_1]"))
    with pytest.raises(ValueError, match="duplicate"):
        Rig.load(path)
    path.write_text(_camera_table())
    with pytest.raises(ValueError, match="units_scale"):
        Rig.load(path, units_scale=0)
    with pytest.raises(ValueError, match="cam_0.*name"):
        Rig.from_toml_dict({"cam_0": {"name": 3, "matrix": 1}})


# ---- review fixes -------------------------------------------------------------------------------
@pytest.mark.parametrize("refine", [False, True])
def test_triangulate_rejects_points_behind_an_observing_camera(refine):
    a = Camera.look_at("a", [0, -3, 1], [0, 0, 1], SIZE, 500.0)
    b = Camera.look_at("b", [3, 0, 1], [0, 0, 1], SIZE, 500.0)
    rig = Rig((a, b))
    X = np.array([[0.3, -5.0, 1.2], [0.2, 0.1, 1.1]])  # point 0: 2 m behind a, seen by b
    mirrored = 2 * a.center - X[0]      # on the line through a's centre and X[0], in front of a
    uv = rig.project(X)
    uv[0, 0] = a.project([mirrored])[0]
    assert np.isfinite(uv).all()
    Y = rig.triangulate(uv, refine=refine)
    assert np.isnan(Y[0]).all()
    np.testing.assert_allclose(Y[1], X[1], atol=1e-6)
    # a camera with weight 0 does not count: b alone (plus an ignored a) gives NaN anyway, and
    # a point behind an unobserving third camera is kept
    c = Camera.look_at("c", [0, 3, 1], [0, 0, 1], SIZE, 500.0)
    rig3 = Rig((a, b, c))
    P = np.array([[0.2, 4.0, 1.1]])                     # in front of a and b, behind c
    uv3 = rig3.project(P)
    assert np.isnan(uv3[2]).all()
    np.testing.assert_allclose(rig3.triangulate(uv3, refine=refine), P, atol=1e-6)
    w = np.ones((3, 1))
    uv3[2] = c.project([2 * c.center - P[0]])
    assert np.isnan(rig3.triangulate(uv3, weights=w, refine=refine)).all()
    w[2] = 0.0
    np.testing.assert_allclose(rig3.triangulate(uv3, weights=w, refine=refine), P, atol=1e-6)


@pytest.mark.parametrize("angle", [np.pi - 1e-5, np.pi - 1e-7, np.pi])
def test_rotation_near_180_degrees_is_kept(angle):
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(3)
    K = [[500.0, 0, 319.5], [0, 500, 239.5], [0, 0, 1]]
    for _ in range(50):
        axis = rng.normal(size=3)
        R = Rotation.from_rotvec(axis / np.linalg.norm(axis) * angle).as_matrix()
        cam = Camera("c", K, None, SIZE, R, [0.1, 0.2, 3.0])
        assert np.abs(cam.R_cam_world - R).max() < 1e-12
        np.testing.assert_array_equal(cv2.Rodrigues(cam.rvec)[0], cam.R_cam_world)


def test_look_at_facing_minus_y_projects_target_to_principal_point(tmp_path):
    for eye in ([0, 3, 1], [1e-5, 3, 1], [3e-6, 3, 1.0], [-2e-6, 2.5, 1.0]):
        cam = Camera.look_at("back", eye, [0, 0, 1], SIZE, 500.0)
        np.testing.assert_allclose(cam.project([[0, 0, 1]])[0], cam.K[:2, 2], atol=1e-9)
    rig = Rig((cam, Camera.look_at("front", [1e-5, -3, 1], [0, 0, 1], SIZE, 500.0)))
    rig.dump(tmp_path / "a.toml")
    back = Rig.load(tmp_path / "a.toml")
    back.dump(tmp_path / "b.toml")
    assert back == rig and (tmp_path / "a.toml").read_text() == (tmp_path / "b.toml").read_text()


def test_bad_arguments_raise_value_errors_naming_them():
    rng = np.random.default_rng(0)
    rig = ring_rig(rng, 3)
    uv = rig.project(cube_points(rng, 4))
    for bad in (2.5, -1, "3", True, None):
        with pytest.raises(ValueError, match="iterations"):
            rig.triangulate(uv, iterations=bad)
    assert np.isfinite(rig.triangulate(uv, iterations=np.int64(3))).all()
    assert np.isfinite(rig.triangulate(uv, iterations=0)).all()
    for bad in ([1.0], [None], [True], [[0]]):
        with pytest.raises(ValueError, match="camera"):
            rig.subset(bad)
    for bad in (3, -4):
        with pytest.raises(IndexError, match="3 cameras"):
            rig[bad]
    assert rig[-1] is rig[2] and rig[np.int64(1)] is rig[1]
    with pytest.raises(ValueError, match="camera"):
        rig[1.0]
    with pytest.raises(ValueError, match="camera"):
        rig.subset(1)
    with pytest.raises(ValueError, match="cameras"):
        rig.subset("cam0")
    with pytest.raises(ValueError, match="cameras"):
        rig.triangulate(uv[:1], cameras="cam0")
    with pytest.raises(ValueError, match="cameras"):
        Rig(rig[0])
    with pytest.raises(ValueError, match="cameras"):
        Rig(5)
    assert Rig([rig[0]]).names == ("cam0",)
    for bad in ([1], None, "cam_0", [("cam_0", {})]):
        with pytest.raises(ValueError, match="<dict>"):
            Rig.from_toml_dict(bad)


@pytest.mark.parametrize("value", ['"false"', '"true"', "0", "[]"])
def test_fisheye_must_be_a_boolean(tmp_path, value):
    path = tmp_path / "calibration.toml"
    path.write_text(_camera_table(fisheye=value))
    with pytest.raises(ValueError) as info:
        Rig.load(path)
    msg = str(info.value)
    assert str(path) in msg and "cam0" in msg and "'fisheye'" in msg and "boolean" in msg, msg
    path.write_text(_camera_table(fisheye="false"))
    assert Rig.load(path).names == ("cam0",)
    path.write_text(_camera_table(fisheye=None))
    assert Rig.load(path).names == ("cam0",)


def test_positive_names_the_argument():
    from hullmocap.validate import positive

    assert positive("2.5", "x") == 2.5 and positive(np.float32(1), "x") == 1.0
    for bad in ("wide", None, [1.0, 2.0], object(), 0, -1, float("nan"), float("inf")):
        with pytest.raises(ValueError, match=r"^fx: expected a positive number, got "):
            positive(bad, "fx")
    with pytest.raises(ValueError, match="camera 'c': fx"):
        Camera.look_at("c", [0, -3, 1], [0, 0, 1], SIZE, "wide")
    with pytest.raises(ValueError, match="units_scale"):
        Rig.from_toml_dict({}, units_scale=None)
