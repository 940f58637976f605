"""firebot.sim.building: seeded layouts, connectivity, the compiled MuJoCo model, heat, the CLI."""

from __future__ import annotations

import json
import re

import mujoco
import numpy as np
import pytest

from firebot.sim.building import (
    BuildingConfig,
    build_building,
    draw_floor_plan,
    generate_layout,
    occupancy_grid,
    rooms_reachable,
    surface_temperature_c,
)
from firebot.sim.building.config import FireConfig
from firebot.sim.building.figures import POSES
from firebot.sim.building.heat import behind_a_wall
from firebot.sim.faces import default_face_catalog, packaged_face_catalog
from firebot.sim.physics import HexapodPhysics


@pytest.fixture(scope="module")
def faces():
    return default_face_catalog()


@pytest.fixture(scope="module")
def building(faces):
    return build_building(BuildingConfig(seed=7), faces=faces)


def test_hundred_seeds_build_connected_floors_within_the_issue_ranges(faces):
    """Seeds 0–99: 4–8 rooms, sizes, doors, 1–3 fires, 1–5 survivors, ≥ 3 decoy kinds, all reachable."""
    poses = set()
    for seed in range(100):
        layout = generate_layout(BuildingConfig(seed=seed), faces)
        x0, y0, x1, y1 = layout.extent
        assert 8.0 <= x1 - x0 <= 14.0 and 6.0 <= y1 - y0 <= 10.0
        assert 4 <= len(layout.rooms) <= 8
        assert all(0.8 <= d.width <= 1.0 for d in layout.doorways)
        assert 1 <= len(layout.fires) <= 3
        assert all(400 <= f.base_temperature_c <= 900 for f in layout.fires)
        assert 1 <= len(layout.survivors) <= 5
        assert len({s.face_subject for s in layout.survivors}) == len(layout.survivors)
        assert len({d.kind for d in layout.decoys}) >= 3
        assert all(d.height <= 0.03 for d in layout.debris if d.kind == "debris_low")
        assert all(d.height > 0.1 for d in layout.debris if d.kind == "debris_tall")
        reach = rooms_reachable(layout, resolution=0.05, inflate=0.2)
        assert all(reach.values()), (seed, reach)
        poses |= {s.pose for s in layout.survivors}
    assert poses == set(POSES)


def test_a_blocked_doorway_makes_its_room_unreachable(faces):
    """The connectivity check can fail: a tall box across a room's only doorway cuts it off."""
    from dataclasses import replace

    from firebot.sim.building.shapes import Box

    layout = generate_layout(BuildingConfig(seed=1), faces)
    counts = {}
    for door in layout.doorways:
        for room in door.rooms:
            counts[room] = counts.get(room, 0) + 1
    door = next(d for d in layout.doorways if counts[d.rooms[0]] == 1)
    along, across = door.width / 2 + 0.1, 0.1  # fills the gap in the wall, nothing more
    half = (along, across) if door.axis == "x" else (across, along)
    plug = Box("plug", "debris_tall", door.center, half, 0.5)
    blocked = replace(layout, debris=(*layout.debris, plug))
    assert rooms_reachable(layout)[door.rooms[0]]
    assert not rooms_reachable(blocked)[door.rooms[0]]


def test_occupancy_grid_marks_walls_and_leaves_the_start_free(faces):
    """Wall cells are occupied, the start cell is free; inflating grows the occupied area."""
    layout = generate_layout(BuildingConfig(seed=2), faces)
    grid = occupancy_grid(layout, resolution=0.05, inflate=0.2)
    wall = layout.walls[0]
    assert grid.occupied[tuple(grid.cell_of(np.array([wall.center]))[0])]
    assert not grid.occupied[tuple(grid.cell_of(np.array([layout.start[:2]]))[0])]
    thin = occupancy_grid(layout, inflate=0.0)
    assert thin.occupied.sum() < grid.occupied.sum()
    with pytest.raises(ValueError, match="unknown occupancy layer"):
        occupancy_grid(layout, include=("walls", "ghosts"))


def test_same_seed_same_ground_truth_and_model(faces):
    """Two builds of one seed give identical building.json text and identical model arrays."""
    a = build_building(BuildingConfig(seed=11), faces=faces)
    b = build_building(BuildingConfig(seed=11), faces=faces)
    assert json.dumps(a.ground_truth(), sort_keys=True) == json.dumps(b.ground_truth(), sort_keys=True)
    # to_xml() cannot save textures given as pixel buffers, so compare every model array instead
    arrays = [n for n in dir(a.model) if isinstance(getattr(a.model, n, None), np.ndarray)]
    assert {"geom_pos", "body_quat", "tex_data", "name_geomadr", "light_diffuse"} <= set(arrays)
    assert bytes(a.model.names) == bytes(b.model.names)
    for name in arrays:
        np.testing.assert_array_equal(getattr(a.model, name), getattr(b.model, name), err_msg=name)
    c = generate_layout(BuildingConfig(seed=12), faces)
    assert c.to_dict() != a.layout.to_dict()


