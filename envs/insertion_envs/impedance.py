"""The Cartesian impedance law as one compiled kernel (numba), for the physics-rate loop.

The law is :meth:`insertion_envs.controller.Controller.reference_impedance`, written
again without numpy temporaries: at 1 kHz the numpy version's fifty small-array calls
cost about 80 µs of Python per physics step, more than the engine itself in free
motion. Compiled once per machine (``cache=True`` keeps the machine code beside the
module); a test holds the two versions equal to 1e-9 on random states.

Solves use Cholesky factors: the mass matrix and the inverse task inertia are symmetric
positive definite. Products are loops: numba's ``@`` needs SciPy's BLAS, a dependency
these 7 x 7 products do not need. Scratch arrays come from a workspace the controller
allocates once: allocating them per call was half the kernel's time.
"""

import numpy as np
from numba import njit

from .transforms import quat_rows, unit_pose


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
def _cholesky_in_place(a, low):
    """``low`` (n x n, overwritten) with low low^T = a; a symmetric positive definite."""
    n = a.shape[0]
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
        for i in range(j):
            low[i, j] = 0.0


@njit(cache=True)
def _cholesky_solve_rows(low, x):
    """Overwrites each row b of ``x`` (m x n) with the solution of (low low^T) y = b."""
    n = low.shape[0]
    for c in range(x.shape[0]):
        for i in range(n):
            s = x[c, i]
            for k in range(i):
                s -= low[i, k] * x[c, k]
            x[c, i] = s / low[i, i]
        for i in range(n - 1, -1, -1):
            s = x[c, i]
            for k in range(i + 1, n):
                s -= low[k, i] * x[c, k]
            x[c, i] = s / low[i, i]


# Layout of the command vector (``pack_pose_command``): what changes once per control period.
_P, _R, _K, _ZETA = 0, 3, 12, 18
# Layout of the posture vector (``pack_posture``): what changes once per trial.
_USE_NULL, _KN, _ZETA_N, _POSTURE = 0, 1, 2, 3


def pack_pose_command(pose, stiffness, damping_ratio):
    """One float vector for the kernel (fewer arguments, less of numba's per-call cost):
    the target pose ``[x, y, z, qw, qx, qy, qz]`` (checked as
    :func:`~insertion_envs.transforms.pose_to_pos_mat` checks it) as position and rotation
    matrix, ``stiffness`` (six floats) and the damping ratio; built from Python floats in
    one array, without the matrix and a concatenation (it runs every control period)."""
    x, y, z, qw, qx, qy, qz = unit_pose(pose)
    return np.array([x, y, z, *quat_rows(qw, qx, qy, qz), *stiffness, damping_ratio])


def pack_posture(null_posture, null_stiffness, null_damping_ratio, torque_limits):
    """The null-space posture (None: no posture term) and the torque limits, packed."""
    dof = len(torque_limits)
    use = 0.0 if null_posture is None else 1.0
    posture = np.zeros(dof) if null_posture is None else null_posture
    return np.concatenate([[use, null_stiffness, null_damping_ratio], posture, torque_limits])


def workspace(dof):
    """The kernel's scratch memory for a robot of ``dof`` joints, allocated once."""
    return np.empty(2 * 6 * dof + dof * dof + 3 * 36 + 9 + 2 * dof)


