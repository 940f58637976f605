"""firebot: a firefighting rescue hexapod.

Stages (one sub-package each): ``sim`` (the MuJoCo hexapod and its Gymnasium environments),
``locomotion`` (tabular Q-learning of gaits, reference gaits, metrics), ``vision`` (visible +
thermal Kalman fusion, CNN face detection) and ``mission`` (walk in, look, report survivors).

Importing ``firebot`` registers the Gymnasium environments ``firebot/HexapodJoint-v0`` and
``firebot/Hexapod-v0``.
"""

__version__ = "0.1.0"


def _register_envs() -> None:
    try:
        from firebot.sim import registration
    except ImportError:  # the sim stage is optional while it is being built
        return
    registration.register_all()


_register_envs()
