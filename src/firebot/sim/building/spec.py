"""The building as a MuJoCo model, built element by element with ``mujoco.MjSpec``.

:func:`build_building` draws the layout (:func:`~firebot.sim.building.layout.generate_layout`),
turns it into an ``MjSpec`` (:func:`layout_to_spec`) and compiles. The building is written into a
copy of the robot's spec, whose root bodies are moved to the start pose, so the robot keeps its
names **without a prefix** (``torso``, ``root``, the joints, ``front_camera``, …) and
``firebot.sim.physics.HexapodPhysics(building.model)`` finds them; its physics options (timestep,
integrator, cone, …) are the building's. The robot spec's own ``floor`` geom and world lights are
dropped; the building's floor plane is also named ``floor``.
Survivors are attached with the prefix ``survivor_<k>/``, the mannequin with ``mannequin/``.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from firebot.sim.building import heat
from firebot.sim.building.config import BuildingConfig
from firebot.sim.building.figures import FACE_GEOM, SKIN_GEOMS, STANDING, static_figure_spec
from firebot.sim.building.layout import Layout, generate_layout
from firebot.sim.building.shapes import Box
from firebot.sim.faces import FaceCatalog, default_face_catalog
from firebot.sim.thermal import ThermalSurface

ROBOT_SURFACE_C = 30.0
"""Robot geoms (servos warm a little above room air), °C."""
EMISSIVITY = {"wall": 0.94, "floor": 0.95, "wood": 0.9, "fabric": 0.9, "debris": 0.93,
              "skin": 0.98, "metal_painted": 0.9, "paper": 0.92, "fire": 1.0, "robot": 0.9}  # fmt: skip
"""Long-wave emissivities: painted plaster 0.94, concrete 0.95, wood/cloth ~0.9, skin 0.98,
painted metal 0.9, paper behind glass 0.92 (typical thermography tables)."""
FIRE_LIGHT_RGB = np.array([1.0, 0.55, 0.2])
"""Fire light colour (a ~1500 K flame is orange)."""
FLAME_EMISSION = 0.9
CLOTHES_RGBA = ((0.2, 0.3, 0.55, 1), (0.45, 0.15, 0.15, 1), (0.25, 0.35, 0.2, 1),
                (0.35, 0.3, 0.25, 1), (0.15, 0.15, 0.18, 1))  # fmt: skip
SKIN_RGBA = ((0.87, 0.68, 0.55, 1), (0.62, 0.44, 0.32, 1), (0.95, 0.78, 0.66, 1),
             (0.45, 0.3, 0.22, 1), (0.8, 0.6, 0.48, 1))  # fmt: skip


def _yaw_quat(yaw: float) -> list[float]:
    return [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]


def _local_to_world(box: Box, local_xy) -> list[float]:
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    return [box.center[0] + c * local_xy[0] - s * local_xy[1], box.center[1] + s * local_xy[0] + c * local_xy[1]]


class _SpecWriter:
    """Adds named geoms to a spec and remembers each geom's thermal surface by name."""

    def __init__(self, spec: mujoco.MjSpec, ambient_c: float):
        self.spec = spec
        self.ambient_c = ambient_c
        self.surfaces: dict[str, ThermalSurface] = {}

    def material(self, name: str, rgba, texture: str | None = None, emission: float = 0.0, **kw) -> str:
        mat = self.spec.add_material(name=name, rgba=list(rgba), emission=emission, **kw)
        if texture is not None:
            mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = texture
        return name

    def texture(self, name: str, image: np.ndarray) -> str:
        """A 2D RGB texture from (H, W, 3) uint8 (or (H, W) grey) pixels."""
        image = np.asarray(image)
        if image.ndim == 2:
            image = np.repeat(image[..., None], 3, axis=2)
        tex = self.spec.add_texture(name=name, type=mujoco.mjtTexture.mjTEXTURE_2D,
                                    width=image.shape[1], height=image.shape[0], nchannel=3)  # fmt: skip
        tex.data = np.ascontiguousarray(image, dtype=np.uint8).tobytes()
        return name

    def box(self, name, centre_xy, half_xyz, z_centre, yaw, material, surface: ThermalSurface,
            body=None, collide=True, geom_type=mujoco.mjtGeom.mjGEOM_BOX):  # fmt: skip
        parent = body if body is not None else self.spec.worldbody
        parent.add_geom(
            name=name, type=geom_type, size=list(half_xyz),
            pos=[centre_xy[0], centre_xy[1], z_centre], quat=_yaw_quat(yaw), material=material,
            contype=1 if collide else 0, conaffinity=1 if collide else 0,
        )  # fmt: skip
        self.surfaces[name] = surface

    def heated(self, emissivity_key: str) -> ThermalSurface:
        return ThermalSurface(self.ambient_c, EMISSIVITY[emissivity_key], heated_by_fires=True)


