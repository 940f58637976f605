"""Kalman fusion (paper Eqs. 2–6), its noise models, baselines, the video filter, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from firebot.fusion.kalman import (
    KalmanFusionConfig,
    KalmanFusionStream,
    KalmanStreamConfig,
    _filter_pixels,
    estimate_noise_std,
    kalman_fuse,
    kalman_fuse_reference,
    kalman_update,
    measurement_noise,
    prepare_pair,
)
from firebot.fusion.methods import FUSION_METHODS, fuse
from firebot.fusion.metrics import qabf
from firebot.imageio import load_image, to_grey_float


def _scene(rows=64, cols=80, seed=0):
    """A smooth ramp with texture: a known 'true' intensity image in [0.2, 0.8]."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:rows, 0:cols]
    base = 0.2 + 0.6 * (xx / cols) * (0.5 + 0.5 * np.sin(yy / 7.0) ** 2)
    return np.clip(base + 0.05 * rng.standard_normal((rows, cols)), 0, 1).astype(np.float32)


# ---------------------------------------------------------------------------- the filter


@pytest.mark.parametrize("noise_model", ["global", "activity"])
def test_vectorised_filter_equals_reference_loop(noise_model):
    """The array filter and the per-pixel Python loop agree to 1e-9 (x and clipped output)."""
    rng = np.random.default_rng(1)
    visible = (rng.random((13, 17, 3)) * 255).astype(np.uint8)
    thermal = (rng.random((13, 17)) * 255).astype(np.uint8)
    config = KalmanFusionConfig(noise_model=noise_model, precision="float64")
    reference = kalman_fuse_reference(visible, thermal, config)
    v, t = prepare_pair(visible, thermal)
    R_v, R_t = measurement_noise(v, t, config)
    x, _P = _filter_pixels(v, t, R_v, R_t, config)
    np.testing.assert_allclose(np.broadcast_to(x, reference.shape), reference, atol=1e-9, rtol=0)
    fused = kalman_fuse(visible, thermal, config)
    np.testing.assert_allclose(fused, np.clip(reference, 0, 1), atol=1e-6, rtol=0)


def test_update_order_does_not_matter_and_equals_information_form():
    """Visible-then-thermal equals thermal-then-visible equals one information-weighted update."""
    rng = np.random.default_rng(2)
    z_v, z_t = rng.random(1000), rng.random(1000)
    R_v, R_t = rng.uniform(1e-4, 1e-2, 1000), rng.uniform(1e-4, 1e-2, 1000)
    x0, P0 = np.full(1000, 0.5), np.full(1000, 0.3)
    xa, Pa = kalman_update(*kalman_update(x0, P0, z_v, R_v), z_t, R_t)
    xb, Pb = kalman_update(*kalman_update(x0, P0, z_t, R_t), z_v, R_v)
    R_f = 1 / (1 / R_v + 1 / R_t)
    z_f = R_f * (z_v / R_v + z_t / R_t)
    xc, Pc = kalman_update(x0, P0, z_f, R_f)
    np.testing.assert_allclose(xa, xb, atol=1e-12)
    np.testing.assert_allclose(Pa, Pb, atol=1e-12)
    np.testing.assert_allclose(xa, xc, atol=1e-12)
    np.testing.assert_allclose(Pa, Pc, atol=1e-12)


def test_global_model_is_inverse_variance_weighted_average():
    """With one noise estimate per camera the filter returns the inverse-variance mean."""
    truth = _scene()
    rng = np.random.default_rng(3)
    v = np.clip(truth + 0.02 * rng.standard_normal(truth.shape), 0, 1).astype(np.float32)
    t = np.clip(truth + 0.06 * rng.standard_normal(truth.shape), 0, 1).astype(np.float32)
    fused = kalman_fuse(v, t, KalmanFusionConfig(noise_model="global"))
    var_v, var_t = estimate_noise_std(v, 4) ** 2, estimate_noise_std(t, 4) ** 2
    expected = (v / var_v + t / var_t) / (1 / var_v + 1 / var_t)
    np.testing.assert_allclose(fused, np.clip(expected, 0, 1), atol=1e-5)


def test_fusing_two_noisy_copies_reduces_error():
    """Two noisy copies of a known image fuse to an image closer to the truth than either."""
    truth = _scene(seed=4)
    rng = np.random.default_rng(4)
    v = np.clip(truth + 0.04 * rng.standard_normal(truth.shape), 0, 1).astype(np.float32)
    t = np.clip(truth + 0.04 * rng.standard_normal(truth.shape), 0, 1).astype(np.float32)
    fused = kalman_fuse(v, t, KalmanFusionConfig(noise_model="global"))
    err = lambda a: float(np.sqrt(np.mean((a - truth) ** 2)))  # noqa: E731
    assert err(fused) < 0.8 * min(err(v), err(t))  # ideal: 1/√2 ≈ 0.71


