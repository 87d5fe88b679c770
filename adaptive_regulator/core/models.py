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
Robot models: forward kinematics and the two regressors of the paper.

A model describes the *structure* the controller knows: which functions of
q multiply the uncertain parameters.  The parameters themselves (phi, phi_J)
are passed in, so one model serves both the true plant and its estimate.

Shapes: q, qdot (..., n); xi, x (..., m); Y (..., n, p); Y_J (..., n, p2).
Leading dimensions broadcast, so the same code runs one arm or a batch.
"""

from abc import ABC, abstractmethod

import numpy as np

from .errors import ConfigError


def signum(v, v_s=0.0):
    """Return sgn(v) (v_s == 0, with sgn(0) = 0) or its smooth form tanh(v / v_s)."""
    if v_s > 0.0:
        return np.tanh(v / v_s)
    return np.sign(v)


class RobotModel(ABC):
    """
    Kinematic and dynamic structure of a revolute arm (Properties 3 and 6).

    Subclasses set ``n`` (joints), ``m`` (task dimensions), ``phi_names`` and
    ``phi_j_names``, and implement the abstract methods.
    """

    n: int
    m: int
    phi_names: tuple
    phi_j_names: tuple

    @property
    def p(self):
        """Return the number p of dynamic parameters phi (eq. 6)."""
        return len(self.phi_names)

    @property
    def friction_columns(self):
        """Return the mask (p,) of phi's static-friction entries, those named 'Fs..' (eq. 6)."""
        return np.array([name.startswith('Fs') for name in self.phi_names], dtype=bool)

    @property
    def p2(self):
        """Return the number p2 of kinematic parameters phi_J (Property 6)."""
        return len(self.phi_j_names)

    @abstractmethod
    def forward_kinematics(self, q, phi_j):
        """Task-space position x = h(q; phi_J), eq. (3)."""

    @abstractmethod
    def Y_J(self, q, xi):  # noqa: N802 (the paper's symbol)
        """Return the kinematic regressor, with Y_J @ phi_J == J(q)^T xi (Property 6)."""

    @abstractmethod
    def Y(self, q, qdot, v_s=0.0):  # noqa: N802 (the paper's symbol)
        """Return the dynamic regressor, with Y @ phi == G(q) + F_s sgn(qdot), eq. (6)."""

    @abstractmethod
    def Y_bound(self):  # noqa: N802
        """Entry-wise bound on |Y_ij(q, qdot)| over all q and qdot, shape (n, p)."""

    def gravity_bound(self, phi_abs):
        """
        Return a bound (n,) on the gravity torque over all q and all |phi| <= phi_abs.

        The triangle inequality on Y_bound: sum_j Y_bound_ij phi_abs_j over the columns
        not named 'Fs..' (docs/design.md, "The bound's parts").
        """
        gravity = ~self.friction_columns
        return self.Y_bound()[:, gravity] @ np.asarray(phi_abs, dtype=float)[gravity]

    @abstractmethod
    def Y_J_bound(self):  # noqa: N802
        """
        Bound on the Euclidean norm over l of Y_J(q, e_l)[i, k], shape (n, p2).

        e_l is the l-th unit task vector.  It bounds |Y_J(q, xi)[i, k]| by
        ||xi|| * Y_J_bound[i, k] (Cauchy-Schwarz), for every q.
        """

    @abstractmethod
    def max_reach(self, phi_j_abs):
        """Upper bound on ||h(q; phi_J)|| over all q and all |phi_J| <= phi_j_abs."""

    @abstractmethod
    def chain_points(self, q, phi_j):
        """Return the base, joint and end-effector points (k, m) of the arm phi_J defines."""

    def jacobian(self, q, phi_j):
        """Return J(q) (..., m, n), rebuilt from Y_J: column l of J^T is Y_J(q, e_l) phi_J."""
        eye = np.eye(self.m)
        cols = [self.Y_J(q, unit) @ phi_j for unit in eye]
        return np.stack(cols, axis=-2)


