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
A-priori torque bounds (Property 11, eq. 29) and the gain conditions (32)-(33).

Everything here is computed from the configuration alone, before the robot
moves, using |tanh| <= 1, |sgn| <= 1 and the estimate boxes.
"""

import numpy as np

from .errors import ConfigError


def torque_bound_eq29(config):
    """
    Return the bound of eq. (29) on ||tau||, as printed (Euclidean norms).

    ||Y||_i-inf ||phi_bar|| + kp ||Y_J||_i-inf ||phi_bar_J|| + kv sqrt(n), with
    kp, kv the largest diagonal gains, phi_bar the component-wise max |phi|
    over the box, and Y_J = Y_J(q, Tanh(e)) so that ||xi|| <= sqrt(m).
    """
    model = config.model
    y_inf = model.Y_bound().sum(axis=1).max()
    y_j_inf = np.sqrt(model.m) * model.Y_J_bound().sum(axis=1).max()
    return float(y_inf * np.linalg.norm(config.phi_box.abs_max)
                 + config.kp.max() * y_j_inf * np.linalg.norm(config.phi_j_box.abs_max)
                 + config.kv.max() * np.sqrt(model.n))


def torque_bound_per_joint(config):
    """
    Return the per-joint bound tau_bar (n,) of docs/design.md, still guaranteed.

    |tau_i| <= sum_j |Y_ij|max phi_bar_j + ||Kp||_2 sum_k Y_J_bound_ik phi_bar_J,k + kv_i,
    since |Y_J(q, Kp Tanh(e))_ik| <= ||Kp Tanh(e)|| Y_J_bound_ik <= ||kp|| Y_J_bound_ik.
    Each entry is no larger than torque_bound_eq29 (term by term).
    """
    return bound_breakdown(config).total


class BoundBreakdown:
    """
    The per-joint bound of docs/design.md split into its parts, against the limits.

    tau_bar_i = gravity_i + friction_i + ||Kp|| kinematic_per_kp_i + kv_i, where
    gravity + friction = sum_j Y_bound_ij phi_bar_j is the dynamic part (the
    columns of phi named 'Fs..' are the friction ones, the rest gravity),
    kinematic_per_kp_i = sum_k Y_J_bound_ik phi_bar_J,k the kinematic part per
    unit of ||Kp||_2, and kv_i the damping part (docs/design.md, "The bound's
    parts").  ``limits`` (n,) is effort_limits, or None.
    """

    def __init__(self, config, kp=None, kv=None):
        model = config.model
        self.kp = np.asarray(config.kp if kp is None else kp, dtype=float)
        self.kv = np.asarray(config.kv if kv is None else kv, dtype=float)
        columns = model.Y_bound() * config.phi_box.abs_max
        self.friction = columns[:, model.friction_columns].sum(axis=1)
        self.gravity = model.gravity_bound(config.phi_box.abs_max)
        self.dynamic = self.gravity + self.friction
        self.kinematic_per_kp = model.Y_J_bound() @ config.phi_j_box.abs_max
        self.kp_norm = float(np.linalg.norm(self.kp))
        self.kinematic = self.kp_norm * self.kinematic_per_kp
        self.total = self.dynamic + self.kinematic + self.kv
        self.limits = config.effort_limits

    def over(self):
        """Return the indices of the joints whose bound exceeds its limit (none without limits)."""
        if self.limits is None:
            return np.zeros(0, dtype=int)
        return np.flatnonzero(self.total > self.limits)

    def kp_room(self):
        """Return limits - dynamic - kv (n,): what is left for the kinematic part."""
        return self.limits - self.dynamic - self.kv

    def kp_scale_max(self):
        """
        Return the largest s such that s Kp fits every limit with this kv (inf without limits).

        0 when the dynamic and damping parts alone reach a limit: no Kp > 0 fits.
        """
        if self.limits is None:
            return float('inf')
        room = self.kp_room()
        if np.any(room <= 0):
            return 0.0
        return float(self._scales().min())

    def _scales(self):
        room = self.kp_room()
        with np.errstate(divide='ignore'):
            return np.where(self.kinematic > 0, room / np.where(self.kinematic > 0,
                                                                self.kinematic, 1.0), np.inf)

    def limiting_joint(self):
        """Return the index of the joint that sets kp_scale_max (None without limits)."""
        return None if self.limits is None else int(np.argmin(self._scales()))

    def fixes(self):
        """Return one sentence per joint over its limit: the part that breaks it and the fix."""
        lines = []
        for i in self.over():
            lim = self.limits[i]
            head = (f'joint {i + 1}: bound {self.total[i]:.1f} N m > limit {lim:.1f} N m '
                    f'(dynamic {self.dynamic[i]:.1f} [gravity {self.gravity[i]:.1f}, friction '
                    f'{self.friction[i]:.1f}] + kinematic {self.kinematic[i]:.1f} '
                    f'[{self.kinematic_per_kp[i]:.4g} x ||Kp|| {self.kp_norm:.4g}] + '
                    f'damping kv {self.kv[i]:.1f})')
            if self.dynamic[i] + self.kv[i] >= lim:
                shrink = (lim - self.kv[i]) / self.dynamic[i] if self.dynamic[i] > 0 else 0.0
                lines.append(f'{head}: the dynamic part alone with kv needs '
                             f'{self.dynamic[i] + self.kv[i]:.1f} N m >= {lim:.1f} N m, so no '
                             f'Kp fits; narrow the phi box (|phi| to below {shrink:.3f} x its '
                             f'size; model urdf: mass_scale_upper) or raise effort_limits['
                             f'{i}] above {self.dynamic[i] + self.kv[i]:.1f}')
            else:
                room = lim - self.dynamic[i] - self.kv[i]
                lines.append(f'{head}: the kinematic part must stay below {room:.1f} N m, so '
                             f'scale kp by <= {room / self.kinematic[i]:.4f} (||Kp|| <= '
                             f'{room / self.kinematic_per_kp[i]:.4g}), or narrow the phi_j box')
        return lines

    def table(self, joint_names=None):
        """Return the breakdown as Markdown table rows (a header, then one row per joint)."""
        names = joint_names or [f'joint {i + 1}' for i in range(len(self.total))]
        rows = ['| joint | gravity | friction | kinematic per unit norm(Kp) | kinematic | '
                'damping kv | bound | limit | margin |',
                '|---|---|---|---|---|---|---|---|---|']
        for i, name in enumerate(names):
            lim = '' if self.limits is None else f'{self.limits[i]:.1f}'
            margin = '' if self.limits is None else f'{self.limits[i] - self.total[i]:+.1f}'
            rows.append(f'| {name} | {self.gravity[i]:.2f} | {self.friction[i]:.2f} | '
                        f'{self.kinematic_per_kp[i]:.4g} | {self.kinematic[i]:.2f} | '
                        f'{self.kv[i]:.2f} | {self.total[i]:.2f} | {lim} | {margin} |')
        return rows


def bound_breakdown(config, kp=None, kv=None):
    """Return the BoundBreakdown of ``config`` (optionally with other kp, kv)."""
    return BoundBreakdown(config, kp, kv)


def check_effort_limits(config, allow_exceed=False):
    """
    Raise ConfigError (effort_limits) if a per-joint bound exceeds ``config.effort_limits``.

    Returns the per-joint bound.  With ``allow_exceed`` the check only reports.
    The message is the breakdown of ``bound`` (BoundBreakdown.fixes), one line.
    """
    breakdown = bound_breakdown(config)
    if len(breakdown.over()) and not allow_exceed:
        raise ConfigError('effort_limits', 'the a-priori torque bound exceeds the limits; '
                          + '; '.join(breakdown.fixes()) + ' (or set allow_exceeding_limits; '
                          '`bound PARAMS.yaml` prints the breakdown)')
    return breakdown.total


def delta_2(config):
    """Return a bound on ||Jhat(q)||_i-inf over all q and the phi_J box (eq. 22)."""
    model = config.model
    jhat_entries = model.Y_J_bound() * config.phi_j_box.abs_max     # bounds |Jhat_li| summed
    return float(jhat_entries.sum())


def min_singular_near_setpoint(config, samples=64, seed=0):
    """
    Return min lambda_min(Jhat Jhat^T) near the setpoint over sampled phi_J_hat.

    For each sampled estimate in the box, the joint configuration that puts
    the *estimated* arm at x_d is found by damped least squares; lambda_min is
    evaluated there.  Sampled, hence an estimate, not a guarantee.
    """
    rng = np.random.default_rng(seed)
    model, box = config.model, config.phi_j_box
    corners = rng.uniform(box.lower, box.upper, size=(samples, model.p2))
    worst = np.inf
    for phi_j in np.vstack([box.lower, box.upper, corners]):
        if model.max_reach(phi_j) <= np.linalg.norm(config.setpoint):
            continue  # this estimate cannot reach x_d, so it has no configuration there
        q = inverse_kinematics(model, phi_j, config.setpoint, rng)
        jac = model.jacobian(q, phi_j)
        worst = min(worst, float(np.linalg.eigvalsh(jac @ jac.T)[0]))
    return worst


def inverse_kinematics(model, phi_j, x_target, rng, iters=200, damping=1e-3):
    """Damped-least-squares IK from a random start; returns q (n,)."""
    q = rng.uniform(-np.pi, np.pi, model.n)
    for _ in range(iters):
        err = x_target - model.forward_kinematics(q, phi_j)
        jac = model.jacobian(q, phi_j)
        q = q + jac.T @ np.linalg.solve(jac @ jac.T + damping * np.eye(model.m), err)
    return q


def gain_conditions(config, inertia_bounds=None):
    """
    Evaluate the sufficient conditions (32) and (33); report, do not enforce.

    inertia_bounds = (m1, m2) of eq. (4) when known (the true plant); without
    them only the parts of (33) that do not involve inertia are evaluated.
    """
    d2 = delta_2(config)
    lam = min_singular_near_setpoint(config)
    kp, kv = config.kp.min(), config.kv.max()
    report = {'delta_2': d2, 'lambda_min_JJt_near_setpoint': lam,
              'kp_required_eq32': kv * d2 / lam if lam > 0 else float('inf')}
    report['eq32_holds'] = bool(kp > report['kp_required_eq32'])
    eps_terms = [1.0 / (2 * d2)]
    if inertia_bounds is not None:
        m1, m2 = inertia_bounds
        eps_terms += [m1 / (2 * d2 * m2), kp / (2 * d2 * m2)]
    report['epsilon_max_eq33'] = float(min(eps_terms))
    report['eq33_uses_inertia'] = inertia_bounds is not None
    report['eq33_holds'] = bool(config.epsilon < report['epsilon_max_eq33'])
    return report
