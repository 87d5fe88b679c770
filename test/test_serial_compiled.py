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

"""The compiled serial-arm engine: its plant against PyBulletArm, its law against the core's."""

from dataclasses import replace
import os
import tempfile

from adaptive_regulator.batch import serial_compiled
from adaptive_regulator.batch.draws import BatchResult, Draw
from adaptive_regulator.batch.simulate import check_engine, simulate
from adaptive_regulator.batch.urdf_plants import draw

from adaptive_regulator.core.errors import ConfigError
from adaptive_regulator.core.plant import JointFriction
from adaptive_regulator.core.regulator import RegulatorConfig, step
from adaptive_regulator.core.urdf_model import UrdfArm
from adaptive_regulator.tools.lib.scenario import load_scenario
import numpy as np
import pytest
from sim_bridge.pybullet_arm import PyBulletArm

IIWA = 'config/kuka_iiwa.yaml'
# Static and viscous friction of the sim section, stronger at the shoulder.
FRICTION = JointFriction(np.array([2.0, 2.0, 1.0, 1.0, 0.5, 0.5, 0.2]),
                         np.array([0.5, 0.5, 0.3, 0.3, 0.1, 0.1, 0.05]))
STEPS = 2001            # 2 s at the iiwa's 1 ms


@pytest.fixture(scope='module')
def iiwa():
    serial_compiled.warm_up()
    return load_scenario(IIWA)


def drawn(setup, config, count, seed):
    """Return the Draw of urdf_plants.draw with FRICTION in the sim section."""
    d = draw(config, setup, count, np.random.default_rng(seed))
    return Draw(replace(d.plants, friction=FRICTION), d.estimates, d.q0)


def with_friction(setup):
    """Return the iiwa's config with phi extended by the Fs columns (eq. 6), Fs_hat at half."""
    c, model = setup.config, setup.config.model
    model = UrdfArm(urdf_path=model.urdf_path, base_link=model.base_link,
                    tip_link=model.link_names[-1], tool_offset=model.layout()['translations'][-1],
                    kinematic_parameters=[n for n in model.phi_j_names if n != 'known'],
                    camera_rotation=model.camera_rotation, gravity=model.gravity, friction=True)
    fs = FRICTION.coulomb_friction
    config, _ = RegulatorConfig.create(
        model, setpoint=c.setpoint, kp=c.kp, kv=c.kv, epsilon=c.epsilon,
        gamma_dynamic=np.concatenate([c.gamma_dynamic, np.full(7, 5.0)]),
        gamma_kinematic=c.gamma_kinematic,
        phi_initial=np.concatenate([setup.estimates.phi_hat, fs / 2]),
        phi_lower=np.concatenate([c.phi_box.lower, 0 * fs]),
        phi_upper=np.concatenate([c.phi_box.upper, 2 * fs]),
        phi_j_initial=setup.estimates.phi_j_hat, phi_j_lower=c.phi_j_box.lower,
        phi_j_upper=c.phi_j_box.upper, effort_limits=c.effort_limits)
    return config


def pybullet_run(plants, q0, dt, steps):
    """Return (q trace, torques): PyBulletArm under a PD torque with a sinusoid on top."""
    kp = np.array([100.0, 100.0, 50.0, 50.0, 10.0, 5.0, 1.0])
    kd = np.array([10.0, 10.0, 5.0, 5.0, 1.0, 0.2, 0.02])     # kd dt / M_ii well below 2
    target = q0 + np.array([0.5, -0.4, 0.6, 0.5, -0.7, 0.6, 0.8])
    with tempfile.TemporaryDirectory() as tmp:
        text, tool = plants.plant(0)
        path = os.path.join(tmp, 'plant.urdf')
        with open(path, 'w', encoding='utf-8') as stream:
            stream.write(text)
        arm = PyBulletArm(path, plants.tip_link, tool, [0.0, 0.0, -plants.gravity],
                          plants.friction, q0, np.zeros(7), dt)
        qs, torques = [], []
        for k in range(steps):
            q, qdot = arm.state()
            tau = kp * (target - q) - kd * qdot + 0.2 * kp * np.sin(np.arange(7) + 5 * k * dt)
            qs.append(q)
            torques.append(tau)
            arm.step(tau)
        qs.append(arm.state()[0])
        arm.close()
    return np.array(qs), np.array(torques)


