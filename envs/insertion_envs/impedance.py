"""The Cartesian impedance law as one compiled kernel (numba), for the physics-rate loop.

The law is :meth:`insertion_envs.controller.Controller.reference_impedance`, written
again without numpy temporaries: at 1 kHz the numpy version's fifty small-array calls
cost about 80 µs of Python per physics step, more than the engine itself in free
motion. Compiled once per machine (``cache=True`` keeps the machine code beside the
module); a test holds the two versions equal to 1e-9 on random states.

Solves use Cholesky factors: the mass matrix and the inverse task inertia are symmetric
positive definite. Products are loops: numba's ``@`` needs SciPy's BLAS, a dependency
these 7 x 7 products do not need.
"""

import numpy as np
from numba import njit


@njit(cache=True)
def _rotation_log(r):
    """As ``transforms.rotation_log``: the rotation vector of a rotation matrix."""
    cos = (r[0, 0] + r[1, 1] + r[2, 2] - 1.0) / 2.0
    cos = min(1.0, max(-1.0, cos))
    angle = np.arccos(cos)
    w = np.empty(3)
    w[0] = r[2, 1] - r[1, 2]
    w[1] = r[0, 2] - r[2, 0]
    w[2] = r[1, 0] - r[0, 1]
    if angle < 1e-9:
        return 0.5 * w
    if np.pi - angle < 1e-6:
        axis = np.empty(3)
        for i in range(3):
            axis[i] = np.sqrt(max((r[i, i] + 1.0) / 2.0, 0.0))
        i = int(np.argmax(axis))
        for j in ((i + 1) % 3, (i + 2) % 3):
            s = np.sign(r[i, j] + r[j, i])
            axis[j] *= s if s != 0.0 else 1.0
        return axis / np.sqrt(np.sum(axis * axis)) * angle
    return w * (angle / (2.0 * np.sin(angle)))


@njit(cache=True)
def _matmul(a, b):
    n, k = a.shape
    m = b.shape[1]
    out = np.zeros((n, m))
    for i in range(n):
        for j in range(m):
            s = 0.0
            for t in range(k):
                s += a[i, t] * b[t, j]
            out[i, j] = s
    return out


@njit(cache=True)
def _matvec(a, x):
    n, k = a.shape
    out = np.zeros(n)
    for i in range(n):
        s = 0.0
        for t in range(k):
            s += a[i, t] * x[t]
        out[i] = s
    return out


@njit(cache=True)
def _cholesky(a):
    n = a.shape[0]
    low = np.zeros((n, n))
    for j in range(n):
        s = a[j, j]
        for k in range(j):
            s -= low[j, k] * low[j, k]
        low[j, j] = np.sqrt(s)
        for i in range(j + 1, n):
            s = a[i, j]
            for k in range(j):
                s -= low[i, k] * low[j, k]
            low[i, j] = s / low[j, j]
    return low


@njit(cache=True)
def _cholesky_solve(low, b):
    """X with (low low^T) X = b, b an n x m matrix."""
    n, m = b.shape
    x = b.copy()
    for c in range(m):
        for i in range(n):
            s = x[i, c]
            for k in range(i):
                s -= low[i, k] * x[k, c]
            x[i, c] = s / low[i, i]
        for i in range(n - 1, -1, -1):
            s = x[i, c]
            for k in range(i + 1, n):
                s -= low[k, i] * x[k, c]
            x[i, c] = s / low[i, i]
    return x


# Layout of the command vector (``pack_command``): what changes once per control period.
_P, _R, _K, _ZETA = 0, 3, 12, 18
# Layout of the posture vector (``pack_posture``): what changes once per trial.
_USE_NULL, _KN, _ZETA_N, _POSTURE = 0, 1, 2, 3


def pack_command(p_target, r_target, stiffness, damping_ratio):
    """One float vector for the kernel: fewer arguments, less of numba's per-call cost."""
    return np.concatenate([p_target, np.ravel(r_target), stiffness, [damping_ratio]])


def pack_posture(null_posture, null_stiffness, null_damping_ratio, torque_limits):
    """The null-space posture (None: no posture term) and the torque limits, packed."""
    dof = len(torque_limits)
    use = 0.0 if null_posture is None else 1.0
    posture = np.zeros(dof) if null_posture is None else null_posture
    return np.concatenate([[use, null_stiffness, null_damping_ratio], posture, torque_limits])


@njit(cache=True)
def impedance_torque(q, qd, mass, bias, p, r, jac, command, posture):
    """Joint torques of the impedance law (errors and stiffness in the tool frame,
    damping from the task inertia, dynamically consistent null-space posture), clipped.
    ``command`` and ``posture`` are ``pack_command`` and ``pack_posture``."""
    dof = q.shape[0]
    p_target = command[_P:_R]
    r_target = command[_R:_K].reshape((3, 3))
    stiffness = command[_K:_ZETA]
    damping_ratio = command[_ZETA]
    null_stiffness, null_damping_ratio = posture[_KN], posture[_ZETA_N]
    null_posture = posture[_POSTURE:_POSTURE + dof]
    torque_limits = posture[_POSTURE + dof:]
    err_world = np.empty(6)
    err_world[:3] = p_target - p
    r_t = np.ascontiguousarray(r.T)
    err_world[3:] = _rotation_log(_matmul(r_target, r_t))
    err_tool = np.empty(6)
    err_tool[:3] = _matvec(r_t, err_world[:3])
    err_tool[3:] = _matvec(r_t, err_world[3:])
    jac_tool = np.empty((6, dof))
    jac_tool[:3, :] = _matmul(r_t, jac[:3, :])
    jac_tool[3:, :] = _matmul(r_t, jac[3:, :])
    jac_tool_t = np.ascontiguousarray(jac_tool.T)
    vel_tool = _matvec(jac_tool, qd)
    m_inv_jt = _cholesky_solve(_cholesky(mass), jac_tool_t)
    task_inertia = _cholesky_solve(_cholesky(_matmul(jac_tool, m_inv_jt)), np.eye(6))
    wrench = np.empty(6)
    for k in range(6):
        d = 2.0 * damping_ratio * np.sqrt(stiffness[k] * max(task_inertia[k, k], 0.0))
        wrench[k] = stiffness[k] * err_tool[k] - d * vel_tool[k]
    tau = _matvec(jac_tool_t, wrench) + bias
    if posture[_USE_NULL] > 0.0:
        tau0 = np.empty(dof)
        for i in range(dof):
            dn = 2.0 * null_damping_ratio * np.sqrt(null_stiffness * mass[i, i])
            tau0[i] = null_stiffness * (null_posture[i] - q[i]) - dn * qd[i]
        moved = _matvec(task_inertia, _matvec(np.ascontiguousarray(m_inv_jt.T), tau0))
        tau += tau0 - _matvec(jac_tool_t, moved)
    for i in range(dof):
        tau[i] = min(torque_limits[i], max(-torque_limits[i], tau[i]))
    return tau


@njit(cache=True)
def spatial_to_flange_wrench(torque_force, about, flange):
    """A spatial force ``[torque about 'about', force]`` as ``[force, torque about
    'flange']`` (the lever law, without numpy temporaries)."""
    out = np.empty(6)
    fx, fy, fz = torque_force[3], torque_force[4], torque_force[5]
    lx, ly, lz = about[0] - flange[0], about[1] - flange[1], about[2] - flange[2]
    out[0], out[1], out[2] = fx, fy, fz
    out[3] = torque_force[0] + ly * fz - lz * fy
    out[4] = torque_force[1] + lz * fx - lx * fz
    out[5] = torque_force[2] + lx * fy - ly * fx
    return out
