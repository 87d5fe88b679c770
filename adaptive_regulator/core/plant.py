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
Analytic planar-arm plant for the reference simulation, eq. (2).

Links are uniform rods: centre of mass at mid-length, inertia m L^2 / 12
about it.  Gravity g acts along -y in the arm's plane (0 for a horizontal
arm).  The model is written from the links' energies (Lagrange's equations
in the absolute link angles), not from the controller's regressors, so tests
can compare the two.
"""

from dataclasses import dataclass

import numpy as np

FRICTION_MODELS = ('sign', 'tanh', 'stiction')


@dataclass(frozen=True)
class JointFriction:
    """The friction of a plant's joints alone, for arms whose body is not a PlanarPlant."""

    coulomb_friction: np.ndarray
    viscous_friction: np.ndarray
    friction_model: str = 'sign'
    friction_smoothing: float = 0.0

    @property
    def n(self):
        """Return the number of joints."""
        return len(self.coulomb_friction)

    def friction_torque(self, qdot):
        """Return the smooth or exact-sign friction torque (not used by 'stiction')."""
        return friction_torque(self, qdot)


@dataclass(frozen=True)
class UrdfPlant(JointFriction):
    """A URDF arm's plant: its friction here, its body in the file (M(q) from PyBullet)."""

    urdf_path: str = ''
    tip_link: str = ''
    tool_offset: tuple = (0.0, 0.0, 0.0)


def friction_torque(plant, qdot):
    """Return F_s sgn(qdot) (or F_s tanh(qdot / v_s)) + F_v qdot for ``plant``'s friction."""
    if plant.friction_model == 'tanh':
        sgn = np.tanh(qdot / plant.friction_smoothing)
    else:
        sgn = np.sign(qdot)
    return plant.coulomb_friction * sgn + plant.viscous_friction * qdot


@dataclass(frozen=True)
class PlanarPlant:
    """
    Physical parameters of a planar arm plus its friction model.

    friction_model: 'sign' (F_s sgn(qdot), sgn(0) = 0), 'tanh'
    (F_s tanh(qdot / friction_smoothing)) or 'stiction' (Coulomb friction as
    a bounded impulse that can hold a joint at rest, as a physics engine's
    friction constraint does).
    """

    link_lengths: np.ndarray
    link_masses: np.ndarray
    coulomb_friction: np.ndarray
    viscous_friction: np.ndarray
    gravity: float = 0.0
    friction_model: str = 'sign'
    friction_smoothing: float = 0.0

    def __post_init__(self):
        """Precompute the constant matrices of the chain's energies (see ``terms``)."""
        n = len(self.link_lengths)
        # lever[j, k]: lever arm of link k in the centre of mass of link j (k <= j).
        lever = np.tril(np.ones((n, n)), -1) * self.link_lengths + np.diag(self.link_lengths / 2)
        chain = np.tril(np.ones((n, n)))             # chain[j, i] = 1 for i <= j
        inertia = self.link_masses * self.link_lengths ** 2 / 12.0
        object.__setattr__(self, '_moves', chain.T)  # moves[i, k] = 1 for k >= i
        object.__setattr__(self, '_rot_inertia', (chain.T * inertia) @ chain)
        object.__setattr__(self, '_mass_lever', lever.T @ (self.link_masses[:, None] * lever))
        object.__setattr__(self, '_gravity_lever', self.gravity * (self.link_masses @ lever))

    @property
    def n(self):
        """Return the number of joints."""
        return len(self.link_lengths)

    def terms(self, q, qdot):
        """
        Return (M(q), V_m(q, qdot) qdot + G(q)) from the links' energies in absolute angles.

        With s = cumsum(q) the absolute link angles, the centre of mass of link j
        is at sum_k lever[j, k] [cos s_k, sin s_k], so the kinetic energy of the
        translations is 1/2 sum_kl A[k, l] cos(s_k - s_l) sdot_k sdot_l with
        A = lever^T diag(m) lever.  Lagrange's equations in s give the torques
        (A * C) sddot + (A * S) sdot^2 + g (lever^T m) * cos(s), with C[k, l] =
        cos(s_k - s_l), S[k, l] = sin(s_k - s_l) and * element-wise; joint i
        carries those of the links k >= i (moves).  The rotational part of M is
        constant for a planar chain.
        """
        s, sdot = np.add.accumulate(q), np.add.accumulate(qdot)   # np.cumsum, cheaper
        diff = s[:, None] - s                        # diff[k, l] = s_k - s_l
        torque = (self._mass_lever * np.sin(diff)) @ sdot ** 2 + self._gravity_lever * np.cos(s)
        mass = self._moves @ (self._mass_lever * np.cos(diff)) @ self._moves.T
        return mass + self._rot_inertia, self._moves @ torque

    def mass_matrix(self, q):
        """Return M(q)."""
        return self.terms(q, np.zeros(self.n))[0]

    def gravity_torque(self, q):
        """Return G(q) = sum_j m_j g J_v,j^T e_y."""
        return self.terms(q, np.zeros(self.n))[1]

    def friction_torque(self, qdot):
        """Return the smooth or exact-sign friction torque (not used by 'stiction')."""
        return friction_torque(self, qdot)

    def true_phi(self, model):
        """Return the true (phi, phi_J) in the layout of a PlanarArm ``model``."""
        masses = self.link_masses
        tail = np.concatenate([np.cumsum(masses[::-1])[::-1][1:], [0.0]])
        theta = self.link_lengths * (masses / 2 + tail)
        phi = np.concatenate([theta, self.coulomb_friction]) if model.gravity \
            else np.array(self.coulomb_friction, dtype=float)
        return phi, np.array(self.link_lengths, dtype=float)

    def step(self, q, qdot, tau, dt, terms=None):
        """
        Advance one semi-implicit Euler step; return the new (q, qdot).

        ``terms`` may pass in (M, bias) already computed for this state.
        """
        mass, bias = terms if terms is not None else self.terms(q, qdot)
        if self.friction_model == 'stiction':
            free = qdot + dt * np.linalg.solve(mass, tau - bias - self.viscous_friction * qdot)
            qdot = self._stick(free, np.linalg.inv(mass), dt)
        else:
            qdot = qdot + dt * np.linalg.solve(mass, tau - bias - self.friction_torque(qdot))
        return q + dt * qdot, qdot

    def _stick(self, free, m_inv, dt, sweeps=30):
        """
        Apply the friction impulses |p_i| <= F_s,i dt that oppose motion (Gauss-Seidel).

        Each joint's impulse is the one that would stop it, clipped to what
        the friction can hold, so a joint sticks exactly when it can.
        """
        limit = self.coulomb_friction * dt
        impulse = np.zeros(self.n)
        for _ in range(sweeps):
            before = impulse.copy()
            for i in range(self.n):
                vel = free[i] - m_inv[i] @ impulse
                impulse[i] = np.clip(impulse[i] + vel / m_inv[i, i], -limit[i], limit[i])
            if np.array_equal(impulse, before):
                break
        qdot = free - m_inv @ impulse
        # Joints whose friction is not saturated are held: zero, not round-off.
        qdot[np.abs(impulse) < limit] = 0.0
        return qdot
