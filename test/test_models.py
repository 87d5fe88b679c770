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

"""Regressor identities (Properties 3 and 6) against finite differences and the plant."""

from adaptive_regulator.core.models import PlanarArm, TwoLinkArm
from adaptive_regulator.core.plant import PlanarPlant
import numpy as np
import pytest

MODELS = [TwoLinkArm(), PlanarArm(2), PlanarArm(3), PlanarArm(3, gravity=9.81),
          PlanarArm(5, gravity=3.7)]


def numeric_jacobian(model, q, phi_j, h=1e-6):
    """Central finite differences of h(q; phi_J)."""
    cols = []
    for i in range(model.n):
        dq = np.zeros(model.n)
        dq[i] = h
        cols.append((model.forward_kinematics(q + dq, phi_j)
                     - model.forward_kinematics(q - dq, phi_j)) / (2 * h))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize('model', MODELS, ids=lambda m: f'{type(m).__name__}{m.n}g{m.gravity}')
def test_kinematic_regressor_matches_finite_differences(model):
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = rng.uniform(-np.pi, np.pi, model.n)
        xi = rng.normal(size=model.m)
        phi_j = rng.uniform(0.1, 2.0, model.p2)
        jac = numeric_jacobian(model, q, phi_j)
        np.testing.assert_allclose(model.Y_J(q, xi) @ phi_j, jac.T @ xi, atol=1e-8)
        np.testing.assert_allclose(model.jacobian(q, phi_j), jac, atol=1e-8)


@pytest.mark.parametrize('model', MODELS, ids=lambda m: f'{type(m).__name__}{m.n}g{m.gravity}')
def test_dynamic_regressor_matches_plant(model):
    rng = np.random.default_rng(2)
    for _ in range(50):
        plant = PlanarPlant(rng.uniform(0.2, 2.0, model.n), rng.uniform(0.5, 5.0, model.n),
                            rng.uniform(0.0, 2.0, model.n), np.zeros(model.n), model.gravity)
        q = rng.uniform(-np.pi, np.pi, model.n)
        qdot = rng.normal(size=model.n)
        phi, phi_j = plant.true_phi(model)
        expected = plant.terms(q, np.zeros(model.n))[1] + plant.coulomb_friction * np.sign(qdot)
        np.testing.assert_allclose(model.Y(q, qdot) @ phi, expected, atol=1e-10)
        np.testing.assert_array_equal(phi_j, plant.link_lengths)


def test_regressor_bounds_hold_on_samples():
    rng = np.random.default_rng(3)
    for model in MODELS:
        y_bound, y_j_bound = model.Y_bound(), model.Y_J_bound()
        for _ in range(200):
            q = rng.uniform(-np.pi, np.pi, model.n)
            assert np.all(np.abs(model.Y(q, rng.normal(size=model.n))) <= y_bound + 1e-12)
            xi = rng.normal(size=model.m)
            assert np.all(np.abs(model.Y_J(q, xi)) <= np.linalg.norm(xi) * y_j_bound + 1e-12)


def test_two_link_closed_form_equals_general_planar_arm():
    rng = np.random.default_rng(4)
    closed, general = TwoLinkArm(), PlanarArm(2)
    q = rng.uniform(-np.pi, np.pi, (100, 2))
    xi = rng.normal(size=(100, 2))
    phi_j = np.array([1.8, 0.81])
    np.testing.assert_allclose(closed.forward_kinematics(q, phi_j),
                               general.forward_kinematics(q, phi_j), atol=1e-12)
    np.testing.assert_allclose(closed.Y_J(q, xi), general.Y_J(q, xi), atol=1e-12)


def test_paper_jacobian_eq50():
    q1, q2, l1, l2 = 0.3, -0.7, 1.8, 0.81
    s1, c1, s12, c12 = np.sin(q1), np.cos(q1), np.sin(q1 + q2), np.cos(q1 + q2)
    eq50 = np.array([[-l1 * s1 - l2 * s12, -l2 * s12], [l1 * c1 + l2 * c12, l2 * c12]])
    np.testing.assert_allclose(TwoLinkArm().jacobian(np.array([q1, q2]), np.array([l1, l2])),
                               eq50, atol=1e-12)


def test_smoothed_sign():
    model = PlanarArm(2)
    qdot = np.array([0.02, -0.5])
    np.testing.assert_allclose(np.diag(model.Y(np.zeros(2), qdot, v_s=0.1)), np.tanh(qdot / 0.1))
    np.testing.assert_array_equal(np.diag(model.Y(np.zeros(2), np.array([0.0, -1e-9]))), [0, -1])


@pytest.mark.parametrize('model', MODELS)
def test_chain_points_are_the_links_end_to_end(model):
    """The drawn arm: link j from point j to point j + 1, the last point h(q; phi_J)."""
    rng = np.random.default_rng(11)
    q, phi_j = rng.uniform(-np.pi, np.pi, model.n), rng.uniform(0.2, 2.0, model.n)
    points = model.chain_points(q, phi_j)
    np.testing.assert_array_equal(points[0], [0.0, 0.0])
    np.testing.assert_allclose(np.linalg.norm(np.diff(points, axis=0), axis=1), phi_j)
    np.testing.assert_allclose(points[-1], model.forward_kinematics(q, phi_j), atol=1e-12)
