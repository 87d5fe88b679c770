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

"""The PyBullet arm against the analytic plant (dynamics, tip, gravity, stiction) and a URDF."""

from adaptive_regulator.core.errors import ConfigError
from adaptive_regulator.core.models import PlanarArm
from adaptive_regulator.core.plant import JointFriction, PlanarPlant
from adaptive_regulator.core.urdf_model import UrdfArm
from adaptive_regulator.params.build import urdf_file
from conftest import five_joint_urdf
import numpy as np
import pybullet
import pytest
from sim_bridge.pybullet_arm import PyBulletArm

LENGTHS = np.array([1.8, 0.81, 0.5])
MASSES = np.array([3.0, 1.5, 0.7])
Q0 = np.array([0.5, -0.5, 0.3])
DT = 1e-3
JOINTS = ['joint1', 'joint2', 'joint3']


def make_plant(gravity=0.0, coulomb=(0.0, 0.0, 0.0), model='sign'):
    """Return the three-link test plant."""
    return PlanarPlant(LENGTHS, MASSES, np.array(coulomb, dtype=float), np.zeros(3),
                       gravity, model, 0.01)


@pytest.fixture
def make_arm():
    """Build PyBulletArms at q0 (at rest) and close them after the test."""
    arms = []

    def build(plant, q0=Q0):
        arms.append(PyBulletArm.planar(plant, JOINTS, q0, np.zeros(3), DT))
        return arms[-1]
    yield build
    for arm in arms:
        arm.close()


def smooth_torques(seed, steps):
    """Return seeded sums of sinusoids, one row per step [N m]."""
    rng = np.random.default_rng(seed)
    amp, freq = rng.normal(0, 2, (3, 3)), rng.uniform(0.5, 5, (3, 3))
    phase = rng.uniform(0, 7, (3, 3))
    t = np.arange(steps)[:, None, None] * DT
    return (amp * np.sin(freq * t + phase)).sum(1)


@pytest.mark.parametrize('gravity', [0.0, 9.81])
def test_follows_analytic_plant(make_arm, gravity):
    plant = make_plant(gravity)
    arm = make_arm(plant)
    q, qdot = Q0.copy(), np.zeros(3)
    joint_error = tip_error = 0.0
    for tau in smooth_torques(seed=3, steps=1000):
        q, qdot = plant.step(q, qdot, tau, DT)
        arm.step(tau)
        q_sim, _ = arm.state()
        joint_error = max(joint_error, np.abs(q_sim - q).max())
        tip = PlanarArm(3).forward_kinematics(q_sim, LENGTHS)
        tip_error = max(tip_error, np.abs(arm.end_effector_position() - [*tip, 0.0]).max())
    assert np.abs(q - Q0).max() > 0.5  # the arm really moved
    # Both are semi-implicit Euler on the same model, so they differ by rounding
    # only: measured 3e-14 rad here (2e-12 rad over other seeds at up to 190 rad/s).
    assert joint_error < 1e-11
    assert tip_error < 1e-12  # measured 1.3e-15 m


def test_gravity_torque_holds_static_pose(make_arm):
    plant = make_plant(gravity=9.81)
    q0 = np.array([0.3, 0.7, -1.1])
    arm = make_arm(plant, q0)
    zeros = [0.0] * 3
    inverse = pybullet.calculateInverseDynamics(arm.body, list(q0), zeros, zeros,
                                                physicsClientId=arm.client)
    hold = plant.terms(q0, np.zeros(3))[1]
    np.testing.assert_allclose(inverse, hold, atol=1e-9)
    for _ in range(500):
        arm.step(hold)
    np.testing.assert_allclose(arm.state()[0], q0, atol=1e-9)
    for _ in range(100):
        arm.step(np.zeros(3))
    assert np.abs(arm.state()[0] - q0).max() > 1e-2  # without it, the arm falls


