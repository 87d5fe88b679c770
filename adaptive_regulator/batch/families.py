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
Scenario families: what the two-link plants of `montecarlo`, `tune` and `verdict` vary.

A family is defined once here and used by all three (docs/verdict.md):

- 'paper': the YAML's boxes, x_d fixed (two_link.draw);
- 'camera30', 'camera60', 'camera120': the camera turned by an unknown angle
  drawn in +-30, +-60, +-120 deg; the controller uses RotatedPlanarArm, phi_J =
  [L cos th, L sin th], its box from the length box and the angle range, and
  starts believing th = 0 (b = 0);
- 'wide_length': the L2 box 0.4x-2.5x the sim's L2, truth and initial estimate
  drawn across it;
- 'setpoints': x_d drawn per plant across its own workspace;
- 'tool_bend45': the tool bent by an unknown angle in +-45 deg at joint 2, so
  the last link's end point is turned by it: phi_J = [L1, L2 cos be, 0, L2 sin be]
  in RotatedPlanarArm's layout, believed straight.  The bend moves only the
  measured point; the link's inertia is the straight rod's.
"""

from dataclasses import dataclass, replace

import numpy as np

from ..core.models import RotatedPlanarArm
from ..core.regulator import Box


@dataclass(frozen=True)
class Family:
    """
    One family of drawn plants.

    camera_deg, bend_deg: the true camera angle / tool bend is uniform in +- this [deg];
    l2_scale: the L2 box becomes (lower, upper) x the sim's L2; setpoints: x_d drawn
    per plant across its workspace.
    """

    name: str
    description: str
    camera_deg: float = 0.0
    bend_deg: float = 0.0
    l2_scale: tuple = None
    setpoints: bool = False

    @property
    def rotated(self):
        """Whether the controller needs RotatedPlanarArm's phi_J = [a1, a2, b1, b2]."""
        return bool(self.camera_deg or self.bend_deg)

    @property
    def keeps_box(self):
        """Whether the controller is the YAML's own (its model and phi_J box)."""
        return not (self.rotated or self.l2_scale)


FAMILIES = {f.name: f for f in (
    Family('paper', "the YAML's boxes, x_d fixed"),
    Family('camera30', 'camera turned by an unknown angle in +-30 deg', camera_deg=30.0),
    Family('camera60', 'camera turned by an unknown angle in +-60 deg', camera_deg=60.0),
    Family('camera120', 'camera turned by an unknown angle in +-120 deg', camera_deg=120.0),
    Family('wide_length', "L2 box 0.4x-2.5x the sim's L2, estimates across it",
           l2_scale=(0.4, 2.5)),
    Family('setpoints', "x_d drawn across each plant's workspace", setpoints=True),
    Family('tool_bend45', 'tool bent by an unknown angle in +-45 deg', bend_deg=45.0),
)}
PAPER = FAMILIES['paper']


def length_box(config, fam, sim_lengths):
    """Return (lower, upper) (2,) of the link lengths the plants and estimates are drawn from."""
    lower, upper = config.phi_j_box.lower.copy(), config.phi_j_box.upper.copy()
    if fam.l2_scale:
        lower[1], upper[1] = np.asarray(fam.l2_scale) * sim_lengths[1]
    return lower, upper


def _angle_box(lower, upper, degrees):
    """
    Return the box (lower, upper) of phi_J = [L cos th, L sin th] (2n,).

    Over the lengths L in [lower, upper] (n,) and the angles |th_i| <= degrees_i (n,).
    """
    th = np.radians(degrees)
    cos, sin_hi = np.cos(th), upper * np.sin(np.minimum(th, np.pi / 2))
    cos_lo = np.where(cos >= 0, lower * cos, upper * cos)
    return np.concatenate([cos_lo, -sin_hi]), np.concatenate([upper, sin_hi])


def controller_config(config, fam, sim_lengths):
    """
    Return the two-link ``config`` turned into the family's controller configuration.

    The gains and the phi box are kept; the phi_J box is the family's (the wide L2 box,
    or RotatedPlanarArm's [a, b] box from the length box and the angle range), and
    Gamma1 is repeated for b1, b2 (Gamma1 of a turned column is the link's).
    """
    if fam.keeps_box:
        return config
    lower, upper = length_box(config, fam, sim_lengths)
    if not fam.rotated:
        return replace(config, phi_j_box=Box(lower, upper))
    degrees = np.array([0.0, fam.bend_deg]) if fam.bend_deg else np.full(2, fam.camera_deg)
    return replace(config, model=RotatedPlanarArm(2, config.model.gravity),
                   phi_j_box=Box(*_angle_box(lower, upper, degrees)),
                   gamma_kinematic=np.tile(config.gamma_kinematic, 2))


def true_kinematics(fam, lengths, rng):
    """Return the plants' true phi_J in the controller's layout (None: the lengths)."""
    if not fam.rotated:
        return None
    count = len(lengths)
    if fam.camera_deg:
        th = rng.uniform(-1.0, 1.0, (count, 1)) * np.radians(fam.camera_deg)
        return RotatedPlanarArm.rotated(lengths, th)
    bend = rng.uniform(-1.0, 1.0, count) * np.radians(fam.bend_deg)
    zero = np.zeros(count)
    return np.column_stack([lengths[:, 0], lengths[:, 1] * np.cos(bend), zero,
                            lengths[:, 1] * np.sin(bend)])


def straight(fam, lengths):
    """
    Return link lengths in the controller's phi_J layout, b = 0: camera and tool unturned.

    The drawn length estimates (the controller believes b = 0) and the nominal plant.
    """
    if not fam.rotated:
        return lengths
    return np.concatenate([lengths, np.zeros_like(lengths)], axis=1)


def setpoints(lengths, margin, rng):
    """
    Return x_d (N, 2) uniform over each plant's workspace shrunk by ``margin`` [m].

    The annulus |L1 - L2| + margin <= |x_d| <= L1 + L2 - margin, uniform in area.
    """
    inner = np.abs(lengths[:, 0] - lengths[:, 1]) + margin
    outer = lengths.sum(1) - margin
    radius = np.sqrt(rng.uniform(inner ** 2, outer ** 2))
    angle = rng.uniform(-np.pi, np.pi, len(lengths))
    return radius[:, None] * np.column_stack([np.cos(angle), np.sin(angle)])
