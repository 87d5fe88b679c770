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

"""UrdfArm against finite differences, PyBullet and PlanarArm; its bounds; bad input."""

import contextlib
import re

from adaptive_regulator.core.bounds import torque_bound_per_joint
from adaptive_regulator.core.errors import ConfigError
from adaptive_regulator.core.models import PlanarArm
from adaptive_regulator.core.regulator import RegulatorConfig, step
from adaptive_regulator.core.urdf_model import check_task_space, UrdfArm
from adaptive_regulator.tools.lib.scenario import load_regulator
from conftest import five_joint_urdf
import numpy as np
import pybullet
import pybullet_data
import pytest
from sim_bridge.arm_urdf import planar_arm_urdf
from sim_bridge.pybullet_arm import massless_links
from sim_bridge.sim_node import load_arm

IIWA = pybullet_data.getDataPath() + '/kuka_iiwa/model.urdf'
PANDA = pybullet_data.getDataPath() + '/franka_panda/panda.urdf'
TOOL = (0.01, -0.02, 0.1)


def rotation(axis, angle):
    """Return the rotation by ``angle`` about the unit vector ``axis``."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


CAMERA = rotation(np.array([1.0, 2.0, 2.0]) / 3.0, 0.7)


def quaternion_matrix(quaternion):
    """Return the rotation matrix of a PyBullet quaternion (x, y, z, w), in double precision."""
    x, y, z, w = quaternion
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _origin(rng, rpy=True):
    xyz = ' '.join(f'{v:.4f}' for v in rng.uniform(-0.3, 0.3, 3))
    angles = ' '.join(f'{v:.4f}' for v in (rng.uniform(-np.pi, np.pi, 3) if rpy else [0] * 3))
    return f'<origin xyz="{xyz}" rpy="{angles}"/>'


def odd_chain_urdf(seed=3):
    """
    Return a random URDF with every feature the model handles.

    Tilted joint origins, skew axes that are not unit vectors, a continuous
    joint, a fixed joint mid-chain, a tool link on a fixed flange and tilted
    inertial frames, except the base's: PyBullet's inverse dynamics takes
    gravity in the base's inertial frame (checked: a tilted one tilts gravity).
    """
    rng = np.random.default_rng(seed)
    types = ['revolute', 'continuous', 'fixed', 'revolute', 'revolute', 'fixed']
    parts = ['<robot name="odd">']
    for k in range(len(types) + 1):
        inertia = ' '.join(f'{a}="{v:.3f}"' for a, v in
                           zip(['ixx', 'iyy', 'izz'], rng.uniform(0.06, 0.1, 3)))
        parts.append(f'<link name="l{k}"><inertial>{_origin(rng, rpy=k > 0)}'
                     f'<mass value="{rng.uniform(0.5, 2.0):.3f}"/>'
                     f'<inertia {inertia} ixy="0" ixz="0" iyz="0"/></inertial></link>')
    for k, kind in enumerate(types):
        axis = ' '.join(f'{v:.3f}' for v in 2 * rng.normal(size=3))
        limit = '<limit effort="40" lower="-3" upper="3" velocity="1"/>' * (kind == 'revolute')
        parts.append(f'<joint name="j{k + 1}" type="{kind}"><parent link="l{k}"/>'
                     f'<child link="l{k + 1}"/>{_origin(rng)}<axis xyz="{axis}"/>{limit}'
                     '<dynamics damping="0" friction="0.3"/></joint>')
    parts.append('</robot>')
    return '\n'.join(parts)


@pytest.fixture(scope='module')
def odd_urdf(tmp_path_factory):
    """Write odd_chain_urdf to a file; return its path."""
    path = tmp_path_factory.mktemp('urdf') / 'odd.urdf'
    path.write_text(odd_chain_urdf())
    return str(path)


def iiwa(**kwargs):
    """Return the KUKA iiwa with the test tool and camera."""
    return UrdfArm(urdf_path=IIWA, base_link='lbr_iiwa_link_0', tip_link='lbr_iiwa_link_7',
                   tool_offset=TOOL, camera_rotation=CAMERA, **kwargs)


def odd(path, **kwargs):
    """Return the odd chain's model, tool on the fixed flange l6."""
    return UrdfArm(urdf_path=path, base_link='l0', tip_link='l6', tool_offset=TOOL,
                   camera_rotation=CAMERA, **kwargs)


