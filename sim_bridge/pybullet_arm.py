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
PyBullet model of a fixed-base serial arm under joint torque control (no ROS here).

Any URDF serves; the built-in planar arm of the reference simulation is the URDF
of arm_urdf.py (``PyBulletArm.planar``).  Friction: 'sign' and 'tanh' Coulomb
friction and the viscous term are explicit joint torques.  'stiction' keeps each
joint's VELOCITY_CONTROL motor at target velocity 0 with maximum force F_s: the
constraint solver applies the impulse (at most F_s dt) that stops the joint, as
PlanarPlant._stick does, so a joint held by less than F_s stays at rest.  Torque
and motor combine on one joint: TORQUE_CONTROL adds a joint torque to the next
step's forward dynamics only (hence re-sent every step), while the motor is a
constraint that keeps its settings until changed (hence set once); the solver
sees the velocity the torque produced.  test_pybullet_arm checks this against
PlanarPlant.

PyBullet's C code prints a banner at import and warnings at each URDF load to
file descriptors 1 and 2, past Python: both are taken here (c_output_taken) and
what the warnings mean is said once per process in the project's words (notes).
"""

import contextlib
import ctypes
import multiprocessing
import os
import re
import sys
import tempfile
import threading
import xml.etree.ElementTree as ElementTree

from adaptive_regulator.core.errors import ConfigError
import numpy as np

from .arm_urdf import planar_arm_urdf

_LIBC = ctypes.CDLL(None)
_SAID = set()       # the notes said in this process
_TAKING = threading.Lock()      # one redirection at a time: the descriptors are the process's


@contextlib.contextmanager
def c_output_taken():
    """
    Take what is written to file descriptors 1 and 2 during the block; yield a list of it.

    The list holds the text once the block ends.  C's stdio buffers are flushed
    before the descriptors are put back, so nothing taken comes out later.  What
    other threads write meanwhile is taken too: keep the block short.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    text = []
    with _TAKING, tempfile.TemporaryFile() as sink:
        saved = [os.dup(1), os.dup(2)]
        os.dup2(sink.fileno(), 1)
        os.dup2(sink.fileno(), 2)
        try:
            yield text
        finally:
            _LIBC.fflush(None)
            for fd, copy in zip((1, 2), saved):
                os.dup2(copy, fd)
                os.close(copy)
            sink.seek(0)
            text.append(sink.read().decode(errors='replace'))


with c_output_taken():      # its build-time banner
    import pybullet

# What PyBullet's URDF importer prints (a link's name after the text), and what it means here.
_PREFIX = r'b3(?:Warning|Printf|Error)(?:\[[^]]*\])?:\s*'
_LINK = r'(?:' + _PREFIX + r')?(\S+?)(?=b3(?:Warning|Printf|Error)|\s|$)'
_NO_INERTIAL = re.compile(r'No inertial data for link, using mass=1, localinertiadiagonal = '
                          r'1,1,1, identity local inertial frame' + _LINK)
_BAD_INERTIA = re.compile(r'Bad inertia tensor properties, setting inertia to zero for link: '
                          + _LINK)


def notes(urdf_path, output):
    """
    Return the project's sentences for PyBullet's ``output`` while loading ``urdf_path``.

    A link without <inertial> is massless here, as the URDF specification says
    (PyBullet's 1 kg is undone, docs/urdf_arms.md#gravity); a link whose inertia
    tensor PyBullet rejects has zero inertia in the plant.  Other text is passed on.
    """
    out = []
    name = os.path.basename(urdf_path)
    for pattern, meaning in ((_NO_INERTIAL, 'no <inertial> on {}: massless, as the URDF '
                              'specification says'),
                             (_BAD_INERTIA, 'PyBullet rejects the inertia tensor of {} as not '
                              'physical and simulates it with zero inertia')):
        links = sorted(set(pattern.findall(output)))
        if links:
            out.append(f'{name}: ' + meaning.format(', '.join(links)))
            output = pattern.sub('\n', output)
    out += [f'pybullet: {line.strip()}' for line in re.sub(_PREFIX, '\n', output).splitlines()
            if line.strip()]
    return out


def say_once(lines):
    """Print each line to stderr once per process, but not in a worker (its parent says it)."""
    if multiprocessing.parent_process() is not None:
        return
    for line in lines:
        if line not in _SAID:
            _SAID.add(line)
            print(f'note: {line}', file=sys.stderr, flush=True)


