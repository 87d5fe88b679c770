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
from adaptive_regulator.core.models import PlanarArm, RotatedPlanarArm, TwoLinkArm
from adaptive_regulator.core.regulator import (adapt, adaptation_rates, control, Estimates,
                                               RegulatorConfig, step)
from adaptive_regulator.tools.lib.scenario import load_regulator, load_sections
import numpy as np
import pytest

PAPER = 'config/paper_two_link.yaml'
IIWA = 'config/kuka_iiwa.yaml'
BOX_KEYS = ('phi_lower', 'phi_upper', 'phi_j_lower', 'phi_j_upper')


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


def _paper():
    """Return the Sec. V two-link configuration and its boxes, as the YAML gives them."""
    section = load_sections(PAPER)['regulator']
    config, est = load_regulator(PAPER)[:2]
    return config, est, {key: np.array(section[key]) for key in BOX_KEYS}


def _rotated():
    """Return a 3-link arm under gravity, seen by a camera turned by an unknown angle."""
    model = RotatedPlanarArm(3, gravity=9.81)
    boxes = {'phi_lower': np.array([-1.0, 0.0, -0.5, 0.0, 0.0, 0.0]),
             'phi_upper': np.array([2.0, 1.5, 0.5, 0.8, 0.3, 0.3]),
             'phi_j_lower': np.array([0.5, 0.4, 0.2, -0.3, -0.2, -0.1]),
             'phi_j_upper': np.array([1.2, 1.0, 0.6, 0.3, 0.2, 0.1])}
    config, est = RegulatorConfig.create(
        model, setpoint=[1.0, 0.8], kp=[50.0, 40.0], kv=[2.0, 1.0, 0.5], epsilon=0.01,
        gamma_dynamic=[5.0, 2.0, 1.0, 0.5, 0.2, 0.2], gamma_kinematic=[0.05] * 6,
        phi_initial=(boxes['phi_lower'] + boxes['phi_upper']) / 2, phi_j_initial=[
            0.8, 0.6, 0.4, 0.0, 0.0, 0.0], **boxes)
    return config, est, boxes


def _iiwa():
    """Return the KUKA iiwa URDF model: 12 gravity parameters and 6 kinematic ones."""
    config, est = load_regulator(IIWA)[:2]
    # model 'urdf' derives the phi box from the mass scales (params/build.py): taken as built.
    return config, est, {'phi_lower': config.phi_box.lower.copy(),
                         'phi_upper': config.phi_box.upper.copy(),
                         **{key: np.array(load_sections(IIWA)['regulator'][key])
                            for key in ('phi_j_lower', 'phi_j_upper')}}


def adversarial_measurements(rng, config, steps):
    """
    Yield (q, qdot, x, dt), in blocks of 50 steps of one kind, seeded.

    Kinds: random states; extremes (|q| = 1e6 rad, |qdot| and |e| = 1e150, dt 10 s or
    1e-9 s: the tanh saturate and Omega is as large as floats allow without overflow);
    one direction held for the whole block (it drives estimates onto a face and keeps
    pushing them out); sub-normal rates with dt 0 (first sample) or 1 ms.
    """
    n, m = config.model.n, config.model.m
    for k in range(steps):
        kind = (k // 50) % 4
        if k % 50 == 0:
            held = (rng.uniform(-np.pi, np.pi, n), rng.choice([-1.0, 1.0], n),
                    rng.choice([-1.0, 1.0], m))
        if kind == 0:
            yield (rng.uniform(-np.pi, np.pi, n), rng.normal(scale=5.0, size=n),
                   config.setpoint + rng.normal(scale=3.0, size=m), rng.uniform(0.0, 0.5))
        elif kind == 1:
            yield (rng.choice([-1e6, 1e6], n), rng.choice([-1e150, 1e150], n),
                   rng.choice([-1e150, 1e150], m), rng.choice([1e-9, 10.0]))
        elif kind == 2:
            yield held[0], 1e3 * held[1], config.setpoint + 1e3 * held[2], 0.1
        else:
            yield (rng.uniform(-np.pi, np.pi, n), rng.choice([-5e-324, 5e-324], n),
                   rng.normal(size=m), rng.choice([0.0, 1e-3]))


@pytest.mark.parametrize('scenario', [_paper, _rotated, _iiwa],
                         ids=['two_link_paper', 'rotated3g', 'iiwa_urdf'])
def test_the_adaptation_keeps_the_estimates_in_their_boxes_whatever_the_measurements(scenario):
    """
    Drive step() (what the node runs) with adversarial measurements; check every estimate.

    After each step both estimates are finite and inside the bounds the test itself
    holds (not Box.contains).  Inside the box a component follows the Euler step of
    eq. (14); one whose step would leave it stops on the face it crosses (eq. 16,
    corrected: docs/design.md), and leaves that face again when Omega points back
    in, so a projection that froze estimates would fail too.  The torque then
    stays within the a-priori bound, the guarantee the boxes exist for.
    """
    config, est, boxes = scenario()
    bound = torque_bound_per_joint(config)
    rng = np.random.default_rng(11)
    steps, pushed_out, left_a_face = 2000, 0, 0
    for q, qdot, x, dt in adversarial_measurements(rng, config, steps):
        omega = adaptation_rates(config, est, q, qdot, x)
        new, tau, _ = step(config, est, q, qdot, x, dt)
        for prefix, old, rate, value in (('phi', est.phi_hat, omega[0], new.phi_hat),
                                         ('phi_j', est.phi_j_hat, omega[1], new.phi_j_hat)):
            lower, upper = boxes[f'{prefix}_lower'], boxes[f'{prefix}_upper']
            assert np.all(np.isfinite(value)), (prefix, value)
            assert np.all((lower <= value) & (value <= upper)), (prefix, value)
            free = old + dt * rate                          # eq. (14) without (16)
            inside = (lower <= free) & (free <= upper)
            np.testing.assert_array_equal(value[inside], free[inside])
            np.testing.assert_array_equal(value[free > upper], upper[free > upper])
            np.testing.assert_array_equal(value[free < lower], lower[free < lower])
            pushed_out += int(np.any(~inside))
            on_face = (old == lower) | (old == upper)
            left_a_face += int(np.any(on_face & (value != old) & (lower < value)
                                      & (value < upper)))
        assert np.all(np.abs(tau) <= bound * (1 + 1e-12)), (tau, bound)
        est = new
    # The measurements were adversarial: unprojected, the estimates would often have left
    # their boxes, and estimates on a face came off it again.
    assert pushed_out > steps // 5 and left_a_face > 10, (pushed_out, left_a_face)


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