@pytest.fixture(params=['iiwa', 'odd'])
def arm_and_urdf(request, odd_urdf):
    """Yield (model, URDF path, tip link) for each test arm."""
    if request.param == 'iiwa':
        return iiwa(friction=True), IIWA, 'lbr_iiwa_link_7'
    return odd(odd_urdf, friction=True), odd_urdf, 'l6'


@contextlib.contextmanager
def bullet(path):
    """
    Yield (client, body, {link name: index}) of a fixed-base PyBullet arm with gravity.

    A link without <inertial> is massless, as PyBulletArm sets it (PyBullet gives it 1 kg).
    """
    client = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(path, useFixedBase=True,
                                 flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
                                 physicsClientId=client)
        pybullet.setGravity(0, 0, -9.81, physicsClientId=client)
        links = {pybullet.getJointInfo(body, j, physicsClientId=client)[12].decode(): j
                 for j in range(pybullet.getNumJoints(body, physicsClientId=client))}
        for name in massless_links(path) & set(links):
            pybullet.changeDynamics(body, links[name], mass=0.0,
                                    localInertiaDiagonal=[0, 0, 0], physicsClientId=client)
        yield client, body, links
    finally:
        pybullet.disconnect(client)


def movable(client, body, names):
    """Return the PyBullet joint indices of ``names``, checking they are its movable joints."""
    index = {}
    for j in range(pybullet.getNumJoints(body, physicsClientId=client)):
        info = pybullet.getJointInfo(body, j, physicsClientId=client)
        if info[2] != pybullet.JOINT_FIXED:
            index[info[1].decode()] = j
    assert sorted(index) == sorted(names)
    return [index[name] for name in names]


def fd_jacobian(arm, q, phi_j, h=1e-6):
    """Return dx/dq by central differences of forward_kinematics, (m, n)."""
    steps = h * np.eye(arm.n)
    return np.stack([(arm.forward_kinematics(q + d, phi_j)
                      - arm.forward_kinematics(q - d, phi_j)) / (2 * h) for d in steps], -1)


def test_iiwa_structure():
    """Joint names, effort limits and the parameter counts reported for the iiwa."""
    arm = iiwa(friction=True)
    assert arm.joint_names == tuple(f'lbr_iiwa_joint_{k}' for k in range(1, 8))
    np.testing.assert_array_equal(arm.effort_limits, np.full(7, 300.0))
    assert (arm.n, arm.m, arm.p2) == (7, 3, 8)
    assert 'known' not in arm.phi_j_names
    assert arm.p == 12 + 7 and arm.phi_names[-7:] == tuple(f'Fs{i}' for i in range(1, 8))
    assert len(arm.full_names) == 84


