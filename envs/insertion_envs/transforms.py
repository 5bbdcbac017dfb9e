"""Rigid transforms in numpy. Poses cross the boundary as [x, y, z, qw, qx, qy, qz] (m)."""

import math

import numpy as np


def quat_rows(w, x, y, z):
    """The rotation matrix of the unit quaternion (w, x, y, z), row by row, as 9 floats."""
    return [
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    ]  # fmt: skip


def quat_to_mat(q):
    # Python floats and one flat array: this runs on every control period.
    w, x, y, z = (float(v) for v in q)
    return np.array(quat_rows(w, x, y, z)).reshape(3, 3)


def mat_to_quat(r):
    """Unit quaternion (w first, w >= 0) of a rotation matrix, as a list of floats."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = np.ravel(r).tolist()
    t = r00 + r11 + r22
    if t > 0:
        s = math.sqrt(t + 1.0) * 2
        q = [0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s]
    else:
        r = ((r00, r01, r02), (r10, r11, r12), (r20, r21, r22))
        diag = [r00, r11, r22]
        i = diag.index(max(diag))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = math.sqrt(1.0 + r[i][i] - r[j][j] - r[k][k]) * 2
        q = [0.0, 0.0, 0.0, 0.0]
        q[0] = (r[k][j] - r[j][k]) / s
        q[i + 1] = 0.25 * s
        q[j + 1] = (r[j][i] + r[i][j]) / s
        q[k + 1] = (r[k][i] + r[i][k]) / s
    w, x, y, z = q
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    sign = 1.0 if w >= 0 else -1.0
    return [sign * w / norm, sign * x / norm, sign * y / norm, sign * z / norm]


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


def unit_pose(pose):
    """``[x, y, z, qw, qx, qy, qz]`` checked (finite, a non-zero quaternion) as floats,
    the quaternion normalised."""
    try:
        x, y, z, qw, qx, qy, qz = (float(v) for v in pose)
    except (TypeError, ValueError):
        raise ValueError(f"a pose is [x, y, z, qw, qx, qy, qz], got {list(pose)}") from None
    norm2 = qw * qw + qx * qx + qy * qy + qz * qz
    # One sum carries any NaN or infinity; a zero quaternion is no rotation.
    if not math.isfinite(x + y + z + norm2) or norm2 == 0.0:
        raise ValueError(f"a pose is [x, y, z, qw, qx, qy, qz], got {list(pose)}")
    norm = math.sqrt(norm2)
    return x, y, z, qw / norm, qx / norm, qy / norm, qz / norm


def pose_to_pos_mat(pose):
    x, y, z, qw, qx, qy, qz = unit_pose(pose)
    return np.array([x, y, z]), quat_to_mat([qw, qx, qy, qz])
