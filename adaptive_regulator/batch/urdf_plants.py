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
URDF plants drawn from the boxes, and PyBullet in DIRECT mode as their engine.

A draw varies what the controller's boxes leave open (docs/tuning.md, "URDF
arms"): each chain link's mass by a factor uniform in [mass_scale_lower,
mass_scale_upper] (its inertia with it), and the uncertain lengths (the phi_J
components) uniform in the phi_J box, as joint origins of a varied URDF
(sim_bridge/arm_urdf.varied_urdf).  The initial estimates are uniform in their
boxes.  With the controller's static-friction box (model.friction), each joint's
coulomb_friction is uniform in that Fs box; without it, the sim section's.  The rest
of the friction (viscous, the friction model) is the sim section's; q0 is its
initial_positions, at rest.

Each plant is a body of its own in a PyBullet DIRECT client (one per worker thread),
stepped by loop.closed_loop with the law the node runs: per sample, the measured
x = R_c p_tool, then eq. (11) after the adaptation step (eqs. 14-16).
"""

from dataclasses import dataclass, replace
import os
import tempfile
import threading

import numpy as np
import pybullet
from sim_bridge.arm_urdf import varied_urdf
from sim_bridge.pybullet_arm import PyBulletArm

from .draws import Draw
from ..core.regulator import Estimates


@dataclass(frozen=True)
class UrdfPlants:
    """
    N URDF plants: the controller's file with per-link mass factors and drawn lengths.

    mass_scale (N, links) multiplies the masses of ``links`` (the model's chain
    links); phi_j (N, p2) holds the true phi_J (names ``phi_j_names``, 'known' = 1);
    coulomb (N, n) holds each plant's coulomb_friction, or is None: the sim section's.
    """

    urdf_path: str
    tip_link: str
    tool_offset: tuple
    gravity: float
    camera_rotation: np.ndarray
    friction: object            # the sim section's JointFriction
    links: tuple
    phi_j_names: tuple
    mass_scale: np.ndarray
    phi_j: np.ndarray
    coulomb: np.ndarray = None

    def __len__(self):
        """Return the number of plants."""
        return len(self.mass_scale)

    def __getitem__(self, index):
        """Return the plants selected by ``index`` (a slice or index array)."""
        coulomb = None if self.coulomb is None else self.coulomb[index]
        return replace(self, mass_scale=self.mass_scale[index], phi_j=self.phi_j[index],
                       coulomb=coulomb)

    def joint_friction(self, i):
        """Return the JointFriction of plant ``i``: the sim section's, its coulomb drawn."""
        if self.coulomb is None:
            return self.friction
        return replace(self.friction, coulomb_friction=self.coulomb[i])

    def plant(self, i):
        """Return (URDF text, tool offset) of plant ``i``."""
        origins, tool = {}, np.array(self.tool_offset, dtype=float)
        for name, value in zip(self.phi_j_names, self.phi_j[i]):
            if name == 'known':
                continue
            owner, axis = name.rsplit('.', 1)
            if owner == 'tool':
                tool['xyz'.index(axis)] = value
            else:
                origins.setdefault(owner, {})['xyz'.index(axis)] = value
        scale = dict(zip(self.links, self.mass_scale[i]))
        return varied_urdf(self.urdf_path, scale, origins), tool

    def start(self, model, q0, dt):
        """Load every plant into this thread's client (emptied first); return their stepper."""
        client = _client()
        pybullet.resetSimulation(physicsClientId=client)
        arms = []
        with tempfile.TemporaryDirectory() as tmp:
            for i in range(len(self)):
                text, tool = self.plant(i)
                path = os.path.join(tmp, f'plant{i}.urdf')
                with open(path, 'w', encoding='utf-8') as stream:
                    stream.write(text)
                arms.append(PyBulletArm(path, self.tip_link, tool, [0.0, 0.0, -self.gravity],
                                        self.joint_friction(i), q0[i], np.zeros(len(q0[i])),
                                        dt, client=client))
        return PyBulletStepper(arms, self.camera_rotation, model.m)


def _plants(config, setup, mass_scale, phi_j, coulomb=None):
    model = config.model
    return UrdfPlants(setup.plant.urdf_path, setup.plant.tip_link, tuple(setup.plant.tool_offset),
                      model.gravity, model.camera_rotation, setup.plant, model.link_names,
                      model.phi_j_names, mass_scale, phi_j, coulomb)