def test_kinematics_match_finite_differences_and_pybullet(arm_and_urdf):
    """Property 6: Y_J phi_J = J^T xi, J from differences of h and from PyBullet; h too."""
    arm, path, tip = arm_and_urdf
    rng = np.random.default_rng(1)
    phi_j = arm.phi_j_values()
    with bullet(path) as (client, body, links):
        joints = movable(client, body, arm.joint_names)
        for _ in range(5):
            q, xi = rng.uniform(-np.pi, np.pi, arm.n), rng.normal(size=3)
            jac = fd_jacobian(arm, q, phi_j)
            np.testing.assert_allclose(arm.Y_J(q, xi) @ phi_j, jac.T @ xi, atol=1e-8)
            np.testing.assert_allclose(arm.jacobian(q, phi_j), jac, atol=1e-8)
            for j, angle in zip(joints, q):
                pybullet.resetJointState(body, j, angle, physicsClientId=client)
            state = pybullet.getLinkState(body, links[tip], computeForwardKinematics=True,
                                          physicsClientId=client)
            tool = np.array(state[4]) + quaternion_matrix(state[5]) @ TOOL
            # PyBullet's link states are good to about 1e-7 m (single precision).
            np.testing.assert_allclose(arm.forward_kinematics(q, phi_j), CAMERA @ tool,
                                       atol=1e-6)
            # Measured: PyBullet takes the point from the link frame's origin, but along
            # the axes of the inertial frame (state[3] is that frame's local rotation).
            local = quaternion_matrix(state[3]).T @ TOOL
            linear, _ = pybullet.calculateJacobian(body, links[tip], list(local), list(q),
                                                   [0.0] * arm.n, [0.0] * arm.n,
                                                   physicsClientId=client)
            np.testing.assert_allclose(arm.jacobian(q, phi_j), CAMERA @ np.array(linear),
                                       atol=1e-6)


def test_regressors_broadcast_like_the_regulator(odd_urdf):
    """Y_J(q[..., None, :], xi stacked) and Y(q, qdot) over batch axes match one-by-one calls."""
    arm = odd(odd_urdf, friction=True)
    rng = np.random.default_rng(2)
    q, qdot = rng.uniform(-3, 3, (5, arm.n)), rng.normal(size=(5, arm.n))
    xi = rng.normal(size=(5, 2, 3))
    y_j, y = arm.Y_J(q[..., None, :], xi), arm.Y(q, qdot, 0.1)
    assert y_j.shape == (5, 2, arm.n, arm.p2) and y.shape == (5, arm.n, arm.p)
    for b in range(5):
        for k in range(2):
            np.testing.assert_allclose(y_j[b, k], arm.Y_J(q[b], xi[b, k]), atol=1e-14)
        np.testing.assert_allclose(y[b], arm.Y(q[b], qdot[b], 0.1), atol=1e-14)
    assert arm.Y(q, np.zeros(arm.n)).shape == (5, arm.n, arm.p)


def test_gravity_matches_pybullet(arm_and_urdf):
    """Eq. (6): Y(q, 0) phi = G(q) from PyBullet; with qdot, plus F_s sgn(qdot)."""
    arm, path, _ = arm_and_urdf
    rng = np.random.default_rng(3)
    coulomb = rng.uniform(0.1, 2.0, arm.n)
    phi, phi_fs = arm.phi_values(), arm.phi_values(coulomb=coulomb)
    with bullet(path) as (client, body, _):
        movable(client, body, arm.joint_names)
        for _ in range(5):
            q, qdot = rng.uniform(-np.pi, np.pi, arm.n), rng.normal(size=arm.n)
            gravity = np.array(pybullet.calculateInverseDynamics(
                body, list(q), [0.0] * arm.n, [0.0] * arm.n, physicsClientId=client))
            assert np.abs(gravity).max() > 1.0
            np.testing.assert_allclose(arm.Y(q, np.zeros(arm.n)) @ phi, gravity,
                                       rtol=1e-9, atol=1e-9 * np.abs(gravity).max())
            np.testing.assert_allclose(arm.Y(q, qdot) @ phi_fs, gravity + coulomb * np.sign(qdot),
                                       rtol=1e-9, atol=1e-9 * np.abs(gravity).max())
            np.testing.assert_allclose(arm.Y(q, qdot, 0.5) @ phi_fs,
                                       gravity + coulomb * np.tanh(qdot / 0.5), atol=1e-8)


