"""The robot's own controllers, written once over an engine adapter.

The real iiwa runs joint-position and Cartesian-impedance control inside its cabinet
and a client streams setpoints; this mirrors that. The control law runs at physics rate
inside :class:`insertion_envs.env.Env`; the harness only sends setpoints.

An adapter supplies, for the current state: the pose of the point the impedance acts
at (the compliance centre: the peg tip, or a point above it on the tool axis) and its
6 x n Jacobian (linear rows first, world frame), the joint-space mass matrix and the bias
forces (gravity and Coriolis, including the peg's load).

The impedance law runs as a compiled kernel (:mod:`insertion_envs.impedance`);
:meth:`Controller.reference_impedance` is the same law in numpy, kept as its reference.
"""

import copy

import numpy as np

from .errors import ConfigError
from .impedance import _K, _P, _R, impedance_torque, pack_pose_command, pack_posture, workspace
from .transforms import rotation_log

JOINT_POSITION = "joint_position"
CARTESIAN_IMPEDANCE = "cartesian_impedance"
MODES = (JOINT_POSITION, CARTESIAN_IMPEDANCE)


class Controller:
    def __init__(self, adapter, torque_limits, null_stiffness, null_damping_ratio, joint_stiffness,
                 compliance_centre=0.0):
        self.adapter = adapter
        # The impedance acts this far above the tip on the tool axis (m): the adapter's
        # ``law_pose`` is there, and each tip target is moved there with it.
        self.compliance_centre = float(compliance_centre)
        self.torque_limits = np.asarray(torque_limits, dtype=float)
        self.null_stiffness = float(null_stiffness)
        self.null_damping_ratio = float(null_damping_ratio)
        self.joint_stiffness = np.asarray(joint_stiffness, dtype=float)
        self.mode = None
        self.stiffness, self._stiffness_given = None, None
        self.null_posture = None  # a property: packs the kernel's posture vector
        self._workspace = workspace(adapter.dof)

    def set_command(self, mode, target, stiffness, damping_ratio):
        if mode not in MODES:
            raise ConfigError(f"command.mode: {mode!r} is not one of {', '.join(MODES)}")
        self.mode = mode
        self.damping_ratio = float(damping_ratio)
        if mode == JOINT_POSITION:
            self.q_target = np.asarray(target, dtype=float)
            if self.q_target.shape != (self.adapter.dof,):
                raise ConfigError(f"command.target: joint_position needs {self.adapter.dof} angles")
        else:
            given = list(stiffness)
            if given != self._stiffness_given:  # checked once while it stays the same
                checked = np.array(given, dtype=float)
                if checked.shape != (6,) or not checked.min() >= 0:  # NaN fails too
                    raise ConfigError("command.stiffness: six non-negative values (N/m x3, N m/rad x3)")
                self.stiffness, self._stiffness_given = checked, given
                self._stiffness_floats = checked.tolist()
            self._command = pack_pose_command(target, self._stiffness_floats, self.damping_ratio)
            if self.compliance_centre != 0.0:
                # The target's tool axis is the third column of its row-major rotation.
                self._command[_P:_R] += self.compliance_centre * self._command[_R + 2:_K:3]

    @property
    def p_target(self):
        """The Cartesian target's position (base frame, m), from the packed command."""
        return self._command[_P:_R].copy()

    @property
    def r_target(self):
        """The Cartesian target's rotation matrix, from the packed command."""
        return self._command[_R:_K].reshape(3, 3).copy()

    @property
    def null_posture(self):
        return self._null_posture

    @null_posture.setter
    def null_posture(self, posture):
        self._null_posture = None if posture is None else np.array(posture, dtype=float)
        self._posture = pack_posture(
            self._null_posture, self.null_stiffness, self.null_damping_ratio, self.torque_limits
        )

    def snapshot(self):
        """The command and posture state (copies), for :meth:`restore`; the adapter and
        the scratch workspace are shared."""
        return {k: copy.copy(v) for k, v in vars(self).items() if k not in ("adapter", "_workspace")}

    def restore(self, snapshot):
        vars(self).update({k: copy.copy(v) for k, v in snapshot.items()})

    def law_inputs(self):
        """``(command, posture, workspace)`` of the impedance law, for an adapter that runs
        the law inside its own step loop; None in joint-position mode."""
        if self.mode != CARTESIAN_IMPEDANCE:
            return None
        return self._command, self._posture, self._workspace

    def torque(self):
        a = self.adapter
        if self.mode == JOINT_POSITION:
            q, qd, m = a.q(), a.qd(), a.mass_matrix()
            kd = 2.0 * self.damping_ratio * np.sqrt(self.joint_stiffness * np.diag(m))
            tau = self.joint_stiffness * (self.q_target - q) - kd * qd + a.bias_forces()
            return np.clip(tau, -self.torque_limits, self.torque_limits)
        return impedance_torque(*a.control_inputs(), self._command, self._posture, self._workspace)

    def reference_torque(self):
        """The impedance law in numpy at the adapter's current state (tests)."""
        a = self.adapter
        q, qd = a.q(), a.qd()
        tau = self.reference_impedance(q, qd, a.mass_matrix(), a.bias_forces())
        return np.clip(tau, -self.torque_limits, self.torque_limits)

    def reference_impedance(self, q, qd, m, bias):
        p, r = self.adapter.law_pose()
        jac = self.adapter.law_jacobian()
        # Errors and velocities in the tool frame, where the stiffness is specified (as
        # on the iiwa's Cartesian impedance controller).
        rot6 = np.zeros((6, 6))
        rot6[:3, :3] = r
        rot6[3:, 3:] = r
        err_world = np.concatenate([self.p_target - p, rotation_log(self.r_target @ r.T)])
        err_tool = rot6.T @ err_world
        jac_tool = rot6.T @ jac
        vel_tool = jac_tool @ qd
        m_inv_jt = np.linalg.solve(m, jac_tool.T)
        task_inertia = np.linalg.inv(jac_tool @ m_inv_jt)
        damping = 2.0 * self.damping_ratio * np.sqrt(self.stiffness * np.maximum(np.diag(task_inertia), 0.0))
        wrench_tool = self.stiffness * err_tool - damping * vel_tool
        tau = jac_tool.T @ wrench_tool + bias
        if self.null_posture is not None:
            kn = self.null_stiffness
            dn = 2.0 * self.null_damping_ratio * np.sqrt(kn * np.diag(m))
            tau0 = kn * (self.null_posture - q) - dn * qd
            # Dynamically consistent null space: tau0 minus what it would do to the TCP.
            tau = tau + tau0 - jac_tool.T @ (task_inertia @ (m_inv_jt.T @ tau0))
        return tau