def test_stiction_holds_below_and_slips_above(make_arm):
    coulomb = np.array([2.0, 1.0, 0.5])
    plant = make_plant(coulomb=coulomb, model='stiction')
    below = make_arm(plant)
    for _ in range(500):
        below.step(0.9 * coulomb * [1, -1, 1])
    q, qdot = below.state()
    np.testing.assert_allclose(q, Q0, atol=1e-9)
    np.testing.assert_allclose(qdot, 0.0, atol=1e-9)

    above = make_arm(plant)
    tau = coulomb * [1.2, 0.0, -1.1]
    q, qdot = Q0.copy(), np.zeros(3)
    for _ in range(500):
        q, qdot = plant.step(q, qdot, tau, DT)
        above.step(tau)
    q_sim, qdot_sim = above.state()
    assert np.abs(qdot_sim[[0, 2]]).min() > 1e-2
    # The same impulse-based stiction as PlanarPlant._stick (measured 1e-15 rad apart).
    np.testing.assert_allclose(q_sim, q, atol=1e-9)


def assert_gravity_holds(arm, model, q0):
    """Assert that the model's gravity torque at q0, for 200 steps, holds the arm at q0."""
    hold = model.Y(q0, np.zeros(model.n)) @ model.phi_values()
    for _ in range(200):
        arm.step(hold)
    np.testing.assert_allclose(arm.state()[0], q0, atol=1e-8)


def test_urdf_arm_chain_pose_and_gravity():
    """A URDF arm: joints from the URDF chain, the tool point in double precision, gravity."""
    urdf, tool = urdf_file('pybullet_data/kuka_iiwa/model.urdf'), [0.01, -0.02, 0.1]
    model = UrdfArm(urdf_path=urdf, base_link='lbr_iiwa_link_0', tip_link='lbr_iiwa_link_7',
                    tool_offset=tool)
    rng = np.random.default_rng(3)
    q0 = rng.uniform(-1.5, 1.5, 7)
    arm = PyBulletArm(urdf, 'lbr_iiwa_link_7', tool, [0.0, 0.0, -9.81],
                      JointFriction(np.zeros(7), np.zeros(7)), q0, np.zeros(7), DT)
    try:
        assert arm.joint_names == list(model.joint_names)
        # Through the centre of mass: rounding level, not PyBullet's 1e-7 m link frame.
        np.testing.assert_allclose(arm.end_effector_position(),
                                   model.forward_kinematics(q0, model.phi_j_values()),
                                   atol=1e-12)
        assert_gravity_holds(arm, model, q0)
    finally:
        arm.close()
    with pytest.raises(ConfigError, match='^tip_link:'):
        PyBulletArm(urdf, 'no_such_link', tool, [0.0, 0.0, -9.81],
                    JointFriction(np.zeros(7), np.zeros(7)), q0, np.zeros(7), DT)


def test_a_link_without_inertial_is_massless_as_in_the_urdf(tmp_path):
    """A link without <inertial> weighs 1 kg in PyBullet; in the plant, as in the model, 0."""
    urdf = tmp_path / 'five.urdf'
    urdf.write_text(five_joint_urdf())        # its 'flange' has no <inertial>
    model = UrdfArm(urdf_path=str(urdf), base_link='base', tip_link='flange')
    q0 = np.random.default_rng(4).uniform(-1.5, 1.5, 5)
    arm = PyBulletArm(str(urdf), 'flange', [0.0, 0.0, 0.0], [0.0, 0.0, -9.81],
                      JointFriction(np.zeros(5), np.zeros(5)), q0, np.zeros(5), DT)
    try:
        assert_gravity_holds(arm, model, q0)
    finally:
        arm.close()


def test_mass_matrix_is_the_analytic_one(make_arm):
    """The M(q) of PyBullet, which V of a URDF arm uses, is the analytic plant's."""
    plant = make_plant(gravity=9.81)
    arm = make_arm(plant)
    for q in np.random.default_rng(5).uniform(-np.pi, np.pi, (20, 3)):
        np.testing.assert_allclose(arm.mass_matrix(q), plant.mass_matrix(q), rtol=1e-9,
                                   atol=1e-12)


