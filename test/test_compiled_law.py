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

"""The compiled law against the NumPy reference (core/regulator.step), for every model kind."""

from adaptive_regulator.compiled import law
from adaptive_regulator.core.models import PlanarArm, RotatedPlanarArm
from adaptive_regulator.core.regulator import Estimates, RegulatorConfig, step
from adaptive_regulator.core.urdf_model import UrdfArm
from adaptive_regulator.params.build import urdf_file
from adaptive_regulator.tools.lib.scenario import load_scenario
import numpy as np
import pytest

SAMPLES = 200


def _config(model, rng, friction_columns=True):
    """Return a RegulatorConfig of ``model`` with seeded gains and boxes about 1."""
    n, m, p, p2 = model.n, model.m, model.p, model.p2
    phi_j = rng.uniform(0.3, 0.6, p2)
    config, _ = RegulatorConfig.create(
        model, setpoint=np.full(m, 0.1), kp=rng.uniform(5, 50, m), kv=rng.uniform(1, 10, n),
        epsilon=0.3, gamma_dynamic=rng.uniform(0.5, 5, p),
        gamma_kinematic=rng.uniform(0.5, 5, p2),
        phi_initial=np.zeros(p), phi_lower=-rng.uniform(0.5, 2, p),
        phi_upper=rng.uniform(0.5, 2, p),
        phi_j_initial=phi_j, phi_j_lower=0.5 * phi_j, phi_j_upper=1.5 * phi_j,
        sign_smoothing=0.0 if friction_columns else 0.05)
    return config


def _scenario(*paths):
    return load_scenario(*paths).config


def _xarm6(rng):
    model = UrdfArm(urdf_path=urdf_file('pybullet_data/xarm/xarm6_robot.urdf'),
                    base_link='link_base', tip_link='link6', tool_offset=(0.0, 0.0, 0.1),
                    kinematic_parameters=['joint2.x', 'joint3.y', 'tool.z'], friction=True)
    return _config(model, rng)


CASES = {
    'two_link': lambda rng: _scenario('config/paper_two_link.yaml'),
    'planar_gravity': lambda rng: _config(PlanarArm(3, gravity=9.81), rng),
    'rotated_planar': lambda rng: _config(RotatedPlanarArm(2, gravity=9.81), rng, False),
    'iiwa': lambda rng: _scenario('config/kuka_iiwa.yaml'),
    'panda_friction': lambda rng: _scenario('config/franka_panda.yaml',
                                            'config/franka_panda_friction.yaml'),
    'xarm6_friction': _xarm6,
}


def _on_edges(box, rng):
    """Return estimates drawn in ``box``, about a third of them on its faces."""
    value = rng.uniform(box.lower, box.upper)
    face = rng.integers(0, 3, value.size)
    return np.where(face == 1, box.lower, np.where(face == 2, box.upper, value))


@pytest.mark.parametrize('case', sorted(CASES))
def test_compiled_law_equals_the_reference(case):
    """tau, e and both estimates of law.Regulator equal regulator.step to 1e-12."""
    rng = np.random.default_rng(7)
    config = CASES[case](rng)
    n, m = config.model.n, config.model.m
    for k in range(SAMPLES):
        est = Estimates(_on_edges(config.phi_box, rng), _on_edges(config.phi_j_box, rng))
        q = rng.uniform(-np.pi, np.pi, n)
        qdot = rng.normal(0, 1, n) * (rng.random(n) < 0.8)      # some joints at rest: sgn(0)
        x = config.setpoint + rng.normal(0, 0.3, m)
        dt = (0.0, 1e-3, 0.5)[k % 3]                              # 0.5 s pushes onto the faces
        want_est, want_tau, want_e = step(config, est, q, qdot, x, dt)
        reg = law.Regulator(config, est)
        tau, e = reg.step(q, qdot, x, dt)
        got = reg.estimates
        np.testing.assert_allclose(tau, want_tau, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(e, want_e, rtol=0, atol=1e-15)
        np.testing.assert_allclose(got.phi_hat, want_est.phi_hat, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(got.phi_j_hat, want_est.phi_j_hat, rtol=1e-12, atol=1e-12)
        assert config.phi_box.contains(got.phi_hat) and config.phi_j_box.contains(got.phi_j_hat)


def test_estimates_carry_over_and_config_can_change():
    """Steps carry the estimates; a new config (a parameter update) keeps them and applies."""
    config = _scenario('config/paper_two_link.yaml')
    rng = np.random.default_rng(3)
    est = Estimates(_on_edges(config.phi_box, rng), _on_edges(config.phi_j_box, rng))
    reg, ref = law.Regulator(config, est), est
    moved = config.with_setpoint([1.2, 0.4])
    for k in range(50):
        if k == 25:
            reg.config, config = moved, moved
        q, qdot = rng.uniform(-1, 1, 2), rng.normal(0, 1, 2)
        x = config.setpoint + rng.normal(0, 0.1, 2)
        ref, want_tau, _ = step(config, ref, q, qdot, x, 1e-3)
        tau, _ = reg.step(q, qdot, x, 1e-3)
        np.testing.assert_allclose(tau, want_tau, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(reg.estimates.phi_hat, ref.phi_hat, rtol=1e-12, atol=1e-12)
