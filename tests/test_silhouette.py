"""Background subtraction with shadow removal, against the true masks of synthetic captures."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from hullmocap.silhouette.model import (
    BACKGROUND,
    FOREGROUND,
    HIGHLIGHT,
    SHADOW,
    BackgroundModel,
    SilhouetteConfig,
    fit_rig,
    segment_frame,
)
from hullmocap.synth.motions import MOTIONS
from oracles.silhouette import classify_slow

SIZE = dict(size=(320, 240), cameras=4)
_BAND = np.ones((3, 3), np.uint8)


def boundary_band(mask: np.ndarray) -> np.ndarray:
    """Pixels within one pixel of the true boundary, on either side (3x3 neighbourhood)."""
    m = mask.astype(np.uint8)
    return cv2.dilate(m, _BAND).astype(bool) & ~cv2.erode(m, _BAND).astype(bool)


def scores(pred: np.ndarray, truth: np.ndarray, shadow: np.ndarray) -> np.ndarray:
    """(tp, fp, fn) outside the band, (tp, fp, fn) exact, shadow pixels, shadow called background."""
    core = ~boundary_band(truth)
    out = []
    for region in (core, np.ones_like(core)):
        out += [(pred & truth & region).sum(), (pred & ~truth & region).sum(), (~pred & truth & region).sum()]
    return np.array(out + [shadow.sum(), (shadow & ~pred).sum()])


def evaluate(rec, config: SilhouetteConfig | None = None) -> np.ndarray:
    """Per camera: precision, recall outside the band, exact precision, recall, shadow rate."""
    models = [BackgroundModel.fit(bg, config) for bg in rec.backgrounds]
    total = np.zeros((len(models), 8))
    for images, masks, shadows in zip(rec.images, rec.masks, rec.shadows):
        for c, model in enumerate(models):
            total[c] += scores(model.segment(images[c]), masks[c], shadows[c])
    tp, fp, fn, etp, efp, efn, sh, shbg = total.T
    return np.stack([tp / (tp + fp), tp / (tp + fn), etp / (etp + efp), etp / (etp + efn),
                     shbg / np.maximum(sh, 1)], axis=1)


@pytest.mark.parametrize("motion", [m if m in ("wave", "reach") else pytest.param(m, marks=pytest.mark.slow)
                                    for m in sorted(MOTIONS)])
def test_precision_recall_and_shadow_removal_on_every_motion(rendered, motion):
    rec = rendered(motion, **SIZE)
    assert sum(s.sum() for fr in rec.shadows for s in fr) > 1000     # the floor shadow is there
    m = evaluate(rec)
    print(f"\n{motion}: precision/recall outside band {m[:, 0].round(4)} {m[:, 1].round(4)}; "
          f"exact {m[:, 2].round(4)} {m[:, 3].round(4)}; shadow as background {m[:, 4].round(4)}")
    assert np.all(m[:, 0] >= 0.97) and np.all(m[:, 1] >= 0.97)
    assert np.all(m[:, 4] >= 0.95)
    assert np.all(m[:, 2] >= 0.9) and np.all(m[:, 3] >= 0.9)


@pytest.mark.slow
def test_illumination_drift_is_followed_by_gain_compensation_and_adaptation(rendered):
    """A global gain drifting by 40 % over 1.5 s (every frame segmented, as a run does; at the
    peak half of the image is saturated): the static model alone, whose highlight test takes a
    gain up to 1.25, calls the room the person (measured precision 0.05); each frame's gain
    divided out (gain_compensation, the default, with the camera's clipping) keeps it (1.00);
    adapting the model by 0.1 per frame, without the compensation, follows it too (0.92)."""
    rec = rendered("wave", frames=90, sample=90, illumination_drift=0.4, drift_period_s=6.0, **SIZE)
    static = evaluate(rec, SilhouetteConfig(gain_compensation=False))
    compensated = evaluate(rec)
    adaptive = evaluate(rec, SilhouetteConfig(gain_compensation=False, adaptation_rate=0.1))
    print(f"\ndrift 0.4: min precision static {static[:, 0].min():.3f}, compensated "
          f"{compensated[:, 0].min():.3f}, adaptive {adaptive[:, 0].min():.3f}")
    assert static[:, 0].min() < 0.5
    for m, precision in ((compensated, 0.97), (adaptive, 0.9)):
        assert np.all(m[:, 0] >= precision) and np.all(m[:, 1] >= 0.97)
        assert np.all(m[:, 4] >= 0.95)


def test_a_noisy_camera_keeps_skin_against_a_skin_coloured_wall(rendered):
    """Sensor noise of 6 grey levels: the chromaticity test with sigma capped at
    shadow_sigma_max keeps the hands and face, which in front of the pinkish wall passed for its
    shadow with the noise's own sigma (worst silhouette IoU 0.85, the init pose not found); the
    floor shadow is still removed."""
    rec = rendered("wave", noise_sigma=6.0, **SIZE)
    ious = {}
    for cap in (SilhouetteConfig().shadow_sigma_max, 1e9):
        models = [BackgroundModel.fit(bg, SilhouetteConfig(shadow_sigma_max=cap)) for bg in rec.backgrounds]
        segs = [(m.segment(im), t) for images, masks in zip(rec.images, rec.masks)
                for m, im, t in zip(models, images, masks)]
        ious[cap] = min((s & t).sum() / (s | t).sum() for s, t in segs)
    m = evaluate(rec)
    print(f"\nnoise 6: worst silhouette IoU {ious[3.5]:.3f} capped, {ious[1e9]:.3f} uncapped; "
          f"shadow called background {m[:, 4].min():.3f}")
    assert ious[3.5] >= 0.93 and ious[1e9] < 0.9
    assert np.all(m[:, 4] >= 0.95)


def test_compiled_classification_equals_the_numpy_oracle(rendered):
    rec = rendered("reach", **SIZE)
    for c in range(2):
        model = BackgroundModel.fit(rec.backgrounds[c])
        for images in rec.images[::3]:
            fast, slow = model.classify(images[c]), classify_slow(model, images[c])
            assert np.mean(fast != slow) < 1e-4          # float32 vs float64 at exact thresholds


def test_the_frames_gain_is_the_median_ratio_to_the_background(rendered):
    """BackgroundModel.gain (a histogram median, compiled) against numpy's median of frame /
    mean over the same pixels (every 4th of every 4th row), within its bin (1/256); 1 with
    gain_compensation off."""
    rec = rendered("wave", illumination_drift=0.3, drift_period_s=2.0, **SIZE)
    model = BackgroundModel.fit(rec.backgrounds[0])
    for images in rec.images[::3]:
        img = images[0]
        ref = [np.median(img[::4, ::4, k].astype(np.float64) / model.mean[::4, ::4, k]) for k in range(3)]
        assert np.allclose(model.gain(img), ref, atol=1 / 256)
    off = BackgroundModel.fit(rec.backgrounds[0], SilhouetteConfig(gain_compensation=False))
    assert np.array_equal(off.gain(rec.images[1][0]), np.ones(3))


def test_classes_of_known_changes():
    rng = np.random.default_rng(0)
    bg = rng.integers(60, 200, (5, 24, 32, 3)).astype(np.uint8)
    bg[1:] = bg[0]
    # whole-frame changes: with gain_compensation (default) they are a global gain, divided out
    compensated = BackgroundModel.fit(bg)
    for factor in (0.6, 1.15, 1.25):                           # (no pixel saturates)
        changed = np.clip(np.rint(bg[0] * factor), 0, 255).astype(np.uint8)
        assert np.mean(compensated.classify(changed) == BACKGROUND) > 0.95, factor
    local = bg[0].copy()                                        # a shadow on a third of it
    local[:, :10] = np.rint(local[:, :10] * 0.6).astype(np.uint8)
    assert np.mean(compensated.classify(local)[:, :10] == SHADOW) > 0.95
    model = BackgroundModel.fit(bg, SilhouetteConfig(gain_compensation=False))   # the rules
    same = bg[0]
    assert np.all(model.classify(same) == BACKGROUND)
    darker = np.rint(bg[0] * 0.6).astype(np.uint8)
    assert np.mean(model.classify(darker) == SHADOW) > 0.99
    brighter = np.clip(np.rint(bg[0] * 1.15), 0, 255).astype(np.uint8)
    assert np.mean(model.classify(brighter) == HIGHLIGHT) > 0.99
    other = bg[0].copy()
    other[..., 1] = np.where(other[..., 1] < 128, 255, 0)
    assert np.mean(model.classify(other) == FOREGROUND) > 0.95
    black = np.zeros_like(bg[0])
    assert np.all(model.classify(black) == FOREGROUND)       # darker than any shadow


def test_clean_up_keeps_the_person_and_drops_specks():
    bg = np.full((3, 60, 80, 3), 120, np.uint8)
    model = BackgroundModel.fit(bg)
    frame = bg[0].copy()
    frame[10:50, 30:45] = (20, 200, 20)                     # the person
    frame[5, 5] = frame[55, 70] = (255, 0, 0)               # specks
    frame[52:55, 2:5] = (255, 0, 0)                          # a 9-pixel blob: below min area
    mask = model.segment(frame)
    assert mask[11:49, 31:44].all()                         # the opening may round corners
    assert 40 * 15 - 4 <= mask.sum() <= 40 * 15 and not mask[:, :20].any()


def test_bad_input_is_named():
    model = BackgroundModel.fit(np.zeros((2, 20, 30, 3), np.uint8))
    with pytest.raises(ValueError, match="expected 30x20 pixels like the background, got 31x20"):
        model.segment(np.zeros((20, 31, 3), np.uint8), name="cam2 frame 7")
    with pytest.raises(ValueError, match=r"cam2 frame 7: expected an \(H, W, 3\) uint8"):
        model.segment(np.zeros((20, 30, 3), np.float32), name="cam2 frame 7")
    with pytest.raises(ValueError, match="at least one background frame"):
        BackgroundModel.fit([])
    with pytest.raises(ValueError, match="background frames differ in size"):
        BackgroundModel.fit([np.zeros((20, 30, 3), np.uint8), np.zeros((21, 30, 3), np.uint8)])
    with pytest.raises(ValueError, match="silhouette shadow_alpha_min"):
        SilhouetteConfig(shadow_alpha_min=-1)
    with pytest.raises(ValueError, match="adaptation_rate"):
        SilhouetteConfig(adaptation_rate=1.5)


def test_single_background_frame_uses_the_sigma_floor():
    model = BackgroundModel.fit(np.full((1, 4, 4, 3), 100, np.uint8))
    assert np.all(model.sigma == SilhouetteConfig().sigma_floor)


def test_models_for_a_rig_check_counts_and_sizes(rendered):
    rec = rendered("wave", size=(320, 240), cameras=4)
    models = fit_rig(rec.rig, rec.backgrounds)
    masks = segment_frame(models, rec.images[3], frame=3)
    assert len(masks) == 4 and all(m.shape == (240, 320) for m in masks)
    with pytest.raises(ValueError, match=r"expected one sequence per camera \(4: cam0, cam1"):
        fit_rig(rec.rig, rec.backgrounds[:3])
    small = [bg[:, :120, :160] for bg in rec.backgrounds]
    with pytest.raises(ValueError, match="background of cam0: frames are 160x120, the calibration says 320x240"):
        fit_rig(rec.rig, small)
    with pytest.raises(ValueError, match="expected one per camera"):
        segment_frame(models, rec.images[3][:2])
    with pytest.raises(ValueError, match="camera 1 frame 3: expected 320x240"):
        segment_frame(models, [rec.images[3][0], rec.images[3][1][:-2]] + rec.images[3][2:], frame=3)
