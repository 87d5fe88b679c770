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

"""The true plant's side of a run: M(q), phi and phi_J for V (eq. 35), the plots, eq. (4)."""

import os

import numpy as np
from sim_bridge.pybullet_arm import PyBulletArm

from ...core.plant import PlanarPlant, UrdfPlant
from ...core.urdf_model import UrdfArm


def true_terms(config, plant, q):
    """
    Return (M(q) per sample, phi, phi_J, '') or (None, None, None, why not).

    The built-in arm: the analytic plant.  A URDF arm: M(q) from PyBullet
    (calculateMassMatrix) for the plant's file; phi and phi_J of the same file
    and tool in the layout of the controller's model, when the controller's
    model is that URDF (docs/recording.md).
    """
    model = config.model
    if isinstance(plant, PlanarPlant):
        phi, phi_j = plant.true_phi(model)
        return np.array([plant.mass_matrix(qk) for qk in q]), phi, phi_j, ''
    if not isinstance(plant, UrdfPlant):
        return None, None, None, 'no true plant was given'
    if not isinstance(model, UrdfArm):
        return None, None, None, (f'the plant is the URDF arm {plant.urdf_path}, the '
                                  "controller's model is not: no true phi in its layout")
    if os.path.realpath(model.urdf_path) != os.path.realpath(plant.urdf_path):
        return None, None, None, (f"the plant's URDF {plant.urdf_path} is not the "
                                  f"controller's {model.urdf_path}")
    truth = UrdfArm(urdf_path=plant.urdf_path, base_link=model.base_link,
                    tip_link=plant.tip_link, tool_offset=plant.tool_offset,
                    kinematic_parameters=[c for c in model.phi_j_names if c != 'known'],
                    camera_rotation=model.camera_rotation, gravity=model.gravity,
                    friction=model.friction)
    arm = PyBulletArm(plant.urdf_path, plant.tip_link, plant.tool_offset, [0.0, 0.0, 0.0],
                      plant, np.zeros(model.n), np.zeros(model.n), 1e-3)
    try:
        mass = np.array([arm.mass_matrix(qk) for qk in q])
    finally:
        arm.close()
    return mass, truth.phi_values(coulomb=plant.coulomb_friction), truth.phi_j_values(), ''


def inertia_bounds(plant, samples=256, seed=0):
    """Return sampled (m1, m2) of eq. (4), extreme eigenvalues of M(q); None without M(q)."""
    if not isinstance(plant, PlanarPlant):
        return None
    rng = np.random.default_rng(seed)
    eig = [np.linalg.eigvalsh(plant.mass_matrix(q))
           for q in rng.uniform(-np.pi, np.pi, (samples, plant.n))]
    return float(min(v[0] for v in eig)), float(max(v[-1] for v in eig))
