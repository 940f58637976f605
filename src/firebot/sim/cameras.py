"""The robot's sensors: a RealSense D435-like colour + depth camera and a Lepton 3.5-like thermal
camera on the pan–tilt head (:mod:`firebot.sim.head`), rendered from MuJoCo.

One :meth:`SensorHead.capture` gives a :class:`FrameSet`:

* ``rgb`` (480, 640, 3) uint8 — the colour render, then smoke (Koschmieder's law per pixel).
* ``depth`` (480, 640) float32 m, aligned to ``rgb`` — the true z-depth plus D435-like noise of
  std σ_z = z² · s / (f · b) (s = 0.08 px subpixel disparity error, f = 337 px the depth
  imager's focal length at 640 × 480 and 87° HFOV, b = 0.05 m baseline; D435 datasheet and
  Intel's depth-tuning white paper), rounded to the D435's 1 mm depth unit. **Missing pixels are
  0.0** (as the RealSense SDK reports them): nearer than 0.2 m, farther than 10 m, glancing
  surfaces (> 80° between the surface normal, from the depth gradient, and the ray), dark
  surfaces (rendered luminance < 0.04: no texture for stereo matching), and where the smoke
  transmits < 5 %.
* ``thermal_counts`` (120, 160) uint16 14-bit radiometric counts, ``thermal_c`` (120, 160) float32
  apparent °C read off them, ``thermal_display`` (120, 160) uint8 AGC image. Per pixel: the geom
  under it (segmentation render) → its :class:`~firebot.sim.thermal.ThermalSurface` → a
  temperature (uniform; or from the building's heated-wall field at the pixel's world point,
  from a depth render; or from the geom's thermal texture, read off a flat-lit render in which
  each face shows its thermal texture) → in-band radiance ε·L(T) + (1 − ε)·L(T_amb) → smoke →
  :class:`~firebot.sim.thermal.ThermalSensor` (blur, fixed pattern, NETD, 14 bits).

Randomness: only the ``rng`` passed to ``capture`` (depth noise, thermal temporal noise) and each
thermal camera's fixed-pattern seed; the same seed gives the same frame set, bit for bit.

The scene is anything with the building's attributes (:class:`ThermalScene`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol

import mujoco
import numpy as np

from firebot.sim.head import (
    PAN_ACTUATOR,
    RGBD_CAMERA,
    THERMAL_CAMERA,
    TILT_ACTUATOR,
    head_joint_qpos,
)
from firebot.sim.smoke import (
    SMOKE_LEVELS,
    SmokeConfig,
    depth_lost_in_smoke,
    smoke_thermal,
    smoke_visible,
)
from firebot.sim.thermal import (
    ThermalCameraConfig,
    ThermalSensor,
    ThermalSurface,
    agc,
    apparent_radiance,
    band_radiance,
    counts_to_celsius,
)
from firebot.sim.thermal_registration import (
    CameraIntrinsics,
    CameraPose,
    back_project,
    camera_to_world,
    register_thermal,
    thermal_occlusion,
)

_GEOM = int(mujoco.mjtObj.mjOBJ_GEOM)


class ThermalScene(Protocol):
    """What the sensors need from a scene (the building's contract, ``firebot.sim.building``).

    Heated surfaces get their temperature from the scene's ``surface_temperature_c(points, t)``
    method if it has one, else from ``firebot.sim.building.surface_temperature_c(points, scene, t)``.
    """

    model: mujoco.MjModel
    geom_surfaces: dict[int, ThermalSurface]
    """Geom id → thermal surface; geoms absent are at the ambient temperature, ε = 1."""
    ambient_c: float
    thermal_textures: dict[str, np.ndarray]
    """Texture name → (H, W) float32 grey in [0, 1]."""
    face_geoms: dict[int, str]
    config: Any
    """Has ``.smoke`` in {none, light, dense}."""

    def update(self, data: mujoco.MjData, t: float) -> None: ...


@dataclass(frozen=True)
class RGBDCameraConfig:
    """A RealSense D435-like colour + aligned-depth camera (D400-series datasheet numbers)."""

    width: int = 640
    height: int = 480
    """640 × 480 colour and aligned depth (a D435 stream mode). The field of view is the model
    camera's fovy (``HeadConfig.rgbd_fovy_deg``: 69.4° horizontal)."""
    depth_subpixel: float = 0.08
    """Stereo matching error in pixels of disparity (Intel: 0.05–0.1 typical; 0.08 nominal)."""
    depth_baseline_m: float = 0.05
    """D435 stereo baseline, m."""
    depth_focal_px: float = 337.0
    """Depth imagers' focal length at 640 px width: 320 / tan(87°/2)."""
    depth_unit_m: float = 0.001
    """D435 default depth unit (1 mm)."""
    min_range_m: float = 0.2
    """D435 minimum depth (≈ 0.2 m at 640 × 480)."""
    max_range_m: float = 10.0
    """Beyond this depth is reported missing (D435: ~10 m usable)."""
    max_incidence_deg: float = 80.0
    """Surfaces seen more obliquely than this (normal vs ray) have no depth."""
    dark_luminance: float = 0.04
    """Pixels darker than this (rendered luminance in [0, 1]) have no depth (nothing to match)."""
    shadows: bool = True
    """Render shadows in the colour image (about +20 ms per frame on CPU rendering)."""
    reflections: bool = True
    """Render floor reflections (the model's materials ask for them; about +25 ms)."""

    def __post_init__(self) -> None:
        if self.width < 2 or self.height < 2:
            raise ValueError(f"image must be at least 2×2, got {self.width}×{self.height}")
        for name in ("depth_baseline_m", "depth_focal_px", "depth_unit_m", "max_range_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"RGBDCameraConfig.{name} must be > 0, got {getattr(self, name)}")
        if self.depth_subpixel < 0 or not 0 <= self.min_range_m < self.max_range_m:
            raise ValueError("need depth_subpixel >= 0 and 0 <= min_range_m < max_range_m")

    def depth_noise_std(self, z: np.ndarray) -> np.ndarray:
        """D435 depth RMS error σ_z = z² · subpixel / (f · baseline), m."""
        return np.square(z) * (self.depth_subpixel / (self.depth_focal_px * self.depth_baseline_m))


@dataclass(frozen=True)
class SensorHeadConfig:
    """The whole head: both cameras, smoke, and whether to return the simulator's truth."""

    rgbd: RGBDCameraConfig = field(default_factory=RGBDCameraConfig)
    thermal: ThermalCameraConfig = field(default_factory=ThermalCameraConfig)
    smoke: SmokeConfig | None = None
    """None: the scene's ``config.smoke`` level with :class:`SmokeConfig`'s defaults."""
    truth: bool = False
    """Also return :class:`SensorTruth` (segmentations, true temperatures; one extra render)."""
    background_c: float | None = None
    """Temperature of rays that hit nothing (sky), °C; None = the scene's ambient."""


@dataclass
class SensorTruth:
    """What the simulator knows (for measuring registration and detection; not sensor output)."""

    rgbd_geoms: np.ndarray
    """(480, 640) int32 geom id under each colour pixel, −1 for none."""
    thermal_geoms: np.ndarray
    """(120, 160) int32 geom id under each thermal pixel, −1 for none."""
    rgbd_depth: np.ndarray
    """(480, 640) float32 true z-depth, m."""
    thermal_temperature_c: np.ndarray
    """(120, 160) float32 true surface temperature, °C (before emissivity, smoke and sensor)."""
    thermal_radiance: np.ndarray
    """(120, 160) float64 radiance reaching the lens, W·m⁻²·sr⁻¹ (after smoke, before the sensor)."""


@dataclass
class FrameSet:
    """One capture of both cameras (see the module docstring for each field's model)."""

    rgb: np.ndarray  # (480, 640, 3) uint8
    depth: np.ndarray  # (480, 640) float32 m, 0 = missing
    thermal_counts: np.ndarray  # (120, 160) uint16, 14-bit
    thermal_c: np.ndarray  # (120, 160) float32 °C
    thermal_display: np.ndarray  # (120, 160) uint8
    thermal_gain: str
    """``high`` or ``low``: the gain the counts are in (for :func:`counts_to_celsius`)."""
    rgbd_intrinsics: CameraIntrinsics
    thermal_intrinsics: CameraIntrinsics
    rgbd_pose: CameraPose
    thermal_pose: CameraPose
    time: float
    truth: SensorTruth | None = None


@dataclass
class RegisteredPair:
    """The thermal image on the colour camera's pixels: what fusion and detection take."""

    rgb: np.ndarray  # (480, 640, 3) uint8
    thermal_c: np.ndarray  # (480, 640) float32 °C, NaN outside the thermal view
    thermal_display: np.ndarray  # (480, 640) uint8 AGC, 0 outside the thermal view
    inside: np.ndarray  # (480, 640) bool, pixels with a registered thermal value
    occluded: np.ndarray | None = None
    """(480, 640) bool: pixels whose surface the thermal camera does not see (a nearer thing
    hides it from the thermal camera, :func:`~firebot.sim.thermal_registration.thermal_occlusion`):
    their ``thermal_c`` is that nearer thing's reading, not theirs."""


def _surface_table(scene: ThermalScene, ngeom: int, background_c: float):
    """Per-geom lookup arrays (ngeom + 1,); the last entry is 'no geom' (background)."""
    temperature = np.full(ngeom + 1, scene.ambient_c, np.float64)
    temperature[ngeom] = background_c
    emissivity = np.ones(ngeom + 1, np.float64)
    heated = np.zeros(ngeom + 1, bool)
    textured = np.zeros(ngeom + 1, bool)
    texture_low = np.zeros(ngeom + 1, np.float64)
    texture_span = np.zeros(ngeom + 1, np.float64)
    for geom_id, surface in scene.geom_surfaces.items():
        if not 0 <= geom_id < ngeom:
            raise ValueError(f"geom_surfaces has geom id {geom_id}, the model has {ngeom} geoms")
        temperature[geom_id] = surface.temperature_c
        emissivity[geom_id] = surface.emissivity
        heated[geom_id] = surface.heated_by_fires
        if surface.thermal_texture is not None:
            textured[geom_id] = True
            texture_low[geom_id] = surface.texture_range_c[0]
            texture_span[geom_id] = surface.texture_range_c[1] - surface.texture_range_c[0]
    return temperature, emissivity, heated, textured, texture_low, texture_span


def _thermal_texture_data(scene: ThermalScene) -> np.ndarray:
    """A copy of ``model.tex_data`` in which each textured geom's colour texture is replaced by
    its thermal texture's grey (resized to the colour texture's size, all channels)."""
    import cv2

    model = scene.model
    tex_data = model.tex_data.copy()
    replaced: dict[int, str] = {}
    rgb_role = int(mujoco.mjtTextureRole.mjTEXROLE_RGB)
    for geom_id, surface in scene.geom_surfaces.items():
        name = surface.thermal_texture
        if name is None:
            continue
        if name not in scene.thermal_textures:
            raise ValueError(
                f"geom {geom_id} uses thermal texture {name!r}, which the scene's thermal_textures lacks"
            )
        material = int(model.geom_matid[geom_id])
        texture = int(model.mat_texid[material, rgb_role]) if material >= 0 else -1
        if texture < 0:
            raise ValueError(
                f"geom {geom_id} has a thermal texture but no coloured texture (material RGB "
                "texture) whose texture coordinates it could use"
            )
        if replaced.get(texture, name) != name:
            raise ValueError(
                f"texture {texture} carries two thermal textures ({replaced[texture]!r}, {name!r}); "
                "give each face its own colour texture"
            )
        replaced[texture] = name
        grey = np.asarray(scene.thermal_textures[name], np.float32)
        if grey.ndim != 2:
            raise ValueError(f"thermal texture {name!r} must be (H, W) grey, got {grey.shape}")
        height, width = int(model.tex_height[texture]), int(model.tex_width[texture])
        channels = int(model.tex_nchannel[texture])
        grey = cv2.resize(grey, (width, height), interpolation=cv2.INTER_LINEAR)
        values = np.clip(np.rint(grey * 255.0), 0, 255).astype(np.uint8)  # (h, w)
        address = int(model.tex_adr[texture])
        block = np.repeat(values[..., None], channels, axis=2)
        if channels == 4:
            block[..., 3] = 255
        tex_data[address : address + block.size] = block.reshape(-1)
    return tex_data


class SensorHead:
    """The head's two cameras on one model: renders, sensor models, registration.

    ``model`` must have the head (:func:`firebot.sim.head.robot_spec_with_head`). Renderers are
    created once (a GL context each) and reused; call :meth:`close` to free them.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        config: SensorHeadConfig | None = None,
    ) -> None:
        self.model, self.data = model, data
        self.config = config = config or SensorHeadConfig()
        self._rgbd_camera = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, RGBD_CAMERA)
        self._thermal_camera = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, THERMAL_CAMERA)
        if self._rgbd_camera < 0 or self._thermal_camera < 0:
            raise ValueError(
                f"the model has no cameras {RGBD_CAMERA!r} / {THERMAL_CAMERA!r}: build it from "
                "firebot.sim.head.robot_spec_with_head()"
            )
        self._pan_qpos, self._tilt_qpos = head_joint_qpos(model)
        self._pan_actuator = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, PAN_ACTUATOR)
        self._tilt_actuator = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, TILT_ACTUATOR)
        rgbd, thermal = config.rgbd, config.thermal
        self.rgbd_intrinsics = CameraIntrinsics.from_fovy(
            rgbd.width, rgbd.height, float(model.cam_fovy[self._rgbd_camera])
        )
        self.thermal_intrinsics = CameraIntrinsics.from_fovy(
            thermal.width, thermal.height, float(model.cam_fovy[self._thermal_camera])
        )
        self._rays = self.rgbd_intrinsics.ray_directions()  # (H, W, 3), z = 1
        self._rgbd_range_per_depth = self.rgbd_intrinsics.range_per_depth()  # (H, W)
        self._thermal_range_per_depth = self.thermal_intrinsics.range_per_depth()  # (h, w)
        self.thermal_sensor = ThermalSensor(thermal)
        self._rgbd_renderer = self._renderer(rgbd.height, rgbd.width)
        self._thermal_renderer: mujoco.Renderer | None = None
        self._thermal_scene_key: tuple[int, int] | None = None
        self._surface_arrays = None

    def _renderer(self, height: int, width: int) -> mujoco.Renderer:
        try:
            return mujoco.Renderer(self.model, height=height, width=width)
        except Exception as error:  # GL back-ends fail with several exception types
            raise RuntimeError(
                f"offscreen rendering unavailable ({error}); install Mesa EGL and set MUJOCO_GL=egl"
            ) from error

    def close(self) -> None:
        """Free the renderers (their GL contexts)."""
        for renderer in (self._rgbd_renderer, self._thermal_renderer):
            if renderer is not None:
                renderer.close()
        self._thermal_renderer = None

    # ------------------------------------------------------------------ head
    def set_head(self, pan: float, tilt: float) -> None:
        """Point the head now: pan (rad, + = left) and tilt (rad, + = down), joints and servo
        targets both (so it stays there if the physics runs), then ``mj_forward``."""
        for value, address, actuator in (
            (pan, self._pan_qpos, self._pan_actuator),
            (tilt, self._tilt_qpos, self._tilt_actuator),
        ):
            low, high = self.model.actuator_ctrlrange[actuator]
            if not low <= value <= high:
                raise ValueError(f"head angle {value:.3f} rad is outside [{low:.3f}, {high:.3f}]")
            self.data.qpos[address] = value
            self.data.ctrl[actuator] = value
        mujoco.mj_forward(self.model, self.data)

    # ------------------------------------------------------------------ per scene
    def _prepare_scene(self, scene: ThermalScene) -> None:
        """The thermal renderer's GL context gets the thermal textures in place of the colour
        ones (uploaded when the context is created), so its flat-lit colour render reads the
        thermal texture's grey at every textured pixel. Done once per scene."""
        if scene.model is not self.model:
            raise ValueError("the scene's model is not the model this SensorHead renders")
        key = (id(scene), len(scene.geom_surfaces))
        if self._thermal_scene_key == key:
            return
        if self._thermal_renderer is not None:
            self._thermal_renderer.close()
        background = self.config.background_c
        self._surface_arrays = _surface_table(
            scene, self.model.ngeom, scene.ambient_c if background is None else background
        )
        thermal_data = _thermal_texture_data(scene)
        visible_data = self.model.tex_data.copy()
        colourspace = self.model.tex_colorspace.copy()
        try:
            self.model.tex_data[:] = thermal_data
            # thermal greys are linear values: no sRGB decoding on upload
            self.model.tex_colorspace[:] = int(mujoco.mjtColorSpace.mjCOLORSPACE_LINEAR)
            config = self.config.thermal
            self._thermal_renderer = self._renderer(config.height, config.width)
        finally:
            self.model.tex_data[:] = visible_data
            self.model.tex_colorspace[:] = colourspace
        self._thermal_scene_key = key
        self._textured_geoms = np.flatnonzero(self._surface_arrays[3])

    def smoke_config(self, scene: ThermalScene) -> SmokeConfig:
        if self.config.smoke is not None:
            return self.config.smoke
        level = getattr(getattr(scene, "config", None), "smoke", "none")
        if level not in SMOKE_LEVELS:
            raise ValueError(f"scene smoke level must be one of {SMOKE_LEVELS}, got {level!r}")
        return SmokeConfig(level=level)

    # ------------------------------------------------------------------ renders
    def _render_rgbd(self) -> tuple[np.ndarray, np.ndarray]:
        renderer, rgbd = self._rgbd_renderer, self.config.rgbd
        renderer.update_scene(self.data, camera=self._rgbd_camera)
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = rgbd.shadows
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = rgbd.reflections
        rgb = renderer.render()
        renderer.enable_depth_rendering()
        try:
            depth = renderer.render()
        finally:
            renderer.disable_depth_rendering()
        return rgb, depth

    def render_rgbd_geoms(self) -> np.ndarray:
        """(H, W) int32 geom id under each colour pixel (−1 none): the segmentation truth."""
        return self._segmentation(self._rgbd_renderer, self._rgbd_camera)

    def _segmentation(self, renderer: mujoco.Renderer, camera: int) -> np.ndarray:
        """(h, w) int32 geom id under each pixel of ``camera`` (−1 where no geom)."""
        renderer.update_scene(self.data, camera=camera)
        renderer.enable_segmentation_rendering()
        try:
            segmentation = renderer.render()
        finally:
            renderer.disable_segmentation_rendering()
        return np.where(segmentation[..., 1] == _GEOM, segmentation[..., 0], -1)

    def _render_thermal_inputs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """(geom ids (h, w) int32, z-depth (h, w) float32, texture grey (h, w) float32 or None)."""
        renderer = self._thermal_renderer
        geoms = self._segmentation(renderer, self._thermal_camera)
        renderer.enable_depth_rendering()
        try:
            depth = renderer.render()
        finally:
            renderer.disable_depth_rendering()
        grey = None
        if self._textured_geoms.size and np.isin(geoms, self._textured_geoms).any():
            grey = self._render_texture_grey(renderer)
        return geoms, depth, grey

    def _render_texture_grey(self, renderer: mujoco.Renderer) -> np.ndarray:
        """Flat-lit render: no lights, every geom purely emissive in white, so a textured pixel's
        colour is its (thermal) texture value. Returns (h, w) float32 grey in [0, 1]."""
        scene = renderer.scene
        scene.nlight = 0
        for flag in ("mjRND_SHADOW", "mjRND_REFLECTION", "mjRND_SKYBOX", "mjRND_FOG", "mjRND_HAZE"):
            scene.flags[getattr(mujoco.mjtRndFlag, flag)] = False
        for index in range(scene.ngeom):
            geom = scene.geoms[index]
            geom.emission = 1.0
            geom.specular = 0.0
            geom.reflectance = 0.0
            geom.rgba[:] = (1.0, 1.0, 1.0, 1.0)
        return renderer.render()[..., 0].astype(np.float32) / 255.0

    # ------------------------------------------------------------------ capture
    def capture(
        self,
        scene: ThermalScene,
        data: mujoco.MjData | None = None,
        t: float | None = None,
        rng: np.random.Generator | int | None = None,
    ) -> FrameSet:
        """Render and sense one frame set at time ``t`` (default ``data.time``).

        ``scene.update(data, t)`` runs first (fire flicker). ``rng``: the temporal noise source.
        """
        data = self.data if data is None else data
        if data is not self.data:
            raise ValueError("capture with the MjData this SensorHead was built with")
        t = float(data.time) if t is None else float(t)
        rng = np.random.default_rng(rng)
        self._prepare_scene(scene)
        scene.update(data, t)
        smoke = self.smoke_config(scene)
        rgbd_pose = CameraPose.of_camera(data, self._rgbd_camera)
        thermal_pose = CameraPose.of_camera(data, self._thermal_camera)

        rgb_clean, depth_true = self._render_rgbd()
        range_rgbd = depth_true * self._rgbd_range_per_depth
        rgb = smoke_visible(rgb_clean, range_rgbd, smoke)
        depth = self._sense_depth(depth_true, rgb_clean, range_rgbd, smoke, rng)

        geoms, depth_thermal, grey = self._render_thermal_inputs()
        temperature, emissivity = self._surface_temperatures(
            scene, geoms, depth_thermal, grey, thermal_pose, t
        )
        radiance = apparent_radiance(temperature, emissivity, scene.ambient_c)
        smoke_c = scene.ambient_c if smoke.temperature_c is None else smoke.temperature_c
        range_thermal = depth_thermal * self._thermal_range_per_depth
        range_thermal[geoms < 0] = np.inf  # rays that hit nothing cross the whole smoke
        radiance = smoke_thermal(radiance, range_thermal, smoke, float(band_radiance(smoke_c)))
        counts, gain = self.thermal_sensor.expose(radiance, rng)
        thermal_config = self.config.thermal
        truth = None
        if self.config.truth:
            truth = SensorTruth(
                rgbd_geoms=self.render_rgbd_geoms(),
                thermal_geoms=geoms.astype(np.int32),
                rgbd_depth=depth_true,
                thermal_temperature_c=temperature.astype(np.float32),
                thermal_radiance=radiance,
            )
        return FrameSet(
            rgb=rgb,
            depth=depth,
            thermal_counts=counts,
            thermal_c=counts_to_celsius(counts, gain, thermal_config),
            thermal_display=agc(counts, thermal_config, gain=gain),
            thermal_gain=gain,
            rgbd_intrinsics=self.rgbd_intrinsics,
            thermal_intrinsics=self.thermal_intrinsics,
            rgbd_pose=rgbd_pose,
            thermal_pose=thermal_pose,
            time=t,
            truth=truth,
        )

    def _sense_depth(self, depth_true, rgb_clean, range_m, smoke, rng) -> np.ndarray:
        """D435 depth: noise growing with z², 1 mm steps, missing pixels (0.0)."""
        config = self.config.rgbd
        noise = rng.standard_normal(depth_true.shape, dtype=np.float32)
        depth = depth_true + config.depth_noise_std(depth_true) * noise
        depth = np.rint(depth / config.depth_unit_m) * np.float32(config.depth_unit_m)
        luminance = rgb_clean.astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32)
        missing = (
            (depth_true < config.min_range_m)
            | (depth_true > config.max_range_m)
            | (luminance < 255.0 * config.dark_luminance)
            | (self._incidence_cos(depth_true) < math.cos(math.radians(config.max_incidence_deg)))
            | depth_lost_in_smoke(range_m, smoke)
        )
        depth[missing] = 0.0
        return depth.astype(np.float32)

    def _incidence_cos(self, depth: np.ndarray) -> np.ndarray:
        """|cos| of the angle between each pixel's ray and the surface normal, from the depth
        gradient. For P = z·r with r = (x̃, ỹ, 1), ∂P/∂col × ∂P/∂row ∝ n = (−a, −b, a·x̃ + b·ỹ + z)
        with a = f·∂z/∂col, b = f·∂z/∂row, and n·r = z, so cos = z / (|n|·|r|): 2-D arrays only."""
        import cv2

        k = self.rgbd_intrinsics
        depth = np.asarray(depth, np.float32)
        # Sobel with ksize=1 is the [−1, 0, 1] kernel: twice the central difference
        a = cv2.Sobel(depth, cv2.CV_32F, 1, 0, ksize=1) * np.float32(0.5 * k.fx)
        b = cv2.Sobel(depth, cv2.CV_32F, 0, 1, ksize=1) * np.float32(0.5 * k.fy)
        x = self._rays[..., 0]
        y = self._rays[..., 1]
        normal_z = a * x + b * y + depth
        normal_norm = np.sqrt(a * a + b * b + normal_z * normal_z) * self._rgbd_range_per_depth
        # guard: depth 0 (nothing rendered) has a zero normal; count it as facing the camera
        return np.where(normal_norm > 0, depth / np.maximum(normal_norm, 1e-12), 1.0)

    def _surface_temperatures(self, scene, geoms, depth, grey, pose, t):
        """True temperature (h, w) °C and emissivity (h, w) of what each thermal pixel sees."""
        temperature_of, emissivity_of, heated_of, textured_of, low_of, span_of = (
            self._surface_arrays
        )
        index = np.where(geoms >= 0, geoms, self.model.ngeom)  # background → the last entry
        temperature = temperature_of[index]
        heated = heated_of[index]
        if heated.any():
            points = camera_to_world(back_project(depth, self.thermal_intrinsics)[heated], pose)
            temperature[heated] = _heated_surface_temperature(scene, points, t)
        if grey is not None:
            textured = textured_of[index]
            temperature[textured] = (
                low_of[index][textured] + grey[textured] * span_of[index][textured]
            )
        return temperature, emissivity_of[index]

    def register(self, frame: FrameSet, fill_holes: bool = True) -> RegisteredPair:
        """The thermal image on the colour pixels (:func:`register_frame`)."""
        return register_frame(frame, self.config.thermal, fill_holes=fill_holes)


def _heated_surface_temperature(scene, points: np.ndarray, t: float) -> np.ndarray:
    own = getattr(scene, "surface_temperature_c", None)
    if callable(own):
        return np.asarray(own(points, t), np.float64)
    try:
        from firebot.sim.building import surface_temperature_c
    except ImportError as error:
        raise ValueError(
            "the scene has heated surfaces but no surface_temperature_c(points, t) method, and "
            f"firebot.sim.building.surface_temperature_c is not importable ({error})"
        ) from error
    return np.asarray(surface_temperature_c(points, scene, t), np.float64)


def register_frame(
    frame: FrameSet, thermal_config: ThermalCameraConfig | None = None, fill_holes: bool = True
) -> RegisteredPair:
    """Register ``frame``'s thermal temperatures onto its colour pixels with its own depth.

    ``fill_holes``: pixels without measured depth use the median measured depth (their thermal
    value is then approximate), so the display has no holes where the D435 has none to give.
    """
    depth = frame.depth
    hole_depth = None
    if fill_holes:
        measured = depth[depth > 0]
        hole_depth = float(np.median(measured)) if measured.size else 3.0
    thermal_c, inside = register_thermal(
        frame.thermal_c,
        depth,
        frame.rgbd_intrinsics,
        frame.rgbd_pose,
        frame.thermal_intrinsics,
        frame.thermal_pose,
        hole_depth_m=hole_depth,
    )
    counts, _ = register_thermal(
        frame.thermal_counts.astype(np.float32),
        depth,
        frame.rgbd_intrinsics,
        frame.rgbd_pose,
        frame.thermal_intrinsics,
        frame.thermal_pose,
        hole_depth_m=hole_depth,
    )
    counts = np.rint(np.nan_to_num(counts, nan=0.0)).astype(np.uint16)
    display = agc(counts, thermal_config, valid=inside, gain=frame.thermal_gain)
    occluded = thermal_occlusion(depth, frame.rgbd_intrinsics, frame.rgbd_pose,
                                 frame.thermal_intrinsics, frame.thermal_pose)  # fmt: skip
    return RegisteredPair(
        rgb=frame.rgb, thermal_c=thermal_c, thermal_display=display, inside=inside,
        occluded=occluded,
    )


# ---------------------------------------------------------------------------- viewpoint images


def _png_bytes(image: np.ndarray) -> bytes:
    import io

    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format="PNG")
    return buffer.getvalue()


