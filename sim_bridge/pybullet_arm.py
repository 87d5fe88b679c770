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
PyBullet model of a PlanarPlant under joint torque control (no ROS here).

Friction: 'sign' and 'tanh' Coulomb friction and the viscous term are explicit
joint torques.  'stiction' keeps each joint's VELOCITY_CONTROL motor at target
velocity 0 with maximum force F_s: the constraint solver applies the impulse
(at most F_s dt) that stops the joint, as PlanarPlant._stick does, so a joint
held by less than F_s stays at rest.  Torque and motor combine on one joint:
TORQUE_CONTROL adds a joint torque to the next step's forward dynamics only
(hence re-sent every step), while the motor is a constraint that keeps its
settings until changed (hence set once); the solver sees the velocity the
torque produced.  test_pybullet_arm checks this against PlanarPlant.
"""

import os
import tempfile

import numpy as np
import pybullet

from .arm_urdf import planar_arm_urdf


class PyBulletArm:
    """A planar arm in its own PyBullet client, stepped with a fixed time step."""

    def __init__(self, plant, joint_names, q0, qdot0, time_step, gui=False):
        self.plant = plant
        self.n = plant.n
        self.client = pybullet.connect(pybullet.GUI if gui else pybullet.DIRECT)
        self._call = {'physicsClientId': self.client}
        pybullet.setTimeStep(time_step, **self._call)
        pybullet.setGravity(0, -plant.gravity, 0, **self._call)
        # Stiction is solved by Gauss-Seidel sweeps over coupled joints: the default
        # early stop (residual 1e-7) and 50 sweeps let a held joint creep at 1e-4 and
        # 1e-8 rad/s; 200 full sweeps reach rounding level (about 20 us more per step).
        pybullet.setPhysicsEngineParameter(solverResidualThreshold=0, numSolverIterations=200,
                                           **self._call)
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, 'arm.urdf')
            with open(path, 'w', encoding='utf-8') as stream:
                stream.write(planar_arm_urdf(plant.link_lengths, plant.link_masses, joint_names))
            self.body = pybullet.loadURDF(path, useFixedBase=True,
                                          flags=pybullet.URDF_USE_INERTIA_FROM_FILE, **self._call)
        self.joints = list(range(self.n))
        for j in self.joints:
            # PyBullet's defaults add link damping 0.04 and clamp joint speeds to 100 rad/s.
            pybullet.changeDynamics(self.body, j, linearDamping=0, angularDamping=0,
                                    jointDamping=0, maxJointVelocity=1e9, **self._call)
            pybullet.resetJointState(self.body, j, q0[j], qdot0[j], **self._call)
        self._stiction = plant.friction_model == 'stiction'
        # The default velocity motors hold the joints: disable them (force 0), or
        # keep them at target velocity 0 with force F_s as the stiction model.
        holding = plant.coulomb_friction if self._stiction else np.zeros(self.n)
        pybullet.setJointMotorControlArray(self.body, self.joints, pybullet.VELOCITY_CONTROL,
                                           targetVelocities=[0.0] * self.n,
                                           forces=list(holding), **self._call)

    def step(self, tau):
        """Apply the joint torques ``tau`` plus friction for one time step, then step."""
        _, qdot = self.state()
        if self._stiction:
            friction = self.plant.viscous_friction * qdot
        else:
            friction = self.plant.friction_torque(qdot)
        pybullet.setJointMotorControlArray(self.body, self.joints, pybullet.TORQUE_CONTROL,
                                           forces=list(np.asarray(tau) - friction), **self._call)
        pybullet.stepSimulation(**self._call)

    def state(self):
        """Return (q, qdot) as arrays."""
        states = pybullet.getJointStates(self.body, self.joints, **self._call)
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    def end_effector_position(self):
        """Return the (x, y) of the last link's tip in the base frame."""
        link = pybullet.getLinkState(self.body, self.n - 1, computeForwardKinematics=True,
                                     **self._call)
        # Half a rod beyond the centre of mass, in numpy: PyBullet's link-frame
        # position and multiplyTransforms are single precision (errors ~1e-7 m).
        com, (_, _, qz, qw) = link[0], link[1]
        angle = 2 * np.arctan2(qz, qw)
        half = self.plant.link_lengths[-1] / 2
        return np.array([com[0] + half * np.cos(angle), com[1] + half * np.sin(angle)])

    def close(self):
        """Disconnect the PyBullet client."""
        pybullet.disconnect(**self._call)
