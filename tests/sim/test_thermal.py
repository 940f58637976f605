"""Thermal radiometry, the Lepton-like sensor model and smoke, on real MuJoCo renders."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from firebot.sim.cameras import SensorHead, SensorHeadConfig
from firebot.sim.physics import HexapodPhysics
from firebot.sim.sensor_scene import SensorSceneConfig, build_sensor_test_scene
from firebot.sim.smoke import SmokeConfig, smoke_thermal, smoke_visible
from firebot.sim.thermal import (
    ThermalCameraConfig,
    ThermalSensor,
    ThermalSurface,
    agc,
    band_radiance,
    celsius_to_counts,
    counts_to_celsius,
    counts_to_radiance,
    false_colour,
    radiance_slope,
    radiance_to_celsius,
    radiance_to_counts,
)

H, C, K = 6.62607015e-34, 2.99792458e8, 1.380649e-23


def planck_band(temperature_c: float) -> float:
    """Reference: Planck's law integrated over 8–14 µm by adaptive quadrature (independent of
    the module's table)."""
    t = temperature_c + 273.15

    def spectral(lam):
        return 2 * H * C**2 / lam**5 / np.expm1(H * C / (lam * K * t))

    return quad(spectral, 8e-6, 14e-6, epsabs=0, epsrel=1e-10)[0]


def test_band_radiance_table_matches_planck_integral():
    """The lookup table equals the quadrature of Planck's law within 1e-5 from −10 to 1000 °C,
    and radiance_to_celsius inverts it."""
    temperatures = np.array([-10.0, 0.0, 25.0, 34.0, 100.0, 450.0, 1000.0])
    expected = np.array([planck_band(t) for t in temperatures])
    np.testing.assert_allclose(band_radiance(temperatures), expected, rtol=1e-5)
    np.testing.assert_allclose(radiance_to_celsius(expected), temperatures, atol=1e-3)


@pytest.fixture(scope="module")
def noise_free_capture():
    """Person at 1 m, noise-free thermal camera, no smoke: (scene, frame set)."""
    scene = build_sensor_test_scene(SensorSceneConfig(wall_emissivity=1.0))
    physics = HexapodPhysics(scene.model)
    scene.place_person(physics.data, 1.0)
    thermal = ThermalCameraConfig(noise=False, gain_mode="high")
    head = SensorHead(scene.model, physics.data, SensorHeadConfig(thermal=thermal, truth=True))
    head.set_head(0.0, 0.3)
    frame = head.capture(scene, rng=0)
    head.close()
    return scene, frame


def _interior(mask: np.ndarray, margin: int) -> np.ndarray:
    """Pixels whose (2·margin+1)² neighbourhood is all in ``mask`` (out of the blur's reach)."""
    from scipy.ndimage import binary_erosion

    return binary_erosion(mask, iterations=margin)


def test_face_and_wall_differ_by_the_planck_radiance_ratio(noise_free_capture):
    """A 34 °C cheek pixel (ε 0.98) and a 25 °C wall pixel (ε 1) read radiances whose ratio is
    Planck's [0.98·L(34) + 0.02·L(25)] / L(25) within 1 %, in noise-free mode."""
    scene, frame = noise_free_capture
    truth = frame.truth
    face = scene.model.geom("person_face").id
    wall = scene.model.geom("wall").id
    cheek = _interior(truth.thermal_geoms == face, 3) & np.isclose(
        truth.thermal_temperature_c, 34.0, atol=1e-3
    )
    cheek &= _interior(cheek, 2)
    cool_wall = _interior(truth.thermal_geoms == wall, 3) & (truth.thermal_temperature_c < 25.01)
    assert cheek.sum() >= 3, "no 34 °C cheek pixel clear of edges in view"
    assert cool_wall.sum() >= 10
    radiance = counts_to_radiance(frame.thermal_counts, frame.thermal_gain)
    measured = np.median(radiance[cheek]) / np.median(radiance[cool_wall])
    expected = (0.98 * planck_band(34.0) + 0.02 * planck_band(25.0)) / planck_band(25.0)
    assert measured == pytest.approx(expected, rel=0.01)
    assert measured > 1.05  # the test can fail: a flat image would give 1