@pytest.mark.parametrize('name', ['panda', 'camera'])
def test_links_off_the_chain_ride_with_the_link_they_hang_from(name, tmp_path):
    """
    Y(q, 0) phi = G(q) of PyBullet with the off-chain joints at 0.

    The Panda's fingers hang from the tip on prismatic joints; the camera is fixed to
    link l2 of the five-joint arm, mid-chain.
    """
    if name == 'panda':
        path, base, tip = PANDA, 'panda_link0', 'panda_hand'
    else:
        path, base, tip = tmp_path / 'arm.urdf', 'base', 'flange'
        path.write_text(five_joint_urdf(branch='fixed'))
    arm = UrdfArm(urdf_path=path, base_link=base, tip_link=tip)
    rng = np.random.default_rng(4)
    with bullet(str(path)) as (client, body, _):
        infos = [pybullet.getJointInfo(body, j, physicsClientId=client)
                 for j in range(pybullet.getNumJoints(body, physicsClientId=client))]
        moving = [info[1].decode() for info in infos if info[2] != pybullet.JOINT_FIXED]
        chain = [moving.index(joint) for joint in arm.joint_names]
        assert len(moving) > arm.n or name == 'camera'
        for _ in range(5):
            q = np.zeros(len(moving))
            q[chain] = rng.uniform(-np.pi, np.pi, arm.n)
            gravity = np.array(pybullet.calculateInverseDynamics(
                body, list(q), [0.0] * q.size, [0.0] * q.size, physicsClientId=client))
            np.testing.assert_allclose(arm.Y(q[chain], np.zeros(arm.n)) @ arm.phi_values(),
                                       gravity[chain], rtol=1e-9, atol=1e-9)


def test_base_parameters_are_exact_and_identifiable(arm_and_urdf):
    """Y_full phi_full = Y phi_base for any masses and lengths; Y has full column rank."""
    arm, _, _ = arm_and_urdf
    rng = np.random.default_rng(4)
    q = rng.uniform(-np.pi, np.pi, (40, arm.n))
    for _ in range(3):
        masses = arm.masses * rng.uniform(0.5, 1.5, arm.masses.size)
        coms = arm.coms + rng.uniform(-0.05, 0.05, arm.coms.shape)
        phi_j = arm.phi_j_values(rng.uniform(0.5, 1.5, arm.p2))
        full = arm.full_gravity_regressor(q) @ arm.full_values(masses, coms, phi_j)
        base = arm.Y(q, np.zeros(arm.n)) @ arm.phi_values(masses, coms, phi_j)
        assert np.abs(full).max() > 1.0
        np.testing.assert_allclose(base, full, atol=1e-10 * np.abs(full).max())
    stacked = arm.Y(q, rng.normal(size=(40, arm.n))).reshape(-1, arm.p)
    assert np.linalg.matrix_rank(stacked) == arm.p
    assert len(arm.describe_phi()) == arm.p - arm.n


@pytest.mark.parametrize('uncertain', [None, ['lbr_iiwa_joint_3.y', 'lbr_iiwa_joint_6.z']])
def test_bounds_hold_and_are_tight(uncertain):
    """|Y| <= Y_bound, ||Y_J(q, .)[i, k]|| <= Y_J_bound, ||h|| <= max_reach, phi in its box."""
    arm = iiwa(friction=True, kinematic_parameters=uncertain)
    assert ('known' in arm.phi_j_names) == (uncertain is not None)
    rng = np.random.default_rng(5)
    q, qdot = rng.uniform(-np.pi, np.pi, (4000, arm.n)), rng.normal(size=(4000, arm.n))
    y = np.abs(arm.Y(q, qdot))
    assert np.all(y <= arm.Y_bound() + 1e-12)
    # Tight: every nonzero bound is nearly reached by some sampled q (4000 of them).
    assert np.all(y.max(axis=0)[arm.Y_bound() > 0] > 0.98 * arm.Y_bound()[arm.Y_bound() > 0])
    norms = np.linalg.norm(arm.Y_J(q[:, None, :], np.eye(3)), axis=1)
    bound = arm.Y_J_bound()
    assert bound.shape == (arm.n, arm.p2)
    assert np.all(norms <= bound + 1e-12)
    uncertain_cols = slice(0, arm.p2 - int(uncertain is not None))      # all but 'known'
    reached = norms.max(axis=0)[:, uncertain_cols]
    assert np.all(reached[bound[:, uncertain_cols] > 0] > 0.98)
    # Reach over the box |phi_J| <= 1.5 |phi_J true|.
    phi_j = arm.phi_j_values()
    reach = arm.max_reach(1.5 * np.abs(phi_j))
    sampled = rng.uniform(-1.5, 1.5, (4000, arm.p2)) * phi_j
    assert np.linalg.norm(arm.forward_kinematics(q, sampled), axis=-1).max() <= reach


