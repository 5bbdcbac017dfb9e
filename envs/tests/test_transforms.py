"""Pose conversions at the boundary: quaternion and rotation matrix agree both ways."""

import math

import numpy as np
import pytest

from insertion_envs.transforms import mat_to_quat, pos_mat_to_pose, pose_to_pos_mat, quat_to_mat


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
    assert pos_mat_to_pose(p, r) == [0.1, -0.2, 0.3, 1.0, 0.0, 0.0, 0.0]
    for bad in ([0.0] * 6, [0.0, 0.0, 0.0, float("nan"), 0.0, 0.0, 0.0]):
        with pytest.raises(ValueError, match=r"a pose is \[x, y, z, qw, qx, qy, qz\]"):
            pose_to_pos_mat(bad)