def test_the_plant_is_the_sim_nodes_pybullet_arm(iiwa):
    """
    Driven by the same torques, a drawn plant stays within 1e-6 rad of PyBulletArm over 2 s.

    Measured: 3e-12 rad, friction and gravity on, drawn masses and lengths.  PyBullet
    applies the URDF's joint damping (0.5 N m s/rad on each iiwa joint) although
    PyBulletArm sets jointDamping=0; without it the plant would be far off.
    """
    d = drawn(iiwa, iiwa.config, 1, 7)
    plants, q0 = d.plants, d.q0
    qs, torques = pybullet_run(plants, q0[0], iiwa.dt, STEPS - 1)
    assert np.ptp(qs, axis=0).min() > 0.3                          # every joint moves
    chain = serial_compiled.chain_arrays(iiwa.config.model, plants)
    q, _ = serial_compiled.simulate(chain, q0, np.zeros_like(q0), torques[None], iiwa.dt)
    assert np.abs(q[0] - qs).max() < 1e-6
    np.testing.assert_array_equal(chain.damping, np.full(7, 0.5))
    undamped, _ = serial_compiled.simulate(chain._replace(damping=np.zeros(7)), q0,
                                           np.zeros_like(q0), torques[None], iiwa.dt)
    assert np.abs(undamped[0] - qs).max() > 1e-3


@pytest.mark.parametrize('friction', [False, True], ids=['gravity', 'gravity+Fs'])
def test_the_law_is_regulator_step(iiwa, friction):
    """
    Over 2 s, three drawn plants give regulator.step's loop within 1e-9.

    The loop: x from UrdfArm.forward_kinematics at the plant's phi_J, regulator.step
    (dt = 0 at the first sample), the engine's plant one step per call.
    """
    config = with_friction(iiwa) if friction else iiwa.config
    model, dt = config.model, iiwa.dt
    d = drawn(iiwa, config, 3, 11)
    plants, est, q0 = d.plants, d.estimates, d.q0
    start = est.copy()
    final, last, peak, finite, est_end = astuple(serial_compiled.run_chunk(config, d, dt, STEPS))
    chain = serial_compiled.chain_arrays(model, plants)
    q, qdot = q0.copy(), np.zeros_like(q0)
    loop_last, loop_peak = np.full(3, -1), np.zeros((3, 7))
    for k in range(STEPS):
        x = model.forward_kinematics(q, plants.phi_j)
        est, tau, e = step(config, est, q, qdot, x, 0.0 if k == 0 else dt)
        err = np.linalg.norm(e, axis=1)
        loop_last[err >= 1e-3] = k
        loop_peak = np.maximum(loop_peak, np.abs(tau))
        qs, qdots = serial_compiled.simulate(chain, q, qdot, tau[:, None], dt)
        q, qdot = qs[:, 1], qdots[:, 1]
    assert finite.all()
    np.testing.assert_array_equal(last, loop_last)
    for ours, theirs in ((final, err), (peak, loop_peak), (est_end.phi_hat, est.phi_hat),
                         (est_end.phi_j_hat, est.phi_j_hat)):
        assert np.abs(ours - theirs).max() < 1e-9
    assert np.abs(est_end.phi_hat - start.phi_hat).max() > 0.1                # adapted


def astuple(result):
    """Return the five fields of a BatchResult."""
    return result.final, result.last_above, result.peak, result.finite, result.estimates


