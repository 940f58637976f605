"""Navigation benchmark: one building, every viewpoint visited, own pose vs the oracle's.

    MUJOCO_GL=egl .venv/bin/python benchmarks/bench_navigation.py [--seed 0] [--smoke light]
        [--captures 1] [--oracle-too]

At each viewpoint the robot captures one full frame set per pan (as the mission does, without
detection). Prints sim time, wall time split (physics, rendering, planning + mapping,
localisation), path length, pose error mean / max, rooms reached, per viewpoint sim / wall time.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from firebot.sim.building import BuildingConfig, build_building
from firebot.sim.head import robot_spec_with_head


def run(seed: int, smoke: str, oracle: bool, captures: int) -> dict:
    from firebot.mission.navigation import Navigator
    from firebot.mission.robot import Robot

    building = build_building(BuildingConfig(seed=seed, smoke=smoke), robot_spec=robot_spec_with_head())
    started = time.perf_counter()
    robot = Robot(building, seed=seed, oracle_pose=oracle)
    navigator = Navigator(robot, building.floor_plan())
    per_viewpoint = []
    for viewpoint in navigator.viewpoints():
        t_sim, t_wall = robot.sim_time, time.perf_counter()
        result = navigator.go_to(viewpoint)
        if result.reached:
            for pan in viewpoint.pans:
                robot.capture(pan, viewpoint.tilt, n_frames=captures)
        per_viewpoint.append({
            "room": viewpoint.room, "reached": result.reached, "reason": result.reason,
            "sim_s": round(robot.sim_time - t_sim, 1), "wall_s": round(time.perf_counter() - t_wall, 1),
        })  # fmt: skip
    wall = time.perf_counter() - started
    errors = np.asarray(robot.pose_errors)
    rooms = [r.name for r in building.layout.rooms]
    return {
        "seed": seed, "smoke": smoke, "oracle_pose": oracle,
        "sim_time_s": round(robot.sim_time, 1), "wall_time_s": round(wall, 1),
        "wall_split_s": {k: round(v, 1) for k, v in {**robot.timing, **navigator.timing}.items()},
        "path_length_m": round(navigator.path_length_m(), 2),
        "pose_error_mean_m": round(float(errors.mean()), 3), "pose_error_max_m": round(float(errors.max()), 3),
        "rooms_reached": f"{len(rooms) - len(navigator.unsearched())}/{len(rooms)}",
        "unsearched": navigator.unsearched(), "replans": navigator.replans,
        "stranded": robot.stranded_count,
        "relearned": sum(o.resumed for o in robot.relearn_outcomes),
        "floor_coverage": navigator.floor_coverage(), "viewpoints": per_viewpoint,
    }  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--smoke", default="light")
    parser.add_argument("--captures", type=int, default=1, help="frame sets per pan")
    parser.add_argument("--oracle-too", action="store_true", help="also run with the true pose")
    args = parser.parse_args()
    for oracle in (False, True) if args.oracle_too else (False,):
        print(json.dumps(run(args.seed, args.smoke, oracle, args.captures), indent=1))


if __name__ == "__main__":
    main()
