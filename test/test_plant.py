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

"""The analytic plant against closed forms: two-link M(q), energy, skew symmetry."""

from adaptive_regulator.core.plant import PlanarPlant
import numpy as np


def two_link_mass_matrix(l1, l2, m1, m2, q2):
    """Textbook M(q) of two uniform rods (Spong, Hutchinson & Vidyasagar, Ch. 7)."""
    lc1, lc2, i1, i2 = l1 / 2, l2 / 2, m1 * l1 ** 2 / 12, m2 * l2 ** 2 / 12
    c2 = np.cos(q2)
    m11 = m1 * lc1 ** 2 + m2 * (l1 ** 2 + lc2 ** 2 + 2 * l1 * lc2 * c2) + i1 + i2
    m12 = m2 * (lc2 ** 2 + l1 * lc2 * c2) + i2
    return np.array([[m11, m12], [m12, m2 * lc2 ** 2 + i2]])


def test_two_link_mass_matrix_closed_form():
    plant = PlanarPlant(np.array([1.8, 0.81]), np.array([3.0, 1.5]), np.zeros(2), np.zeros(2))
    for q2 in np.linspace(-3, 3, 7):
        np.testing.assert_allclose(plant.mass_matrix(np.array([0.4, q2])),
                                   two_link_mass_matrix(1.8, 0.81, 3.0, 1.5, q2), atol=1e-12)


def test_coriolis_from_christoffel_symbols():
    """V_m qdot = Mdot qdot - 1/2 d/dq (qdot^T M qdot), with M differentiated numerically."""
    rng = np.random.default_rng(5)
    plant = PlanarPlant(rng.uniform(0.3, 1.5, 4), rng.uniform(0.5, 3, 4), np.zeros(4),
                        np.zeros(4))
    q, qdot, h = rng.uniform(-3, 3, 4), rng.normal(size=4), 1e-6
    dm = [(plant.mass_matrix(q + h * e) - plant.mass_matrix(q - h * e)) / (2 * h)
          for e in np.eye(4)]
    mdot = sum(d * v for d, v in zip(dm, qdot))
    expected = mdot @ qdot - 0.5 * np.array([qdot @ d @ qdot for d in dm])
    np.testing.assert_allclose(plant.terms(q, qdot)[1], expected, atol=1e-7)


def test_energy_is_conserved_without_input_or_friction():
    plant = PlanarPlant(np.array([1.0, 0.7, 0.5]), np.array([2.0, 1.0, 0.5]), np.zeros(3),
                        np.zeros(3), gravity=9.81)
    q, qdot = np.array([0.3, -0.2, 0.5]), np.zeros(3)

    def energy(q, qdot):
        y = np.cumsum(np.r_[0.0, plant.link_lengths * np.sin(np.cumsum(q))])
        y_com = y[:-1] + plant.link_lengths / 2 * np.sin(np.cumsum(q))
        return 0.5 * qdot @ plant.mass_matrix(q) @ qdot + 9.81 * plant.link_masses @ y_com

    start = energy(q, qdot)
    for _ in range(2000):
        q, qdot = plant.step(q, qdot, np.zeros(3), 1e-4)
    assert abs(energy(q, qdot) - start) < 1e-2 * abs(start)


def test_stiction_holds_below_and_slips_above_the_friction():
    plant = PlanarPlant(np.array([1.8, 0.81]), np.array([3.0, 1.5]), np.array([0.5, 0.2]),
                        np.zeros(2), friction_model='stiction')
    q, qdot = np.zeros(2), np.zeros(2)
    for _ in range(100):
        q, qdot = plant.step(q, qdot, np.array([0.49, -0.19]), 1e-3)
    np.testing.assert_array_equal(qdot, 0.0)
    for _ in range(100):
        q, qdot = plant.step(q, qdot, np.array([0.6, 0.0]), 1e-3)
    assert qdot[0] > 0
