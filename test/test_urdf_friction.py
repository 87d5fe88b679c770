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
Static-friction adaptation for URDF arms: the counterparts of the two-link friction tests.

The Fs box of the controller's section (friction_initial / _lower / _upper) gives phi
one Fs column per joint (eq. 6), the bound its friction part, and `tune`'s plants
their coulomb_friction; config/kuka_iiwa_friction.yaml puts it on the iiwa.
"""

import os

from adaptive_regulator.batch import urdf_plants
from adaptive_regulator.core.bounds import check_effort_limits, torque_bound_per_joint
from adaptive_regulator.core.errors import ConfigError
from adaptive_regulator.core.regulator import control, Estimates
from adaptive_regulator.nodes import topics
from adaptive_regulator.nodes.regulator_node import RegulatorNode
from adaptive_regulator.params.build import regulator_from_params
from adaptive_regulator.params.files import read_table
from adaptive_regulator.params.schema import CONTROLLER_PARAMS, resolve
from adaptive_regulator.tools.commands import bound, tune
from adaptive_regulator.tools.lib.bag_trace import load_trace, read_topics
from adaptive_regulator.tools.lib.dds_run import run_demo
from adaptive_regulator.tools.lib.run_figures import summarize
from adaptive_regulator.tools.lib.scenario import _node_section, load_regulator, load_scenario
from adaptive_regulator.tools.lib.true_plant import true_terms
from conftest import assert_same_loop, LOOP_KEYS, pybullet_loop, scenario_arm, scenario_loop
import numpy as np
import pybullet
import pytest
import rclpy
from rclpy.parameter import Parameter

IIWA = 'config/kuka_iiwa.yaml'
FRICTION = 'config/kuka_iiwa_friction.yaml'
FS = np.array([2.0, 2.0, 1.5, 1.5, 0.5, 0.5, 0.2])     # the sim section of FRICTION [N m]
PANDA, PANDA_FRICTION = 'config/franka_panda.yaml', 'config/franka_panda_friction.yaml'


@pytest.fixture(scope='module')
def setup():
    """Return the Setup of the iiwa with the friction overrides."""
    return load_scenario(IIWA, FRICTION)


def controller_values(*paths, **overrides):
    """Return the regulator section of ``paths`` with ``overrides``, as the node resolves it."""
    values = _node_section(read_table(*paths), list(paths), 'regulator', CONTROLLER_PARAMS)
    return resolve(CONTROLLER_PARAMS, {**values, **overrides}, 'regulator')


def test_the_fs_box_adds_one_column_per_joint_after_gravity(setup):
    config, est = setup.config, setup.estimates
    model = config.model
    assert model.friction and (model.n, model.p, model.p2) == (7, 12 + 7, 6)
    assert model.phi_names[-7:] == tuple(f'Fs{i}' for i in range(1, 8))
    # One value stands for all joints; the gravity part of the box is the base file's.
    np.testing.assert_array_equal(config.phi_box.lower[-7:], np.zeros(7))
    np.testing.assert_array_equal(config.phi_box.upper[-7:], np.full(7, 3.0))
    np.testing.assert_array_equal(est.phi_hat[-7:], np.zeros(7))
    base = load_regulator(IIWA)[0]
    assert not base.model.friction and base.model.p == 12      # friction off by default
    np.testing.assert_allclose(config.phi_box.upper[:12], base.phi_box.upper, rtol=1e-12)
    np.testing.assert_array_equal(setup.plant.coulomb_friction, FS)
    assert np.all(FS <= config.phi_box.upper[-7:])             # the truth is in the box


def test_regressor_identity_with_fs_columns_against_pybullet(setup):
    """Y(q, qdot) phi == G(q) + Fs sgn(qdot) of the plant; sgn(0) = 0; tanh with v_s."""
    config, plant = setup.config, setup.plant
    model = config.model
    rng = np.random.default_rng(5)
    qs = rng.uniform(-np.pi, np.pi, (6, model.n))
    _, phi, _, why_not = true_terms(config, plant, qs[:1])
    assert why_not == '' and phi.shape == (model.p,)
    np.testing.assert_array_equal(phi[-7:], FS)
    client = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(plant.urdf_path, useFixedBase=True,
                                 flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
                                 physicsClientId=client)
        pybullet.setGravity(0, 0, -9.81, physicsClientId=client)
        for q in qs:
            qdot = rng.normal(size=model.n)
            qdot[rng.integers(model.n)] = 0.0                  # a joint at rest
            gravity = np.array(pybullet.calculateInverseDynamics(
                body, q.tolist(), [0.0] * model.n, [0.0] * model.n, physicsClientId=client))
            np.testing.assert_allclose(model.Y(q, qdot) @ phi, gravity + FS * np.sign(qdot),
                                       atol=1e-9)
            np.testing.assert_allclose(model.Y(q, qdot, 0.05) @ phi,
                                       gravity + FS * np.tanh(qdot / 0.05), atol=1e-9)
    finally:
        pybullet.disconnect(client)


def test_bound_includes_the_friction_part(capsys):
    """`bound` on both files: a friction part of friction_upper on every joint, in the total."""
    assert bound.main([IIWA]) == 0
    before = capsys.readouterr().out
    assert bound.main([IIWA, FRICTION]) == 0
    after = capsys.readouterr().out

    def rows(text):         # the bound's table (9 columns), not the damping rule's (4)
        return {r.split('|')[1].strip(): [float(c) for c in r.split('|')[2:9]]
                for r in text.splitlines()
                if r.startswith('| lbr_iiwa_joint') and len(r.split('|')) == 11}
    plain, friction = rows(before), rows(after)
    assert len(friction) == 7
    for joint, row in friction.items():
        assert plain[joint][1] == 0.0 and row[1] == 3.0
        assert row[5] == pytest.approx(plain[joint][5] + 3.0, abs=0.011)
    config = load_regulator(IIWA, FRICTION)[0]
    np.testing.assert_allclose(torque_bound_per_joint(config),
                               torque_bound_per_joint(load_regulator(IIWA)[0]) + 3.0)


def test_a_friction_box_over_the_limits_is_refused_with_its_part():
    values = controller_values(IIWA, FRICTION, friction_upper=[290.0])
    config, _ = regulator_from_params(values)
    with pytest.raises(ConfigError, match=r'effort_limits: .*friction 290\.0\]'):
        check_effort_limits(config)


def test_torque_never_exceeds_the_bound_with_friction(setup):
    """Random states and estimates anywhere in the boxes (Fs included): |tau| <= the bound."""
    config = setup.config
    bound_ = torque_bound_per_joint(config)
    rng = np.random.default_rng(9)
    count = 4000
    est = Estimates(rng.uniform(config.phi_box.lower, config.phi_box.upper,
                                (count, config.model.p)),
                    rng.uniform(config.phi_j_box.lower, config.phi_j_box.upper,
                                (count, config.model.p2)))
    q = rng.uniform(-np.pi, np.pi, (count, 7))
    qdot = rng.normal(scale=5.0, size=(count, 7))
    x = config.setpoint + rng.normal(scale=2.0, size=(count, 3))
    tau, _ = control(config, est, q, qdot, x)
    assert np.all(np.abs(tau) <= bound_)
    # Held at zero, the Fs entries would give other torques: the columns are in the law.
    zero = Estimates(est.phi_hat.copy(), est.phi_j_hat)
    zero.phi_hat[:, -7:] = 0.0
    diff = tau - control(config, zero, q, qdot, x)[0]
    np.testing.assert_allclose(diff, est.phi_hat[:, -7:] * np.sign(qdot), atol=1e-9)


@pytest.mark.parametrize('overrides, name', [
    ({'friction_lower': [1.0], 'friction_upper': [0.5]}, 'friction_lower'),
    ({'friction_initial': [4.0]}, 'friction_initial'),
    ({'friction_upper': [1.0, 2.0]}, 'friction_upper'),            # neither 1 nor 7 values
])
def test_a_bad_friction_box_is_named(overrides, name):
    with pytest.raises(ConfigError) as err:
        regulator_from_params(controller_values(IIWA, FRICTION, **overrides))
    assert err.value.parameter == name


def test_a_built_in_arm_refuses_the_friction_box(tmp_path):
    """The built-in arm holds Fs in its phi box: a friction box there is named, not ignored."""
    extra = tmp_path / 'friction.yaml'
    extra.write_text('regulator:\n  ros__parameters:\n    friction_upper: [1.0]\n')
    with pytest.raises(ConfigError) as err:
        load_regulator('config/paper_two_link.yaml', str(extra))
    assert err.value.parameter == 'friction_upper'


def test_a_running_controller_keeps_its_fs_entries(setup):
    """An update must hold the current Fs estimates, and cannot switch friction on or off."""
    values = controller_values(IIWA, FRICTION)
    config, est = regulator_from_params(values)
    moved = Estimates(est.phi_hat.copy(), est.phi_j_hat)
    moved.phi_hat[-7:] = 2.5
    regulator_from_params({**values, 'friction_upper': [2.6]}, moved, 'friction_upper')
    with pytest.raises(ConfigError, match="friction_upper: the controller's current phi_hat"):
        regulator_from_params({**values, 'friction_upper': [2.0]}, moved, 'friction_upper')
    off = {**values, 'friction_upper': [0.0], 'friction_initial': [0.0]}
    with pytest.raises(ConfigError, match='friction_upper: phi would change from 19 to 12'):
        regulator_from_params(off, moved, 'friction_upper')


def test_a_zero_width_box_holds_a_known_friction():
    """friction_lower = friction_upper = friction_initial > 0: the Fs entries stay put."""
    values = controller_values(IIWA, FRICTION, friction_initial=[1.0], friction_lower=[1.0],
                               friction_upper=[1.0])
    config, est = regulator_from_params(values)
    assert config.model.p == 19
    np.testing.assert_array_equal(est.phi_hat[-7:], np.ones(7))
    np.testing.assert_array_equal(config.phi_box.lower[-7:], config.phi_box.upper[-7:])


def test_tune_draws_the_coulomb_friction_in_the_fs_box(setup):
    draw = urdf_plants.draw(setup.config, setup, 40, np.random.default_rng(3))
    coulomb = draw.plants.coulomb
    assert coulomb.shape == (40, 7) and np.all((0.0 <= coulomb) & (coulomb <= 3.0))
    assert np.ptp(coulomb) > 2.0
    again = urdf_plants.draw(setup.config, setup, 40, np.random.default_rng(3))
    np.testing.assert_array_equal(again.plants.coulomb, coulomb)
    # Slices keep each plant's friction; a plant's PyBullet arm is built with it.
    part = draw.plants[5:7]
    np.testing.assert_array_equal(part.coulomb, coulomb[5:7])
    assert part.joint_friction(1).friction_model == 'stiction'
    np.testing.assert_array_equal(part.joint_friction(1).coulomb_friction, coulomb[6])
    stepper = part.start(setup.config.model, draw.q0[5:7], setup.dt)
    try:
        np.testing.assert_array_equal(stepper.arms[1].friction.coulomb_friction, coulomb[6])
    finally:
        stepper.close()
    bare = urdf_plants.draw(setup.config, setup, 4, np.random.default_rng(3), friction=False)
    np.testing.assert_array_equal(bare.plants.coulomb, np.zeros((4, 7)))
    # Without an Fs box the plants keep the sim section's friction (as before).
    plain = load_scenario(IIWA)
    assert urdf_plants.draw(plain.config, plain, 2, np.random.default_rng(3)).plants.coulomb \
        is None


def test_the_iiwa_with_static_friction_adapts_fs_and_settles(setup):
    """
    Stiction [2, 2, 1.5, 1.5, 0.5, 0.5, 0.2] N m in PyBullet: below 1 mm, Fs_hat in [0, 3].

    Measured with this loop over 15 s (2026-12-23): below 1 mm from 3.6 s, 5 um at 8 s;
    Fs_hat ends near [1.6, 2.1, 1.14, 0.63, 0.085, 0.037, 0] N m.  A joint the stiction
    holds reads about 1e-16 rad/s of either sign, and sgn of it dithers the Fs term
    (docs/urdf_arms.md); the same plant with the friction box off stops 34 mm short (the
    next test).
    """
    config = setup.config
    trace = pybullet_loop(scenario_arm(setup), config, setup.estimates, setup.dt, 5001)
    summary = summarize(trace, config)
    assert summary['initial_error_norm'] > 0.5
    assert summary['final_error_norm'] < 1e-3
    assert summary['effort_within_bound'] and summary['estimates_in_bounds']
    fs_hat = trace['phi_hat'][:, -7:]
    assert np.all((0.0 <= fs_hat) & (fs_hat <= 3.0))
    assert fs_hat[-1, :4].min() > 0.3            # the estimates moved off their start (0)
    assert np.all(np.abs(trace['tau']) <= torque_bound_per_joint(config))


def test_the_panda_with_static_friction_adapts_fs_and_settles():
    """
    The Panda's stiction file, gains tuned with friction drawn: below 1 mm within 8 s.

    Measured over DDS (2026-12-23, `demo` on both files, 12 s): 0.000 mm at the end,
    below 1 mm from 3.774 s.
    """
    setup = load_scenario(PANDA, PANDA_FRICTION)
    config = setup.config
    trace = pybullet_loop(scenario_arm(setup), config, setup.estimates, setup.dt, 8001)
    summary = summarize(trace, config)
    assert summary['final_error_norm'] < 1e-3 and summary['estimates_in_bounds']
    fs_hat = trace['phi_hat'][:, -7:]
    assert np.all((0.0 <= fs_hat) & (fs_hat <= config.phi_box.upper[-7:]))
    assert np.abs(fs_hat[-1]).max() > 0.05       # the estimates moved off their start (0)
    assert np.all(np.abs(trace['tau']) <= torque_bound_per_joint(config))


def test_without_the_fs_box_the_iiwa_stops_in_the_dead_band():
    """
    Friction off in the controller, on in the plant: the arm stops short (docs/design.md).

    A joint stays at rest only while the friction holds the torque beyond gravity,
    |tau_i - G_i(q)| <= Fs_i, and slides only at that level.  Measured (2026-12-23): 34.2
    to 34.4 mm from 2 s to 6 s; joints 2 and 4 creep at a few mrad/s with |tau_i - G_i|
    at their Fs (2.0 and 1.5 N m), the others at rest.
    """
    setup = load_scenario(IIWA, FRICTION)
    off = load_scenario(IIWA)
    trace = pybullet_loop(scenario_arm(off._replace(plant=setup.plant)), off.config,
                          off.estimates, off.dt, 3001)
    last = slice(-1000, None)                                       # the last second
    # G(q) of the true arm: the regressor of the identity test above, at rest.
    _, phi, _, _ = true_terms(setup.config, setup.plant, trace['q'][-1:])
    gravity = setup.config.model.Y(trace['q'][last], np.zeros((1000, 7))) @ phi
    beyond = np.abs(trace['tau'][last] - gravity)
    rest = np.abs(trace['qdot'][last]) < 1e-9
    assert np.all(np.linalg.norm(trace['e'][last], axis=1) > 0.03)
    assert rest.mean() > 0.5 and np.all(beyond[rest] <= np.broadcast_to(FS, rest.shape)[rest]
                                        + 1e-6)
    assert np.all(np.abs(beyond[~rest] - np.broadcast_to(FS, rest.shape)[~rest]) < 0.02)


DDS_SPAN = 5.0      # [s]: the loop above is below 1 mm from 3.6 s


@pytest.mark.dds
def test_the_iiwa_with_static_friction_settles_over_dds(ros_env, tmp_path):
    """
    Over DDS, both nodes on the two files: the loop above for 0.3 s, then below 1 mm.

    Sample by sample only at first: a joint the plant's stiction holds reads a velocity
    of about 1e-16 rad/s of either sign, and sgn(qdot) turns that rounding into a jump of
    Fs_hat_i in the torque (measured 2026-12-23: the first difference above 1e-9 at
    0.458 s, 0.08 N m on joint 5; 1.5e-3 rad at most over 5 s), where the friction-free
    run of test_urdf_loop stays within 3e-13.  The Fs estimates move inside their box
    and every command is within the bound with its friction part.
    """
    bag = run_demo([IIWA, FRICTION], DDS_SPAN, tmp_path, int(os.environ['ROS_DOMAIN_ID']),
                   timeout=300)
    setup = load_scenario(IIWA, FRICTION)
    config = setup.config
    trace = load_trace(bag, config, setup.plant)
    assert trace['samples_dropped'] == 0
    alone = scenario_loop(IIWA, FRICTION, duration=DDS_SPAN)
    first = {key: value[:300] for key, value in trace.items() if key in LOOP_KEYS + ('t',)}
    assert_same_loop(first, {key: value[:300] for key, value in alone.items()})
    summary = summarize(trace, config)
    assert summary['final_error_norm'] < 1e-3 and summary['estimates_in_bounds']
    fs_hat = trace['phi_hat'][:, -7:]
    assert np.all((0.0 <= fs_hat) & (fs_hat <= 3.0)) and fs_hat[-1, :4].min() > 0.3
    commands = np.array([m.data for _, m in read_topics(bag)[topics.COMMANDS]])
    assert np.all(np.abs(commands) <= torque_bound_per_joint(config))


def test_tune_runs_the_iiwa_with_friction(tmp_path, monkeypatch, capsys):
    """`tune` on both files: the friction case searched, tuned.yaml keeps the Fs box."""
    monkeypatch.setenv('ADAPTIVE_REGULATOR_RUNS', str(tmp_path))
    assert tune.main([IIWA, FRICTION, '--plants', '1', '--holdout', '1', '--duration', '1.05',
                      '--trials', '2', '--friction', 'both']) == 0
    # The stiction model puts the search in the slow engine, and tune says so first.
    assert "note: the 'stiction' friction model runs in the pybullet engine" in \
        capsys.readouterr().err
    folder = next(p for p in tmp_path.iterdir() if p.is_dir())
    tuned = load_scenario(str(folder / 'tuned.yaml')).config
    assert tuned.model.p == 19 and len(tuned.gamma_dynamic) == 19
    np.testing.assert_array_equal(tuned.phi_box.upper[-7:], np.full(7, 3.0))
    assert np.all(torque_bound_per_joint(tuned) <= tuned.effort_limits)
    text = (folder / 'tune.md').read_text()
    assert '| tuned, friction |' in text and '| tuned, friction-free |' in text
    assert 'gravity and friction estimate at its initial guess' in text


def test_the_node_refuses_an_fs_box_update_that_drops_its_estimates(ros_env):
    """In the node: the Fs box may move while it holds Fs_hat; the bound follows it."""
    rclpy.init()
    try:
        node = RegulatorNode(cli_args=['--ros-args', '--params-file', IIWA,
                                       '--params-file', FRICTION])
        est = node._reg.estimates
        moved = est.phi_hat.copy()
        moved[-7:] = 2.5
        node._reg.estimates = Estimates(moved, est.phi_j_hat)
        bound_before = node._bound.copy()
        for value, reason in (([2.0], "friction_upper: the controller's current phi_hat"),
                              ([0.0], 'friction_upper: phi would change from 19 to 12')):
            result = node.set_parameters([Parameter('friction_upper', value=value)])[0]
            assert not result.successful and result.reason.startswith(reason)
        np.testing.assert_array_equal(node._bound, bound_before)
        assert node.set_parameters([Parameter('friction_upper', value=[2.8])])[0].successful
        np.testing.assert_allclose(node._bound, bound_before - 0.2)
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
