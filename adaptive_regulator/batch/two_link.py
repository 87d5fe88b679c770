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
Batches of the paper's planar two-link arm, drawn from the boxes, and their stepper.

The plant is the horizontal two-link arm of uniform rods with 'sign' Coulomb friction
(eq. 2), the closed-form plant of core/plant.py's PlanarPlant written for N arms at once;
check_plant refuses a scenario whose sim section is another plant.
"""

from dataclasses import dataclass, replace

import numpy as np

from . import families
from .draws import Draw
from ..core.errors import ConfigError
from ..core.models import TwoLinkArm
from ..core.regulator import Estimates

# True masses: uniform in this range times the sim section's link_masses (the
# law does not use them, and the paper gives none).
MASS_RANGE = (0.5, 2.0)
# Drawn lengths must put x_d at least this far [m] inside their workspace.
REACH_MARGIN = 0.1
# |x_d| = 1.3 m lies inside the workspace of most of the Sec. V length box; the
# paper's x_d (2.60 m) is reachable only from its 3.0 m corner.
SETPOINT = (1.2, 0.5)


def check_plant(config, plant):
    """Raise ConfigError unless the scenario is the two-link arm these batches simulate."""
    if not isinstance(config.model, TwoLinkArm):
        raise ConfigError('model', "the two-link batch runs the 'two_link' arm; a 'urdf' arm "
                          'runs as URDF plants (docs/tuning.md)')
    if plant.friction_model != 'sign' or plant.gravity or np.any(plant.viscous_friction):
        raise ConfigError('friction_model', 'the two-link batch plant is horizontal, with '
                          "'sign' Coulomb friction only: set gravity 0, viscous_friction 0, "
                          "friction_model 'sign' in the sim section")


@dataclass(frozen=True)
class TwoLinkBatch:
    """
    N horizontal two-link arms of uniform rods, eq. (2), stepped at once.

    lengths, masses, coulomb_friction are (N, 2).  M(q) = [[c0 + 2 c1 cos q2,
    c2 + c1 cos q2], [c2 + c1 cos q2, c2]] with c0 = m1 L1^2 / 3 + m2 L1^2 + c2,
    c1 = m2 L1 L2 / 2, c2 = m2 L2^2 / 3; friction F_s sgn(qdot) with sgn(0) = 0
    and the semi-implicit Euler step of PlanarPlant ('sign' model).  kinematics
    (N, p2), optional, is the true phi_J in the controller model's layout when it is
    not the lengths (a turned camera, a bent tool: families.py); setpoints
    (N, 2), optional, a per-plant x_d.
    """

    lengths: np.ndarray
    masses: np.ndarray
    coulomb_friction: np.ndarray
    kinematics: np.ndarray = None
    setpoints: np.ndarray = None

    def __len__(self):
        """Return the number of plants."""
        return len(self.lengths)

    def __getitem__(self, index):
        """Return the plants selected by index (a slice or index array)."""
        def pick(values):
            return None if values is None else values[index]
        return TwoLinkBatch(self.lengths[index], self.masses[index],
                            self.coulomb_friction[index], pick(self.kinematics),
                            pick(self.setpoints))

    @property
    def inertia_coefficients(self):
        """Return (c0, c1, c2), each (N,), of M(q) (see the class)."""
        (l1, l2), (m1, m2) = self.lengths.T, self.masses.T
        c2 = m2 * l2 ** 2 / 3
        return m1 * l1 ** 2 / 3 + m2 * l1 ** 2 + c2, m2 * l1 * l2 / 2, c2

    @property
    def true_phi_j(self):
        """Return the true phi_J (N, p2) in the controller's layout."""
        return self.lengths if self.kinematics is None else self.kinematics

    def step(self, q, qdot, tau, dt):
        """Advance every arm one step of dt; return the new (q, qdot)."""
        c0, c1, c2 = self.inertia_coefficients
        cos2, sin2 = np.cos(q[:, 1]), np.sin(q[:, 1])
        m12 = c2 + c1 * cos2
        m11 = c0 + 2 * c1 * cos2
        h = c1 * sin2
        w1, w2 = qdot[:, 0], qdot[:, 1]
        r = tau - self.coulomb_friction * np.sign(qdot)
        r1 = r[:, 0] + h * (2 * w1 + w2) * w2           # minus the Coriolis/centripetal bias
        r2 = r[:, 1] - h * w1 * w1
        det = m11 * c2 - m12 * m12
        acc = np.stack([c2 * r1 - m12 * r2, m11 * r2 - m12 * r1], axis=1) / det[:, None]
        qdot = qdot + dt * acc
        return q + dt * qdot, qdot

    def start(self, model, q0, dt):
        """Return a stepper (loop.py) of these arms from rest at q0, seen by model's h(q)."""
        return _Stepper(self, model, np.array(q0, dtype=float), dt)