def test_config_rejects_bad_smoke_and_seed():
    """Smoke level and seed are validated with messages naming the allowed values."""
    with pytest.raises(ValueError, match="none, light, dense"):
        BuildingConfig(smoke="thick")
    with pytest.raises(ValueError, match="non-negative integer"):
        BuildingConfig(seed=-1)
    assert BuildingConfig(smoke="dense").smoke == "dense"


def test_contract_fields_cover_every_geom(building):
    """geom_surfaces has every geom; face geoms carry a thermal texture of the face's size; floor named."""
    model = building.model
    assert set(building.geom_surfaces) == set(range(model.ngeom))
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor") >= 0
    assert building.geom_surfaces[model.geom("floor").id].heated_by_fires
    assert len(building.face_geoms) == len(building.layout.survivors)
    for geom_id, face in building.face_geoms.items():
        surface = building.geom_surfaces[geom_id]
        assert face in {s.face for s in building.layout.survivors}
        assert surface.thermal_texture.endswith(face)  # the paired thermal image of that person
        texture = building.thermal_textures[surface.thermal_texture]
        assert texture.dtype == np.float32 and texture.ndim == 2 and 0 <= texture.min() < texture.max() <= 1
        assert surface.texture_range_c == (24.0, 37.0) and surface.emissivity == 0.98
        assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TEXTURE, surface.thermal_texture) >= 0
        material = model.geom_matid[geom_id]
        assert material >= 0 and model.mat_texid[material].max() >= 0
    temps = {s.temperature_c for s in building.geom_surfaces.values()}
    assert max(temps) >= 400  # fire geoms


def test_robot_and_survivors_settle_in_the_building(building):
    """1 s of physics: the hexapod stands (torso > 0.05 m) and survivors' heads move < 1 cm."""
    physics = HexapodPhysics(building.model)  # finds the robot's names, prefix-free
    heads = [building.model.geom(f"{s.name}/head").id for s in building.layout.survivors]
    before = physics.data.geom_xpos[heads].copy()
    np.testing.assert_allclose(before, [s.head for s in building.layout.survivors], atol=1e-6)
    for _ in range(500):
        physics.step(physics.standing)
    assert physics.torso_height() > 0.05
    assert np.abs(physics.data.geom_xpos[heads] - before).max() < 0.01


def test_survivors_are_static_over_two_seconds(faces):
    """Survivors have no joints: over 2 s of physics no head moves more than 1 cm."""
    building = build_building(BuildingConfig(seed=4), faces=faces)
    model = building.model
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    heads = [model.geom(f"{s.name}/head").id for s in building.layout.survivors]
    before = data.geom_xpos[heads].copy()
    mujoco.mj_step(model, data, nstep=int(2.0 / model.opt.timestep))
    assert np.abs(data.geom_xpos[heads] - before).max() < 0.01
    assert model.njnt == 21  # the robot's free joint, 18 leg hinges and the head's pan + tilt; nothing else


def test_surface_temperature_falls_with_distance_from_fire(building):
    """T at a fire's flames ≫ T 1 m away > T 3 m away ≈ ambient + a little, within its room."""
    fire = building.layout.fires[0]
    centre = np.array(fire.center)
    x0, y0, x1, y1 = next(r for r in (building.layout.corridor, *building.layout.rooms)
                          if r.name == fire.room).rect  # fmt: skip
    # along the room's longer free direction from the fire, so that no wall stands between
    room_far = np.array([[x0, centre[1]], [x1, centre[1]], [centre[0], y0], [centre[0], y1]])
    far = room_far[np.argmax(np.hypot(*(room_far - centre[:2]).T))]
    direction = np.r_[(far - centre[:2]) / np.hypot(*(far - centre[:2])), 0.0]
    reach = float(np.hypot(*(far - centre[:2]))) - 0.1
    assert reach > 1.0
    points = centre + np.outer([0.0, 0.5, 1.0, reach], direction)
    points = np.vstack([points, centre + [30.0, 0, 0]])
    temps = surface_temperature_c(points, building, t=0.0)
    assert temps.shape == (5,)
    assert temps[0] > temps[1] > temps[2] > temps[3] > temps[4]
    assert temps[4] == pytest.approx(building.ambient_c, abs=0.1)
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        surface_temperature_c(points[:, :2], building, 0.0)