def test_immerkaer_noise_estimate_on_known_noise():
    """Immerkær's estimate recovers the std of white noise on a flat image within 5 %."""
    rng = np.random.default_rng(5)
    img = 0.5 + 0.03 * rng.standard_normal((200, 240))
    for step in (1, 4):
        assert estimate_noise_std(img, row_step=step) == pytest.approx(0.03, rel=0.05)


def test_activity_noise_model_keeps_edges_of_both_cameras():
    """Activity-based R keeps visible texture and a thermal hot spot; global R blurs both."""
    rows, cols = 96, 128
    yy, xx = np.mgrid[0:rows, 0:cols]
    visible = np.full((rows, cols), 0.3, np.float32)
    visible[:, : cols // 2] += 0.4 * ((xx[:, : cols // 2] // 4) % 2)  # stripes, left half
    thermal = np.full((rows, cols), 0.2, np.float32)
    thermal[(yy - 48) ** 2 + (xx - 96) ** 2 < 15**2] = 0.9  # a hot disk, right half
    v8, t8 = visible * 255, thermal * 255
    q_activity = qabf(v8, t8, kalman_fuse(visible, thermal) * 255)
    q_global = qabf(v8, t8, kalman_fuse(visible, thermal, KalmanFusionConfig("global")) * 255)
    assert q_activity > 0.75
    assert q_activity > q_global + 0.15


# ---------------------------------------------------------------------------- all methods


@pytest.mark.parametrize("method", FUSION_METHODS)
def test_every_method_returns_grey_float32_and_keeps_identical_inputs(method):
    """Each method returns float32 rows × columns in [0, 1]; fusing an image with itself keeps it."""
    img = _scene(rows=70, cols=90, seed=6)
    rgb = np.repeat(img[:, :, None], 3, axis=2)
    out = fuse(rgb, img, method)
    assert out.dtype == np.float32 and out.shape == img.shape
    assert 0.0 <= out.min() and out.max() <= 1.0
    tol = 1e-4 if method != "max" else 1e-6
    np.testing.assert_allclose(out, img, atol=tol)


def test_methods_differ_on_real_vifb_pair(shared_data):
    """On a real VIFB pair the methods give different images (no method silently aliases another)."""
    vifb = shared_data / "vifb"
    visible = load_image(vifb / "visible" / "walking.jpg")
    thermal = load_image(vifb / "infrared" / "walking.jpg")
    outs = {m: fuse(visible, thermal, m) for m in FUSION_METHODS}
    names = list(outs)
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            assert np.abs(outs[a] - outs[b]).mean() > 1e-3, (a, b)


# ---------------------------------------------------------------------------- video


def _noisy(truth, rng, std=0.03):
    return np.clip(truth + std * rng.standard_normal(truth.shape), 0, 1).astype(np.float32)


def test_stream_reduces_noise_on_a_static_scene():
    """Over 12 frames of a still scene the stream's error falls well below frame-by-frame's."""
    truth = _scene(seed=7)
    rng = np.random.default_rng(7)
    config = KalmanStreamConfig(fusion=KalmanFusionConfig(noise_model="global"))
    stream = KalmanFusionStream(config)
    for _ in range(12):
        v, t = _noisy(truth, rng), _noisy(truth, rng)
        out = stream.update(v, t)
    single = kalman_fuse(v, t, config.fusion)
    err = lambda a: float(np.sqrt(np.mean((a - truth) ** 2)))  # noqa: E731
    assert err(out) < 0.6 * err(single)
    assert stream.frames == 12 and not stream.last_scene_cut


def test_stream_does_not_ghost_a_moving_target():
    """A bright square moving 8 px per frame leaves no trail where it was."""
    rows, cols = 60, 120
    rng = np.random.default_rng(8)
    background = np.full((rows, cols), 0.3, np.float32)
    stream = KalmanFusionStream(KalmanStreamConfig(fusion=KalmanFusionConfig("global")))
    for k in range(10):
        truth = background.copy()
        c0 = 10 + 8 * k
        truth[20:36, c0 : c0 + 16] = 0.9
        out = stream.update(_noisy(truth, rng, 0.01), _noisy(truth, rng, 0.01))
    old = np.zeros((rows, cols), bool)
    old[20:36, c0 - 8 : c0] = True  # covered one frame ago, background now
    new = np.zeros((rows, cols), bool)
    new[20:36, c0 : c0 + 16] = True
    assert abs(float(out[old].mean()) - 0.3) < 0.02
    assert abs(float(out[new].mean()) - 0.9) < 0.02


def test_stream_resets_on_scene_jump_and_on_reset():
    """A different scene triggers a full reset (output = that frame's own fusion); reset() too."""
    rng = np.random.default_rng(9)
    scene_a, scene_b = _scene(seed=10), _scene(seed=11)[::-1, ::-1].copy()
    config = KalmanStreamConfig(fusion=KalmanFusionConfig("global"))
    stream = KalmanFusionStream(config)
    for _ in range(5):
        stream.update(_noisy(scene_a, rng), _noisy(scene_a, rng))
        assert not stream.last_scene_cut
    v, t = _noisy(scene_b, rng), _noisy(scene_b, rng)
    out = stream.update(v, t)
    assert stream.last_scene_cut and stream.frames == 1
    np.testing.assert_allclose(out, kalman_fuse(v, t, config.fusion), atol=1e-5)
    stream.reset()
    assert stream.x is None and stream.frames == 0


def test_stream_finds_the_real_scene_cut_between_tno_parts(shared_data):
    """Run back to back, TNO part_1's end and part_2's start are cut exactly at the boundary."""
    from firebot.fusion.stream_eval import load_sequence

    seq = shared_data / "tno_fire_sequence"
    frames = load_sequence(seq / "part_1")[-4:] + load_sequence(seq / "part_2")[:3]
    stream = KalmanFusionStream()
    cuts = []
    for k, (v, t) in enumerate(frames):
        stream.update(v, t)
        if stream.last_scene_cut:
            cuts.append(k)
    assert cuts == [4]


# ---------------------------------------------------------------------------- bad input


def test_different_sizes_are_refused_with_a_hint():
    """Pairs of different sizes fail, naming both sizes and the --register resize option."""
    with pytest.raises(ValueError, match=r"does not match.*--register resize"):
        kalman_fuse(np.zeros((40, 50), np.uint8), np.zeros((40, 60), np.uint8))


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.zeros((20, 30, 4), np.uint8), "channel count 4"),
        (np.zeros((20, 30, 2), np.uint8), "channel count 2"),
        (np.zeros((2, 20, 30, 3), np.uint8), "rows × columns"),
        (np.full((20, 30), np.nan, np.float32), "non-finite"),
        (np.full((20, 30), 1.5, np.float32), r"must be in \[0, 1\]"),
        (np.zeros((0, 30), np.uint8), "empty"),
    ],
)
def test_bad_arrays_fail_clearly(bad, match):
    """Wrong channel counts, NaN, out-of-range floats and empty arrays give named errors."""
    good = np.zeros(bad.shape[:2] if bad.ndim >= 2 else (20, 30), np.uint8)
    with pytest.raises(ValueError, match=match):
        kalman_fuse(good if bad.ndim != 4 else np.zeros((20, 30), np.uint8), bad)