@njit(cache=True)
def impedance_torque(q, qd, mass, bias, p, r, jac, command, posture, work):
    """Joint torques of the impedance law (errors and stiffness in the tool frame,
    damping from the task inertia, dynamically consistent null-space posture), clipped.
    ``command`` and ``posture`` are ``pack_pose_command`` and ``pack_posture``; ``work`` is
    ``workspace(dof)``, so the law allocates nothing but the torque it returns."""
    dof = q.shape[0]
    stiffness = command[_K:_ZETA]
    damping_ratio = command[_ZETA]
    null_stiffness, null_damping_ratio = posture[_KN], posture[_ZETA_N]
    null_posture = posture[_POSTURE:_POSTURE + dof]
    torque_limits = posture[_POSTURE + dof:]
    # Scratch views: the tool-frame Jacobian, M^-1 J^T stored by rows (J M^-1), the
    # Cholesky factors, the inverse task inertia and the task inertia.
    o = 0
    jac_tool = work[o:o + 6 * dof].reshape((6, dof))
    o += 6 * dof
    jac_m_inv = work[o:o + 6 * dof].reshape((6, dof))
    o += 6 * dof
    low = work[o:o + dof * dof].reshape((dof, dof))
    o += dof * dof
    inverse_inertia = work[o:o + 36].reshape((6, 6))
    o += 36
    low6 = work[o:o + 36].reshape((6, 6))
    o += 36
    task_inertia = work[o:o + 36].reshape((6, 6))
    o += 36
    r_err = work[o:o + 9].reshape((3, 3))
    o += 9
    tau0 = work[o:o + dof]
    o += dof
    jm_tau0 = work[o:o + dof]  # only its first six entries: (J M^-1) tau0
    # Rotation error R_target R^T, and both errors in the tool frame (R^T e).
    for i in range(3):
        for j in range(3):
            s = 0.0
            for k in range(3):
                s += command[_R + 3 * i + k] * r[j, k]
            r_err[i, j] = s
    w = _rotation_log(r_err)
    err_tool = np.empty(6)
    for i in range(3):
        err_tool[i] = r[0, i] * (command[_P] - p[0]) + r[1, i] * (command[_P + 1] - p[1]) + r[2, i] * (command[_P + 2] - p[2])
        err_tool[3 + i] = r[0, i] * w[0] + r[1, i] * w[1] + r[2, i] * w[2]
    for i in range(3):
        for c in range(dof):
            jac_tool[i, c] = r[0, i] * jac[0, c] + r[1, i] * jac[1, c] + r[2, i] * jac[2, c]
            jac_tool[3 + i, c] = r[0, i] * jac[3, c] + r[1, i] * jac[4, c] + r[2, i] * jac[5, c]
    # J M^-1 (rows solved against the mass matrix's factor) and the task inertia.
    _cholesky_in_place(mass, low)
    jac_m_inv[:, :] = jac_tool
    _cholesky_solve_rows(low, jac_m_inv)
    for i in range(6):
        for j in range(6):
            s = 0.0
            for c in range(dof):
                s += jac_tool[i, c] * jac_m_inv[j, c]
            inverse_inertia[i, j] = s
    _cholesky_in_place(inverse_inertia, low6)
    for i in range(6):
        for j in range(6):
            task_inertia[i, j] = 1.0 if i == j else 0.0
    _cholesky_solve_rows(low6, task_inertia)
    wrench = np.empty(6)
    for k in range(6):
        v = 0.0
        for c in range(dof):
            v += jac_tool[k, c] * qd[c]
        d = 2.0 * damping_ratio * np.sqrt(stiffness[k] * max(task_inertia[k, k], 0.0))
        wrench[k] = stiffness[k] * err_tool[k] - d * v
    tau = np.empty(dof)
    for c in range(dof):
        s = bias[c]
        for k in range(6):
            s += jac_tool[k, c] * wrench[k]
        tau[c] = s
    if posture[_USE_NULL] > 0.0:
        for i in range(dof):
            dn = 2.0 * null_damping_ratio * np.sqrt(null_stiffness * mass[i, i])
            tau0[i] = null_stiffness * (null_posture[i] - q[i]) - dn * qd[i]
        # tau0 minus what it would do to the TCP: J^T Lambda (J M^-1) tau0.
        for k in range(6):
            s = 0.0
            for c in range(dof):
                s += jac_m_inv[k, c] * tau0[c]
            jm_tau0[k] = s
        for k in range(6):
            s = 0.0
            for j in range(6):
                s += task_inertia[k, j] * jm_tau0[j]
            wrench[k] = s
        for c in range(dof):
            s = tau0[c]
            for k in range(6):
                s -= jac_tool[k, c] * wrench[k]
            tau[c] += s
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