def test_measured_temporal_noise_matches_netd():
    """200 frames of a uniform 30 °C scene: per-pixel temporal std, read back as temperature,
    is 50 mK within 10 %; the fixed pattern is constant over frames and seeded per camera."""
    config = ThermalCameraConfig(gain_mode="high")
    sensor = ThermalSensor(config)
    rng = np.random.default_rng(7)
    scene = np.full((config.height, config.width), band_radiance(30.0))
    frames = np.stack([counts_to_celsius(sensor.expose(scene, rng)[0]) for _ in range(200)])
    temporal_std = frames.std(axis=0, ddof=1)  # (120, 160): fixed pattern removed
    assert np.mean(temporal_std) == pytest.approx(0.05, rel=0.10)
    again = ThermalSensor(config)
    other = ThermalSensor(ThermalCameraConfig(gain_mode="high", fpn_seed=1))
    np.testing.assert_array_equal(again.fpn_offset, sensor.fpn_offset)
    assert not np.allclose(other.fpn_offset, sensor.fpn_offset)
    # the time-averaged frame keeps the fixed pattern: offset 0.5 NETD and gain non-uniformity
    gain_k = config.fpn_gain_std * band_radiance(30.0) / radiance_slope(30.0)
    expected_fpn_k = np.hypot(config.fpn_offset_netd * config.netd_k, gain_k)
    assert np.std(frames.mean(axis=0)) == pytest.approx(expected_fpn_k, rel=0.15)


def test_counts_are_radiometric_in_both_gains():
    """celsius_to_counts / counts_to_celsius round-trip within half a count; skin (34 °C) and a
    fire (800 °C) stay apart in low gain, and high gain saturates at its 140 °C limit."""
    temperatures = np.array([-5.0, 25.0, 34.0, 120.0])
    for gain, tolerance in (("high", 0.01), ("low", 0.15)):
        counts = celsius_to_counts(temperatures, gain)
        assert counts.dtype == np.uint16 and counts.max() <= 2**14 - 1
        np.testing.assert_allclose(counts_to_celsius(counts, gain), temperatures, atol=tolerance)
    skin, fire = counts_to_celsius(celsius_to_counts(np.array([34.0, 800.0]), "low"), "low")
    assert skin == pytest.approx(34.0, abs=0.15) and fire == pytest.approx(800.0, abs=1.0)
    assert celsius_to_counts(800.0, "high") == 2**14 - 1
    display = agc(celsius_to_counts(np.array([[25.0, 34.0], [34.0, 800.0]]), "low"))
    assert display[0, 0] < display[0, 1] < display[1, 1]
    assert false_colour(display).shape == (2, 2, 3)


def _contrast(image: np.ndarray, person: np.ndarray, surround: np.ndarray) -> float:
    return abs(float(np.mean(image[person])) - float(np.mean(image[surround])))


