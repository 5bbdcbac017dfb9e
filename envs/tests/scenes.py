"""Scene configs for the Python tests: a square peg in a square blind hole.

The Rust harness builds the real parts' convex pieces; here a 20 mm square peg and a
block made of four wall boxes and a floor keep the tests self-contained.
"""

import numpy as np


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
    return {
        "backend": backend,
        "peg_pieces": [box(-half, half, -half, half, 0.0, 0.06)],
        "hole_pieces": walls,
        "peg_length_m": 0.06,
        "peg_density": 2700.0,
        "physics": {
            "timestep": 0.001, "solref_timeconst": 0.002, "solref_dampratio": 1.0,
            "solimp": [0.95, 0.99, 0.0001, 0.5, 2.0], "friction": [0.3, 0.005, 0.0001],
            "impratio": 10.0, "cone": "elliptic", "solver": "newton", "iterations": 50,
            "tolerance": 1e-10, "noslip_iterations": 0, "multiccd": True, "margin": 0.0,
            "max_penetration": 0.002,
        },
        "pybullet": {
            "collision_margin": 1e-5, "contact_breaking_threshold": 1e-4, "solver_iterations": 100,
            "erp": 0.2, "contact_erp": 0.2, "friction_erp": 0.2, "cone_friction": True,
        },
        "robot": {"joint_damping": 0.5, "armature": 0.1},
        "controller": {"null_stiffness": 20.0, "null_damping_ratio": 1.0,
                       "joint_stiffness": [800, 800, 500, 500, 200, 100, 50]},
        "sensor": {"force_noise_std": 0.0, "torque_noise_std": 0.0, "contact_threshold": 2.0},
    }


HOLE = [0.55, 0.0, 0.10, 1.0, 0.0, 0.0, 0.0]


def above_hole(dz, dx=0.0, dy=0.0):
    """Peg tip pose aligned with the hole frame, ``dz`` above the mouth (peg z = hole z)."""
    return [HOLE[0] + dx, HOLE[1] + dy, HOLE[2] + dz, 1.0, 0.0, 0.0, 0.0]
