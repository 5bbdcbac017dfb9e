"""Where a physics step's time goes, for ``harness bench``: the env's own step (control
law, sensing, checks) against the engine alone, in three canonical states of the scene.

The engine alone is the adapter's ``raw_steps``: the same torques held for as many steps,
nothing else. Their ratio is what the Python side costs on top of the engine.
"""

import time

import numpy as np

# The hole is placed here (base frame, [x y z qw qx qy qz]); the states are relative to it.
HOLE = [0.55, 0.0, 0.10, 1.0, 0.0, 0.0, 0.0]
STIFFNESS = [1000.0, 1000.0, 1000.0, 30.0, 30.0, 30.0]


def _at(dz, dx=0.0):
    return [HOLE[0] + dx, HOLE[1], HOLE[2] + dz, 1.0, 0.0, 0.0, 0.0]


def canonical_states(depth_m, mouth_half_width_m):
    """(name, start, target) of each state: free motion 20 mm above the block; aligned in
    the hole, pressed 10 N on its floor; the peg pressed 10 N on the block's top with its
    tip 2 mm beyond the mouth's edge (too far off the axis to drop in, so the face rests
    on the block's top across many of its pieces)."""
    off = mouth_half_width_m + 0.002
    return [
        ("free motion above the block", _at(0.02), _at(0.02)),
        ("aligned in the hole, pressed on the floor", _at(-depth_m + 0.001), _at(-depth_m - 0.01)),
        ("peg face pressed on the block top, off the hole", _at(0.001, dx=off), _at(-0.01, dx=off)),
    ]


def state_rates(env, depth_m, mouth_half_width_m, periods=100, period_s=0.004):
    """For each canonical state: its name, contact count, and physics steps per second
    of the env (``Env.step``) and of the engine alone, measured in the same state."""
    rows = []
    for name, start, target in canonical_states(depth_m, mouth_half_width_m):
        env.reset(0, HOLE, start)
        for _ in range(periods):  # settle into the state
            env.step("cartesian_impedance", target, STIFFNESS, 1.0, period_s)
        first, inside = env.physics_steps, 0.0
        for _ in range(periods):
            inside += env.step("cartesian_impedance", target, STIFFNESS, 1.0, period_s)["step_wall_s"]
        steps = env.physics_steps - first
        contacts = env.adapter.contact_count()
        env.adapter.prepare()
        tau = np.asarray(env.controller.torque())
        started = time.perf_counter()
        env.adapter.raw_steps(tau, steps)
        raw = time.perf_counter() - started
        rows.append((name, int(contacts), steps / inside, steps / raw))
    return rows
