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
The adaptive regulator of Dixon (2007): control law (11), adaptation (14)-(16).

Configuration (model, gains, boxes, setpoint) is the frozen
``RegulatorConfig``; what evolves (phi_hat, phi_J_hat) is ``Estimates``.
Signs and projection follow docs/design.md, "Adaptation signs and projection",
which corrects the misprinted table (16); a diagonal Kp acts in task space
(docs/design.md, "Diagonal Kp in task space").
"""

from dataclasses import dataclass, field, replace

import numpy as np

from .bounds import torque_bound_per_joint
from .errors import ConfigError, vector
from .models import RobotModel


@dataclass(frozen=True)
class Box:
    """Known bounds lower <= phi <= upper (eq. 7, Property 6).  Equal bounds mean known."""

    lower: np.ndarray
    upper: np.ndarray

    def clip(self, value):
        """Return ``value`` clipped into the box."""
        return np.minimum(np.maximum(value, self.lower), self.upper)   # np.clip, at half the cost

    def contains(self, value):
        """Whether every component of ``value`` lies in the box."""
        return bool(np.all((self.lower <= value) & (value <= self.upper)))

    @property
    def abs_max(self):
        """Component-wise max |phi| over the box."""
        return np.maximum(np.abs(self.lower), np.abs(self.upper))


def _box(prefix, lower, upper, initial, length):
    lower = vector(f'{prefix}_lower', lower, length)
    upper = vector(f'{prefix}_upper', upper, length)
    initial = vector(f'{prefix}_initial', initial, length)
    if np.any(lower > upper):
        raise ConfigError(f'{prefix}_lower', f'lower bound exceeds upper bound at index '
                          f'{int(np.argmax(lower > upper))}')
    if np.any((initial < lower) | (initial > upper)):
        raise ConfigError(f'{prefix}_initial', 'initial estimate lies outside its box')
    return Box(lower, upper), initial


def _setpoint(model, phi_j_box, value):
    setpoint = vector('setpoint', value, model.m)
    reach = model.max_reach(phi_j_box.abs_max)
    if np.linalg.norm(setpoint) >= reach:
        raise ConfigError('setpoint', f'|x_d| = {np.linalg.norm(setpoint):.4f} m is outside '
                          f'the reach {reach:.4f} m of the upper-bound lengths')
    return setpoint


@dataclass(frozen=True)
class RegulatorConfig:
    """
    Everything the law needs that does not change while it runs.

    kp (m,) and kv (n,) are the diagonals of Kp and Kv; gamma_dynamic (p,) and
    gamma_kinematic (p2,) the diagonals of Gamma0 and Gamma1; sign_smoothing is
    v_s in tanh(qdot / v_s), 0 for the exact sgn.
    """

    model: RobotModel
    setpoint: np.ndarray
    kp: np.ndarray
    kv: np.ndarray
    epsilon: float
    gamma_dynamic: np.ndarray
    gamma_kinematic: np.ndarray
    phi_box: Box
    phi_j_box: Box
    sign_smoothing: float = 0.0
    effort_limits: np.ndarray = field(default=None)

    def __post_init__(self):
        """Precompute the rows [1, kp] that turn Tanh(e) into both xi of the law."""
        object.__setattr__(self, '_xi_gains', np.stack([np.ones_like(self.kp), self.kp]))

    @classmethod
    def create(cls, model, *, setpoint, kp, kv, epsilon, gamma_dynamic, gamma_kinematic,
               phi_initial, phi_lower, phi_upper, phi_j_initial, phi_j_lower, phi_j_upper,
               sign_smoothing=0.0, effort_limits=None):
        """
        Validate every argument and return (config, initial Estimates).

        One keyword argument per controller parameter of the schema (params/schema.py),
        so that each error names the parameter a user wrote.  Raises ConfigError (a
        ValueError) naming the first bad parameter.
        """
        n, m = model.n, model.m
        phi_box, phi_hat = _box('phi', phi_lower, phi_upper, phi_initial, model.p)
        phi_j_box, phi_j_hat = _box('phi_j', phi_j_lower, phi_j_upper, phi_j_initial, model.p2)
        if not (np.isfinite(epsilon) and epsilon > 0):
            raise ConfigError('epsilon', f'must be > 0, got {epsilon}')
        if not (np.isfinite(sign_smoothing) and sign_smoothing >= 0):
            raise ConfigError('sign_smoothing', f'must be >= 0, got {sign_smoothing}')
        setpoint = _setpoint(model, phi_j_box, setpoint)
        limits = None if effort_limits is None else vector('effort_limits', effort_limits, n,
                                                           positive=True)
        config = cls(model=model, setpoint=setpoint,
                     kp=vector('kp', kp, m, positive=True),
                     kv=vector('kv', kv, n, positive=True),
                     epsilon=float(epsilon),
                     gamma_dynamic=vector('gamma_dynamic', gamma_dynamic, model.p, positive=True),
                     gamma_kinematic=vector('gamma_kinematic', gamma_kinematic, model.p2,
                                            positive=True),
                     phi_box=phi_box, phi_j_box=phi_j_box,
                     sign_smoothing=float(sign_smoothing), effort_limits=limits)
        return config, Estimates(phi_hat, phi_j_hat)

    def with_setpoint(self, setpoint):
        """Return a copy with a new x_d, validated like the original."""
        return replace(self, setpoint=_setpoint(self.model, self.phi_j_box, setpoint))


def check_estimates(config, estimates, parameter, what):
    """
    Raise ConfigError(parameter, ...) unless both estimates lie in their boxes.

    ``what`` says whose estimates they are (a file, the running controller).
    """
    for name, box, value in (('phi_hat', config.phi_box, estimates.phi_hat),
                             ('phi_j_hat', config.phi_j_box, estimates.phi_j_hat)):
        if value.shape != box.lower.shape or not box.contains(value):
            raise ConfigError(parameter, f'{what} {name} {np.round(value, 6).tolist()} does not '
                              f'fit its box [{box.lower.tolist()}, {box.upper.tolist()}]')


@dataclass
class Estimates:
    """The evolving state of the law: phi_hat (p,) and phi_J_hat (p2,)."""

    phi_hat: np.ndarray
    phi_j_hat: np.ndarray

    def copy(self):
        """Return an independent copy."""
        return Estimates(self.phi_hat.copy(), self.phi_j_hat.copy())


def _mv(matrix, vector):
    """Matrix-vector product over the last axes; leading (batch) axes broadcast."""
    return (matrix @ vector[..., None])[..., 0]


def _mtv(matrix, vector):
    """Transposed matrix-vector product over the last axes, batch axes broadcast."""
    return (vector[..., None, :] @ matrix)[..., 0, :]


def _regressors(config, q, qdot, x):
    """
    Return e, Y(q, qdot), Y_J(q, Tanh(e)) and Y_J(q, Kp Tanh(e)): all the law needs.

    Both Y_J come from one call, with the two xi stacked on a leading axis.
    """
    e = x - config.setpoint
    y_j = config.model.Y_J(q[..., None, :], np.tanh(e)[..., None, :] * config._xi_gains)
    return e, config.model.Y(q, qdot, config.sign_smoothing), y_j[..., 0, :, :], y_j[..., 1, :, :]


def _torque(config, est, qdot, y, y_j_kp):
    """Eq. (11): Y phi_hat - Y_J(q, Kp Tanh(e)) phi_J_hat - Kv Tanh(qdot)."""
    return _mv(y, est.phi_hat) - _mv(y_j_kp, est.phi_j_hat) - config.kv * np.tanh(qdot)


def _rates(config, est, qdot, y, y_j_tanh, y_j_kp):
    """Eq. (15) with the signs of docs/design.md (see adaptation_rates)."""
    jhat_t_tanh = _mv(y_j_tanh, est.phi_j_hat)
    omega_o = -config.gamma_dynamic * _mtv(y, qdot + config.epsilon * jhat_t_tanh)
    omega_1 = config.gamma_kinematic * _mtv(y_j_kp, qdot)
    return omega_o, omega_1


def _integrate(config, est, omega_o, omega_1, dt):
    """
    Eq. (14) with the corrected projection (16): one Euler step of dt, clipped into the box.

    The clip alone gives, bit for bit, the projection of docs/design.md followed
    by the clip (for dt >= 0): a component that (16) stops sits on a face with
    Omega pointing out, so the unprojected step leaves the box there and the clip
    puts it back on that face (test_regulator checks it against the table).
    """
    return Estimates(config.phi_box.clip(est.phi_hat + dt * omega_o),
                     config.phi_j_box.clip(est.phi_j_hat + dt * omega_1))


def control(config, est, q, qdot, x):
    """
    Return (tau, e) of eq. (11) with diagonal Kp in task space.

    tau = Y(q, qdot) phi_hat - Y_J(q, Kp Tanh(e)) phi_J_hat - Kv Tanh(qdot)
    where Y_J(q, Kp Tanh(e)) phi_J_hat = Jhat^T Kp Tanh(e), eq. (13).
    """
    e, y, _, y_j_kp = _regressors(config, q, qdot, x)
    return _torque(config, est, qdot, y, y_j_kp), e


def adaptation_rates(config, est, q, qdot, x):
    """
    Return (Omega_o, Omega_1) of eq. (15) with the signs derived in docs/design.md.

    Omega_o = -Gamma0 Y^T (qdot + eps Jhat^T Tanh(e))
    Omega_1 =  Gamma1 Y_J(q, Kp Tanh(e))^T qdot
    """
    _, y, y_j_tanh, y_j_kp = _regressors(config, q, qdot, x)
    return _rates(config, est, qdot, y, y_j_tanh, y_j_kp)


def adapt(config, est, q, qdot, x, dt):
    """Return the estimates advanced by dt with proj{Omega} (eq. 14, corrected 16)."""
    return _integrate(config, est, *adaptation_rates(config, est, q, qdot, x), dt)


def step(config, est, q, qdot, x, dt):
    """
    Return (estimates, tau, e): adapt over the elapsed dt, then apply eq. (11).

    The regressors are evaluated once for both.  Every argument may carry
    leading batch axes (N plants at once); dt may be 0 (first sample).
    """
    e, y, y_j_tanh, y_j_kp = _regressors(config, q, qdot, x)
    est = _integrate(config, est, *_rates(config, est, qdot, y, y_j_tanh, y_j_kp), dt)
    return est, _torque(config, est, qdot, y, y_j_kp), e


class DixonRegulator:
    """Stateful wrapper: one ``step`` per measurement, estimates carried across steps."""

    def __init__(self, config, estimates):
        self.config = config
        self.estimates = estimates.copy()

    def step(self, q, qdot, x, dt):
        """Adapt over the elapsed dt at the current sample, then return (tau, e)."""
        self.estimates, tau, e = step(self.config, self.estimates, q, qdot, x, dt)
        return tau, e

    def torque_bound(self):
        """Return the per-joint a-priori bound on |tau| (docs/design.md)."""
        return torque_bound_per_joint(self.config)


def lyapunov(config, est, q, qdot, x, mass, phi, phi_j):
    """
    Return V of eq. (35) with diagonal Kp (docs/design.md); needs the true plant.

    V = 1/2 qdot^T M qdot + eps Tanh(e)^T Jhat M qdot + sum_i kp_i ln cosh(e_i)
        + 1/2 phi_tilde^T Gamma0^-1 phi_tilde + 1/2 phi_tilde_J^T Gamma1^-1 phi_tilde_J
    """
    e = x - config.setpoint
    jhat_t_tanh = _mv(config.model.Y_J(q, np.tanh(e)), est.phi_j_hat)
    mq = _mv(mass, qdot)
    phi_t = phi - est.phi_hat
    phi_jt = phi_j - est.phi_j_hat
    # ln cosh(e) written to stay finite for large |e|.
    log_cosh = np.abs(e) + np.log1p(np.exp(-2 * np.abs(e))) - np.log(2.0)
    return ((0.5 * qdot + config.epsilon * jhat_t_tanh) * mq).sum(-1) \
        + (config.kp * log_cosh).sum(-1) \
        + 0.5 * (phi_t * phi_t / config.gamma_dynamic).sum(-1) \
        + 0.5 * (phi_jt * phi_jt / config.gamma_kinematic).sum(-1)