# Failed physics: a step whose energy grew by more than this share of the kinetic energy,
# plus ENERGY_SLACK, beyond the work of the applied torques (PyBulletArm.physics_failure).
ENERGY_GAIN = 0.5
ENERGY_SLACK = 1e-6     # [J] rounding at rest


def quaternion_matrix(quaternion):
    """Return the rotation matrix of a PyBullet quaternion (x, y, z, w), in double precision."""
    x, y, z, w = quaternion
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def massless_links(urdf_path):
    """Return the names of the links without <inertial>: massless by the URDF specification."""
    return {link.get('name') for link in ElementTree.parse(urdf_path).getroot().iter('link')
            if link.find('inertial') is None}


class PyBulletArm:
    """
    A fixed-base arm loaded from a URDF into its own PyBullet client, with a fixed time step.

    The movable joints on the chain from the base to ``tip_link`` are the arm's
    joints, in chain order (``joint_names``); the end effector is the point
    ``tool_offset`` of the tip link's frame.  ``friction`` is a PlanarPlant or a
    JointFriction; ``gravity`` the 3-vector in the base frame.  ``client``: an
    existing PyBullet client to load into (several arms may share one: ``apply``
    each, stepSimulation once, ``refresh`` each; batch/urdf_plants.py); the
    client's time step and gravity are then set for all its bodies.  Ten arguments:
    the sim section's description of the arm and its start, one per parameter.
    """

    def __init__(self, urdf_path, tip_link, tool_offset, gravity, friction, q0, qdot0,
                 time_step, gui=False, client=None):
        self.friction = friction
        self.tool_offset = np.asarray(tool_offset, dtype=float)
        self._owns_client = client is None
        self.client = pybullet.connect(pybullet.GUI if gui else pybullet.DIRECT) \
            if client is None else client
        self._call = {'physicsClientId': self.client}
        pybullet.setTimeStep(time_step, **self._call)
        pybullet.setGravity(*gravity, **self._call)
        # Stiction is solved by Gauss-Seidel sweeps over coupled joints: the default
        # early stop (residual 1e-7) and 50 sweeps let a held joint creep at 1e-4 and
        # 1e-8 rad/s; 200 full sweeps reach rounding level (about 20 us more per step).
        pybullet.setPhysicsEngineParameter(solverResidualThreshold=0, numSolverIterations=200,
                                           **self._call)
        with c_output_taken() as output:
            self.body = pybullet.loadURDF(urdf_path, useFixedBase=True,
                                          flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
                                          **self._call)
        say_once(notes(urdf_path, output[0]))
        self.tip, self.joints = self._chain(tip_link)
        self.n = len(self.joints)
        # calculateMassMatrix takes and gives every movable joint of the body, in index order.
        self._movable = [j for j in range(pybullet.getNumJoints(self.body, **self._call))
                         if pybullet.getJointInfo(self.body, j, **self._call)[2]
                         != pybullet.JOINT_FIXED]
        self._chain_dofs = [self._movable.index(j) for j in self.joints]
        infos = [pybullet.getJointInfo(self.body, j, **self._call) for j in self.joints]
        self.joint_names = [info[1].decode() for info in infos]
        # The URDF's <limit effort>; 0 where it gives none (no limit).
        self.effort_limits = np.array([info[10] if info[10] > 0 else np.inf for info in infos])
        self.velocity_limits = np.array([info[11] if info[11] > 0 else np.inf for info in infos])
        if len(q0) != self.n or len(qdot0) != self.n:
            self.close()
            raise ConfigError('initial_positions', f'the arm has {self.n} joints '
                              f'({", ".join(self.joint_names)}), got {len(q0)} positions')
        massless = massless_links(urdf_path)
        for j in range(pybullet.getNumJoints(self.body, **self._call)):
            # PyBullet's defaults add link damping 0.04 and clamp joint speeds to 100 rad/s.
            pybullet.changeDynamics(self.body, j, linearDamping=0, angularDamping=0,
                                    jointDamping=0, maxJointVelocity=1e9, **self._call)
            # It gives a link without <inertial> 1 kg and unit inertia; the URDF, and the
            # controller's model, none (docs/urdf_arms.md#gravity).
            if pybullet.getJointInfo(self.body, j, **self._call)[12].decode() in massless:
                pybullet.changeDynamics(self.body, j, mass=0.0, localInertiaDiagonal=[0, 0, 0],
                                        **self._call)
        for j, q, qdot in zip(self.joints, q0, qdot0):
            pybullet.resetJointState(self.body, j, q, qdot, **self._call)
        self.refresh()
        self._gravity = np.asarray(gravity, dtype=float)
        self._links = list(range(pybullet.getNumJoints(self.body, **self._call)))
        self._masses = np.array([pybullet.getDynamicsInfo(self.body, j, **self._call)[0]
                                 for j in self._links])
        self._applied = np.zeros(self.n)        # the last step's joint torques, friction in
        self._balance = self.energy()           # before the next step, for physics_failure
        self._stiction = friction.friction_model == 'stiction'
        # The default velocity motors hold the joints: disable them (force 0), or
        # keep them at target velocity 0 with force F_s as the stiction model.
        holding = friction.coulomb_friction if self._stiction else np.zeros(self.n)
        pybullet.setJointMotorControlArray(self.body, self.joints, pybullet.VELOCITY_CONTROL,
                                           targetVelocities=[0.0] * self.n,
                                           forces=list(holding), **self._call)

    @classmethod
    def planar(cls, plant, joint_names, q0, qdot0, time_step, gui=False):
        """Return the arm of a PlanarPlant (gravity along -y, tool at the last rod's end)."""
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, 'arm.urdf')
            with open(path, 'w', encoding='utf-8') as stream:
                stream.write(planar_arm_urdf(plant.link_lengths, plant.link_masses, joint_names))
            return cls(path, f'link{plant.n}', [plant.link_lengths[-1], 0.0, 0.0],
                       [0.0, -plant.gravity, 0.0], plant, q0, qdot0, time_step, gui)

    def _chain(self, tip_link):
        """Return (tip link index, movable joint indices from the base to it)."""
        infos = [pybullet.getJointInfo(self.body, j, **self._call)
                 for j in range(pybullet.getNumJoints(self.body, **self._call))]
        names = [info[12].decode() for info in infos]     # joint j's child is link j
        if tip_link not in names:
            self.close()
            raise ConfigError('tip_link', f"no link '{tip_link}' in the URDF "
                              f'(links: {", ".join(names)})')
        chain, link = [], names.index(tip_link)
        while link >= 0:
            if infos[link][2] != pybullet.JOINT_FIXED:
                chain.append(link)
            link = infos[link][16]                       # the parent link's index
        return names.index(tip_link), chain[::-1]

    def step(self, tau):
        """Apply the joint torques ``tau`` plus friction for one time step, then step."""
        self.apply(tau)
        pybullet.stepSimulation(**self._call)
        self.refresh()

    def apply(self, tau):
        """Set the joint torques ``tau`` plus friction for the client's next step."""
        qdot = self._qdot
        if self._stiction:
            friction = self.friction.viscous_friction * qdot
        else:
            friction = self.friction.friction_torque(qdot)
        self._applied = np.asarray(tau) - friction
        pybullet.setJointMotorControlArray(self.body, self.joints, pybullet.TORQUE_CONTROL,
                                           forces=list(self._applied), **self._call)

    def refresh(self):
        """Read q and qdot after the client stepped (``step`` does it)."""
        # Once per step: the plant node reads the state after each step and the next
        # step's friction needs it again.
        states = pybullet.getJointStates(self.body, self.joints, **self._call)
        self._q = np.array([s[0] for s in states])
        self._qdot = np.array([s[1] for s in states])

    def finite(self):
        """Return True while q and qdot hold only finite numbers (PyBullet lets NaN through)."""
        return bool(np.isfinite(self._q).all() and np.isfinite(self._qdot).all())

    def energy(self):
        """
        Return (kinetic + potential energy [J], q of every movable joint) of the body now.

        Kinetic 0.5 qdot^T M qdot over every movable joint (a gripper's fingers too),
        potential from the links' centres of mass in the client's gravity.
        """
        states = pybullet.getJointStates(self.body, self._movable, **self._call)
        q = np.array([s[0] for s in states])
        qdot = np.array([s[1] for s in states])
        matrix = np.array(pybullet.calculateMassMatrix(self.body, q.tolist(), **self._call))
        kinetic = 0.5 * float(qdot @ matrix @ qdot)
        coms = pybullet.getLinkStates(self.body, self._links, computeForwardKinematics=True,
                                      **self._call)
        potential = -float(self._masses @ (np.array([c[0] for c in coms]) @ self._gravity))
        return kinetic, kinetic + potential, q

    def physics_failure(self):
        """
        Return why the physics failed in the last step, or '' while it holds.

        Failed physics, not fast motion (docs/nodes.md#physics-failure): a state that
        is not finite, or energy that grew beyond the work of the applied joint
        torques over the step (gravity is in the potential energy; friction is in
        the applied torque, the stiction motors and joint limits only take energy
        out).  PyBullet's step is not exact (the paper arm at its effort limits: -4 % to
        +9 % of its kinetic energy per step); one that gains more than ENERGY_GAIN of
        it has failed (pybullet_data's xArm6: 95 % at its third step).  Call it after
        every step.
        """
        if not self.finite():
            return 'the state is not finite'
        kinetic, total, q = self.energy()
        before_kinetic, before_total, before_q = self._balance
        self._balance = kinetic, total, q
        work = float(self._applied @ (q - before_q)[self._chain_dofs])
        gain = total - before_total - work
        if gain <= ENERGY_GAIN * max(kinetic, before_kinetic) + ENERGY_SLACK:
            return ''
        i = int(np.argmax(np.abs(self._qdot)))
        return (f'the energy grew by {gain:.3g} J more than the efforts put in, in one step '
                f"(kinetic energy {kinetic:.3g} J; joint '{self.joint_names[i]}' moves at "
                f'{abs(self._qdot[i]):.3g} rad/s); try a smaller time_step or check the '
                "URDF's <inertia> (PyBullet's 'Bad inertia tensor' warning)")

    def over_speed(self, max_joint_speed):
        """
        Return the protective stop's reason, or '' while every joint is within its limit.

        A joint's limit is its URDF <limit velocity>, else ``max_joint_speed`` [rad/s].
        """
        limits = np.where(np.isfinite(self.velocity_limits), self.velocity_limits,
                          max_joint_speed)
        fast = np.flatnonzero(np.abs(self._qdot) > limits)
        if not fast.size:
            return ''
        i = fast[np.argmax(np.abs(self._qdot[fast]) / limits[fast])]
        source = '<limit velocity>' if np.isfinite(self.velocity_limits[i]) else \
            'max_joint_speed (the URDF gives no <limit velocity>)'
        return (f"joint '{self.joint_names[i]}' moves at {abs(self._qdot[i]):.3g} rad/s, beyond "
                f'its {source} of {limits[i]:g} rad/s')

    def hold(self, q):
        """Brake every joint of the chain at ``q``: zero velocity, no torque for this step."""
        for j, qi in zip(self.joints, q):
            pybullet.resetJointState(self.body, j, qi, 0.0, **self._call)
        self.refresh()
        self._applied = np.zeros(self.n)
        self._balance = self.energy()

    def state(self):
        """Return (q, qdot) as arrays (copies)."""
        return self._q.copy(), self._qdot.copy()

    def end_effector_position(self):
        """Return the position of the tool point in the base frame."""
        com, com_quat, inertial_pos, inertial_quat, *_ = pybullet.getLinkState(
            self.body, self.tip, computeForwardKinematics=True, **self._call)
        # Through the centre of mass, in numpy: PyBullet's link-frame position and
        # multiplyTransforms are single precision (errors ~1e-7 m).
        rotation = quaternion_matrix(com_quat) @ quaternion_matrix(inertial_quat).T
        return np.asarray(com) + rotation @ (self.tool_offset - np.asarray(inertial_pos))

    def chain_points(self):
        """Return the base, the frames of the joints' links and the tool point (base frame)."""
        frames = [pybullet.getLinkState(self.body, j, computeForwardKinematics=True,
                                        **self._call)[4] for j in self.joints]
        return np.array([[0.0, 0.0, 0.0], *frames, self.end_effector_position()])

    def mass_matrix(self, q):
        """Return M(q) of the arm's joints (PyBullet's, over all movable joints of the body)."""
        full = np.zeros(len(self._movable))
        full[self._chain_dofs] = q
        matrix = np.array(pybullet.calculateMassMatrix(self.body, full.tolist(), **self._call))
        return matrix[np.ix_(self._chain_dofs, self._chain_dofs)]

    def close(self):
        """Disconnect the PyBullet client, or remove the body from a client given to it."""
        if self._owns_client:
            pybullet.disconnect(**self._call)
        else:
            pybullet.removeBody(self.body, **self._call)