def _match_options(child: mujoco.MjSpec, parent: mujoco.MjSpec) -> None:
    """Give ``child`` the parent's options so attaching it raises no conflict warnings."""
    for name in ("timestep", "iterations", "integrator", "solver", "cone", "impratio",
                 "noslip_iterations"):  # fmt: skip
        setattr(child.option, name, getattr(parent.option, name))
    child.nkey = parent.nkey
    child.nuser_geom = parent.nuser_geom


def layout_to_spec(
    layout: Layout,
    config: BuildingConfig,
    faces: FaceCatalog,
    robot_spec: mujoco.MjSpec | None = None,
) -> tuple[mujoco.MjSpec, dict[str, ThermalSurface], dict[str, str], dict[str, np.ndarray]]:
    """(spec, surfaces by geom name, face geom name → face name, thermal textures by name)."""
    from firebot.sim.head import robot_spec_with_head

    # The robot's spec (a copy) is the base the building is written into: its names stay
    # prefix-free and its physics options stay its own (attaching with an empty prefix would
    # work too, but MuJoCo warns that such a model may not save to XML correctly).
    spec = (robot_spec if robot_spec is not None else robot_spec_with_head()).copy()
    for geom in list(spec.worldbody.geoms):  # the robot file's own floor
        spec.delete(geom)
    for light in list(spec.worldbody.lights):
        spec.delete(light)
    robot_bodies = list(spec.worldbody.bodies)
    spec.modelname = f"firebot_building_seed{layout.seed}"
    robot = spec
    spec.visual.global_.offwidth = max(1280, robot.visual.global_.offwidth)
    spec.visual.global_.offheight = max(800, robot.visual.global_.offheight)
    spec.visual.headlight.ambient = [0.15, 0.15, 0.15]
    spec.visual.headlight.diffuse = [0.3, 0.3, 0.3]
    spec.visual.quality.shadowsize = robot.visual.quality.shadowsize
    w = _SpecWriter(spec, layout.ambient_c)

    # ---------------------------------------------------------------- materials
    w.texture("floor_tiles", _tile_image())
    w.material("floor", (1, 1, 1, 1), texture="floor_tiles", texrepeat=[4, 4], texuniform=True)
    w.material("plaster", (0.78, 0.76, 0.72, 1))
    w.material("soot", (0.25, 0.23, 0.22, 1))
    w.material("wood", (0.55, 0.38, 0.22, 1))
    w.material("fabric", (0.35, 0.42, 0.5, 1))
    w.material("mattress", (0.85, 0.85, 0.8, 1))
    w.material("debris", (0.4, 0.38, 0.36, 1))
    w.material("metal_white", (0.92, 0.92, 0.9, 1), specular=0.6)
    w.material("hob", (0.1, 0.1, 0.1, 1))
    w.material("pet_fur", (0.5, 0.35, 0.2, 1))
    w.material("mannequin", (0.75, 0.75, 0.75, 1))
    w.material("embers", (0.6, 0.15, 0.05, 1), emission=0.6)

    # ---------------------------------------------------------------- floor, walls, lintels
    x0, y0, x1, y1 = layout.extent
    spec.worldbody.add_light(name="building_sun", pos=[(x0 + x1) / 2, (y0 + y1) / 2, 6.0],
                             dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
                             diffuse=[0.35, 0.35, 0.35], castshadow=False)  # fmt: skip
    spec.worldbody.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, material="floor",
        pos=[(x0 + x1) / 2, (y0 + y1) / 2, 0.0], size=[(x1 - x0) / 2 + 1.0, (y1 - y0) / 2 + 1.0, 0.05],
        friction=[1.0, 0.005, 0.0001],
    )  # fmt: skip
    w.surfaces["floor"] = w.heated("floor")
    for wall in layout.walls:
        w.box(wall.name, wall.center, (*wall.half, wall.height / 2), wall.height / 2, 0.0,
              "plaster", w.heated("wall"))  # fmt: skip
    t = config.floor.wall_thickness_m
    lintel_half_z = (layout.wall_height - layout.door_height) / 2
    for door in layout.doorways:
        half = (door.width / 2, t / 2) if door.axis == "x" else (t / 2, door.width / 2)
        w.box(f"lintel_{door.name}", door.center, (*half, lintel_half_z),
              layout.door_height + lintel_half_z, 0.0, "plaster", w.heated("wall"))  # fmt: skip

    # ---------------------------------------------------------------- furniture and debris
    for item in layout.furniture:
        _add_furniture(w, item)
    for piece in layout.debris:
        w.box(piece.name, piece.center, (*piece.half, piece.height / 2), piece.height / 2,
              piece.yaw, "debris", w.heated("debris"))  # fmt: skip

    # ---------------------------------------------------------------- fires
    for k, fire in enumerate(layout.fires):
        w.material(f"{fire.name}_flame", (1.0, 0.5, 0.1, 0.85), emission=FLAME_EMISSION)
        hot = ThermalSurface(fire.base_temperature_c, EMISSIVITY["fire"])
        w.box(f"{fire.name}_base", fire.center[:2], (fire.radius, fire.radius * 0.8, 0.06), 0.06,
              0.3 * k, "embers", hot)  # fmt: skip
        for j, (dx, dy, scale) in enumerate(((0, 0, 1.0), (0.35, 0.2, 0.7), (-0.3, -0.25, 0.6))):
            r = fire.radius * scale
            w.box(f"{fire.name}_flame_{j}",
                  (fire.center[0] + dx * fire.radius, fire.center[1] + dy * fire.radius),
                  (0.6 * r, 0.6 * r, 1.6 * r), 0.1 + 1.6 * r, 0.0, f"{fire.name}_flame", hot,
                  collide=False, geom_type=mujoco.mjtGeom.mjGEOM_ELLIPSOID)  # fmt: skip
        spec.worldbody.add_light(
            name=f"{fire.name}_light", pos=[fire.center[0], fire.center[1], 0.9],
            type=mujoco.mjtLightType.mjLIGHT_POINT, diffuse=list(FIRE_LIGHT_RGB),
            attenuation=[1.0, 0.0, 2.0 / config.fires.light_range_m**2], castshadow=False,
        )  # fmt: skip

    # ---------------------------------------------------------------- faces and survivors
    face_geoms: dict[str, str] = {}
    thermal_textures: dict[str, np.ndarray] = {}
    sc = config.survivors
    for k, survivor in enumerate(layout.survivors):
        pair = faces.load(survivor.face)
        visible_tex = w.texture(f"visible_{k}_{survivor.face}", pair.visible)
        thermal_tex = w.texture(f"thermal_{k}_{survivor.face}", (pair.thermal * 255).round().astype(np.uint8))
        thermal_textures[thermal_tex] = pair.thermal.astype(np.float32)
        face_material = w.material(f"face_{k}", (1, 1, 1, 1), texture=visible_tex)
        prefix = f"{survivor.name}/"
        figure = static_figure_spec(survivor.pose, sc.height_m)
        _match_options(figure, spec)
        frame = spec.worldbody.add_frame(pos=[*survivor.position, 0.0], quat=_yaw_quat(survivor.yaw))
        spec.attach(figure, frame=frame, prefix=prefix)
        skin, clothes = SKIN_RGBA[k % len(SKIN_RGBA)], CLOTHES_RGBA[k % len(CLOTHES_RGBA)]
        for geom in figure_geoms(spec, prefix):
            local = geom.name.removeprefix(prefix)
            if local == FACE_GEOM:
                geom.material = face_material
                face_geoms[geom.name] = survivor.face
                w.surfaces[geom.name] = ThermalSurface(sc.skin_temperature_c, EMISSIVITY["skin"],
                                                       thermal_tex, sc.face_texture_range_c)  # fmt: skip
            elif local in SKIN_GEOMS:
                geom.rgba = list(skin)
                w.surfaces[geom.name] = ThermalSurface(sc.skin_temperature_c, EMISSIVITY["skin"])
            else:
                geom.rgba = list(clothes)
                w.surfaces[geom.name] = ThermalSurface(sc.clothing_temperature_c, EMISSIVITY["fabric"])

    # ---------------------------------------------------------------- decoys
    for decoy in layout.decoys:
        _add_decoy(w, decoy, layout, faces, sc.height_m)

    # ---------------------------------------------------------------- the robot at the start
    start_x, start_y, start_yaw = layout.start
    for body in robot_bodies:
        c, s = math.cos(start_yaw), math.sin(start_yaw)
        bx, by, bz = body.pos
        body.pos = [start_x + c * bx - s * by, start_y + s * bx + c * by, bz]
        rotated = np.zeros(4)
        mujoco.mju_mulQuat(rotated, np.array(_yaw_quat(start_yaw)), np.asarray(body.quat, dtype=float))
        body.quat = rotated
    return spec, w.surfaces, face_geoms, thermal_textures


