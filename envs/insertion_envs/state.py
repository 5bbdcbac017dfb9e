"""The robot state the env returns every control period, packed by one compiled call.

Joint angles and the flange and peg poses as one float vector, the rotations turned into
quaternions by :func:`insertion_envs.transforms.mat_to_quat`'s own arithmetic (the same
operations in the same order, so the same bits; envs/tests/test_transforms.py), and
whether the joint state is finite. Done in Python it was a third of the env's own time
per period in free motion.
"""

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _quat_into(r, out, o):
    """``mat_to_quat(r)`` written to ``out[o:o + 4]``."""
    t = r[0, 0] + r[1, 1] + r[2, 2]
    q = np.empty(4)
    if t > 0:
        s = math.sqrt(t + 1.0) * 2
        q[0] = 0.25 * s
        q[1] = (r[2, 1] - r[1, 2]) / s
        q[2] = (r[0, 2] - r[2, 0]) / s
        q[3] = (r[1, 0] - r[0, 1]) / s
    else:
        i = 0  # the first largest diagonal element, as list.index(max(...))
        if r[1, 1] > r[i, i]:
            i = 1
        if r[2, 2] > r[i, i]:
            i = 2
        j, k = (i + 1) % 3, (i + 2) % 3
        s = math.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k]) * 2
        q[0] = (r[k, j] - r[j, k]) / s
        q[i + 1] = 0.25 * s
        q[j + 1] = (r[j, i] + r[i, j]) / s
        q[k + 1] = (r[k, i] + r[i, k]) / s
    w, x, y, z = q[0], q[1], q[2], q[3]
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    sign = 1.0 if w >= 0 else -1.0
    out[o] = sign * w / norm
    out[o + 1] = sign * x / norm
    out[o + 2] = sign * y / norm
    out[o + 3] = sign * z / norm


@njit(cache=True)
def pack_state(q, qd, flange_p, flange_r, peg_p, peg_r, out):
    """``out`` = q, flange pose, peg pose (positions, then quaternions w first); returns
    whether every joint angle and velocity is finite. ``out`` has ``len(q) + 14``
    elements."""
    n = q.shape[0]
    total = 0.0
    for i in range(n):
        out[i] = q[i]
        total += q[i]
    for i in range(qd.shape[0]):
        total += qd[i]
    for i in range(3):
        out[n + i] = flange_p[i]
        out[n + 7 + i] = peg_p[i]
    _quat_into(flange_r, out, n + 3)
    _quat_into(peg_r, out, n + 10)
    return math.isfinite(total)


def state_buffer(dof):
    return np.empty(dof + 14)
