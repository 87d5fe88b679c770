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

"""The law, the projection and the a-priori bound: invariants and closed-form cases."""

from adaptive_regulator.core.bounds import (check_effort_limits, gain_conditions,
                                            torque_bound_eq29, torque_bound_per_joint)
from adaptive_regulator.core.errors import ConfigError
from adaptive_regulator.core.models import PlanarArm, TwoLinkArm
from adaptive_regulator.core.regulator import (adapt, adaptation_rates, control, Estimates,
                                               RegulatorConfig, step)
import numpy as np
import pytest


def make_config(model, rng):
    """Random valid configuration for ``model`` with random boxes around random estimates."""
    lower = rng.uniform(0.0, 1.0, model.p)
    lower_j = rng.uniform(0.1, 1.0, model.p2)
    upper_j = lower_j + rng.uniform(0.0, 1.0, model.p2)
    return RegulatorConfig.create(
        model, setpoint=np.full(model.m, 0.1), kp=rng.uniform(1, 100, model.m),
        kv=rng.uniform(0.1, 5, model.n), epsilon=0.01,
        gamma_dynamic=rng.uniform(0.01, 1, model.p),
        gamma_kinematic=rng.uniform(0.01, 1, model.p2),
        phi_initial=lower, phi_lower=lower, phi_upper=lower + 1.0,
        phi_j_initial=lower_j, phi_j_lower=lower_j, phi_j_upper=upper_j)


def projection_16(box, estimate, omega):
    """Return proj{Omega} as corrected in docs/design.md: stop only motion leaving the box."""
    blocked = (((estimate >= box.upper) & (omega > 0))
               | ((estimate <= box.lower) & (omega < 0)))
    return np.where(blocked, 0.0, omega)


def test_adapt_is_the_projected_euler_step_then_clip():
    """Adapt's clip alone equals Euler with proj (16), then clip, bit for bit, faces included."""
    rng = np.random.default_rng(10)
    model = PlanarArm(3, gravity=9.81)
    config, _ = make_config(model, rng)
    on_face = 0
    for _ in range(2000):
        est = Estimates(*(np.where(rng.random(box.lower.size) < 0.3,
                                   rng.choice([box.lower, box.upper]),
                                   rng.uniform(box.lower, box.upper))
                          for box in (config.phi_box, config.phi_j_box)))
        q, qdot = rng.uniform(-np.pi, np.pi, 3), rng.normal(scale=5.0, size=3)
        x, dt = rng.normal(size=2), rng.choice([0.0, rng.uniform(0, 0.5)])
        omega_o, omega_1 = adaptation_rates(config, est, q, qdot, x)
        new = adapt(config, est, q, qdot, x, dt)
        for box, old, omega, value in ((config.phi_box, est.phi_hat, omega_o, new.phi_hat),
                                       (config.phi_j_box, est.phi_j_hat, omega_1,
                                        new.phi_j_hat)):
            projected = projection_16(box, old, omega)
            np.testing.assert_array_equal(value, box.clip(old + dt * projected))
            on_face += int(np.any(projected != omega))
    assert on_face > 100     # the projection did stop components in many of the cases


def test_no_sequence_of_omega_leaves_the_box():
    rng = np.random.default_rng(6)
    model = PlanarArm(3, gravity=9.81)
    config, est = make_config(model, rng)
    for _ in range(2000):
        q, qdot = rng.uniform(-np.pi, np.pi, 3), rng.normal(scale=5.0, size=3)
        est = adapt(config, est, q, qdot, rng.normal(size=2), dt=rng.uniform(0, 0.5))
        assert config.phi_box.contains(est.phi_hat)
        assert config.phi_j_box.contains(est.phi_j_hat)


def test_equal_bounds_keep_a_known_parameter_fixed():
    model = TwoLinkArm()
    config, est = RegulatorConfig.create(
        model, setpoint=[1.0, 0.5], kp=[10, 10], kv=[1, 1], epsilon=0.01,
        gamma_dynamic=[1, 1], gamma_kinematic=[1, 1], phi_initial=[0.2, 0.2],
        phi_lower=[0.2, 0.0], phi_upper=[0.2, 1.0], phi_j_initial=[1.0, 0.8],
        phi_j_lower=[1.0, 0.1], phi_j_upper=[1.0, 2.0])
    rng = np.random.default_rng(7)
    for _ in range(200):
        est = adapt(config, est, rng.normal(size=2), rng.normal(size=2), rng.normal(size=2), 0.1)
    assert est.phi_hat[0] == 0.2 and est.phi_j_hat[0] == 1.0


