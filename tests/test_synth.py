"""Synthetic captures: geometry of the body and motions, exact rendering, ground truth, files.

Captures here are small (160x120, a few dozen frames) and each is built once per session.
"""

from __future__ import annotations

import hashlib
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from hullmocap.capture.folder import Capture
from hullmocap.skeleton.body import BodyDims
from hullmocap.skeleton.joints import FEATURE_NAMES, JOINT_NAMES
from hullmocap.synth.bones import J, init_pose_dirs
from hullmocap.synth.config import SynthConfig
from hullmocap.synth.generate import build_scene, generate_capture
from hullmocap.synth.motions import MOTIONS
from hullmocap.synth.render import SHADOW_TRUTH_DARKENING, Renderer, cast_body
from hullmocap.synth.shapes import Capsule, CutEllipsoid, Ellipsoid

SMALL = dict(size=(160, 120), cameras=4)


def _bone_lengths(p: np.ndarray) -> np.ndarray:
    pairs = [("pelvis", "neck"), ("neck", "head"), ("neck", "l_shoulder"), ("l_shoulder", "l_elbow"),
             ("l_elbow", "l_hand"), ("r_shoulder", "r_elbow"), ("r_elbow", "r_hand"),
             ("l_hip", "l_knee"), ("l_knee", "l_ankle"), ("r_hip", "r_knee"), ("r_knee", "r_ankle"),
             ("l_hip", "r_hip")]
    return np.stack([np.linalg.norm(p[:, J[a]] - p[:, J[b]], axis=1) for a, b in pairs], axis=1)


@pytest.fixture(scope="session")
def scenes(bvh_files):
    """Scenes (no files) of every built-in motion and every shared BVH file."""
    out = {name: build_scene(SynthConfig(motion=name, frames=90 if name == "reach" else 60, **SMALL))
           for name in MOTIONS}
    for f in bvh_files:
        out[f.name] = build_scene(SynthConfig(motion=str(f), frames=60, **SMALL))
    return out


