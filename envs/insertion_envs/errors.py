"""Errors the harness distinguishes: each maps to a trial outcome or a config error."""


class ConfigError(ValueError):
    """A scene setting is missing or invalid; the message names the field."""


class SimulatorUnstable(RuntimeError):
    """The simulation left its valid regime (NaN state, runaway penetration, engine warning).

    The harness records the trial as ``sim_fault`` and goes on with the next one.
    """