def test_bool_images_are_a_type_error():
    """A boolean mask is not an image."""
    with pytest.raises(TypeError, match="unsupported dtype bool"):
        to_grey_float(np.zeros((5, 5), bool))


def test_sixteen_bit_thermal_is_normalised():
    """uint16 thermal maps its own min..max (or a fixed range, clipped) onto [0, 1]."""
    counts = np.linspace(3000, 9000, 50 * 60).reshape(50, 60).astype(np.uint16)
    grey = to_grey_float(counts)
    assert grey.dtype == np.float32 and grey.min() == 0.0 and grey.max() == 1.0
    fixed = to_grey_float(counts, value_range=(0, 6000))
    assert fixed.max() == 1.0 and fixed.min() == pytest.approx(0.5)
    fused = kalman_fuse(np.zeros((50, 60, 3), np.uint8), counts, thermal_range=(0, 16383))
    assert fused.shape == (50, 60) and np.isfinite(fused).all()
    with pytest.raises(ValueError, match="hi > lo"):
        to_grey_float(counts, value_range=(5, 5))


def test_image_files_bad_cases(tmp_path):
    """Missing, empty, unreadable files and folders each fail with a message naming the file."""
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_image(tmp_path / "nope.png")
    (tmp_path / "empty.png").write_bytes(b"")
    with pytest.raises(ValueError, match="empty"):
        load_image(tmp_path / "empty.png")
    (tmp_path / "junk.png").write_bytes(b"this is not an image at all")
    with pytest.raises(ValueError, match="cannot be read"):
        load_image(tmp_path / "junk.png")
    with pytest.raises(IsADirectoryError, match="folder"):
        load_image(tmp_path)


def test_sixteen_bit_png_round_trip(tmp_path):
    """A 16-bit PNG loads as uint16 with its values intact."""
    from PIL import Image

    counts = (np.arange(30 * 40).reshape(30, 40) * 37 % 65535).astype(np.uint16)
    Image.fromarray(counts).save(tmp_path / "t16.png")
    loaded = load_image(tmp_path / "t16.png")
    assert loaded.dtype == np.uint16
    np.testing.assert_array_equal(loaded, counts)


def test_unknown_method_and_bad_config():
    """Unknown method names and config values fail with the valid choices listed."""
    img = np.zeros((10, 10), np.uint8)
    with pytest.raises(ValueError, match="unknown fusion method"):
        fuse(img, img, "wavelet_magic")
    with pytest.raises(ValueError, match="noise_model must be"):
        KalmanFusionConfig(noise_model="psychic")
    with pytest.raises(ValueError, match="process_noise"):
        KalmanStreamConfig(process_noise=-1.0)
