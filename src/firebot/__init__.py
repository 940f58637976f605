"""firebot: a firefighting rescue hexapod.

Stages (one sub-package each): ``sim`` (the MuJoCo hexapod and its Gymnasium environments),
``locomotion`` (the paper's one-joint Q-learning; whole-body gaits, metrics, re-learning),
``fusion`` (visible + thermal Kalman fusion), ``detection`` (the CNN face detector) and
``mission`` (walk in, look, report survivors). Shared: ``imageio``, ``splits``, ``_io``,
``config``, ``seeding``, ``report``, ``cli``.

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