def _tiff16_bytes(counts: np.ndarray) -> bytes:
    import io

    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(counts, dtype=np.uint16)).save(buffer, format="TIFF")
    return buffer.getvalue()


def depth_colour(depth: np.ndarray, max_m: float = 10.0) -> np.ndarray:
    """(H, W) depth m → (H, W, 3) uint8 through 'viridis' over 0…max_m; missing (0) is black."""
    from matplotlib import colormaps

    table = (colormaps["viridis"](np.linspace(0, 1, 256))[:, :3] * 255 + 0.5).astype(np.uint8)
    index = np.clip(np.rint(np.asarray(depth) / max_m * 255), 0, 255).astype(np.uint8)
    image = table[index]
    image[np.asarray(depth) <= 0] = 0
    return image


def viewpoint_poses(
    building: ThermalScene, data: mujoco.MjData, n: int = 4, seed: int = 0
) -> list[tuple[np.ndarray, float, float]]:
    """Up to ``n`` robot poses (torso position (3,), yaw rad, head tilt rad): the current
    (start) pose, then poses 1.5–2.5 m from survivors' faces, facing them.

    On a building with a layout, each pose stands on free floor (walls, furniture, tall debris,
    fires, decoys and survivors 0.25 m away) in the survivor's room with no wall or furniture on
    the sight line; the direction towards the start is tried first, then every 15°. Scenes
    without a layout (the sensor test scene) use the direction towards the start.
    """
    from firebot.sim.model import STANDING_HEIGHT

    rng = np.random.default_rng(seed)
    mujoco.mj_forward(building.model, data)
    torso = mujoco.mj_name2id(building.model, mujoco.mjtObj.mjOBJ_BODY, "torso")
    start = data.xpos[torso].copy()
    heading = data.xmat[torso].reshape(3, 3)[:, 0]
    poses = [(start, float(np.arctan2(heading[1], heading[0])), 0.25)]
    camera_height = 0.43  # the head's cameras above the floor when standing (HeadConfig default)
    clear = ClearSpots(building)
    for geom_id, face_name in list(building.face_geoms.items())[: max(0, n - 1)]:
        face = data.geom_xpos[geom_id].copy()
        away = start[:2] - face[:2]
        if np.linalg.norm(away) < 1e-6:
            away = np.array([-1.0, 0.0])
        first = math.atan2(away[1], away[0])
        distance = rng.uniform(1.5, 2.5)
        jitter = rng.uniform(-0.1, 0.1)
        direction = clear.direction(face[:2], distance, first, face_name)
        away = np.array([math.cos(direction), math.sin(direction)])
        position = np.array([*(face[:2] + distance * away), STANDING_HEIGHT])
        yaw = float(np.arctan2(-away[1], -away[0]) + jitter)
        tilt = float(np.clip(np.arctan2(camera_height - face[2], distance), -0.5, 1.2))
        poses.append((position, yaw, tilt))
    return poses[:n]