@pytest.mark.parametrize('name', ['iiwa', 'panda', 'odd'])
def test_gravity_bound_holds_and_is_no_looser_than_y_bound(name, odd_urdf):
    """|G_i(q; phi)| <= gravity_bound(|phi| box) for phi in a box; <= the Y_bound sum."""
    arm = {'iiwa': lambda: iiwa(friction=True), 'odd': lambda: odd(odd_urdf, friction=True),
           'panda': lambda: UrdfArm(urdf_path=PANDA, base_link='panda_link0',
                                    tip_link='panda_hand', tool_offset=TOOL,
                                    camera_rotation=CAMERA, friction=True)}[name]()
    rng = np.random.default_rng(11)
    phi = arm.phi_values()
    lower, upper = phi - 0.3 * np.abs(phi) - 0.01, phi + 0.3 * np.abs(phi) + 0.01
    phi_abs = np.maximum(np.abs(lower), np.abs(upper))
    bound = arm.gravity_bound(phi_abs)
    q = rng.uniform(-np.pi, np.pi, (3000, arm.n))
    gravity = arm.Y(q, np.zeros_like(q))
    for corner in rng.integers(0, 2, (64, arm.p)).astype(bool):
        sampled = np.where(corner, upper, lower)
        sampled[-arm.n:] = 0.0                                    # the Fs entries
        assert np.all(np.abs(gravity @ sampled) <= bound + 1e-9)
    is_gravity = np.arange(arm.p) < arm.p - arm.n
    triangle = arm.Y_bound()[:, is_gravity] @ phi_abs[is_gravity]
    assert np.all(bound <= triangle + 1e-12)
    if name == 'panda':          # its links' mass moments have two components per frame
        assert bound[1] < 0.95 * triangle[1]


def test_reach_is_attained_by_the_stretched_iiwa():
    """With the tool along the last axis, max_reach is ||h(0)||: the arm points straight up."""
    arm = UrdfArm(urdf_path=IIWA, base_link='lbr_iiwa_link_0', tip_link='lbr_iiwa_link_7',
                  tool_offset=(0, 0, 0.1), camera_rotation=CAMERA)
    phi_j = arm.phi_j_values()
    np.testing.assert_allclose(np.linalg.norm(arm.forward_kinematics(np.zeros(7), phi_j)),
                               arm.max_reach(phi_j), rtol=1e-12)
    np.testing.assert_allclose(arm.max_reach(phi_j), 0.36 + 0.42 + 0.4 + 0.081 + 0.1)


def test_phi_bounds_contain_sampled_plants(odd_urdf):
    """Eq. (7): boxes from mass, length, centre-of-mass and friction boxes contain phi."""
    arm = odd(odd_urdf, friction=True)
    rng = np.random.default_rng(6)
    phi_j = arm.phi_j_values()
    m_lo, m_hi = 0.5 * arm.masses, 1.5 * arm.masses
    t_lo, t_hi = phi_j - 0.05, phi_j + 0.05
    c_lo, c_hi = arm.coms - 0.02, arm.coms + 0.02
    lower, upper = arm.phi_bounds(m_lo, m_hi, t_lo, t_hi, c_lo, c_hi, np.zeros(arm.n),
                                  np.ones(arm.n))
    assert lower.shape == upper.shape == (arm.p,) and np.all(upper - lower > 0)
    for _ in range(300):
        phi = arm.phi_values(rng.uniform(m_lo, m_hi), rng.uniform(c_lo, c_hi),
                             rng.uniform(t_lo, t_hi), rng.uniform(0, 1, arm.n))
        assert np.all((lower <= phi) & (phi <= upper))
    with pytest.raises(ConfigError, match='mass_upper: lies below'):
        arm.phi_bounds(m_hi, m_lo, t_lo, t_hi)
    np.testing.assert_allclose(arm.phi_values()[-arm.n:], 0.3)      # URDF friction
    point = arm.phi_bounds(arm.masses, arm.masses, phi_j, phi_j)
    np.testing.assert_allclose(point[0], arm.phi_values(), atol=1e-14)
    np.testing.assert_allclose(point[1], arm.phi_values(), atol=1e-14)


