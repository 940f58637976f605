"""Mission test helpers: a stand-in navigator that places the real robot at chosen viewpoints.

The real ``Navigator`` walks there with the gaits; these tests are about perception and the
report, so the stand-in puts the torso at the viewpoint (the free joint's qpos) and the robot
runs with the oracle pose (its estimator never saw the jump).
"""

from __future__ import annotations

import math

import numpy as np

from firebot.mission.navigation import GoResult, Viewpoint
from firebot.sim.cameras import viewpoint_poses


class TeleportNavigator:
    """Viewpoints 1.5–2.5 m from survivors' faces (``sim.cameras.viewpoint_poses``), reached by
    placing the torso there."""

    def __init__(self, robot, building, events=None, n: int = 2, pans=(0.0,)):
        self.robot, self.building = robot, building
        poses = viewpoint_poses(building, robot.physics.data, n + 1, seed=0)[1:]
        self._viewpoints = [
            Viewpoint(float(p[0]), float(p[1]), float(yaw), _room_of(building, p), tuple(pans), tilt)
            for p, yaw, tilt in poses
        ]
        self.timing = {"planning": 0.0}
        self.path = []

    def viewpoints(self):
        return list(self._viewpoints)

    def go_to(self, vp):
        self.robot.physics.set_torso_pose(
            np.array([vp.x, vp.y, 0.1]), np.array([math.cos(vp.yaw / 2), 0, 0, math.sin(vp.yaw / 2)])
        )
        return GoResult(True)

    def unsearched(self):
        return [{"room": r.name, "reason": "stand-in navigator visits survivors' rooms only"}
                for r in self.building.layout.rooms
                if r.name not in {v.room for v in self._viewpoints}]  # fmt: skip

    def floor_coverage(self):
        return None


def _room_of(building, p) -> str:
    for room in (*building.layout.rooms, building.layout.corridor):
        x0, y0, x1, y1 = room.rect
        if x0 <= p[0] <= x1 and y0 <= p[1] <= y1:
            return room.name
    return "outside"


def teleport_factory(n: int = 2, pans=(0.0,)):
    def make(robot, building, events):
        return TeleportNavigator(robot, building, events, n=n, pans=pans)

    return make


def oracle_robot(building, config, events):
    from firebot.mission.robot import Robot

    return Robot(building, seed=config.seed, oracle_pose=True, events=events)


def run_standin(out, seed: int = 0, smoke: str = "light", n: int = 3, navigator_factory=None,
                detector=None):  # fmt: skip
    """A real mission (real building, renders, CNN, robot) at a stand-in navigator's viewpoints."""
    from firebot.mission.run import MissionConfig, run_mission

    config = MissionConfig(seed=seed, smoke=smoke, oracle_pose=True, progress=False)
    return run_mission(config, out, overwrite=True, robot_factory=oracle_robot,
                       navigator_factory=navigator_factory or teleport_factory(n),
                       detector=detector)  # fmt: skip