def test_dense_smoke_hides_a_survivor_at_5m_from_the_visible_camera_not_the_thermal():
    """Survivor 5 m ahead: dense smoke drops the visible image's person-vs-surround contrast by
    ≥ 80 % and the thermal image's by ≤ 30 %; light smoke lies in between."""
    drops = {}
    clear = None
    for level in ("none", "light", "dense"):
        scene = build_sensor_test_scene(SensorSceneConfig(smoke=level))
        physics = HexapodPhysics(scene.model)
        scene.place_person(physics.data, 5.0)
        scene.place_fire(physics.data, np.array([3.0, -3.0, 0.0]))  # out of view
        thermal = ThermalCameraConfig(noise=False, gain_mode="high")
        head = SensorHead(scene.model, physics.data, SensorHeadConfig(thermal=thermal, truth=True))
        head.set_head(0.0, 0.05)
        frame = head.capture(scene, rng=0)
        head.close()
        person_ids = np.array(scene.person_geom_ids)
        grey = frame.rgb.astype(np.float32).mean(axis=2)
        if clear is None:
            from scipy.ndimage import binary_dilation

            masks = {}
            for name, geoms, size in (
                ("visible", frame.truth.rgbd_geoms, 24),
                ("thermal", frame.truth.thermal_geoms, 6),
            ):
                person = np.isin(geoms, person_ids)
                surround = binary_dilation(person, iterations=size) & ~binary_dilation(
                    person, iterations=size // 4
                )
                masks[name] = (_interior(person, 2), surround)
            clear = {
                "visible": _contrast(grey, *masks["visible"]),
                "thermal": _contrast(frame.thermal_c, *masks["thermal"]),
            }
            assert clear["visible"] > 10 and clear["thermal"] > 2
            continue
        drops[level] = {
            "visible": 1 - _contrast(grey, *masks["visible"]) / clear["visible"],
            "thermal": 1 - _contrast(frame.thermal_c, *masks["thermal"]) / clear["thermal"],
        }
    assert drops["dense"]["visible"] >= 0.80
    assert drops["dense"]["thermal"] <= 0.30
    assert drops["light"]["visible"] < drops["dense"]["visible"]
    assert 0 < drops["light"]["thermal"] < drops["dense"]["thermal"]


def test_bad_inputs_fail_with_clear_errors():
    """Unknown smoke level, wrong image shapes, impossible emissivity or gain: ValueError naming it."""
    with pytest.raises(ValueError, match="smoke level must be one of"):
        SmokeConfig(level="thick")
    with pytest.raises(ValueError, match="smoke must be one of"):
        SensorSceneConfig(smoke="fog")
    with pytest.raises(ValueError, match="does not match the visible image"):
        smoke_visible(np.zeros((4, 4, 3), np.uint8), np.ones((4, 5)), SmokeConfig("dense"))
    with pytest.raises(ValueError, match=r"\(H, W, 3\) uint8"):
        smoke_visible(np.zeros((4, 4), np.uint8), np.ones((4, 4)), SmokeConfig("dense"))
    with pytest.raises(ValueError, match="does not match the thermal image"):
        smoke_thermal(np.zeros((4, 4)), np.ones((3, 4)), SmokeConfig("light"), 50.0)
    with pytest.raises(ValueError, match="does not match the thermal camera"):
        ThermalSensor().expose(np.zeros((480, 640)), np.random.default_rng(0))
    with pytest.raises(ValueError, match="emissivity must be in"):
        ThermalSurface(30.0, 1.5)
    with pytest.raises(ValueError, match="gain_mode must be one of"):
        ThermalCameraConfig(gain_mode="medium")
    with pytest.raises(ValueError, match="temperatures must be in"):
        band_radiance(5000.0)
    with pytest.raises(ValueError, match="gain must be 'high' or 'low'"):
        radiance_to_counts(np.zeros(3), gain="auto")


def test_agc_does_not_stretch_the_noise_of_a_uniform_room():
    """The AGC's max-gain limit: a 22 °C room with 50 mK of noise stays about mid-grey with a
    few levels of noise, while a 34 °C person in it stands far above the room."""
    config = ThermalCameraConfig(gain_mode="high")
    rng = np.random.default_rng(0)
    room_c = 22.0 + rng.normal(0.0, 0.05, (120, 160))
    display = agc(celsius_to_counts(room_c, "high", config), config, gain="high")
    assert 80 < display.mean() < 175 and display.std() < 6
    unlimited = ThermalCameraConfig(gain_mode="high", agc_min_span_c=0.0)
    assert agc(celsius_to_counts(room_c, "high", config), unlimited).std() > 40  # the old stretch
    scene_c = room_c.copy()
    scene_c[40:80, 60:100] = 34.0
    shown = agc(celsius_to_counts(scene_c, "high", config), config, gain="high")
    person, room = shown[40:80, 60:100].mean(), shown[:30].mean()
    assert person - room > 100
    assert shown[:30].std() < 6