class PlanarArm(RobotModel):
    """
    Planar n-link arm; the task space is the end-effector (x, y) in the arm's plane.

    phi_J = [L_1 .. L_n], the link lengths (the last one includes the tool).
    phi = [theta_1 .. theta_n, Fs_1 .. Fs_n] when gravity acts in the plane
    (theta_k is the first mass moment of links k..n about joint k), else
    phi = [Fs_1 .. Fs_n].  Gravity g points along -y.
    """

    def __init__(self, n, gravity=0.0):
        if int(n) < 1:
            raise ConfigError('joints', 'a planar arm needs at least one joint')
        self.n = int(n)
        self.m = 2
        self.gravity = float(gravity)
        self.phi_j_names = tuple(f'L{k + 1}' for k in range(self.n))
        friction = tuple(f'Fs{k + 1}' for k in range(self.n))
        moments = tuple(f'theta{k + 1}' for k in range(self.n)) if self.gravity else ()
        self.phi_names = moments + friction
        # upper[i, j] = 1 where link j moves with joint i (j >= i).
        self._upper = np.triu(np.ones((self.n, self.n)))
        self._eye = np.eye(self.n)

    def _angles(self, q):
        s = np.cumsum(q, axis=-1)
        return np.sin(s), np.cos(s)

    def forward_kinematics(self, q, phi_j):
        """Return h(q; L) = sum_j L_j [cos s_j, sin s_j], s_j = q_1 + .. + q_j."""
        sin, cos = self._angles(q)
        return np.stack([(cos * phi_j).sum(-1), (sin * phi_j).sum(-1)], axis=-1)

    def chain_points(self, q, phi_j):
        """Return [0, L_1 u_1, L_1 u_1 + L_2 u_2, ...], u_j = [cos s_j, sin s_j]."""
        sin, cos = self._angles(np.asarray(q, dtype=float))
        return self._cumulate(np.stack([cos * phi_j, sin * phi_j], axis=-1))

    @staticmethod
    def _cumulate(links):
        """Return the points reached by the link vectors ``links`` (n, 2), from the base."""
        return np.concatenate([np.zeros((1, 2)), np.cumsum(links, axis=0)])

    def Y_J(self, q, xi):  # noqa: N802
        """Y_J[i, j] = [j >= i] (-sin s_j xi_1 + cos s_j xi_2), eq. (50) in general form."""
        xi = np.asarray(xi, dtype=float)
        sin, cos = self._angles(q)
        row = -sin * xi[..., :1] + cos * xi[..., 1:2]
        return self._upper * row[..., None, :]

    def Y(self, q, qdot, v_s=0.0):  # noqa: N802
        """Gravity columns g cos(s_k) for k >= i, then diagonal sgn(qdot_i) columns."""
        friction = signum(np.asarray(qdot, dtype=float), v_s)[..., None] * self._eye
        if not self.gravity:
            return friction
        _, cos = self._angles(q)
        grav = self.gravity * self._upper * cos[..., None, :]
        return np.concatenate([grav, friction], axis=-1)

    def Y_bound(self):  # noqa: N802
        """|g cos| <= g on the gravity columns; |sgn| <= 1 on the friction ones."""
        friction = np.eye(self.n)
        if not self.gravity:
            return friction
        return np.concatenate([abs(self.gravity) * self._upper, friction], axis=-1)

    def Y_J_bound(self):  # noqa: N802
        """||(-sin s_j, cos s_j)|| = 1 wherever link j moves with joint i."""
        return self._upper.copy()

    def max_reach(self, phi_j_abs):
        """Reach of the longest admissible arm: sum of the largest lengths."""
        return float(np.sum(np.abs(phi_j_abs)))