def test_known_translations_and_constant_offset():
    """'known' lumps the known moving translations (value 1); the base offset is constant."""
    full = iiwa()
    arm = iiwa(kinematic_parameters=['tool.z', 'lbr_iiwa_joint_4.z'])
    assert arm.phi_j_names == ('tool.z', 'lbr_iiwa_joint_4.z', 'known')
    np.testing.assert_allclose(arm.phi_j_values(), [TOOL[2], 0.2155, 1.0])
    q = np.random.default_rng(7).uniform(-3, 3, (20, 7))
    np.testing.assert_allclose(arm.forward_kinematics(q, arm.phi_j_values()),
                               full.forward_kinematics(q, full.phi_j_values()), atol=1e-14)
    # Only the uncertain components scale; the lumped ones (joint 3 ...) and the
    # base column 0.36 m stay.
    longer = arm.phi_j_values(2.0)
    np.testing.assert_allclose(longer, [2 * TOOL[2], 2 * 0.2155, 1.0])
    x0 = CAMERA.T @ arm.forward_kinematics(np.zeros(7), longer)
    np.testing.assert_allclose(x0, [TOOL[0], TOOL[1], 0.36 + 0.2045 + 2 * 0.2155 + 0.1845
                                    + 0.2155 + 0.081 + 2 * TOOL[2]], atol=1e-12)


def test_planar_kinematics_match_planar_arm(tmp_path):
    """Joint axes along base z, links along x: x[:2] and the planar Y_J are PlanarArm's."""
    lengths = [1.8, 0.81]
    path = tmp_path / 'planar.urdf'
    path.write_text(planar_arm_urdf(lengths, [3.0, 1.5], ['j1', 'j2']))
    arm = UrdfArm(urdf_path=str(path), base_link='base', tip_link='link2',
                  tool_offset=(lengths[1], 0, 0))
    planar = PlanarArm(2)
    assert arm.phi_j_names == ('j2.x', 'tool.x') and arm.p == 0
    np.testing.assert_allclose(arm.phi_j_values(), lengths)
    rng = np.random.default_rng(8)
    q, xi = rng.uniform(-np.pi, np.pi, (50, 2)), rng.normal(size=(50, 2))
    x = arm.forward_kinematics(q, arm.phi_j_values())
    np.testing.assert_allclose(x[:, :2], planar.forward_kinematics(q, np.array(lengths)),
                               atol=1e-14)
    np.testing.assert_allclose(x[:, 2], 0.0, atol=1e-14)
    xi3 = np.concatenate([xi, np.zeros((50, 1))], axis=-1)
    np.testing.assert_allclose(arm.Y_J(q, xi3), planar.Y_J(q, xi), atol=1e-14)
    np.testing.assert_allclose(arm.Y_J_bound(), planar.Y_J_bound())
    np.testing.assert_allclose(arm.max_reach(lengths), planar.max_reach(lengths))