def test_the_closed_loop_is_the_pybullet_engines(iiwa):
    """The serial engine and the pybullet engine (PyBullet with regulator.step) agree over 1 s."""
    d = drawn(iiwa, iiwa.config, 2, 5)
    ours = astuple(simulate(iiwa.config, d, iiwa.dt, 1001, 'serial'))
    theirs = astuple(simulate(iiwa.config, d, iiwa.dt, 1001, 'pybullet'))
    np.testing.assert_array_equal(ours[1], theirs[1])
    np.testing.assert_array_equal(ours[3], theirs[3])
    for a, b in ((ours[0], theirs[0]), (ours[2], theirs[2]), (ours[4].phi_hat, theirs[4].phi_hat),
                 (ours[4].phi_j_hat, theirs[4].phi_j_hat)):
        np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-9)


def test_each_plants_drawn_static_friction_is_the_one_pybullet_gets():
    """
    With the Fs box of kuka_iiwa_friction.yaml, serial and pybullet agree plant by plant.

    The file's sim section uses 'stiction', which the serial engine lacks: the default
    engine is then pybullet, and the comparison runs with the 'sign' model.
    """
    setup = load_scenario(IIWA, 'config/kuka_iiwa_friction.yaml')
    d = draw(setup.config, setup, 2, np.random.default_rng(8))
    assert check_engine(None, d.plants) == 'pybullet'
    with pytest.raises(ConfigError, match="^friction_model: the serial engine has no 'stiction'"):
        simulate(setup.config, d, setup.dt, 3, 'serial')
    d = Draw(replace(d.plants, friction=replace(d.plants.friction, friction_model='sign')),
             d.estimates, d.q0)
    assert check_engine(None, d.plants) == 'serial'
    assert d.plants.coulomb.shape == (2, 7) and np.ptp(d.plants.coulomb, axis=0).min() > 0
    ours = astuple(simulate(setup.config, d, setup.dt, 1001, 'serial'))
    theirs = astuple(simulate(setup.config, d, setup.dt, 1001, 'pybullet'))
    np.testing.assert_array_equal(ours[1], theirs[1])
    for a, b in ((ours[0], theirs[0]), (ours[2], theirs[2]), (ours[4].phi_hat, theirs[4].phi_hat)):
        np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-9)
    assert np.abs(ours[4].phi_hat[:, -7:] - d.estimates.phi_hat[:, -7:]).max() > 1e-3


def test_a_non_finite_plant_is_marked_and_the_split_does_not_matter(iiwa):
    """A NaN start and a massless arm are non-finite; the others run as they would alone."""
    config = with_friction(iiwa)
    d = drawn(iiwa, config, 6, 3)
    d.q0[1, 2] = np.nan
    d.plants.mass_scale[4] = 0.0                                    # M(q) singular
    whole = astuple(serial_compiled.run_chunk(config, d, iiwa.dt, 300))
    parts = astuple(BatchResult.join([serial_compiled.run_chunk(config, d.take(sl), iiwa.dt, 300)
                                      for sl in (slice(0, 1), slice(1, 4), slice(4, 6))]))
    np.testing.assert_array_equal(whole[3], [True, False, True, True, False, True])
    for a, b in zip(whole[:4] + (whole[4].phi_hat, whole[4].phi_j_hat),
                    parts[:4] + (parts[4].phi_hat, parts[4].phi_j_hat)):
        np.testing.assert_array_equal(a, b)                         # bit for bit, NaN too
    alone = serial_compiled.run_chunk(config, d.take(slice(2, 3)), iiwa.dt, 300)
    np.testing.assert_array_equal(alone.peak, whole[2][2:3])


def test_the_serial_engine_is_the_default_for_urdf_plants_and_refuses_a_baseline(iiwa):
    """By default UrdfPlants run in the serial engine; another controller goes to pybullet."""
    d = drawn(iiwa, iiwa.config, 1, 1)
    assert check_engine(None, d.plants) == 'serial'
    assert check_engine(None, d.plants, controller=object) == 'pybullet'
    with pytest.raises(ConfigError, match='--engine pybullet'):
        check_engine('serial', d.plants, controller=object)
