"""Rigid transforms in numpy. Poses cross the boundary as [x, y, z, qw, qx, qy, qz] (m)."""

import math

import numpy as np


def quat_to_mat(q):
    # Python floats, not numpy: this runs on every control period.
    w, x, y, z = (float(v) for v in q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def mat_to_quat(r):
    """Unit quaternion (w first, w >= 0) of a rotation matrix, as a list of floats."""
    r = r.tolist()
    t = r[0][0] + r[1][1] + r[2][2]
    if t > 0:
        s = math.sqrt(t + 1.0) * 2
        q = [0.25 * s, (r[2][1] - r[1][2]) / s, (r[0][2] - r[2][0]) / s, (r[1][0] - r[0][1]) / s]
    else:
        diag = [r[0][0], r[1][1], r[2][2]]
        i = diag.index(max(diag))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = math.sqrt(1.0 + r[i][i] - r[j][j] - r[k][k]) * 2
        q = [0.0, 0.0, 0.0, 0.0]
        q[0] = (r[k][j] - r[j][k]) / s
        q[i + 1] = 0.25 * s
        q[j + 1] = (r[j][i] + r[i][j]) / s
        q[k + 1] = (r[k][i] + r[i][k]) / s
    norm = math.sqrt(sum(v * v for v in q))
    sign = 1.0 if q[0] >= 0 else -1.0
    return [sign * v / norm for v in q]


def rotation_log(r):
    """The rotation vector (axis * angle) of a rotation matrix."""
    cos = np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cos)
    w = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    if angle < 1e-9:
        return 0.5 * w
    if np.pi - angle < 1e-6:
        # Near pi the antisymmetric part vanishes: take the axis from the symmetric part.
        axis = np.sqrt(np.maximum((np.diag(r) + 1.0) / 2.0, 0.0))
        i = int(np.argmax(axis))
        axis[(i + 1) % 3] *= np.sign(r[i, (i + 1) % 3] + r[(i + 1) % 3, i]) or 1.0
        axis[(i + 2) % 3] *= np.sign(r[i, (i + 2) % 3] + r[(i + 2) % 3, i]) or 1.0
        return axis / np.linalg.norm(axis) * angle
    return w * (angle / (2.0 * np.sin(angle)))


def pose_to_pos_mat(pose):
    try:
        values = [float(v) for v in pose]
    except (TypeError, ValueError):
        values = []
    if len(values) != 7 or not all(math.isfinite(v) for v in values):
        raise ValueError(f"a pose is [x, y, z, qw, qx, qy, qz], got {list(pose)}")
    norm = math.sqrt(sum(v * v for v in values[3:]))
    return np.array(values[:3]), quat_to_mat([v / norm for v in values[3:]])


def pos_mat_to_pose(p, r):
    return [float(v) for v in p] + mat_to_quat(r)