def figure_geoms(spec: mujoco.MjSpec, prefix: str) -> list:
    return [g for g in spec.geoms if g.name.startswith(prefix)]


def _tile_image(size: int = 64) -> np.ndarray:
    """A 2 × 2 grey tile pattern with grout lines (64 × 64 RGB uint8)."""
    y, x = np.mgrid[0:size, 0:size]
    checker = ((x // (size // 2)) + (y // (size // 2))) % 2
    grey = np.where(checker == 1, 150, 130).astype(np.uint8)
    grout = (x % (size // 2) < 1) | (y % (size // 2) < 1)
    grey[grout] = 90
    return np.repeat(grey[..., None], 3, axis=2)


def _add_furniture(w: _SpecWriter, item: Box) -> None:
    hx, hy = item.half
    h = item.height
    wood = w.heated("wood")
    if item.kind == "table":
        w.box(f"{item.name}_top", item.center, (hx, hy, 0.02), h - 0.02, item.yaw, "wood", wood)
        for j, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
            centre = _local_to_world(item, (sx * (hx - 0.04), sy * (hy - 0.04)))
            w.box(f"{item.name}_leg_{j}", centre, (0.025, 0.025, (h - 0.04) / 2), (h - 0.04) / 2,
                  item.yaw, "wood", wood)  # fmt: skip
    elif item.kind == "bed":
        w.box(f"{item.name}_frame", item.center, (hx, hy, 0.15), 0.15, item.yaw, "wood", wood)
        w.box(f"{item.name}_mattress", item.center, (hx - 0.03, hy - 0.03, 0.1), 0.4, item.yaw,
              "mattress", w.heated("fabric"))  # fmt: skip
    elif item.kind == "sofa":
        fabric = w.heated("fabric")
        w.box(f"{item.name}_seat", item.center, (hx, hy, 0.22), 0.22, item.yaw, "fabric", fabric)
        back = _local_to_world(item, (0.0, -hy + 0.1))  # local −y is against the wall
        w.box(f"{item.name}_back", back, (hx, 0.1, h / 2), h / 2, item.yaw, "fabric", fabric)
    else:  # shelf
        w.box(item.name, item.center, (hx, hy, h / 2), h / 2, item.yaw, "wood", wood)


def _add_decoy(w: _SpecWriter, decoy, layout: Layout, faces: FaceCatalog, height_m: float) -> None:
    box = decoy.footprint
    ambient = ThermalSurface(layout.ambient_c, EMISSIVITY["paper"])
    if decoy.kind == "poster":
        pair = faces.load(decoy.face)
        tex = w.texture(f"poster_{decoy.face}", pair.visible)
        w.material("poster", (1, 1, 1, 1), texture=tex)
        w.box(decoy.name, box.center, (*box.half, box.height / 2), 1.2 + box.height / 2, box.yaw,
              "poster", ambient)  # fmt: skip
    elif decoy.kind == "mannequin":
        figure = static_figure_spec(STANDING, height_m)
        _match_options(figure, w.spec)
        frame = w.spec.worldbody.add_frame(pos=[*box.center, 0.0], quat=_yaw_quat(box.yaw))
        w.spec.attach(figure, frame=frame, prefix="mannequin/")
        for geom in figure_geoms(w.spec, "mannequin/"):
            geom.material = "mannequin"
            w.surfaces[geom.name] = ThermalSurface(layout.ambient_c, 0.9)
    elif decoy.kind == "pet":
        warm = ThermalSurface(decoy.temperature_c, EMISSIVITY["skin"])
        body = w.spec.worldbody.add_body(name=decoy.name, pos=[*box.center, 0.0], quat=_yaw_quat(box.yaw))
        capsule = mujoco.mjtGeom.mjGEOM_CAPSULE
        parts = {  # a dog ~0.55 m nose to tail, made of capsules and a sphere head
            "body": ([0.0, 0.0, 0.24], [-0.15, 0, 0.24, 0.15, 0, 0.24], 0.08),
            "leg_fl": (None, [0.12, 0.06, 0.2, 0.12, 0.06, 0.02], 0.025),
            "leg_fr": (None, [0.12, -0.06, 0.2, 0.12, -0.06, 0.02], 0.025),
            "leg_bl": (None, [-0.12, 0.06, 0.2, -0.12, 0.06, 0.02], 0.025),
            "leg_br": (None, [-0.12, -0.06, 0.2, -0.12, -0.06, 0.02], 0.025),
            "tail": (None, [-0.22, 0, 0.27, -0.3, 0, 0.33], 0.015),
        }
        for part, (_, fromto, radius) in parts.items():
            body.add_geom(name=f"{decoy.name}_{part}", type=capsule, fromto=fromto, size=[radius, 0, 0],
                          material="pet_fur")  # fmt: skip
            w.surfaces[f"{decoy.name}_{part}"] = warm
        body.add_geom(name=f"{decoy.name}_head", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                      pos=[0.25, 0, 0.33], size=[0.065, 0, 0], material="pet_fur")  # fmt: skip
        w.surfaces[f"{decoy.name}_head"] = warm
    elif decoy.kind == "radiator":
        w.box(decoy.name, box.center, (*box.half, box.height / 2), 0.12 + box.height / 2, box.yaw,
              "metal_white", ThermalSurface(decoy.temperature_c, EMISSIVITY["metal_painted"]))  # fmt: skip
    else:  # appliance: a stove, warm body, hot hob plate on top
        w.box(f"{decoy.name}_body", box.center, (*box.half, box.height / 2), box.height / 2,
              box.yaw, "metal_white", ThermalSurface(40.0, EMISSIVITY["metal_painted"]))  # fmt: skip
        w.box(f"{decoy.name}_hob", box.center, (box.half[0] - 0.05, box.half[1] - 0.05, 0.005),
              box.height + 0.005, box.yaw, "hob",
              ThermalSurface(decoy.temperature_c, EMISSIVITY["metal_painted"]))  # fmt: skip


# -------------------------------------------------------------------- the built building
class Building:
    """A compiled burning floor with its ground truth and what the thermal camera needs.

    Attributes: ``model`` (``mujoco.MjModel``), ``layout`` (:class:`Layout`), ``config``,
    ``spec`` (the ``MjSpec`` it was compiled from), ``geom_surfaces`` (geom id →
    :class:`ThermalSurface`, every geom; the robot's at ``ROBOT_SURFACE_C``), ``ambient_c``,
    ``thermal_textures`` (texture name → (H, W) float32 grey [0, 1]), ``face_geoms`` (geom id →
    face name), ``fire_geoms`` (geom id → fire index, for flame temperatures over time).
    """

    def __init__(self, config, layout, spec, model, surfaces, face_geoms, thermal_textures):
        self.config: BuildingConfig = config
        self.layout: Layout = layout
        self.spec: mujoco.MjSpec = spec
        self.model: mujoco.MjModel = model
        self.ambient_c: float = layout.ambient_c
        self.thermal_textures: dict[str, np.ndarray] = thermal_textures
        robot = ThermalSurface(ROBOT_SURFACE_C, EMISSIVITY["robot"])
        self.geom_surfaces: dict[int, ThermalSurface] = {}
        for geom_id in range(model.ngeom):
            self.geom_surfaces[geom_id] = surfaces.get(model.geom(geom_id).name, robot)
        self.face_geoms: dict[int, str] = {model.geom(n).id: face for n, face in face_geoms.items()}
        self.fire_geoms: dict[int, int] = {}
        self._fire_lights: list[int] = []
        self._fire_materials: list[int] = []
        for k, fire in enumerate(layout.fires):
            for geom_id in range(model.ngeom):
                if model.geom(geom_id).name.startswith(f"{fire.name}_"):
                    self.fire_geoms[geom_id] = k
            self._fire_lights.append(model.light(f"{fire.name}_light").id)
            self._fire_materials.append(model.material(f"{fire.name}_flame").id)

    @property
    def smoke(self) -> str:
        return self.layout.smoke

    def fire_temperature_c(self, index: int, t: float) -> float:
        """Flame temperature of fire ``index`` at sim time ``t`` s, °C (deterministic)."""
        return heat.fire_temperature_c(self.layout, index, t, self.config.fires)

    def update(self, data: mujoco.MjData | None, t: float) -> None:
        """Set each fire's light and flame glow for sim time ``t`` (model fields; ``data`` unused)."""
        for k in range(len(self.layout.fires)):
            factor = heat.flicker_factor(self.layout, k, t, self.config.fires)
            self.model.light_diffuse[self._fire_lights[k]] = FIRE_LIGHT_RGB * factor
            self.model.mat_emission[self._fire_materials[k]] = min(1.0, FLAME_EMISSION * factor)

    def floor_plan(self) -> dict:
        return self.layout.floor_plan()

    def ground_truth(self) -> dict:
        """building.json's content."""
        data = self.layout.to_dict()
        data["fires"] = [
            {**fire, "temperature_c": fire["base_temperature_c"]} for fire in data["fires"]
        ]
        data["config"] = _config_dict(self.config)
        data["geom_count"] = int(self.model.ngeom)
        return data


def _config_dict(config: BuildingConfig) -> dict:
    from dataclasses import asdict

    return asdict(config)


def build_building(
    config: BuildingConfig | None = None,
    robot_spec: mujoco.MjSpec | None = None,
    faces: FaceCatalog | None = None,
    layout: Layout | None = None,
) -> Building:
    """Generate (or take) the layout, build its ``MjSpec`` with the robot at the start, compile.

    ``robot_spec``: the robot to place; default the hexapod with its sensor head
    (``firebot.sim.head.robot_spec_with_head``)."""
    config = config if config is not None else BuildingConfig()
    faces = faces if faces is not None else default_face_catalog()
    layout = layout if layout is not None else generate_layout(config, faces)
    spec, surfaces, face_geoms, thermal_textures = layout_to_spec(layout, config, faces, robot_spec)
    try:
        model = spec.compile()
    except ValueError as error:
        raise ValueError(f"building seed {config.seed} does not compile: {error}") from error
    building = Building(config, layout, spec, model, surfaces, face_geoms, thermal_textures)
    building.update(None, 0.0)
    return building
