"""``harness bench``'s measurements, on the square test scene for every backend."""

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