class _Stepper:
    """The arms' state, measured through the true phi_J and stepped by TwoLinkBatch.step."""

    def __init__(self, plants, model, q0, dt):
        self.plants, self.model, self.dt = plants, model, dt
        self.q, self.qdot = q0, np.zeros_like(q0)

    def measure(self):
        """Return (q, qdot, x) of every arm."""
        return self.q, self.qdot, self.model.forward_kinematics(self.q, self.plants.true_phi_j)

    def step(self, tau):
        """Hold tau over one step."""
        self.q, self.qdot = self.plants.step(self.q, self.qdot, tau, self.dt)

    def finite(self):
        """Return (N,): whether each arm's state is finite."""
        return np.isfinite(self.q).all(1) & np.isfinite(self.qdot).all(1)

    def close(self):
        """Nothing to release."""


def at_setpoints(config, plants):
    """Return config with the plants' own x_d (N, 2) as its setpoint, if they have one."""
    if plants.setpoints is None:
        return config
    return replace(config, setpoint=plants.setpoints)


def draw(config, sim_masses, count, rng, friction=True, fam=families.PAPER, sim_lengths=None):
    """
    Return (Draw, acceptance) of ``count`` random plants of family ``fam``.

    Lengths and friction are uniform in the estimate boxes (the truth may be
    anywhere in them; the length box is the family's, families.py), lengths
    rejected unless x_d is REACH_MARGIN inside the workspace (for a family with an
    x_d per plant: unless both links exceed REACH_MARGIN, so that the workspace has an
    inside); masses per MASS_RANGE; estimates uniform in the boxes; q0 uniform in
    [-pi, pi)^2, at rest.  Then the family's draws: the true phi_J of a turned camera
    or bent tool, the per-plant x_d.  ``acceptance`` is the share of length draws kept.
    ``config`` is the two-link one; the estimates come in the layout of
    families.controller_config(config, fam, sim_lengths) (``sim_lengths``: the
    sim's, for a family that scales the box).
    """
    lower, upper = families.length_box(config, fam, sim_lengths)
    reach = np.linalg.norm(config.setpoint)
    accepted, tried = [], 0
    while sum(len(a) for a in accepted) < count:
        lengths = rng.uniform(lower, upper, (count, 2))
        tried += count
        if fam.setpoints:
            ok = lengths.min(1) > REACH_MARGIN
        else:
            ok = ((np.abs(lengths[:, 0] - lengths[:, 1]) + REACH_MARGIN <= reach)
                  & (reach <= lengths.sum(1) - REACH_MARGIN))
        accepted.append(lengths[ok])
    acceptance = sum(len(a) for a in accepted) / tried
    lengths = np.concatenate(accepted)[:count]
    masses = np.asarray(sim_masses) * rng.uniform(*MASS_RANGE, (count, 2))
    fs = rng.uniform(config.phi_box.lower, config.phi_box.upper, (count, 2))
    if not friction:
        if not config.phi_box.contains(np.zeros(2)):
            raise ConfigError('phi_lower', 'a friction-free plant lies outside the phi box: '
                              'set phi_lower to 0 or draw the plants with friction')
        fs = np.zeros_like(fs)
    estimates = Estimates(rng.uniform(config.phi_box.lower, config.phi_box.upper, (count, 2)),
                          families.straight(fam, rng.uniform(lower, upper, (count, 2))))
    q0 = rng.uniform(-np.pi, np.pi, (count, 2))
    kinematics = families.true_kinematics(fam, lengths, rng)
    x_d = families.setpoints(lengths, REACH_MARGIN, rng) if fam.setpoints else None
    return Draw(TwoLinkBatch(lengths, masses, fs, kinematics, x_d), estimates, q0), acceptance


def nominal_draw(plant, estimates, q0, fam=families.PAPER, phi_j_box=None):
    """
    Return the YAML's own nominal scenario (the sim: plant, the initial estimates) as a Draw.

    In a family's layout (families.py): camera and tool straight (b = 0), the
    length estimate clipped into the family's ``phi_j_box``.
    """
    lengths = plant.link_lengths[None]
    phi_j = families.straight(fam, estimates.phi_j_hat[None])
    return Draw(TwoLinkBatch(lengths, plant.link_masses[None], plant.coulomb_friction[None],
                             families.straight(fam, lengths)),
                Estimates(estimates.phi_hat[None],
                          phi_j if phi_j_box is None else phi_j_box.clip(phi_j)), q0[None])