def test_control_law_closed_form_two_link():
    """Eq. (11) written out by hand for the two-link arm."""
    model = TwoLinkArm()
    config, _ = RegulatorConfig.create(
        model, setpoint=[2.0, 0.3], kp=[120, 80], kv=[1.0, 2.0], epsilon=0.005,
        gamma_dynamic=[0.35, 0.025], gamma_kinematic=[0.015, 0.0015], phi_initial=[0.1, 0.04],
        phi_lower=[0, 0], phi_upper=[1, 1], phi_j_initial=[1.5, 0.7], phi_j_lower=[0.1, 0.1],
        phi_j_upper=[2, 1])
    est = Estimates(np.array([0.3, 0.1]), np.array([1.6, 0.9]))
    q, qdot, x = np.array([0.4, -0.3]), np.array([0.2, -0.1]), np.array([2.2, 0.5])
    e = x - config.setpoint
    l1, l2 = est.phi_j_hat
    jhat = np.array([[-l1 * np.sin(0.4) - l2 * np.sin(0.1), -l2 * np.sin(0.1)],
                     [l1 * np.cos(0.4) + l2 * np.cos(0.1), l2 * np.cos(0.1)]])
    expected = (est.phi_hat * np.sign(qdot) - jhat.T @ (config.kp * np.tanh(e))
                - config.kv * np.tanh(qdot))
    tau, e_out = control(config, est, q, qdot, x)
    np.testing.assert_allclose(tau, expected, atol=1e-12)
    np.testing.assert_allclose(e_out, e)
    omega_o, omega_1 = adaptation_rates(config, est, q, qdot, x)
    np.testing.assert_allclose(omega_o, -config.gamma_dynamic * np.sign(qdot)
                               * (qdot + 0.005 * jhat.T @ np.tanh(e)), atol=1e-12)
    xi = config.kp * np.tanh(e)
    a = -np.sin(0.4) * xi[0] + np.cos(0.4) * xi[1]
    b = -np.sin(0.1) * xi[0] + np.cos(0.1) * xi[1]
    y_j = np.array([[a, b], [0.0, b]])       # columns multiply L1 and L2
    np.testing.assert_allclose(model.Y_J(q, xi), y_j, atol=1e-12)
    np.testing.assert_allclose(omega_1, config.gamma_kinematic * (y_j.T @ qdot), atol=1e-12)


@pytest.mark.parametrize('model', [TwoLinkArm(), PlanarArm(4, gravity=9.81)],
                         ids=['two_link', 'planar4g'])
def test_torque_never_exceeds_the_a_priori_bound(model):
    rng = np.random.default_rng(8)
    config, _ = make_config(model, rng)
    bound = torque_bound_per_joint(config)
    assert np.all(bound <= torque_bound_eq29(config))
    worst = 0.0
    for _ in range(5000):
        est = Estimates(rng.uniform(config.phi_box.lower, config.phi_box.upper),
                        rng.uniform(config.phi_j_box.lower, config.phi_j_box.upper))
        x = rng.normal(scale=3.0, size=model.m)
        tau, _ = control(config, est, rng.uniform(-np.pi, np.pi, model.n),
                         rng.normal(scale=10.0, size=model.n), x)
        worst = max(worst, float(np.max(np.abs(tau) / bound)))
    assert worst <= 1.0
    assert worst > 0.3  # the bound is not vacuous for these random cases


def test_effort_limit_check_names_the_joint():
    model = TwoLinkArm()
    config, _ = RegulatorConfig.create(
        model, setpoint=[2.0, 0.3], kp=[120, 80], kv=[1, 1], epsilon=0.005,
        gamma_dynamic=[1, 1], gamma_kinematic=[1, 1], phi_initial=[0, 0], phi_lower=[0, 0],
        phi_upper=[1, 1], phi_j_initial=[1.5, 0.7], phi_j_lower=[0.1, 0.1],
        phi_j_upper=[2, 1], effort_limits=[500.0, 100.0])
    with pytest.raises(ConfigError, match='^effort_limits: .*joint 2: bound 146.2 N m'):
        check_effort_limits(config)
    np.testing.assert_allclose(check_effort_limits(config, allow_exceed=True),
                               torque_bound_per_joint(config))


def test_gain_conditions_report():
    model = TwoLinkArm()
    config, _ = RegulatorConfig.create(
        model, setpoint=[1.5, 0.5], kp=[100, 100], kv=[0.1, 0.1], epsilon=1e-4,
        gamma_dynamic=[1, 1], gamma_kinematic=[1, 1], phi_initial=[0, 0], phi_lower=[0, 0],
        phi_upper=[1, 1], phi_j_initial=[1.0, 1.0], phi_j_lower=[0.9, 0.9],
        phi_j_upper=[1.1, 1.1])
    report = gain_conditions(config, inertia_bounds=(0.5, 5.0))
    assert report['delta_2'] == pytest.approx(2 * 1.1 + 1.1)   # |Jhat| row-sum bound
    # Near x_d, |x_d| = 1.58 m: the arm is far from singular, so lambda_min is well above 0.
    assert report['lambda_min_JJt_near_setpoint'] > 0.1
    assert report['eq32_holds'] and report['eq33_holds']
    assert report['epsilon_max_eq33'] == pytest.approx(0.5 / (2 * 3.3 * 5.0))


@pytest.mark.parametrize('model', [TwoLinkArm(), PlanarArm(3, gravity=9.81)],
                         ids=['two_link', 'planar3g'])
def test_batched_step_equals_the_scalar_step(model):
    """One call over N plants gives what N scalar calls give, to round-off."""
    rng = np.random.default_rng(9)
    config, _ = make_config(model, rng)
    n_plants = 50
    est = Estimates(rng.uniform(config.phi_box.lower, config.phi_box.upper, (n_plants, model.p)),
                    rng.uniform(config.phi_j_box.lower, config.phi_j_box.upper,
                                (n_plants, model.p2)))
    q = rng.uniform(-np.pi, np.pi, (n_plants, model.n))
    qdot = rng.normal(size=(n_plants, model.n))
    x = rng.normal(size=(n_plants, model.m))
    batch_est, batch_tau, _ = step(config, est, q, qdot, x, 0.01)
    for i in range(n_plants):
        one = Estimates(est.phi_hat[i], est.phi_j_hat[i])
        est_i, tau_i, _ = step(config, one, q[i], qdot[i], x[i], 0.01)
        np.testing.assert_allclose(batch_tau[i], tau_i, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(batch_est.phi_j_hat[i], est_i.phi_j_hat, rtol=1e-12)
        np.testing.assert_allclose(batch_est.phi_hat[i], est_i.phi_hat, rtol=1e-12)
