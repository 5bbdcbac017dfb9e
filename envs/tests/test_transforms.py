"""Pose conversions at the boundary: quaternion and rotation matrix agree both ways."""

import math

import numpy as np
import pytest

from insertion_envs.impedance import pack_pose_command
from insertion_envs.state import pack_state, state_buffer
from insertion_envs.transforms import mat_to_quat, pose_to_pos_mat, quat_to_mat


def random_unit_quaternions(n, seed=0):
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_quaternion_to_matrix_is_a_rotation_and_back_gives_the_same_rotation():
    # Half turns (trace -1) take mat_to_quat's other branch; include them and near misses.
    extra = [[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0], [1e-9, 0.6, 0.8, 0.0]]
    for q in list(random_unit_quaternions(500)) + [np.array(e) / np.linalg.norm(e) for e in extra]:
        r = quat_to_mat(q)
        assert np.allclose(r @ r.T, np.eye(3), atol=1e-12) and math.isclose(np.linalg.det(r), 1.0, abs_tol=1e-12)
        back = np.array(mat_to_quat(r))
        assert back[0] >= 0.0
        assert math.isclose(np.linalg.norm(back), 1.0, abs_tol=1e-12)
        # q and -q are one rotation; mat_to_quat picks w >= 0.
        assert min(np.linalg.norm(back - q), np.linalg.norm(back + q)) < 1e-9
        assert np.allclose(quat_to_mat(back), r, atol=1e-12)


def test_a_rotation_about_z_has_the_textbook_matrix_and_quaternion():
    angle = 0.3
    r = quat_to_mat([math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)])
    c, s = math.cos(angle), math.sin(angle)
    assert np.allclose(r, [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], atol=1e-15)


def test_pose_round_trip_normalises_the_quaternion_and_refuses_bad_poses():
    p, r = pose_to_pos_mat([0.1, -0.2, 0.3, 2.0, 0.0, 0.0, 0.0])
    assert np.array_equal(p, [0.1, -0.2, 0.3]) and np.allclose(r, np.eye(3))
    for bad in ([0.0] * 6, [0.0, 0.0, 0.0, float("nan"), 0.0, 0.0, 0.0]):
        with pytest.raises(ValueError, match=r"a pose is \[x, y, z, qw, qx, qy, qz\]"):
            pose_to_pos_mat(bad)
        with pytest.raises(ValueError, match=r"a pose is \[x, y, z, qw, qx, qy, qz\]"):
            pack_pose_command(bad, [1.0] * 6, 1.0)


def test_the_compiled_state_packing_is_mat_to_quat_to_the_bit():
    # The env's per-period state: the same quaternions as mat_to_quat, both of its
    # branches (half turns, traces near zero), and the finiteness of the joint state.
    rng = np.random.default_rng(4)
    extra = [[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0], [0.5, 0.5, 0.5, 0.5]]
    quats = list(random_unit_quaternions(300, seed=5)) + [np.array(e) / np.linalg.norm(e) for e in extra]
    out = state_buffer(7)
    for a, b in zip(quats, quats[1:]):
        q, qd, pa, pb = rng.normal(size=7), rng.normal(size=7), rng.normal(size=3), rng.normal(size=3)
        ra, rb = quat_to_mat(a), quat_to_mat(b)
        assert pack_state(q, qd, pa, ra, pb, rb, out)
        expected = q.tolist() + pa.tolist() + mat_to_quat(ra) + pb.tolist() + mat_to_quat(rb)
        assert out.tolist() == expected
    qd[3] = float("nan")
    assert not pack_state(q, qd, pa, ra, pb, rb, out)
    q[0] = float("inf")
    assert not pack_state(q, np.zeros(7), pa, ra, pb, rb, out)


def test_the_setpoint_packs_the_same_numbers_as_the_matrix_route():
    rng = np.random.default_rng(6)
    stiffness = [1000.0, 1000.0, 800.0, 30.0, 30.0, 5.0]
    for quat in random_unit_quaternions(100, seed=7):
        pose = rng.normal(size=3).tolist() + (quat * 1.7).tolist()  # not unit: normalised
        p, r = pose_to_pos_mat(pose)
        expected = np.concatenate((p, r.ravel(), stiffness, (0.7,)))
        assert pack_pose_command(pose, stiffness, 0.7).tolist() == expected.tolist()