def test_a_wall_stops_a_fires_heating():
    """Seed 82: a fire 0.48 m from the corridor's wall heats the wall's face towards it above
    100 °C; the corridor's face of the same wall stays at ambient, which once closed the corridor
    to the robot's 1 m heat keep-out. ``through_wall_fraction=1`` is the wall-blind model."""
    layout = generate_layout(BuildingConfig(seed=82))
    fire = layout.fires[0]
    wall_y = layout.corridor.rect[1]
    half_thickness = BuildingConfig().floor.wall_thickness_m / 2
    assert 0.3 < wall_y - fire.center[1] < 0.7 or 0.3 < fire.center[1] - wall_y < 0.7
    side = np.sign(fire.center[1] - wall_y)
    near_face = [fire.center[0], wall_y + side * (half_thickness + 0.01), 0.5]
    far_face = [fire.center[0], wall_y - side * (half_thickness + 0.01), 0.5]
    near, far = surface_temperature_c(np.array([near_face, far_face]), layout, 0.0)
    assert near > 100.0
    assert far == pytest.approx(layout.ambient_c)
    blind = surface_temperature_c(np.array([far_face]), layout, 0.0, FireConfig(through_wall_fraction=1.0))
    assert blind[0] > 100.0
    # the plan test itself: the near face is in the flames' view, the far face is not
    behind = behind_a_wall(np.array([fire.center[:2]]), np.array([near_face[:2], far_face[:2]]), layout.walls)
    assert behind[:, 0].tolist() == [False, True]


def test_fire_flicker_is_deterministic_and_moves_the_light(building):
    """update(t) sets the fire light from a deterministic function of t; temperature in range."""
    model = building.model
    light = model.light(f"{building.layout.fires[0].name}_light").id
    building.update(None, 0.3)
    a = model.light_diffuse[light].copy()
    building.update(None, 0.55)
    b = model.light_diffuse[light].copy()
    building.update(None, 0.3)
    np.testing.assert_array_equal(model.light_diffuse[light], a)
    assert not np.allclose(a, b)
    base = building.layout.fires[0].base_temperature_c
    temps = [building.fire_temperature_c(0, t) for t in np.linspace(0, 3, 31)]
    assert min(temps) >= 0.93 * base and max(temps) <= 1.07 * base and np.std(temps) > 0


def test_visible_render_shows_a_bright_fire(building):
    """Offscreen render looking down on a fire: the flame pixels are orange-bright."""
    model = building.model
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    fire = building.layout.fires[0]
    camera = mujoco.MjvCamera()
    camera.lookat[:] = fire.center
    camera.distance, camera.elevation, camera.azimuth = 1.5, -89.0, 0.0  # straight down, under the walls' tops
    with mujoco.Renderer(model, 120, 160) as renderer:
        renderer.update_scene(data, camera)
        image = renderer.render().astype(float)
    centre = image[45:75, 65:95]
    assert centre[..., 0].mean() > 150 and centre[..., 0].mean() > centre[..., 2].mean() + 60


def test_packaged_faces_build_without_shared_data():
    """With the fallback faces the building still builds and says so in face_source."""
    building = build_building(BuildingConfig(seed=5), faces=packaged_face_catalog())
    assert building.ground_truth()["face_source"] == "packaged"
    assert len(building.face_geoms) == len(building.layout.survivors)


def test_floor_plan_png_and_cli_files(tmp_path, building):
    """draw_floor_plan writes a PNG; `firebot building` writes building.json + floor_plan.png."""
    from PIL import Image

    from firebot.sim import cli as sim_cli

    png = draw_floor_plan(building.layout, tmp_path / "plan.png")
    assert Image.open(png).size[0] > 400
    out = tmp_path / "run"
    sim_cli.run_building(3, "light", None, out, viewpoints=False)
    truth = json.loads((out / "building.json").read_text())
    assert truth["seed"] == 3 and truth["smoke"] == "light"
    assert truth["face_source"] == "faces_rgbt_val" or truth["face_source"] == "packaged"
    assert {"rooms", "doorways", "walls", "furniture", "debris", "fires", "decoys", "survivors",
            "start"} <= set(truth)  # fmt: skip
    for survivor in truth["survivors"]:
        assert len(survivor["head"]) == 3 and survivor["pose"] in POSES
    plan = json.loads((out / "floor_plan.json").read_text())
    assert set(plan) == {"extent", "rooms", "walls", "doorways"}
    assert (out / "floor_plan.png").stat().st_size > 10_000