def test_urdf_chain_points_are_pybullets_link_frames():
    """The arm a URDF model draws for the true phi_J: PyBullet's link frames, then the tool."""
    urdf, tool = urdf_file('pybullet_data/kuka_iiwa/model.urdf'), [0.01, -0.02, 0.1]
    model = UrdfArm(urdf_path=urdf, base_link='lbr_iiwa_link_0', tip_link='lbr_iiwa_link_7',
                    tool_offset=tool)
    q0 = np.random.default_rng(4).uniform(-1.5, 1.5, 7)
    arm = PyBulletArm(urdf, 'lbr_iiwa_link_7', tool, [0.0, 0.0, 0.0],
                      JointFriction(np.zeros(7), np.zeros(7)), q0, np.zeros(7), DT)
    try:
        frames = [pybullet.getLinkState(arm.body, j, computeForwardKinematics=True,
                                        physicsClientId=arm.client)[4] for j in arm.joints]
        points = model.chain_points(q0, model.phi_j_values())
        np.testing.assert_allclose(points[1:-1], frames, atol=1e-6)    # single precision
        np.testing.assert_allclose(points[-1], arm.end_effector_position(), atol=1e-12)
    finally:
        arm.close()


def test_energy_is_the_analytic_one():
    """Kinetic 0.5 qdot^T M qdot and potential from the centres of mass, under gravity."""
    plant = make_plant(gravity=9.81)
    arm = PyBulletArm.planar(plant, JOINTS, Q0, np.array([0.3, -0.2, 0.1]), DT)
    try:
        kinetic, total, q = arm.energy()
        qdot = np.array([0.3, -0.2, 0.1])
        assert kinetic == pytest.approx(0.5 * qdot @ plant.mass_matrix(Q0) @ qdot, rel=1e-9)
        rise = np.sin(np.cumsum(Q0)) * LENGTHS        # gravity along -y: the rods' rise
        heights = np.cumsum(rise) - 0.5 * rise          # of each rod's centre
        assert total - kinetic == pytest.approx(9.81 * MASSES @ heights, rel=1e-9)
        np.testing.assert_array_equal(q, Q0)
    finally:
        arm.close()


def test_fast_motion_under_saturated_efforts_is_not_failed_physics():
    """The paper arm at its effort limits for 1 s: past 100 rad/s, its energy still balances."""
    plant = PlanarPlant(np.array([1.8, 0.81]), np.array([3.0, 1.5]), np.zeros(2), np.zeros(2),
                        0.0, 'sign', 0.01)
    arm = PyBulletArm.planar(plant, ['joint1', 'joint2'], [0.5, -0.5], np.zeros(2), DT)
    try:
        speeds = []
        for _ in range(1000):
            arm.step(np.array([500.0, -200.0]))
            assert arm.physics_failure() == ''
            speeds.append(np.abs(arm.state()[1]).max())
        assert max(speeds) > 100.0          # what the old speed check took for failed physics
        assert arm.over_speed(100.0).startswith("joint 'joint2' moves at")
        assert 'beyond its max_joint_speed (the URDF gives no <limit velocity>)' in \
            arm.over_speed(100.0)
        assert arm.over_speed(1e9) == ''
        arm.hold(arm.state()[0])
        assert not arm.state()[1].any() and arm.over_speed(100.0) == ''
    finally:
        arm.close()


def test_physics_pybullet_cannot_integrate_is_told_by_the_energy():
    """pybullet_data's xArm6 at 0.001 s: the energy grows from nothing within three steps."""
    zeros = np.zeros(6)
    arm = PyBulletArm(urdf_file('pybullet_data/xarm/xarm6_robot.urdf'), 'link6', [0, 0, 0],
                      [0, 0, -9.81], JointFriction(zeros, zeros), zeros, zeros, DT)
    try:
        failures = []
        for _ in range(5):
            arm.step(np.array([0.0] * 5 + [0.02]))
            failures.append(arm.physics_failure())
        assert failures[:2] == ['', ''] and failures[2].startswith('the energy grew by '), failures
        assert "joint 'joint6' moves at" in failures[2]
    finally:
        arm.close()
