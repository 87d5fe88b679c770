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
    model = config.model
    dynamic = model.Y_bound() @ config.phi_box.abs_max
    kinematic = np.linalg.norm(config.kp) * (model.Y_J_bound() @ config.phi_j_box.abs_max)
    return dynamic + kinematic + config.kv


def check_effort_limits(config, allow_exceed=False):
    """
    Raise ConfigError (effort_limits) if a per-joint bound exceeds ``config.effort_limits``.

    Returns the per-joint bound.  With ``allow_exceed`` the check only reports.
    """
    bound = torque_bound_per_joint(config)
    limits = config.effort_limits
    if limits is not None and not allow_exceed and np.any(bound > limits):
        over = [f'joint {i}: bound {b:.2f} N m > limit {lim:.2f} N m'
                for i, (b, lim) in enumerate(zip(bound, limits)) if b > lim]
        raise ConfigError('effort_limits', 'the a-priori torque bound exceeds the limits ('
                          + '; '.join(over) + '); lower kp or kv, tighten the boxes, or set '
                          'allow_exceeding_limits')
    return bound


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