def _main(argv, capsys):
    """``firebot`` itself: exit code and its one-line error."""
    from firebot.cli import main

    code = main(argv)
    return code, capsys.readouterr().err


def test_cli_errors_are_clear(tmp_path, capsys):
    """Unknown smoke, bad seed, an unpaired or empty faces folder, an output path that is a file."""
    out = str(tmp_path / "o")
    code, err = _main(["building", "--seed", "0", "--smoke", "fog", "--out", out], capsys)
    assert code == 2 and "unknown smoke level 'fog'" in err
    code, err = _main(["building", "--seed", "-3", "--out", out], capsys)
    assert code == 2 and "--seed must be >= 0" in err
    with pytest.raises(SystemExit):
        _main(["building", "--seed", "1.5", "--out", out], capsys)
    empty = tmp_path / "faces_empty"
    (empty / "visible").mkdir(parents=True)
    (empty / "thermal").mkdir()
    code, err = _main(["building", "--seed", "0", "--faces", str(empty), "--out", out], capsys)
    assert code == 2 and "no visible/thermal image pairs" in err
    (empty / "visible" / "alice.jpg").write_bytes(b"x")
    code, err = _main(["building", "--seed", "0", "--faces", str(empty), "--out", out], capsys)
    assert code == 2 and re.search("unpaired images.*visible/alice.jpg", err)
    afile = tmp_path / "afile"
    afile.write_text("x")
    code, err = _main(["building", "--seed", "0", "--out", str(afile)], capsys)
    assert code == 2 and "is a file" in err
    # An output folder that cannot be written (even as root: /proc takes no new folders).
    code, err = _main(["building", "--seed", "0", "--out", "/proc/firebot-test-out"], capsys)
    assert code == 2 and "cannot create output folder '/proc/firebot-test-out'" in err


@pytest.mark.slow
def test_hundred_seeds_compile_with_the_robot_standing_at_the_start(faces):
    """Seeds 0–99 all build into a MuJoCo model (robot with its head included) whose first
    physics step is finite, with the torso at the layout's start."""
    for seed in range(100):
        building = build_building(BuildingConfig(seed=seed), faces=faces)
        data = mujoco.MjData(building.model)
        mujoco.mj_step(building.model, data)
        assert np.all(np.isfinite(data.qpos)), seed
        torso = building.model.body("torso").id
        start = building.layout.start
        assert np.hypot(*(data.xpos[torso][:2] - np.asarray(start[:2]))) < 0.05, seed


@pytest.mark.slow
def test_same_seed_same_files_bit_for_bit(tmp_path):
    """`firebot building` twice with one seed: every file it writes (building.json, the floor
    plan, each viewpoint's visible, depth, thermal, radiometric TIFF, registered and fused
    images) is byte-identical; another seed's differ."""
    from firebot.sim import cli as sim_cli

    runs = [sim_cli.run_building(2, "dense", None, tmp_path / name) for name in ("a", "b")]
    files = sorted(p.relative_to(runs[0]) for p in runs[0].rglob("*") if p.is_file())
    assert any(f.suffix == ".tiff" for f in files) and any(f.name == "fused.png" for f in files)
    for name in files:
        assert (runs[0] / name).read_bytes() == (runs[1] / name).read_bytes(), name
    other = sim_cli.run_building(3, "dense", None, tmp_path / "c", viewpoints=True)
    assert (other / "view_0" / "visible.png").read_bytes() != (
        runs[0] / "view_0" / "visible.png"
    ).read_bytes()


def test_survivors_lie_where_the_fires_radiant_heat_is_tenable():
    """ISO 13571's 2.5 kW/m²: no survivor footprint within a fire's tenable distance, over 40
    seeds; the distance grows with the fire's size and temperature."""
    from firebot.sim.building.layout import Fire, tenable_distance_m

    config = BuildingConfig()
    small = Fire("f", "r", (0.0, 0.0, 0.35), 0.25, 400.0, (0.0, 0.0, 0.0))
    large = Fire("f", "r", (0.0, 0.0, 0.35), 0.4, 900.0, (0.0, 0.0, 0.0))
    assert 0.4 < tenable_distance_m(small, config) < 0.7
    assert 2.4 < tenable_distance_m(large, config) < 3.0
    for seed in range(40):
        layout = generate_layout(BuildingConfig(seed=seed))
        assert layout.survivors
        for survivor in layout.survivors:
            for fire in layout.fires:
                gap = survivor.footprint.distance_to(fire.center[:2])
                assert gap >= tenable_distance_m(fire, config), (seed, survivor.name, fire.name)
