"""The scene config: the one contract between the Rust harness and this package.

The harness defines the config once, as typed structs (``harness/src/scene.rs``), and
writes their shape and defaults to ``scene_schema.json`` beside this file; a Rust test
fails when that file is stale, so a field renamed on the Rust side changes the schema,
and :func:`check` (run by ``make_env`` on every config) and the Python tests, which build
their configs from :func:`defaults`, see it at once rather than end to end.

Units are SI: metres, seconds, radians, kilograms.
"""

import copy
import json
import os

from .errors import ConfigError

SCHEMA_PATH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "scene_schema.json")

_schema = None


def schema():
    """``{"fields": {name: type or {...}}, "defaults": {...}}`` as the harness wrote it."""
    global _schema
    if _schema is None:
        try:
            with open(SCHEMA_PATH) as f:
                _schema = json.load(f)
        except (OSError, ValueError) as exc:
            raise ConfigError(f"{SCHEMA_PATH}: cannot read the scene schema ({exc}); "
                              "it ships with insertion_envs, reinstall the package") from exc
    return _schema


def defaults():
    """Every field of a scene config but the part's geometry (``peg_pieces``,
    ``hole_pieces``, ``peg_length_m``), at the harness's defaults; a fresh copy."""
    return copy.deepcopy(schema()["defaults"])


def _type_ok(kind, value):
    if kind.startswith("array<") and kind.endswith(">"):
        inner = kind[len("array<"):-1]
        return isinstance(value, list) and all(_type_ok(inner, v) for v in value)
    if kind == "array":
        return isinstance(value, list)
    if kind == "boolean":
        return isinstance(value, bool)
    if kind == "integer":
        return isinstance(value, int) and not isinstance(value, bool)
    if kind == "number":
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if kind == "string":
        return isinstance(value, str)
    raise ConfigError(f"{SCHEMA_PATH}: unknown field type {kind!r}")


def _check(fields, config, prefix):
    if not isinstance(config, dict):
        raise ConfigError(f"scene config: {prefix or 'the config'} must be an object")
    for name in config:
        if name not in fields:
            raise ConfigError(
                f"scene config: unknown field {prefix + name!r}; the harness and insertion_envs "
                f"disagree about the scene (valid here: {', '.join(sorted(fields))})"
            )
    for name, kind in fields.items():
        path = prefix + name
        if name not in config:
            raise ConfigError(f"scene config: missing field {path!r}")
        if isinstance(kind, dict):
            _check(kind, config[name], path + ".")
        elif not _type_ok(kind, config[name]):
            raise ConfigError(f"scene config: field {path!r} must be {kind}, got {config[name]!r:.80}")


def check(config):
    """Raises a ConfigError naming the first missing, unknown or mistyped field."""
    _check(schema()["fields"], config, "")


def require(config, path):
    """``config[a][b]...`` for ``path = "a.b"``, or a ConfigError naming the field."""
    node = config
    for key in path.split("."):
        if not isinstance(node, dict) or key not in node:
            raise ConfigError(f"scene config: missing field {path!r}")
        node = node[key]
    return node
