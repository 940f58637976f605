"""Registers firebot's Gymnasium environments (called when ``firebot`` is imported)."""

from __future__ import annotations

import gymnasium as gym

HEXAPOD_ID = "firebot/Hexapod-v0"
HEXAPOD_JOINT_ID = "firebot/HexapodJoint-v0"


def register_all() -> None:
    """Register ``firebot/Hexapod-v0`` and ``firebot/HexapodJoint-v0`` (idempotent)."""
    if HEXAPOD_ID not in gym.registry:
        # 1000 steps × frame_skip 10 × 0.002 s = 20 s of simulated time
        gym.register(
            id=HEXAPOD_ID, entry_point="firebot.sim.envs.hexapod:HexapodEnv", max_episode_steps=1000
        )
    if HEXAPOD_JOINT_ID not in gym.registry:
        # 40 actions × 0.2 s = 8 s of simulated time; the paper's scheduled sweep needs 24 steps
        gym.register(
            id=HEXAPOD_JOINT_ID,
            entry_point="firebot.sim.envs.hexapod_joint:HexapodJointEnv",
            max_episode_steps=40,
        )
