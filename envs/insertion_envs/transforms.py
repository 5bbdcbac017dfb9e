"""Rigid transforms in numpy. Poses cross the boundary as [x, y, z, qw, qx, qy, qz] (m)."""

import numpy as np


def quat_to_mat(q):
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def mat_to_quat(r):
    """Unit quaternion (w first, w >= 0) of a rotation matrix."""
    t = np.trace(r)
    if t > 0:
        s = np.sqrt(t + 1.0) * 2
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = np.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k]) * 2
        q = [0.0, 0.0, 0.0, 0.0]
        q[0] = (r[k, j] - r[j, k]) / s
        q[i + 1] = 0.25 * s
        q[j + 1] = (r[j, i] + r[i, j]) / s
        q[k + 1] = (r[k, i] + r[i, k]) / s
    q = np.array(q)
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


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
    pose = np.asarray(pose, dtype=float)
    if pose.shape != (7,) or not np.all(np.isfinite(pose)):
        raise ValueError(f"a pose is [x, y, z, qw, qx, qy, qz], got {pose.tolist()}")
    q = pose[3:] / np.linalg.norm(pose[3:])
    return pose[:3].copy(), quat_to_mat(q)


def pos_mat_to_pose(p, r):
    return [float(v) for v in p] + [float(v) for v in mat_to_quat(r)]