def test_vertical_planar_gravity_matches_planar_arm(tmp_path):
    """Axes along -y: the arm moves in the x-z plane, where PlanarArm's (x, y) are base (x, z)."""
    lengths, masses = np.array([1.8, 0.81]), np.array([3.0, 1.5])
    path = tmp_path / 'vertical.urdf'
    path.write_text(planar_arm_urdf(lengths, masses, ['j1', 'j2']).replace(
        '<axis xyz="0 0 1"/>', '<axis xyz="0 -1 0"/>'))
    arm = UrdfArm(urdf_path=str(path), base_link='base', tip_link='link2',
                  tool_offset=(lengths[1], 0, 0), gravity=9.81)
    planar = PlanarArm(2, gravity=9.81)
    theta = [masses[0] * lengths[0] / 2 + masses[1] * lengths[0], masses[1] * lengths[1] / 2]
    moments = [arm.phi_names.index(f'link{k}.moment_x') for k in (1, 2)]
    np.testing.assert_allclose(arm.phi_values()[moments], theta)
    q = np.random.default_rng(9).uniform(-np.pi, np.pi, (50, 2))
    y_planar = planar.Y(q, np.zeros_like(q))[..., :2]
    np.testing.assert_allclose(arm.Y(q, np.zeros(2))[..., moments], y_planar, atol=1e-12)
    np.testing.assert_allclose(arm.Y(q, np.zeros(2)) @ arm.phi_values(), y_planar @ theta,
                               atol=1e-12)
    x = arm.forward_kinematics(q, arm.phi_j_values())
    np.testing.assert_allclose(x[:, [0, 2]], planar.forward_kinematics(q, lengths), atol=1e-14)


PRISMATIC = """<robot name="slide">
  <link name="a"/><link name="b"/><link name="c"/>
  <joint name="hinge" type="revolute"><parent link="a"/><child link="b"/>
    <limit effort="1" lower="-1" upper="1" velocity="1"/></joint>
  <joint name="slider" type="prismatic"><parent link="b"/><child link="c"/>
    <limit effort="1" lower="0" upper="1" velocity="1"/></joint>
</robot>"""


@pytest.mark.parametrize('kwargs, message', [
    ({'tip_link': 'nope'}, "tip_link: no link 'nope'"),
    ({'base_link': 'lbr_iiwa_link_9'}, "base_link: no link 'lbr_iiwa_link_9'"),
    ({'base_link': 'lbr_iiwa_link_5', 'tip_link': 'lbr_iiwa_link_2'},
     "base_link: 'lbr_iiwa_link_5' is not an ancestor"),
    ({'base_link': 'lbr_iiwa_link_3', 'tip_link': 'lbr_iiwa_link_3'}, 'tip_link: no revolute'),
    ({'kinematic_parameters': ['lbr_iiwa_joint_3.w']},
     "kinematic_parameters: unknown kinematic parameter 'lbr_iiwa_joint_3.w'"),
    ({'kinematic_parameters': ['lbr_iiwa_joint_1.z']},
     "kinematic_parameters: 'lbr_iiwa_joint_1.z' does not affect"),
    ({'kinematic_parameters': ['lbr_iiwa_joint_2.z']},
     "kinematic_parameters: 'lbr_iiwa_joint_2.z' does not affect"),
    ({'kinematic_parameters': ['tool.z', 'tool.z']}, 'kinematic_parameters: repeated'),
    ({'tool_offset': (0, 1)}, 'tool_offset: expected 3'),
    ({'camera_rotation': 2 * np.eye(3)}, 'camera_rotation: expected a 3x3 rotation'),
    ({'gravity': -9.81}, 'gravity: expected a magnitude'),
])
def test_bad_arguments_are_named(kwargs, message):
    """Each bad argument raises a ConfigError whose message names it."""
    args = {'urdf_path': IIWA, 'base_link': 'lbr_iiwa_link_0', 'tip_link': 'lbr_iiwa_link_7'}
    with pytest.raises(ConfigError, match=message):
        UrdfArm(**{**args, **kwargs})


def test_prismatic_joint_is_rejected(tmp_path):
    """A prismatic joint on the chain is named in the error."""
    path = tmp_path / 'slide.urdf'
    path.write_text(PRISMATIC)
    with pytest.raises(ConfigError, match="joint 'slider' is prismatic"):
        UrdfArm(urdf_path=str(path), base_link='a', tip_link='c')
    assert UrdfArm(urdf_path=str(path), base_link='a', tip_link='b').n == 1


