"""Speed of one sensor frame set (640×480 RGB + aligned depth + 160×120 thermal, sensor models
included) against one plain 640×480 RGB render of the same camera, in the same run.

    MUJOCO_GL=egl .venv/bin/python benchmarks/bench_cameras.py [--frames 20] [--smoke dense]

Uses a building from ``firebot.sim.building`` when it offers ``build_building(config)``,
otherwise the sensor test scene (``firebot.sim.sensor_scene``). Prints ms per frame set, ms per
plain render, their ratio, and the process's peak memory.
"""

from __future__ import annotations

import argparse
import os
import resource
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from firebot.sim.cameras import SensorHead, SensorHeadConfig  # noqa: E402
from firebot.sim.head import RGBD_CAMERA  # noqa: E402
from firebot.sim.physics import HexapodPhysics  # noqa: E402


def _scene(smoke: str):
    try:
        from firebot.sim.building import BuildingConfig, build_building  # type: ignore[attr-defined]

        building = build_building(BuildingConfig(smoke=smoke))
        if mujoco.mj_name2id(building.model, mujoco.mjtObj.mjOBJ_CAMERA, RGBD_CAMERA) < 0:
            raise AttributeError("the building's robot has no sensor head")
        return building, "building"
    except (ImportError, TypeError, AttributeError, ValueError) as why:
        print(f"(no usable building: {why}; using the sensor test scene)")
        from firebot.sim.sensor_scene import SensorSceneConfig, build_sensor_test_scene

        return build_sensor_test_scene(SensorSceneConfig(smoke=smoke)), "sensor test scene"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--frames", type=int, default=20, help="frame sets timed (after 2 warm-ups)"
    )
    parser.add_argument("--smoke", default="none", choices=("none", "light", "dense"))
    args = parser.parse_args()

    scene, label = _scene(args.smoke)
    physics = HexapodPhysics(scene.model)
    if hasattr(scene, "place_person"):
        scene.place_person(physics.data, 2.0)
    head = SensorHead(scene.model, physics.data, SensorHeadConfig())
    head.set_head(0.0, 0.25)
    rng = np.random.default_rng(0)
    for _ in range(2):
        head.capture(scene, rng=rng)
    capture_s = []
    for _ in range(args.frames):
        start = time.perf_counter()
        head.capture(scene, rng=rng)
        capture_s.append(time.perf_counter() - start)

    plain = mujoco.Renderer(scene.model, height=480, width=640)
    for _ in range(2):
        plain.update_scene(physics.data, camera=RGBD_CAMERA)
        plain.render()
    render_s = []
    for _ in range(args.frames):
        start = time.perf_counter()
        plain.update_scene(physics.data, camera=RGBD_CAMERA)
        plain.render()
        render_s.append(time.perf_counter() - start)
    plain.close()
    head.close()

    capture_ms, render_ms = 1e3 * np.median(capture_s), 1e3 * np.median(render_s)
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: kB
    print(
        f"scene: {label}, smoke {args.smoke}, {args.frames} frames, load {os.getloadavg()[0]:.1f}"
    )
    print(
        f"frame set (RGB + depth + thermal, sensor models): {capture_ms:.1f} ms median "
        f"(min {1e3 * min(capture_s):.1f}, max {1e3 * max(capture_s):.1f})"
    )
    print(f"plain 640x480 RGB render:                          {render_ms:.1f} ms median")
    print(f"ratio: {capture_ms / render_ms:.2f}x; peak memory {peak_mb:.0f} MB")


if __name__ == "__main__":
    main()
