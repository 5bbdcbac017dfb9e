"""The scene contract: the schema the harness writes is what this package reads."""

import os
import re

import pytest

from insertion_envs import ConfigError, make_env, scene
from scenes import square_scene

PACKAGE = os.path.join(os.path.dirname(__file__), "..", "insertion_envs")


def _leaf_paths(fields, prefix=""):
    for name, kind in fields.items():
        if isinstance(kind, dict):
            yield from _leaf_paths(kind, prefix + name + ".")
        else:
            yield prefix + name


def test_every_field_the_package_reads_is_in_the_schema():
    read = set()
    for name in os.listdir(PACKAGE):
        if name.endswith(".py"):
            with open(os.path.join(PACKAGE, name)) as f:
                read |= set(re.findall(r'require\(\s*(?:self\.)?config,\s*"([^"]+)"', f.read()))
    leaves = set(_leaf_paths(scene.schema()["fields"]))
    assert len(read) > 20, read  # the adapters read most of the config
    assert read - leaves == set(), f"read but not in the harness's schema: {read - leaves}"


def test_the_check_names_unknown_missing_and_mistyped_fields():
    config = square_scene()
    config["physics"]["timestpe"] = 0.001
    with pytest.raises(ConfigError, match=r"unknown field 'physics\.timestpe'"):
        make_env(config)
    config = square_scene()
    del config["sensor"]["contact_threshold"]
    with pytest.raises(ConfigError, match=r"missing field 'sensor\.contact_threshold'"):
        make_env(config)
    config = square_scene()
    config["physics"]["iterations"] = 50.5
    with pytest.raises(ConfigError, match=r"'physics\.iterations' must be integer"):
        make_env(config)
    config = square_scene()
    config["hole_pieces"] = [[[0.0, 0.0, "x"]]]
    with pytest.raises(ConfigError, match=r"'hole_pieces' must be array<array<array<number>>>"):
        make_env(config)


def test_defaults_are_complete_but_for_the_geometry():
    fields = scene.schema()["fields"]
    missing = set(fields) - set(scene.defaults())
    assert missing == {"peg_pieces", "hole_pieces", "peg_length_m"}
    # A copy each time: a test that edits its config cannot change the next one's.
    scene.defaults()["physics"]["timestep"] = 1.0
    assert scene.defaults()["physics"]["timestep"] != 1.0