class TwoLinkArm(PlanarArm):
    """
    The horizontal two-link arm of Sec. V: phi_J = [L1, L2], phi = [Fs1, Fs2].

    Written out in the closed form of eq. (50), so it doubles as a check on
    the general PlanarArm.
    """

    def __init__(self):
        super().__init__(2, gravity=0.0)

    def forward_kinematics(self, q, phi_j):
        """Return x = [L1 c1 + L2 c12, L1 s1 + L2 s12]."""
        q1, q12 = q[..., 0], q[..., 0] + q[..., 1]
        l1, l2 = phi_j[..., 0], phi_j[..., 1]
        x1 = l1 * np.cos(q1) + l2 * np.cos(q12)
        x = np.empty(x1.shape + (2,))
        x[..., 0] = x1
        x[..., 1] = l1 * np.sin(q1) + l2 * np.sin(q12)
        return x

    def Y_J(self, q, xi):  # noqa: N802
        """J^T xi from eq. (50), split into the L1 and L2 columns: [[a, b], [0, b]]."""
        xi = np.asarray(xi, dtype=float)
        q1, q12 = q[..., 0], q[..., 0] + q[..., 1]
        a = np.cos(q1) * xi[..., 1] - np.sin(q1) * xi[..., 0]
        b = np.cos(q12) * xi[..., 1] - np.sin(q12) * xi[..., 0]
        out = np.zeros(b.shape + (2, 2))
        out[..., 0, 0] = a
        out[..., 0, 1] = out[..., 1, 1] = b
        return out


class RotatedPlanarArm(PlanarArm):
    """
    Planar arm seen by a camera turned by an unknown angle th about its viewing axis.

    x = R(th) h(q; L) = sum_j [a_j cos s_j - b_j sin s_j, a_j sin s_j + b_j cos s_j]
    with phi_J = [a_1 .. a_n, b_1 .. b_n], a_j = L_j cos th and b_j = L_j sin th:
    still linear in phi_J (Property 6), with p2 = 2n.  The dynamics (Y) are the arm's.
    """

    def __init__(self, n, gravity=0.0):
        super().__init__(n, gravity)
        self.phi_j_names = (tuple(f'a{k + 1}' for k in range(self.n))
                            + tuple(f'b{k + 1}' for k in range(self.n)))

    @staticmethod
    def rotated(lengths, theta):
        """Return phi_J = [L cos th, L sin th] for link lengths L and camera angle th."""
        lengths = np.asarray(lengths, dtype=float)
        return np.concatenate([lengths * np.cos(theta), lengths * np.sin(theta)], axis=-1)

    def forward_kinematics(self, q, phi_j):
        """Return x = R(th) h(q; L), written in a_j and b_j."""
        sin, cos = self._angles(q)
        a, b = phi_j[..., :self.n], phi_j[..., self.n:]
        return np.stack([(a * cos - b * sin).sum(-1), (a * sin + b * cos).sum(-1)], axis=-1)

    def chain_points(self, q, phi_j):
        """Return the points of the arm as the camera sees it, link by link."""
        sin, cos = self._angles(np.asarray(q, dtype=float))
        a, b = phi_j[:self.n], phi_j[self.n:]
        return self._cumulate(np.stack([a * cos - b * sin, a * sin + b * cos], axis=-1))

    def Y_J(self, q, xi):  # noqa: N802
        """Return Y_J: the a columns of PlanarArm, b columns [j >= i] (-cos s_j, -sin s_j) xi."""
        xi = np.asarray(xi, dtype=float)
        sin, cos = self._angles(q)
        row_a = -sin * xi[..., :1] + cos * xi[..., 1:2]
        row_b = -cos * xi[..., :1] - sin * xi[..., 1:2]
        return np.concatenate([self._upper * row_a[..., None, :],
                               self._upper * row_b[..., None, :]], axis=-1)

    def Y_J_bound(self):  # noqa: N802
        """Both (-sin s_j, cos s_j) and (-cos s_j, -sin s_j) have unit norm."""
        return np.concatenate([self._upper, self._upper], axis=-1)

    def max_reach(self, phi_j_abs):
        """Return sum_j hypot(a_j, b_j): the reach for all |phi_J| <= phi_j_abs."""
        upper = np.abs(np.asarray(phi_j_abs, dtype=float))
        return float(np.hypot(upper[:self.n], upper[self.n:]).sum())


def build_model(name, n, gravity=0.0):
    """Build a model from its configuration name ('two_link' or 'planar')."""
    if name == 'two_link':
        if n != 2 or gravity:
            raise ConfigError('model', "'two_link' is the horizontal 2-joint arm of Sec. V; "
                              "use model 'planar' for other arms")
        return TwoLinkArm()
    if name == 'planar':
        return PlanarArm(n, gravity)
    raise ConfigError('model', f"unknown model '{name}' (expected 'two_link' or 'planar')")
