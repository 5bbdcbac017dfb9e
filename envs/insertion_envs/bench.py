"""Where a physics step's time goes, for ``harness bench``: the env's own step (control
law, sensing, checks) against the engine alone, in three canonical states of the scene.

The engine alone is the adapter's ``raw_steps``: the same torques held for as many steps,
nothing else. Their ratio is what the Python side costs on top of the engine.
"""

import math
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


def _about_x(z, angle):
    """The hole-aligned tip pose ``z`` above the mouth, turned ``angle`` rad about x."""
    return [HOLE[0], HOLE[1], HOLE[2] + z, math.cos(angle / 2), math.sin(angle / 2), 0.0, 0.0]


def tilt_response(env, z_m, translation_stiffness, rotation_stiffness, frequency_hz, amplitude_deg,
                  period_s=0.004):
    """How far the peg's tilt follows a commanded one: the tip held ``z_m`` above the
    mouth (negative: in the hole, aligned), the setpoint turned about x by
    ``amplitude_deg`` * sin(2 pi f t) about the tip, under Cartesian impedance.

    Returns (gain, lag_ms, min_deg, max_deg, peak_force_n) over the last two cycles (the
    first cycles settle): gain and lag of the sinusoid fitted to the measured tilt, the
    measured tilt's range, and the largest sensed force. In the hole the walls clip the
    range, which is what tells a collection whether its swing reaches both walls."""
    env.reset(0, HOLE, _about_x(z_m, 0.0))
    amplitude = math.radians(amplitude_deg)
    stiffness = list(translation_stiffness) + [rotation_stiffness] * 3
    duration = max(4.0, 3.0 / frequency_hz)
    settle = max(0.5, duration - 2.0 / frequency_hz)
    times, tilts, forces = [], [], []
    for i in range(int(round(duration / period_s))):
        commanded = amplitude * math.sin(2 * math.pi * frequency_hz * i * period_s)
        state = env.step("cartesian_impedance", _about_x(z_m, commanded), stiffness, 1.0, period_s)
        t = (i + 1) * period_s
        if t > settle:
            w, x = state["peg_pose"][3], state["peg_pose"][4]
            times.append(t)
            tilts.append(2.0 * math.atan2(x, w))
            forces.append(float(np.linalg.norm(state["wrench"][:3])))
    times, tilts = np.array(times), np.array(tilts)
    phase = 2 * math.pi * frequency_hz * times
    basis = np.column_stack([np.sin(phase), np.cos(phase), np.ones_like(times)])
    (s, c, _), *_ = np.linalg.lstsq(basis, tilts, rcond=None)
    gain = math.hypot(s, c) / amplitude
    lag_ms = -math.atan2(c, s) / (2 * math.pi * frequency_hz) * 1e3
    return gain, lag_ms, math.degrees(tilts.min()), math.degrees(tilts.max()), max(forces)
