"""Simulated KUKA LBR iiwa 14 peg-in-hole scenes for the Rust ``harness``.

Entry point: :func:`make_env` builds an :class:`~insertion_envs.env.Env` for a backend
from a scene config (a dict the harness fills from the scenario file).
"""

from .env import Env, require
from .errors import ConfigError, SimulatorUnstable

BACKENDS = ("mujoco", "pybullet")


def make_env(config):
    backend = require(config, "backend")
    if backend == "mujoco":
        from .mujoco_adapter import MujocoAdapter

        return Env(MujocoAdapter(config), config)
    if backend == "pybullet":
        from .pybullet_adapter import PybulletAdapter

        return Env(PybulletAdapter(config), config)
    raise ConfigError(f"backend: {backend!r} is not one of {', '.join(BACKENDS)}")


def versions():
    """Engine versions, recorded with every run."""
    import mujoco
    import numpy
    import pybullet

    return {"mujoco": mujoco.__version__, "pybullet": str(pybullet.getAPIVersion()), "numpy": numpy.__version__}


__all__ = ["ConfigError", "Env", "SimulatorUnstable", "make_env", "versions", "BACKENDS"]
