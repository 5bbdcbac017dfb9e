"""Scene configs for the Python tests: a square peg in a square blind hole.

The Rust harness builds the real parts' convex pieces; here a 20 mm square peg and a
block made of four wall boxes and a floor keep the tests self-contained. Every other
setting comes from the scene schema the harness writes (insertion_envs/scene_schema.json),
so these configs cannot drift from what the harness sends.
"""

from insertion_envs import scene


def box(x0, x1, y0, y1, z0, z1):
    return [[x, y, z] for z in (z0, z1) for y in (y0, y1) for x in (x0, x1)]


def square_scene(backend="mujoco", clearance=0.1e-3, half=0.01, depth=0.015, wall=0.015):
    h = half + clearance
    o = h + wall
    walls = [
        box(-o, o, h, o, -depth, 0.0),
        box(-o, o, -o, -h, -depth, 0.0),
        box(h, o, -h, h, -depth, 0.0),
        box(-o, -h, -h, h, -depth, 0.0),
        box(-o, o, -o, o, -depth - 0.005, -depth),
    ]
    config = scene.defaults()  # the harness's own defaults, from its scene schema
    config["backend"] = backend
    config["peg_pieces"] = [box(-half, half, -half, half, 0.0, 0.06)]
    config["hole_pieces"] = walls
    config["peg_length_m"] = 0.06
    # A noiseless sensor, so the tests' force thresholds are exact.
    config["sensor"]["force_noise_std"] = 0.0
    config["sensor"]["torque_noise_std"] = 0.0
    return config


HOLE = [0.55, 0.0, 0.10, 1.0, 0.0, 0.0, 0.0]


def above_hole(dz, dx=0.0, dy=0.0):
    """Peg tip pose aligned with the hole frame, ``dz`` above the mouth (peg z = hole z)."""
    return [HOLE[0] + dx, HOLE[1] + dy, HOLE[2] + dz, 1.0, 0.0, 0.0, 0.0]