@pytest.fixture(scope="session")
def capture(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("synth") / "reach"
    generate_capture(out, SynthConfig(motion="reach", frames=24, background_frames=5, **SMALL))
    return out


# -- primitives: the analytic intersection against an independent oracle --------------------

def _segment_distance(origin, dirs, a, b, ts):
    """Brute force: min over sampled ray points of the distance to the segment a-b."""
    pts = origin + ts[None, :, None] * dirs[:, None, :]          # (N, T, 3)
    ab = b - a
    h = np.clip(((pts - a) @ ab) / (ab @ ab), 0, 1)
    return np.linalg.norm(pts - (a + h[..., None] * ab), axis=-1)  # (N, T)


def test_capsule_hits_match_brute_force_distance():
    rng = np.random.default_rng(0)
    cap = Capsule(np.array([0.1, 0.0, 1.0]), np.array([0.3, 0.2, 0.6]), 0.08)
    origin = np.array([0.0, -3.0, 1.0])
    dirs = rng.normal([0.05, 1.0, -0.05], 0.08, (1500, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    t = cap.intersect(origin, dirs)
    ts = np.linspace(2.0, 4.5, 2501)                     # 1 mm steps over the capsule's depth
    d = _segment_distance(origin, dirs, cap.a, cap.b, ts)
    inside = d.min(axis=1) < cap.radius
    clear = np.abs(d.min(axis=1) - cap.radius) > 2e-3      # away from grazing rays
    assert 150 < inside.sum() < 1350
    assert np.array_equal(np.isfinite(t)[clear], inside[clear])
    # the hit point lies on the surface, and is the first sample inside
    hit = np.isfinite(t)
    p = origin + t[hit, None] * dirs[hit]
    ab = cap.b - cap.a
    h = np.clip(((p - cap.a) @ ab) / (ab @ ab), 0, 1)
    surf = np.linalg.norm(p - (cap.a + h[:, None] * ab), axis=1)
    assert np.allclose(surf, cap.radius, atol=1e-9)
    first = ts[np.argmax(d[hit] < cap.radius, axis=1)]
    assert np.all(np.abs(first - t[hit])[clear[hit]] < 2e-3)


def test_ellipsoid_hits_lie_on_the_surface_and_misses_stay_outside():
    rng = np.random.default_rng(1)
    axes, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    ell = Ellipsoid(np.array([0.2, 0.1, 1.2]), axes, np.array([0.05, 0.1, 0.2]))
    origin = np.array([1.0, -2.5, 1.4])
    target = ell.centre + rng.normal(0, 0.15, (3000, 3))
    dirs = (target - origin) / np.linalg.norm(target - origin, axis=1, keepdims=True)
    t = ell.intersect(origin, dirs)
    hit = np.isfinite(t)
    assert 300 < hit.sum() < 2700

    def level(p):   # <1 inside, 1 on the surface
        return np.sum((((p - ell.centre) @ ell.axes) / ell.semi) ** 2, axis=-1)

    assert np.allclose(level(origin + t[hit, None] * dirs[hit]), 1.0, atol=1e-9)
    ts = np.linspace(0, 5, 5001)
    samples = level(origin + ts[None, :, None] * dirs[~hit, None, :])
    assert samples.min() > 1.0 - 1e-3


@pytest.mark.slow
def test_cut_ellipsoid_hits_the_first_inside_point_and_two_halves_make_the_whole():
    rng = np.random.default_rng(2)
    axes, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    ell = Ellipsoid(np.array([0.0, 0.1, 1.0]), axes, np.array([0.08, 0.12, 0.25]))
    normal = np.array([0.3, -0.2, 0.93]) / np.linalg.norm([0.3, -0.2, 0.93])
    lower = CutEllipsoid(ell, ell.centre + [0.0, 0.0, 0.03], normal)
    upper = CutEllipsoid(ell, ell.centre + [0.0, 0.0, 0.03], -normal)
    for origin in (np.array([0.5, -3.0, 1.6]), np.array([0.0, -0.5, 3.0])):
        target = ell.centre + rng.normal(0, 0.15, (2000, 3))
        dirs = (target - origin) / np.linalg.norm(target - origin, axis=1, keepdims=True)
        t = lower.intersect(origin, dirs)
        ts = np.linspace(0, 5, 20001)                      # 0.25 mm steps
        pts = origin + ts[None, :, None] * dirs[:, None, :]
        inside = lower.inside(pts.reshape(-1, 3)).reshape(pts.shape[:2])
        hit = inside.any(axis=1)
        clear = np.isfinite(t) == hit
        assert clear.mean() > 0.99 and 100 < hit.sum() < 1900
        first = ts[np.argmax(inside[hit & clear], axis=1)]
        assert np.all(np.abs(first - t[hit & clear]) < 1e-3)
        # the two halves of one ellipsoid: their nearer hit is the whole ellipsoid's
        both = np.minimum(lower.intersect(origin, dirs), upper.intersect(origin, dirs))
        assert np.allclose(both, ell.intersect(origin, dirs), rtol=0, atol=1e-12)
        # rays from many origins at once (the shadow pass) give the same hits
        many = lower.intersect(np.broadcast_to(origin, dirs.shape), dirs)
        assert np.array_equal(many, t)


# -- body and motions ----------------------------------------------------------------------

def test_the_spine_is_two_bones_straight_unless_asked_to_bend(scenes, bvh_files):
    """Every built-in motion and (spine="rigid") BVH clip has a straight spine: the chest at
    the middle of pelvis and neck. spine="bent" bends it at the chest as the file's spine
    bends from its first frame: halves of constant length, the first clip frame straight,
    the pelvis-to-neck direction the rigid one's."""
    for name, sc in scenes.items():
        mid = (sc.joints[:, J["pelvis"]] + sc.joints[:, J["neck"]]) / 2
        assert np.allclose(sc.joints[:, J["chest"]], mid, atol=1e-12), name
    f = next(f for f in bvh_files if f.name == "cmu_131_01.bvh")
    cfg = SynthConfig(motion=str(f), frames=200, **SMALL)
    rigid, bent = build_scene(cfg), build_scene(replace(cfg, spine="bent"))
    p, half = bent.joints, bent.dims.segments.neck_pelvis / 2
    lo, up = p[:, J["chest"]] - p[:, J["pelvis"]], p[:, J["neck"]] - p[:, J["chest"]]
    assert np.allclose(np.linalg.norm(lo, axis=1), half) and np.allclose(np.linalg.norm(up, axis=1), half)
    bend = np.degrees(np.arccos(np.clip(np.sum(lo * up, 1) / half ** 2, -1, 1)))
    assert bend[:10 + 15 + 1].max() < 1e-4                   # init, blend, the clip's first frame
    assert bend.max() > 20                                   # cmu_131 bows: up to ~33 degrees
    chord = lambda q: (q[:, J["neck"]] - q[:, J["pelvis"]]) / np.linalg.norm(q[:, J["neck"]] - q[:, J["pelvis"]], axis=1, keepdims=True)
    assert np.allclose(chord(bent.joints), chord(rigid.joints), atol=1e-9)
    # the torso is rendered bent: its two halves lie along the two spine bones
    from hullmocap.synth.bodyshape import PRIMITIVE_NAMES
    k = int(np.argmax(bend))
    prims = bent.primitives(k)
    lower_half = prims[PRIMITIVE_NAMES.index("torso")][0]
    upper_half = prims[PRIMITIVE_NAMES.index("chest")][0]
    assert np.allclose(lower_half.ellipsoid.axes[:, 2], lo[k] / half)
    assert np.allclose(upper_half.ellipsoid.axes[:, 2], up[k] / half)
    along = np.linspace(0.05, 0.95, 10)[:, None]
    assert lower_half.inside(p[k, J["pelvis"]] + along * lo[k]).all()
    assert upper_half.inside(p[k, J["chest"]] + along * up[k]).all()



def _clavicle_elevation(joints: np.ndarray, side: str) -> np.ndarray:
    """Degrees (F,) of the neck-to-shoulder direction above the plane across the spine."""
    up = joints[:, J["neck"]] - joints[:, J["pelvis"]]
    up /= np.linalg.norm(up, axis=1, keepdims=True)
    c = joints[:, J[f"{side}_shoulder"]] - joints[:, J["neck"]]
    c /= np.linalg.norm(c, axis=1, keepdims=True)
    return np.degrees(np.arcsin(np.sum(c * up, axis=1)))


def test_clavicle_dirs_drop_the_files_rest_geometry_and_keep_its_motion():
    """clavicle_dirs: a file's clavicle at its rest direction (here 25 degrees up and 10
    forward of the shoulder line, as CMU's neck joint lies below the shoulders) becomes the
    synthetic rest clavicle, along the torso's right; a shrug of 10 degrees from rest stays a
    10-degree shrug; the torso's own turn is followed."""
    from scipy.spatial.transform import Rotation

    from hullmocap.synth.retarget import clavicle_dirs
    up, right = np.array([0, 0, 1.0]), np.array([1.0, 0, 0])
    tilt = Rotation.from_euler("yz", [-25, 10], degrees=True)       # up 25, forward 10 (right side)
    rest = tilt.apply(right)
    shrug = Rotation.from_rotvec(np.radians(-10) * np.array([0, 1.0, 0]))   # about forward: up
    turn = Rotation.from_euler("z", 40, degrees=True)                # the whole body turned
    file_dirs = np.stack([rest, shrug.apply(rest), turn.apply(rest)])
    chords = np.stack([up, up, up])
    hips = np.stack([right, right, turn.apply(right)])
    out = clavicle_dirs(file_dirs, chords, hips, rest, up, right, 1.0)
    assert np.allclose(out[0], right, atol=1e-9)
    assert np.degrees(np.arcsin(out[1] @ up)) == pytest.approx(10.0, abs=0.5)
    assert np.allclose(out[2], turn.apply(right), atol=1e-9)
    assert np.allclose(np.linalg.norm(out, axis=1), 1.0)


def test_bvh_clavicles_keep_the_init_poses_geometry(bvh_files):
    """A BVH capture's clavicles (clavicles="rest", the default) start where the init pose
    has them, along the shoulder line: over each shared clip their elevation stays near 0 on
    average (measured -1.2 to 3.1 degrees; the files' own neck-to-shoulder directions, with
    clavicles="file", lie 6 to 26 degrees off it: the files' skeletons, not motion), and
    cmu_131's shrugs (7.8 degrees sd) are kept."""
    for f in bvh_files:
        cfg = SynthConfig(motion=str(f), frames=200, **SMALL)
        rest = build_scene(cfg).joints[10 + 15:]                               # the default
        file = build_scene(replace(cfg, clavicles="file")).joints[10 + 15:]    # after init and blend
        for side in "lr":
            mean_rest, mean_file = _clavicle_elevation(rest, side).mean(), _clavicle_elevation(file, side).mean()
            assert abs(mean_rest) < 7.0, (f.name, side, mean_rest)
            assert abs(mean_file) > 5.0, (f.name, side, mean_file)
        if f.name == "cmu_131_01.bvh":
            assert _clavicle_elevation(rest, "l").std() > 4.0


def test_every_motion_keeps_bone_lengths_and_starts_in_the_init_pose(scenes):
    for name, sc in scenes.items():
        L = _bone_lengths(sc.joints)
        assert np.allclose(L, L[0], atol=1e-9), name
        held = sc.init_frames
        assert len(held) == 10 and held[0] == 0
        assert np.allclose(sc.motion.dirs[held], init_pose_dirs(np.radians(6.0)), atol=1e-12), name
        assert np.allclose(sc.joints[held], sc.joints[0], atol=1e-12), name


def test_motions_are_smooth_and_stay_on_the_floor(scenes):
    for name, sc in scenes.items():
        step = np.linalg.norm(np.diff(sc.joints, axis=0), axis=2)   # metres per frame at 30 fps
        assert step.max() < 0.15, (name, step.max())                # < 4.5 m/s anywhere
        feet = sc.joints[:, [J["l_foot"], J["r_foot"]], 2]
        assert feet.min() > 0.0, name                               # never below the floor
        assert np.median(feet.min(axis=1)) < 0.08, name             # a foot on the floor
        assert sc.joints[:, J["head"], 2].max() < 2.0


def test_init_pose_faces_the_front_cameras_with_arms_spread(scenes):
    p = scenes["init"].joints[0]
    assert p[J["l_hand"], 0] < -0.7 and p[J["r_hand"], 0] > 0.7          # left is -X
    assert abs(p[J["l_hand"], 2] - p[J["l_shoulder"], 2]) < 1e-9        # horizontal arms
    gap = p[J["r_foot"], 0] - p[J["l_foot"], 0]
    assert 0.25 < gap < 0.5                                              # feet apart
    dims = scenes["init"].dims
    assert abs(dims.height - 1.74) < 1e-9
    top = p[J["head"], 2] + 0.11 * dims.height / 1.74
    assert abs(top - dims.height) < 0.02


@pytest.mark.parametrize("motion", ["init", "squat"])
def test_leg_splay_is_honoured_and_the_feet_stay_on_the_floor(motion):
    sc = build_scene(SynthConfig(motion=motion, frames=40, leg_splay_deg=15.0, **SMALL))
    p = sc.joints[0]
    gap = p[J["r_foot"], 0] - p[J["l_foot"], 0]
    assert gap > 0.5
    from hullmocap.synth.bodyshape import lowest_point
    lows = [lowest_point(sc.primitives(f)) for f in (0, 20, 39)]
    assert np.allclose(lows, 0.0, atol=1e-3)         # the foot rolls a little as the shank tilts


def test_bvh_motions_are_turned_to_face_the_front_and_keep_still_horizontally(scenes, bvh_files):
    for f in bvh_files:
        sc = scenes[f.name]
        p = sc.joints
        clip = slice(10 + 15, None)
        left = p[clip, J["l_hip"]] - p[clip, J["r_hip"]]
        forward = np.cross(left[0], [0, 0, 1])
        assert forward[1] > 0.95 * np.linalg.norm(forward), f.name    # faces +Y at the start
        drift = np.abs(p[clip, J["pelvis"], :2] - p[clip.start, J["pelvis"], :2]).max()
        assert drift < 0.3, (f.name, drift)                             # treadmill


def test_keep_translation_keeps_the_walk_and_stops_at_the_volume(bvh_dir):
    f = bvh_dir / "bvhtoolbox_walk01.bvh"
    cfg = SynthConfig(motion=str(f), frames=90, keep_translation=True, **SMALL)
    sc = build_scene(cfg)
    travelled = np.linalg.norm(sc.joints[-1, J["pelvis"], :2] - sc.joints[0, J["pelvis"], :2])
    assert travelled > 0.5
    assert len(sc.motion) < 90                                        # left the 2 m volume
    assert np.all(np.abs(sc.joints[..., :2]) <= 1.0 - 0.15 + 1e-9)


def test_bvh_without_the_needed_joints_names_them(tmp_path):
    text = ("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n"
            " End Site\n {\n  OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 2\nFrame Time: 0.1\n0 0 0\n0 0 0\n")
    path = tmp_path / "tiny.bvh"
    path.write_text(text)
    with pytest.raises(ValueError, match=r"cannot find joints for l_hip.*joints in the file: Hips"):
        build_scene(SynthConfig(motion=str(path), frames=40, **SMALL))


# -- rendering ----------------------------------------------------------------------------

def test_culled_render_equals_the_every_pixel_oracle(scenes):
    for name in ("wave", "reach", "cmu_12_01_walk.bvh"):
        sc = scenes[name]
        renderer = Renderer(sc.rig, sc.room, seed=0)
        for f in (0, 35, 59):
            prims = sc.primitives(f)
            for cam, bg in zip(sc.rig, renderer.backgrounds):
                _, fast, hits, _ = cast_body(cam, bg.rays, prims, cull=True)
                _, slow, hits_slow, _ = cast_body(cam, bg.rays, prims, cull=False)
                assert np.array_equal(fast, slow), (name, f, cam.name)
                assert np.array_equal(hits, hits_slow)


def test_culling_is_exact_under_lens_distortion():
    sc = build_scene(SynthConfig(motion="wave", frames=40, distortion_k1=-0.25, **SMALL))
    renderer = Renderer(sc.rig, sc.room, seed=0)
    for cam, bg in zip(sc.rig, renderer.backgrounds):
        prims = sc.primitives(30)
        assert np.array_equal(cast_body(cam, bg.rays, prims)[1],
                              cast_body(cam, bg.rays, prims, cull=False)[1])


def test_mask_is_exactly_the_pixels_that_differ_from_the_empty_room(scenes):
    sc = scenes["step"]
    renderer = Renderer(sc.rig, sc.room, seed=0)
    empty = renderer.render_background(0, noise=False)
    for f in (0, 40):
        frames = renderer.render(sc.primitives(f), f, noise=False)
        for cf, bg in zip(frames, empty):
            differs = np.any(cf.image != bg, axis=2)
            untouched = ~cf.mask & ~cf.shadow
            # outside body and shadow only the faint penumbra changes: darker, by < 5 % (+ rounding)
            faint = differs & untouched
            assert faint.sum() < 0.03 * untouched.sum()
            img, ref = cf.image[faint].astype(float), bg[faint].astype(float)
            assert np.all(img <= ref)
            assert np.all(ref - img <= SHADOW_TRUTH_DARKENING * ref + 1.0)
            # every body pixel is the body's colour, not the room's
            assert differs[cf.mask].mean() > 0.99
            assert cf.mask.sum() > 400


def test_shadow_is_darker_with_the_same_chromaticity_and_outside_the_mask(scenes):
    sc = scenes["wave"]
    renderer = Renderer(sc.rig, sc.room, seed=0)
    empty = renderer.render_background(0, noise=False)
    frames = renderer.render(sc.primitives(30), 30, noise=False)
    total = 0
    for cf, bg in zip(frames, empty):
        assert not np.any(cf.shadow & cf.mask)
        s = cf.shadow
        total += s.sum()
        if s.sum() == 0:
            continue
        ratio = cf.image[s].astype(float) / np.maximum(bg[s].astype(float), 1)
        assert np.all(ratio.mean(axis=1) < 0.97)                   # darker by >= ~5 %
        spread = ratio.max(axis=1) - ratio.min(axis=1)              # one gain for B, G, R
        assert np.median(spread) < 0.03
    assert total > 200


def test_every_true_joint_projects_inside_the_true_mask(scenes):
    for name, sc in scenes.items():
        renderer = Renderer(sc.rig, sc.room, seed=0)
        for f in (0, 30, len(sc.motion) - 1):
            frames = renderer.render(sc.primitives(f), f, noise=False)
            uv = sc.rig.project(sc.joints[f, :len(JOINT_NAMES)])
            for c, cf in enumerate(frames):
                w, h = sc.rig[c].size
                col, row = np.rint(uv[c]).astype(int).T
                seen = (col >= 0) & (col < w) & (row >= 0) & (row < h)
                assert seen.all()
                assert cf.mask[row, col].all(), (name, f, c, np.array(JOINT_NAMES)[~cf.mask[row, col]])


def test_init_silhouette_has_five_extremities_in_the_front_cameras(scenes):
    sc = scenes["init"]
    frames = Renderer(sc.rig, sc.room, seed=0).render(sc.primitives(0), 0, noise=False)
    for cf, cam in zip(frames[:2], sc.rig):
        knee = cam.project(sc.joints[0, [J["l_knee"]]])[0]
        row = cf.mask[int(round(knee[1]))]
        runs = np.count_nonzero(np.diff(row.astype(int)) == 1)
        assert runs == 2, cam.name                           # two separate legs
        for hand in ("l_hand", "r_hand"):
            u, v = np.rint(cam.project(sc.joints[0, [J[hand]]])[0]).astype(int)
            assert cf.mask[v, u]


# -- the capture folder on disk -------------------------------------------------------------

def test_capture_folder_opens_and_matches_its_truth(capture):
    cap = Capture.open(capture)
    assert cap.n_frames == 24 and cap.camera_names == ("cam0", "cam1", "cam2", "cam3")
    assert cap.front_cameras == ("cam0", "cam1") and cap.fps == 30.0
    assert cap.truth_path is not None
    t = np.load(capture / "truth" / "joints.npz")
    assert t["positions"].shape == (24, 15, 3) and t["positions"].dtype == np.float64
    assert tuple(t["names"]) == JOINT_NAMES and float(t["fps"]) == 30.0
    assert list(t["init_frames"]) == list(range(10))
    ft = np.load(capture / "truth" / "features.npz")
    assert ft["xyz"].shape == (24, 5, 3) and ft["uv"].shape == (4, 24, 5, 2)
    assert ft["visible"].dtype == bool and tuple(ft["names"]) == FEATURE_NAMES
    assert np.allclose(ft["xyz"], t["positions"][:, [0, 5, 8, 11, 14]])
    assert np.allclose(ft["uv"], cap.rig.project(ft["xyz"].reshape(-1, 3)).reshape(4, 24, 5, 2))
    assert ft["visible"][:, :10].all()                   # all five seen in the init pose
    assert BodyDims.load(capture / "truth" / "body.toml").height == pytest.approx(1.74)
    cfg = SynthConfig.load(capture / "truth" / "synth.toml")
    assert cfg.motion == "reach" and cfg.frames == 24
    for k, images in cap.frames(0, 3):
        for c, img in enumerate(images):
            mask = cv2.imread(str(capture / "truth" / "masks" / f"cam{c}" / f"{k:06d}.png"), cv2.IMREAD_UNCHANGED)
            assert mask.shape == img.shape[:2] and set(np.unique(mask)) <= {0, 255}
            assert (mask > 0).sum() > 300
    assert len(cap.background_frames("cam0")) == 5


def test_features_are_visible_in_the_init_pose_and_hands_hide_while_reaching(scenes):
    sc = scenes["reach"]
    renderer = Renderer(sc.rig, sc.room, seed=0)
    init = renderer.render(sc.primitives(0), 0, noise=False)
    # the front pair sees every feature (the side cameras of the "axes" layout may not see the
    # far hand behind the body)
    assert all(np.all(cf.visible_fraction >= 0.8) for cf in init[:2])
    # the hands cross in front of the torso, then come near the head (frames 62-80), where the
    # front cameras lose one behind the other arm or the head
    hidden = [cf.visible_fraction[1:3].min() for f in range(62, 81, 2)
              for cf in renderer.render(sc.primitives(f), f, noise=False)[:2]]
    assert min(hidden) < 0.5


def _digest(folder: Path) -> dict:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def test_same_seed_same_bytes_other_seed_other_bytes(tmp_path):
    cfg = SynthConfig(motion="squat", frames=12, background_frames=2, size=(64, 48), cameras=2)
    generate_capture(tmp_path / "a", cfg)
    generate_capture(tmp_path / "b", cfg)
    generate_capture(tmp_path / "c", replace(cfg, seed=1))
    a, b, c = (_digest(tmp_path / n) for n in "abc")
    assert a == b
    assert a["videos/cam0/000005.png"] != c["videos/cam0/000005.png"]


def test_regenerating_from_synth_toml_reproduces_the_capture(tmp_path, capture):
    cfg = SynthConfig.load(capture / "truth" / "synth.toml")
    generate_capture(tmp_path / "again", cfg)
    assert _digest(tmp_path / "again") == _digest(capture)


def test_existing_output_is_kept_and_an_interrupted_run_leaves_nothing(tmp_path):
    cfg = SynthConfig(motion="init", frames=6, init_frames=2, background_frames=1, size=(64, 48),
                      cameras=2)
    out = tmp_path / "cap"
    generate_capture(out, cfg)
    before = _digest(out)
    with pytest.raises(FileExistsError, match="already exists"):
        generate_capture(out, cfg)

    def interrupt(done, total):
        if done == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        generate_capture(out, replace(cfg, seed=5), overwrite=True, progress=interrupt)
    assert _digest(out) == before                       # the old capture is intact
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cap"]   # no temporary left behind


def test_mp4_capture_opens(tmp_path):
    out = tmp_path / "mp4"
    generate_capture(out, SynthConfig(motion="wave", frames=12, background_frames=3, format="mp4",
                                      size=(64, 48), cameras=2))
    cap = Capture.open(out)
    assert cap.n_frames == 12
    k, images = next(iter(cap.frames(11, 12)))
    assert images[0].shape == (48, 64, 3)


@pytest.mark.parametrize("changes, key", [
    (dict(cameras=1), "cameras"), (dict(size=(10, 10)), "size"), (dict(format="gif"), "format"),
    (dict(frames=0), "frames"), (dict(init_frames=100), "init_frames"),
    (dict(volume_min=(0, 0, 0), volume_max=(1, -1, 2)), "volume_max"),
    (dict(illumination_drift=0.9), "illumination_drift"), (dict(body_height=5.0), "body_height"),
    (dict(seed=1.5), "seed"), (dict(seed=-1), "seed"), (dict(fps="30"), "fps"),
    (dict(volume_min=(0, 0)), "volume_min"), (dict(keep_translation=1), "keep_translation"),
    (dict(drift_period_s=0.0), "drift_period_s"), (dict(light=(0, 0, 0)), "light"),
])
def test_bad_config_values_are_named(changes, key):
    with pytest.raises(ValueError, match=f"synth {key}"):
        SynthConfig(**changes)


def test_unknown_motion_and_unknown_synth_toml_key(tmp_path):
    with pytest.raises(ValueError, match="neither a built-in motion"):
        build_scene(SynthConfig(motion="moonwalk"))
    path = tmp_path / "synth.toml"
    path.write_text('motion = "wave"\ncolour = "red"\n')
    with pytest.raises(ValueError, match=r"synth.toml: unknown keys \['colour'\]"):
        SynthConfig.load(path)


def test_a_given_body_toml_sets_the_proportions(tmp_path):
    long_arms = BodyDims().to_toml_dict()
    long_arms["segments"]["upper_arm"] = 0.36
    sc = build_scene(SynthConfig(motion="wave", frames=20, body=long_arms, **SMALL))
    p = sc.joints
    assert np.allclose(np.linalg.norm(p[:, J["l_elbow"]] - p[:, J["l_shoulder"]], axis=1), 0.36)
    assert sc.dims.segments.upper_arm == 0.36 and abs(sc.dims.height - 1.745) < 0.01
    long_arms["segments"]["shank"] = 0.6      # disagrees with the [ankle] table
    with pytest.raises(ValueError, match="synth body: .*shank"):
        build_scene(SynthConfig(motion="wave", frames=20, body=long_arms, **SMALL))


def test_synth_toml_version_1_keeps_the_files_clavicles():
    """synth.toml version 2 writes ``clavicles``; a version-1 file (before it existed) is read
    with the clavicles its generator made, "file", so that a capture regenerated from its own
    synth.toml is the same; one without a version is hand-written and gets the default."""
    d = SynthConfig().to_toml_dict()
    assert d["format_version"] == 2 and d["clavicles"] == "rest"
    assert SynthConfig.from_toml_dict(d) == SynthConfig()
    old = {k: v for k, v in d.items() if k != "clavicles"}
    assert SynthConfig.from_toml_dict({**old, "format_version": 1}).clavicles == "file"
    assert SynthConfig.from_toml_dict({**old, "format_version": 1, "clavicles": "rest"}).clavicles == "rest"
    assert SynthConfig.from_toml_dict({k: v for k, v in old.items() if k != "format_version"}).clavicles == "rest"
    with pytest.raises(ValueError, match="clavicles"):
        SynthConfig(clavicles="bent")


def test_randomized_captures_are_reproducible_varied_and_plausible():
    """random_config: the same seed, the same capture; bodies inside the usual anthropometric
    range; clothes never skin-like; cameras, sizes and the init pose's splay vary."""
    import colorsys

    from hullmocap.skeleton.anthropometry import body_findings
    from hullmocap.synth.generate import synthetic_body
    from hullmocap.synth.randomize import SKIN_TONES, random_config

    assert random_config(3, "wave") == random_config(3, "wave")
    configs = [random_config(seed, "wave") for seed in range(24)]
    assert len({c.cameras for c in configs}) >= 3 and len({c.size for c in configs}) == 3
    assert max(c.leg_splay_deg for c in configs) - min(c.leg_splay_deg for c in configs) > 4
    heights = []
    for c in configs:
        dims, _ = synthetic_body(c.body_height, c.body, np.radians(c.leg_splay_deg))
        heights.append(dims.height)
        assert body_findings(dims, "random") == ([], []), body_findings(dims, "random")
        assert c.skin_colour in SKIN_TONES
        for cloth in (c.shirt_colour, c.trousers_colour):
            b, g, r = (v / 255 for v in cloth)
            h, s, _ = colorsys.rgb_to_hsv(r, g, b)
            assert s == 0 or 0.15 <= h <= 0.92, cloth              # grey, or not a skin hue
    assert 1.45 < min(heights) and max(heights) < 2.1 and max(heights) - min(heights) > 0.25


def test_camera_heights_and_azimuths_jittered_from_the_seed():
    from hullmocap.synth.generate import build_scene

    six = dict(motion="init", frames=2, init_frames=2, size=(160, 120), cameras=6)
    plain = build_scene(SynthConfig(**six))
    moved = build_scene(SynthConfig(**six, camera_height_spread=0.4, camera_azimuth_jitter_deg=15.0))
    zs = np.array([c.center[2] for c in moved.rig])
    assert np.all(np.abs(zs - 1.6) <= 0.4 + 1e-9) and zs.std() > 0.05
    az = lambda rig: np.degrees(np.arctan2([c.center[1] for c in rig], [c.center[0] for c in rig]))
    d = np.abs((az(moved.rig) - az(plain.rig) + 180) % 360 - 180)
    assert np.all(d[:2] < 1e-9) and np.all(d[2:] <= 15 + 1e-9) and d[2:].max() > 1
