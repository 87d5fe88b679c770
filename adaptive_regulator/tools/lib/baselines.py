# Copyright 2026 The adaptive_regulator developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Controllers a user would pick instead of the adaptive law, behind its interface.

Each has ``step(q, qdot, x, dt) -> (tau, e)`` and ``torque_bound()`` (the
per-joint a-priori bound on |tau|, or None), as ``regulator.DixonRegulator``.
"""

from dataclasses import replace

import numpy as np

from ...core.bounds import inverse_kinematics, torque_bound_per_joint
from ...core.errors import ConfigError
from ...core.models import PlanarArm
from ...core.regulator import Box, control, Estimates


class StaticJacobian:
    """
    Eq. (11) with adaptation off: a fixed best-guess Jacobian and friction estimate.

    tau = Y(q, qdot) phi_hat - Jhat^T(q) Kp Tanh(e) - Kv Tanh(qdot) with phi_hat,
    phi_J_hat held at their initial values: the approximate-Jacobian setpoint
    controller of Cheah et al.
    """

    def __init__(self, config, estimates):
        self.config = config
        self.estimates = estimates.copy()

    def step(self, q, qdot, x, dt):
        """Return (tau, e) of the core law (11); dt is unused, nothing adapts."""
        return control(self.config, self.estimates, q, qdot, x)

    def torque_bound(self):
        """Return the per-joint bound (docs/design.md), boxes shrunk to the held estimates."""
        est = self.estimates
        held = replace(self.config, phi_box=Box(est.phi_hat, est.phi_hat),
                       phi_j_box=Box(est.phi_j_hat, est.phi_j_hat))
        return torque_bound_per_joint(held)


class KnownModel(StaticJacobian):
    """
    The ideal: a saturated transpose-Jacobian PD with the exact model.

    tau = Y(q, qdot) phi - J^T(q; phi_J) Kp Tanh(e) - Kv Tanh(qdot) with the
    plant's true phi (exact Coulomb compensation) and phi_J: eq. (11) at zero
    estimation error.
    """

    def __init__(self, config, plant):
        if np.any(plant.viscous_friction):
            raise ConfigError('viscous_friction', 'Y has no viscous columns to compensate it: '
                              'set viscous_friction 0 for the known-model baseline')
        super().__init__(config, Estimates(*plant.true_phi(config.model)))


class DataSheetPD:
    """
    Joint-space saturated PD toward the inverse kinematics of the data-sheet lengths.

    tau = -Kq Tanh(q - q_d) - Kv Tanh(qdot), q_d = IK(x_d; L_nominal) on the
    branch closest to q(0).  Kq = diag(J^T Kp J) at q_d with the nominal J: the
    joint stiffness the task-space law (11) has at the goal.  The camera is not
    used: e is computed for the report only.
    """

    def __init__(self, config, lengths, q0, starts=8, seed=0):
        arm = PlanarArm(config.model.n)
        lengths = np.asarray(lengths, dtype=float)
        q0 = np.asarray(q0, dtype=float)
        rng = np.random.default_rng(seed)
        branches = []
        for _ in range(starts):
            q = inverse_kinematics(arm, lengths, config.setpoint, rng)
            if np.linalg.norm(arm.forward_kinematics(q, lengths) - config.setpoint) < 1e-9:
                branches.append(q0 + np.angle(np.exp(1j * (q - q0))))  # nearest 2 pi copy
        if not branches:
            raise ConfigError('setpoint', f'out of reach of the data-sheet lengths {lengths}: '
                              'choose an x_d inside their workspace')
        self.q_d = min(branches, key=lambda q: np.linalg.norm(q - q0))
        jac = arm.jacobian(self.q_d, lengths)
        self.kq = np.diag(jac.T @ np.diag(config.kp) @ jac).copy()
        self.kv = config.kv
        self.setpoint = config.setpoint

    def step(self, q, qdot, x, dt):
        """Return (tau, e); tau does not depend on x."""
        tau = -self.kq * np.tanh(q - self.q_d) - self.kv * np.tanh(qdot)
        return tau, x - self.setpoint

    def torque_bound(self):
        """Return Kq + Kv, the sum of the saturations."""
        return self.kq + self.kv