class ClearSpots:
    """Robot spots with a clear view of a target, on a building's layout (ground truth: for test
    and figure viewpoints, never for the robot's decisions). Free floor = walls, furniture, tall
    debris, fires, decoys and survivors 0.25 m away; the sight line (up to 0.4 m short of the
    target, where its own furniture may be) crosses no wall, furniture or tall debris."""

    def __init__(self, building):
        self.layout = getattr(building, "layout", None)
        if self.layout is None:
            return
        from firebot.sim.building.occupancy import occupancy_grid

        self.free = occupancy_grid(self.layout, 0.05, 0.25, include=(
            "walls", "furniture", "debris_tall", "fires", "decoys", "survivors"))  # fmt: skip
        self.solid = occupancy_grid(self.layout, 0.05, 0.0, include=("walls", "furniture", "debris_tall"))
        self.rooms = {r.name: r.rect for r in (self.layout.corridor, *self.layout.rooms)}

    def spots(self, target, distance: float, first: float = 0.0, room: str | None = None):
        """Yield ``(xy (2,), yaw facing the target)`` for each clear direction, ``first`` (rad,
        from the target) and then alternately either side of it in 15° steps; inside ``room``
        (0.3 m off its walls) when given. Nothing without a layout."""
        if self.layout is None:
            return
        target = np.asarray(target, float)
        rect = self.rooms.get(room) if room is not None else None
        rows, cols = self.free.occupied.shape
        for step in range(24):
            angle = first + math.radians(15.0) * ((step + 1) // 2) * (1 if step % 2 else -1)
            spot = target + distance * np.array([math.cos(angle), math.sin(angle)])
            if rect is not None and not (rect[0] + 0.3 < spot[0] < rect[2] - 0.3
                                         and rect[1] + 0.3 < spot[1] < rect[3] - 0.3):
                continue
            row, col = self.free.cell_of(spot[None])[0]
            if not (0 <= row < rows and 0 <= col < cols) or self.free.occupied[row, col]:
                continue
            along = np.linspace(0.0, 1.0 - 0.4 / distance, 40)[:, None]
            cells = self.solid.cell_of(spot + along * (target - spot))
            if self.solid.occupied[cells[:, 0], cells[:, 1]].any():
                continue
            yield spot, math.atan2(target[1] - spot[1], target[0] - spot[0])

    def direction(self, target, distance: float, first: float, face_name: str) -> float:
        """The first clear direction (rad, from the target) for the survivor wearing
        ``face_name``, in its room; ``first`` when none is."""
        if self.layout is None:
            return first
        survivor = next((s for s in self.layout.survivors if s.face == face_name), None)
        room = survivor.room if survivor is not None else None
        for spot, _ in self.spots(target, distance, first, room):
            return math.atan2(spot[1] - target[1], spot[0] - target[0])
        return first


def write_viewpoints(building: ThermalScene, out_dir, n: int = 4, seed: int = 0):
    """Write each viewpoint's images and an ``index.html`` showing them; returns the index path.

    Per viewpoint ``view_<k>/``: visible.png, depth.png (colour-mapped, missing black),
    thermal.png (false colour), thermal.tiff (14-bit radiometric counts, 16-bit TIFF; the gain
    is in index.html), registered_thermal.png (AGC on the colour pixels), fused.png
    (``firebot.fusion.colour.fuse_colour``). The robot is placed by editing the root joint's qpos.
    """
    from pathlib import Path

    from firebot._io import atomic_write_bytes
    from firebot.fusion.colour import fuse_colour
    from firebot.report import html_table, image, write_report
    from firebot.sim.physics import HexapodPhysics
    from firebot.sim.thermal import false_colour

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    physics = HexapodPhysics(building.model)
    head = SensorHead(building.model, physics.data, SensorHeadConfig())
    sections, rows = [], []
    try:
        for k, (position, yaw, tilt) in enumerate(viewpoint_poses(building, physics.data, n, seed)):
            physics.set_torso_pose(position, np.array([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]))
            head.set_head(0.0, tilt)
            frame = head.capture(building, rng=np.random.default_rng(seed + k))
            pair = head.register(frame)
            folder = out / f"view_{k}"
            folder.mkdir(exist_ok=True)
            files = {
                "visible.png": _png_bytes(frame.rgb),
                "depth.png": _png_bytes(depth_colour(frame.depth)),
                "thermal.png": _png_bytes(false_colour(frame.thermal_display)),
                "thermal.tiff": _tiff16_bytes(frame.thermal_counts),
                "registered_thermal.png": _png_bytes(pair.thermal_display),
                "fused.png": _png_bytes(fuse_colour(frame.rgb, pair.thermal_display)),
            }
            for name, payload in files.items():
                atomic_write_bytes(folder / name, payload)
            body = "".join(
                image(f"view_{k}/{name}", name) for name in files if name.endswith(".png")
            )
            sections.append(
                (
                    f"viewpoint {k}",
                    body + f"<p><a href='view_{k}/thermal.tiff'>thermal.tiff</a></p>",
                )
            )
            rows.append(
                [
                    k,
                    *np.round(position, 2).tolist(),
                    round(float(np.degrees(yaw)), 1),
                    round(float(np.degrees(tilt)), 1),
                    frame.thermal_gain,
                    float(np.nanmax(frame.thermal_c)),
                ]
            )
    finally:
        head.close()
        physics.close()
    header = ["view", "x m", "y m", "z m", "yaw °", "tilt ° (down)", "thermal gain", "max °C"]
    sections.insert(0, ("viewpoints", html_table(header, rows)))
    return write_report(out / "index.html", "firebot sensor viewpoints", sections)
