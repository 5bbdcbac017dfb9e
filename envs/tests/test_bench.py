"""``harness bench``'s measurements, on the square test scene for every backend."""

import numpy as np
import pytest

from insertion_envs import BACKENDS, bench, make_env
from scenes import square_scene

STAGE2_TRANSLATION = [2000.0, 2000.0, 1000.0]


@pytest.fixture(params=BACKENDS)
def backend(request):
    return request.param


def test_tilt_follows_slow_stiff_commands_and_lags_fast_soft_ones(backend):
    # The compliant wrist is a low-pass filter: at 3 N m/rad its natural frequency is
    # near 0.25 Hz, so a 1.3 Hz swing barely moves the peg (issue 18).
    env = make_env(square_scene(backend))
    slow_stiff = bench.tilt_response(env, 0.02, STAGE2_TRANSLATION, 30.0, 0.25, 7.0)
    fast_soft = bench.tilt_response(env, 0.02, STAGE2_TRANSLATION, 3.0, 1.3, 7.0)
    print(backend, "slow stiff", slow_stiff, "fast soft", fast_soft)
    assert slow_stiff[0] > 0.8, slow_stiff
    assert fast_soft[0] < 0.2, fast_soft
    # Free, the measured range is the fitted sinusoid's, on both sides.
    assert slow_stiff[2] < -5.0 and slow_stiff[3] > 5.0, slow_stiff
    assert fast_soft[4] < 2.0, fast_soft  # no contact in free space


def test_walls_clip_the_tilt_in_the_hole_on_both_sides(backend):
    # 9 mm deep in a 0.1 mm-clearance hole a 20 mm peg spans the hole at a tilt of
    # (2 x 0.1) / 9 rad, 1.3 deg, either way; a 7 deg swing at 15 N m/rad and 0.25 Hz
    # reaches +-6 deg free, so in the hole both walls must stop it near +-1.3 deg.
    env = make_env(square_scene(backend, clearance=0.1e-3))
    gain, lag_ms, low, high, peak = bench.tilt_response(env, -0.009, STAGE2_TRANSLATION, 15.0, 0.25, 7.0)
    print(backend, gain, lag_ms, low, high, peak)
    assert -2.0 < low < -0.8 and 0.8 < high < 2.0, (low, high)
    assert peak > 2.0, peak  # pressed on the walls: the contact threshold is 2 N


def test_the_engine_alone_stays_in_each_canonical_state(backend):
    """The bench's raw steps hold the controller's last torques; the state they measure
    must be the one named (Bullet drops a torque command after each step: held once,
    the arm fell off the block face and the 'face contact' rate was free fall's)."""
    env = make_env(square_scene(backend))
    stiffness = [1000.0, 1000.0, 1000.0, 30.0, 30.0, 30.0]
    for name, start, target in bench.canonical_states(0.015, 0.0101):
        env.reset(0, bench.HOLE, start)
        for _ in range(100):
            state = env.step("cartesian_impedance", target, stiffness, 1.0, 0.004)
        tip = np.array(state["peg_pose"][:3])
        contacts = env.adapter.contact_count()
        env.adapter.prepare()
        env.adapter.raw_steps(np.asarray(env.controller.torque()), 400)
        env.adapter.prepare()
        drift = np.linalg.norm(env.adapter.tcp_pose()[0] - tip)
        assert drift < 0.5e-3, (name, drift)
        assert (env.adapter.contact_count() > 0) == (contacts > 0), name