def coulomb_box(config):
    """Return the (lower, upper) box (n,) of the drawn coulomb_friction: phi's Fs entries."""
    n, box = config.model.n, config.phi_box
    return box.lower[-n:], box.upper[-n:]


def draw(config, setup, count, rng, friction=True):
    """
    Return a Draw of ``count`` random URDF plants (see the module).

    ``setup`` is the tools/lib/scenario.Setup of the YAML: its mass_scale box, its
    sim section's friction and q0.  Unlike two_link.draw, no reach test: a
    redundant arm has no closed-form workspace (docs/tuning.md, "URDF arms").
    ``friction`` False: coulomb_friction 0 on every plant, whatever the Fs box.
    """
    (lower, upper), model, box = setup.mass_scale, config.model, config.phi_j_box
    mass_scale = rng.uniform(lower, upper, (count, len(model.link_names)))
    phi_j = rng.uniform(box.lower, box.upper, (count, model.p2))
    estimates = Estimates(rng.uniform(config.phi_box.lower, config.phi_box.upper,
                                      (count, model.p)),
                          rng.uniform(box.lower, box.upper, (count, model.p2)))
    coulomb = None
    if not friction:
        coulomb = np.zeros((count, model.n))
    elif model.friction:        # drawn last, so the draws above keep their seeded values
        coulomb = rng.uniform(*coulomb_box(config), (count, model.n))
    return Draw(_plants(config, setup, mass_scale, phi_j, coulomb), estimates,
                np.tile(setup.q0, (count, 1)))


def nominal_draw(config, setup):
    """Return the YAML's own scenario as a Draw of one: the URDF's truth, its estimates."""
    model = config.model
    plants = _plants(config, setup, np.ones((1, len(model.link_names))),
                     model.phi_j_values()[None])
    return Draw(plants, Estimates(setup.estimates.phi_hat[None],
                                  setup.estimates.phi_j_hat[None]), setup.q0[None])


_local = threading.local()      # one PyBullet client per worker thread, for the whole run


def _client():
    if getattr(_local, 'client', None) is None:
        _local.client = pybullet.connect(pybullet.DIRECT)
    return _local.client


class PyBulletStepper:
    """
    PyBulletArm bodies that share one client, stepped together (loop.py's stepper).

    ``camera_rotation`` R_c turns the tool point into the camera's x, of which the
    first ``m`` components are measured (2 for a planar arm).  An arm whose
    torque or state turns non-finite is removed from the client (so a NaN cannot
    reach the other bodies) and reads as NaN from then on.
    """

    def __init__(self, arms, camera_rotation=None, m=3):
        self.arms, self.m = arms, m
        self.rc = np.eye(3) if camera_rotation is None else np.asarray(camera_rotation)
        self.live = np.ones(len(arms), dtype=bool)

    def measure(self):
        """Return (q, qdot, x) of every arm; NaN rows for a removed one."""
        count, n = len(self.arms), self.arms[0].n
        q, qdot = np.full((count, n), np.nan), np.full((count, n), np.nan)
        x = np.full((count, self.m), np.nan)
        for i in np.flatnonzero(self.live):
            q[i], qdot[i] = self.arms[i].state()
            x[i] = (self.rc @ self.arms[i].end_effector_position())[:self.m]
        return q, qdot, x

    def step(self, tau):
        """Apply ``tau`` (N, n) to the live arms and step the client once."""
        good = self.live & np.isfinite(tau).all(1)
        for i in np.flatnonzero(good):
            self.arms[i].apply(tau[i])
        if good.any():
            pybullet.stepSimulation(physicsClientId=self.arms[0].client)
        for i in np.flatnonzero(self.live):
            if good[i]:
                self.arms[i].refresh()
            if not (good[i] and self.arms[i].finite()):
                self.live[i] = False
                self.arms[i].close()

    def finite(self):
        """Return (N,): whether each arm is still in the client."""
        return self.live.copy()

    def close(self):
        """Remove the live arms from the client."""
        for i in np.flatnonzero(self.live):
            self.arms[i].close()
        self.live[:] = False
