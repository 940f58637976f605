"""A small scene for testing and benchmarking the sensors without the building.

It follows the building's contract (:class:`firebot.sim.cameras.ThermalScene`): the hexapod with
its sensor head, a floor, a heated wall 6 m ahead, a "person" (a box body lying on its side,
a head with a textured face plate facing the robot) and a hot box (an 800 °C fire stand-in with
a light). The person and the hot box are mocap bodies, so a test moves them with
:meth:`SensorTestScene.place_person` without recompiling.

The face plate's visible texture is a drawn face; its thermal texture maps grey g ∈ [0, 1]
linearly onto 30.6…35.7 °C, so one 8-bit grey step is exactly 0.02 °C and the cheeks (grey 170)
are exactly 34.0 °C.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from firebot.sim.head import HeadConfig, robot_spec_with_head
from firebot.sim.smoke import SMOKE_LEVELS
from firebot.sim.thermal import ThermalSurface

FACE_TEXTURE_SIZE = 64
FACE_RANGE_C = (30.6, 35.7)
"""Thermal texture grey 0 → 30.6 °C, grey 1 → 35.7 °C (0.02 °C per 8-bit step)."""
CHEEK_GREY = 170
"""Thermal texture value of the face's skin: 30.6 + 170 · 0.02 = 34.0 °C."""
WALL_X_M = 6.0
PERSON_GEOMS = ("person_body", "person_head", "person_face")


@dataclass(frozen=True)
class SensorSceneConfig:
    """The test scene's numbers."""

    smoke: str = "none"
    """Smoke level (``none``, ``light``, ``dense``), read by the cameras as ``config.smoke``."""
    ambient_c: float = 25.0
    """Room temperature, °C."""
    wall_c: float = 25.0
    """The wall's temperature far from the fire, °C."""
    wall_emissivity: float = 0.92
    """Painted plaster, LWIR (0.9–0.95)."""
    fire_c: float = 800.0
    """The hot box: a flame / glowing embers, °C."""
    wall_heating_c: float = 60.0
    """Extra temperature of heated surfaces at the fire, falling off with a 0.5 m Gaussian."""
    body_c: float = 31.0
    """Clothed body surface, °C."""

    def __post_init__(self) -> None:
        if self.smoke not in SMOKE_LEVELS:
            raise ValueError(f"smoke must be one of {SMOKE_LEVELS}, got {self.smoke!r}")


def _face_textures() -> tuple[np.ndarray, np.ndarray]:
    """(visible (64, 64, 3) uint8, thermal grey (64, 64) float32) of a simple frontal face."""
    n = FACE_TEXTURE_SIZE
    rows, cols = np.mgrid[0:n, 0:n] / (n - 1)  # row 0 is the top of the face
    visible = np.empty((n, n, 3), np.uint8)
    visible[:] = (205, 150, 120)  # skin
    thermal = np.full((n, n), CHEEK_GREY / 255.0, np.float32)
    hair = rows < 0.18
    visible[hair] = (60, 40, 25)
    thermal[hair] = 60 / 255.0  # hair insulates: 31.8 °C
    for eye_col in (0.32, 0.68):
        eye = (rows - 0.40) ** 2 / 0.004 + (cols - eye_col) ** 2 / 0.01 < 1
        visible[eye] = (40, 30, 30)
        thermal[eye] = 230 / 255.0  # the inner canthi are the face's warmest spots: 35.2 °C
    nose = (np.abs(cols - 0.5) < 0.06) & (rows > 0.45) & (rows < 0.65)
    visible[nose] = (185, 125, 100)
    thermal[nose] = 120 / 255.0  # the nose tip is cooler: 33.0 °C
    mouth = (rows - 0.78) ** 2 / 0.002 + (cols - 0.5) ** 2 / 0.03 < 1
    visible[mouth] = (150, 60, 60)
    thermal[mouth] = 200 / 255.0
    return visible, thermal


