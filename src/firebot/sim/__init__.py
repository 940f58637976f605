"""The simulated hexapod: MuJoCo model (MJCF in ``assets/``), physics accessors, Gymnasium envs."""

import os

# MuJoCo picks its OpenGL back-end when it is first imported; offscreen EGL works without a display.
os.environ.setdefault("MUJOCO_GL", "egl")