@pytest.mark.parametrize('text, line', [
    (PRISMATIC.replace('</joint>', '</jiont>', 1), 4),     # a typo in a closing tag
    (PRISMATIC[:200], 4),                                   # a truncated copy
])
def test_an_xml_syntax_error_is_named_with_its_line(text, line, tmp_path):
    """The error, not what yourdfpy's parser reads up to it when it recovers."""
    path = tmp_path / 'broken.urdf'
    path.write_text(text)
    with pytest.raises(ConfigError, match=f"urdf_path: '{re.escape(str(path))}' is not "
                       f'well-formed XML: .* at line {line}, column'):
        UrdfArm(urdf_path=str(path), base_link='a', tip_link='b')


def test_the_plant_names_the_xml_syntax_error_too(tmp_path):
    """The line is named, where PyBullet itself says only 'Cannot load URDF file.'."""
    path = tmp_path / 'broken.urdf'
    path.write_text(PRISMATIC[:200])
    values = {'urdf_path': str(path), 'tip_link': 'b', 'tool_offset': [0.0] * 3,
              'gravity': 9.81, 'gui': False}
    with pytest.raises(ConfigError, match='urdf_path: .* is not well-formed XML: .* at line 4'):
        load_arm(values, None, [0.0], [0.0], 0.001)


def test_a_chain_shorter_than_the_task_space_is_refused(tmp_path):
    """The config route refuses fewer joints than x has axes; the model alone holds them."""
    path = tmp_path / 'slide.urdf'
    path.write_text(PRISMATIC)
    arm = UrdfArm(urdf_path=str(path), base_link='a', tip_link='b')
    with pytest.raises(ConfigError, match=r"tip_link: 1 movable joint\(s\) \(hinge\) from 'a' "
                       "to 'b', fewer than the 3 axes of the task space"):
        check_task_space(arm)
    assert check_task_space(iiwa()).n == 7
    override = tmp_path / 'short.yaml'
    override.write_text('regulator:\n  ros__parameters:\n    tip_link: lbr_iiwa_link_2\n')
    with pytest.raises(ConfigError, match=r'tip_link: 2 movable joint\(s\)'):
        load_regulator('config/kuka_iiwa.yaml', str(override))


def test_runs_in_the_regulator():
    """The model drops into RegulatorConfig: boxes from phi_bounds, a batched step."""
    arm = iiwa(friction=True, kinematic_parameters=['lbr_iiwa_joint_4.z', 'tool.z'])
    phi_j = arm.phi_j_values()
    j_lo, j_hi = np.append(0.8 * phi_j[:-1], 1.0), np.append(1.2 * phi_j[:-1], 1.0)
    lower, upper = arm.phi_bounds(0.5 * arm.masses, 1.5 * arm.masses, j_lo, j_hi,
                                  coulomb_lower=np.zeros(7), coulomb_upper=np.ones(7))
    config, est = RegulatorConfig.create(
        arm, setpoint=[0.4, 0.2, 0.6], kp=[50.0] * 3, kv=[5.0] * 7, epsilon=0.01,
        gamma_dynamic=[1.0] * arm.p, gamma_kinematic=[1.0] * arm.p2,
        phi_initial=(lower + upper) / 2, phi_lower=lower, phi_upper=upper,
        phi_j_initial=(j_lo + j_hi) / 2, phi_j_lower=j_lo, phi_j_upper=j_hi,
        effort_limits=arm.effort_limits)
    rng = np.random.default_rng(11)
    q, qdot = rng.uniform(-2, 2, (4, 7)), rng.normal(size=(4, 7))
    est, tau, e = step(config, est, q, qdot, arm.forward_kinematics(q, phi_j), 1e-3)
    assert tau.shape == (4, 7) and e.shape == (4, 3) and np.all(np.isfinite(tau))
    assert np.all(np.abs(tau) <= torque_bound_per_joint(config))
    assert np.all(est.phi_j_hat[..., -1] == 1.0)