@dataclass
class SensorTestScene:
    """The test scene: provides what the cameras need (see :class:`~firebot.sim.cameras.ThermalScene`)."""

    model: mujoco.MjModel
    config: SensorSceneConfig
    geom_surfaces: dict[int, ThermalSurface]
    thermal_textures: dict[str, np.ndarray]
    face_geoms: dict[int, str]
    person_geom_ids: tuple[int, ...]
    fire_position: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def ambient_c(self) -> float:
        return self.config.ambient_c

    def update(self, data: mujoco.MjData, t: float) -> None:
        """Nothing flickers in the test scene (the building's fires do)."""

    def surface_temperature_c(self, points: np.ndarray, t: float) -> np.ndarray:
        """Temperature (N,) °C of heated surfaces at world ``points`` (N, 3): a warm spot by the fire."""
        distance2 = np.sum((np.asarray(points) - self.fire_position) ** 2, axis=-1)
        return self.config.wall_c + self.config.wall_heating_c * np.exp(-distance2 / (2 * 0.5**2))

    def place_person(self, data: mujoco.MjData, distance_m: float, lateral_m: float = 0.0) -> None:
        """Put the person's face plate ``distance_m`` ahead of the world origin along +x
        (``lateral_m`` to the left), then recompute positions (``mj_forward``)."""
        body = self.model.body("person")
        data.mocap_pos[self.model.body_mocapid[body.id]] = (distance_m, lateral_m, 0.0)
        mujoco.mj_forward(self.model, data)

    def place_fire(self, data: mujoco.MjData, position: np.ndarray) -> None:
        body = self.model.body("hot_box")
        data.mocap_pos[self.model.body_mocapid[body.id]] = position
        self.fire_position = np.asarray(position, dtype=float) + (0.0, 0.0, 0.2)
        mujoco.mj_forward(self.model, data)


def build_sensor_test_scene(
    config: SensorSceneConfig | None = None, head: HeadConfig | None = None
) -> SensorTestScene:
    """Compile the hexapod with its head and the test scene's objects (≈ 0.1 s)."""
    config = config or SensorSceneConfig()
    spec = robot_spec_with_head(head)
    visible_face, thermal_face = _face_textures()
    texture = spec.add_texture(
        name="survivor_face",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        width=FACE_TEXTURE_SIZE,
        height=FACE_TEXTURE_SIZE,
        nchannel=3,
    )
    texture.data = visible_face.tobytes()
    material = spec.add_material(name="survivor_face")
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "survivor_face"
    # the hot box glows: full emission makes it bright whatever the lighting (fire glare)
    spec.add_material(name="fire", rgba=[1.0, 0.55, 0.15, 1], emission=1.0)
    world = spec.worldbody
    world.add_geom(
        name="wall",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=[WALL_X_M + 0.05, 0, 1.25],
        size=[0.05, 4.0, 1.25],
        rgba=[0.72, 0.70, 0.66, 1],
    )
    # the person lies on its side across the robot's path, face towards the robot (−x)
    person = world.add_body(name="person", mocap=True, pos=[2.0, 0, 0])
    person.add_geom(
        name="person_body",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=[0.14, -0.55, 0.17],
        size=[0.12, 0.55, 0.17],
        rgba=[0.20, 0.28, 0.45, 1],
        contype=0,
        conaffinity=0,
    )
    person.add_geom(
        name="person_head",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=[0.12, 0.12, 0.14],
        size=[0.11, 0.09, 0.12],
        rgba=[0.24, 0.16, 0.10, 1],
        contype=0,
        conaffinity=0,
    )
    person.add_geom(
        name="person_face",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=[0.005, 0.12, 0.14],
        size=[0.005, 0.08, 0.10],
        material="survivor_face",
        contype=0,
        conaffinity=0,
    )
    hot_box = world.add_body(name="hot_box", mocap=True, pos=[4.0, 1.6, 0])
    hot_box.add_geom(
        name="hot_box",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=[0, 0, 0.2],
        size=[0.2, 0.2, 0.2],
        material="fire",
        contype=0,
        conaffinity=0,
    )
    hot_box.add_light(name="hot_box_light", pos=[0, 0, 0.6], diffuse=[0.9, 0.5, 0.2], castshadow=False)
    model = spec.compile()
    geom = {name: model.geom(name).id for name in ("floor", "wall", "hot_box", *PERSON_GEOMS)}
    surfaces = {
        geom["floor"]: ThermalSurface(config.ambient_c, 0.95, heated_by_fires=True),
        geom["wall"]: ThermalSurface(config.wall_c, config.wall_emissivity, heated_by_fires=True),
        geom["hot_box"]: ThermalSurface(config.fire_c, 0.95),
        geom["person_body"]: ThermalSurface(config.body_c, 0.95),
        geom["person_head"]: ThermalSurface(32.0, 0.98),  # hair and the back of the head
        geom["person_face"]: ThermalSurface(
            34.0, 0.98, thermal_texture="survivor_face_thermal", texture_range_c=FACE_RANGE_C
        ),
    }
    scene = SensorTestScene(
        model=model,
        config=config,
        geom_surfaces=surfaces,
        thermal_textures={"survivor_face_thermal": thermal_face},
        face_geoms={geom["person_face"]: "person"},
        person_geom_ids=tuple(geom[name] for name in PERSON_GEOMS),
    )
    scene.fire_position = np.array([4.0, 1.6, 0.2])
    return scene
