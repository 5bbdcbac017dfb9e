"""Simulated KUKA LBR iiwa 14 peg-in-hole scenes for the Rust ``harness``.

Entry point: :func:`make_env` builds an :class:`~insertion_envs.env.Env` for a backend
from a scene config (a dict the harness fills from the scenario file).
"""

from . import scene
from .errors import ConfigError, SimulatorUnstable
from .scene import require

BACKENDS = ("mujoco", "pybullet")


def make_env(config):
    """The env for ``config``, checked against the harness's scene schema first."""
    from .env import Env  # imported here: numba's import alone takes a second

    scene.check(config)
    backend = require(config, "backend")
    if backend == "mujoco":
        from .mujoco_adapter import MujocoAdapter

        return Env(MujocoAdapter(config), config)
    if backend == "pybullet":
        from .pybullet_adapter import PybulletAdapter

        return Env(PybulletAdapter(config), config)
    raise ConfigError(f"backend: {backend!r} is not one of {', '.join(BACKENDS)}")


def versions():
    """Engine versions, recorded with every run: the installed packages' own, read without
    importing the engines (importing pybullet prints its build banner on every run)."""
    from importlib.metadata import version

    return {name: version(name) for name in ("mujoco", "pybullet", "numpy")}


def __getattr__(name):
    # ``insertion_envs.Env`` without importing the env (and numba) with the package: a
    # run with workers asks the package for ``versions`` only, before they start.
    if name == "Env":
        from .env import Env

        return Env
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["ConfigError", "Env", "SimulatorUnstable", "make_env", "versions", "BACKENDS"]
