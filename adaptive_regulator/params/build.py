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
Factories: the core's objects built from the parameter values of each node.

The values are those of the tables in schema.py, already merged over the
defaults.  A bad value raises ConfigError naming its parameter.
"""

import os
from typing import NamedTuple

import numpy as np

from .schema import CONTROLLER_PARAMS, defaults, FRICTION_BOX, URDF_DERIVED
from ..core.errors import ConfigError, vector
from ..core.models import build_model
from ..core.plant import PlanarPlant, UrdfPlant
from ..core.regulator import check_estimates, RegulatorConfig
from ..core.urdf_model import check_task_space, rpy_matrix, UrdfArm


def urdf_file(path):
    """
    Return ``path``, or the file inside the pybullet_data package for 'pybullet_data/...'.

    pybullet_data is imported only for such a path: the controller runs where
    PyBullet is not installed.  Without it, ConfigError names urdf_path and the fix.
    """
    prefix = 'pybullet_data/'
    if not str(path).startswith(prefix):
        return str(path)
    try:
        import pybullet_data
    except ImportError:
        raise ConfigError('urdf_path', f"'{path}' is read inside the pybullet_data package, "
                          'which is not installed: pip install pybullet, or give the '
                          "file's own path") from None
    return os.path.join(pybullet_data.getDataPath(), str(path)[len(prefix):])


def regulator_from_params(values, current=None, changed=''):
    """
    Build (RegulatorConfig, Estimates) from controller parameter values.

    ``current``, the Estimates of a running controller, then replace the initial
    values: they must fit the new boxes, or ConfigError names ``changed`` (the
    updated parameters).
    """
    joints = list(values['joints'])
    if len(set(joints)) != len(joints) or not joints:
        raise ConfigError('joints', f'need distinct joint names, got {joints}')
    model = _model(values, len(joints))
    if values['model'] == 'urdf' and joints != list(model.joint_names):
        raise ConfigError('joints', f'must be the URDF chain joints in order: '
                          f'{list(model.joint_names)}')
    keys = ('setpoint', 'kp', 'kv', 'epsilon', 'phi_initial', 'phi_lower', 'phi_upper',
            'phi_j_initial', 'phi_j_lower', 'phi_j_upper', 'sign_smoothing', 'effort_limits')
    given = {k: values[k] for k in keys}
    for key, size in (('gamma_dynamic', model.p), ('gamma_kinematic', model.p2)):
        given[key] = values[key] * size if len(values[key]) == 1 else values[key]
    if values['model'] == 'urdf':
        _refuse_phi_box(values)
        given.update(_derived_phi_box(model, values, initial=current is None))
    else:
        _refuse_friction_box(values)
    if current is None:
        return RegulatorConfig.create(model, **given)
    if current.phi_hat.size != model.p:
        raise ConfigError(changed, f'phi would change from {current.phi_hat.size} to '
                          f'{model.p} entries (static friction switched on or off: a '
                          'friction box [0, 0] has no Fs entries); restart the controller')
    # The lower bounds stand in for the initial values (they lie in their boxes once the
    # boxes are valid); the current estimates are what must fit.
    given['phi_initial'], given['phi_j_initial'] = given['phi_lower'], given['phi_j_lower']
    config, _ = RegulatorConfig.create(model, **given)
    check_estimates(config, current, changed, "the controller's current")
    return config, current


def _model(values, n):
    """Build the RobotModel that ``values['model']`` names."""
    if values['model'] != 'urdf':
        return build_model(values['model'], n, values['gravity'])
    names = list(values['kinematic_parameters'])
    path = urdf_file(values['urdf_path'])
    if not os.path.isfile(path):
        raise ConfigError('urdf_path', f"no URDF file at '{values['urdf_path']}'")
    camera_rpy = vector('camera_rpy', values['camera_rpy'], 3)
    return check_task_space(UrdfArm(
        urdf_path=path, base_link=values['base_link'], tip_link=values['tip_link'],
        tool_offset=values['tool_offset'],
        kinematic_parameters=None if names == ['default'] else names,
        camera_rotation=rpy_matrix(camera_rpy), gravity=values['gravity'],
        friction=friction_on(values)))


def friction_on(values):
    """
    Whether a URDF model adapts static friction: its Fs box is not [0, 0].

    friction_initial = friction_lower = friction_upper = 0 (the defaults) is friction
    off: phi then has no Fs entries, which is the same law as Fs columns held at 0
    (docs/urdf_arms.md, "Static friction").
    """
    return any(any(values[key]) for key in FRICTION_BOX)


def friction_box(values, n, initial=True):
    """
    Return the Fs levels (initial, lower, upper) [N m], (n,) each, of a URDF model.

    One value stands for all joints.  ConfigError names the parameter whose length
    is wrong, or the box that is empty or (``initial``) misses its initial value.
    """
    fs_initial, lower, upper = (vector(key, values[key] * n if len(values[key]) == 1
                                       else values[key], n) for key in FRICTION_BOX)
    if np.any(lower > upper):
        raise ConfigError('friction_lower', 'exceeds friction_upper at joint '
                          f'{int(np.argmax(lower > upper)) + 1}')
    outside = (fs_initial < lower) | (fs_initial > upper)
    if initial and np.any(outside):
        raise ConfigError('friction_initial', 'must lie in [friction_lower, friction_upper]; '
                          f'joint {int(np.argmax(outside)) + 1} does not')
    return fs_initial, lower, upper


def _refuse_phi_box(values):
    """
    Raise ConfigError for a phi box set on a URDF model, which derives it (_derived_phi_box).

    "Set" is any value but the default: the derived box would replace it silently.
    """
    initial = defaults(CONTROLLER_PARAMS)
    for key in URDF_DERIVED:
        if list(values[key]) != initial[key]:
            raise ConfigError(key, "model 'urdf' derives phi_initial, phi_lower and phi_upper "
                              'from mass_scale_initial/_lower/_upper and the phi_J box: set '
                              f'those instead of {key}')


def _refuse_friction_box(values):
    """Raise ConfigError for a friction box set on a built-in model, whose phi holds Fs."""
    for key in FRICTION_BOX:
        if any(values[key]):
            raise ConfigError(key, f"model '{values['model']}' holds its Fs levels in "
                              'phi_initial, phi_lower and phi_upper; the friction box is '
                              "model 'urdf''s")


def _derived_phi_box(model, values, initial=True):
    """Return phi_initial, phi_lower and phi_upper of a URDF model: mass scales, Fs box."""
    if initial and not values['mass_scale_lower'] <= values['mass_scale_initial'] <= \
            values['mass_scale_upper']:
        raise ConfigError('mass_scale_initial', 'must lie in [mass_scale_lower, '
                          'mass_scale_upper]')
    for key in ('phi_j_initial', 'phi_j_lower', 'phi_j_upper'):
        if len(values[key]) != model.p2:
            raise ConfigError(key, f'expected {model.p2} values, one per phi_J entry '
                              f'{list(model.phi_j_names)}')
    # A running controller: its estimates, not the initial values, must fit (the caller).
    fs_initial, fs_lower, fs_upper = friction_box(values, model.n, initial)
    lower, upper = model.phi_bounds(model.masses * values['mass_scale_lower'],
                                    model.masses * values['mass_scale_upper'],
                                    values['phi_j_lower'], values['phi_j_upper'],
                                    coulomb_lower=fs_lower, coulomb_upper=fs_upper)
    initial = model.phi_values(masses=model.masses * values['mass_scale_initial'],
                               phi_j=values['phi_j_initial'], coulomb=fs_initial)
    return {'phi_initial': initial, 'phi_lower': lower, 'phi_upper': upper}


def plant_from_params(values):
    """
    Build (plant, q0, qdot0, dt) from plant parameter values.

    plant is a PlanarPlant for the built-in arm and a UrdfPlant (friction and the
    file, which holds the rest) for a urdf_path arm, whose joint count PyBulletArm
    checks.  The lengths are checked here; the ranges (lengths, masses and limits
    > 0, friction >= 0) by the schema's resolve.
    """
    urdf = bool(values['urdf_path'])
    n = len(values['initial_positions'] if urdf else values['joints'])
    arrays = {key: vector(key, values[key], n) for key in ('initial_positions',
                                                           'initial_velocities')}
    arrays.update({key: vector(key, values[key], 3) for key in ('tool_offset', 'camera_rpy')})
    arrays.update({key: vector(key, values[key], n)
                   for key in ('coulomb_friction', 'viscous_friction')})
    if not urdf:        # a URDF holds its own body and limits
        arrays.update({key: vector(key, values[key], n)
                       for key in ('link_lengths', 'link_masses', 'effort_limits')})
    if urdf and not values['tip_link']:
        raise ConfigError('tip_link', 'a urdf_path arm needs the link of its end effector')
    friction = (arrays['coulomb_friction'], arrays['viscous_friction'])
    options = (values['friction_model'], float(values['friction_smoothing']))
    if urdf:
        plant = UrdfPlant(*friction, *options, urdf_file(values['urdf_path']),
                          values['tip_link'], tuple(arrays['tool_offset']))
    else:
        plant = PlanarPlant(arrays['link_lengths'], arrays['link_masses'], *friction,
                            float(values['gravity']), *options)
    return plant, arrays['initial_positions'], arrays['initial_velocities'], values['time_step']


class Schedule(NamedTuple):
    """The plant node's publishing and stopping, in steps of time_step."""

    pose_every: int         # steps between poses on /end_effector/pose
    clock_every: int        # steps between /clock messages
    last_step: int          # the step at which duration is reached; None: no end


def schedule_from_params(values):
    """
    Return the Schedule of plant parameter values; ConfigError for a rate above 1 / time_step.

    A rate is rounded to a whole number of steps per message, as the node publishes
    (so one up to twice 1 / time_step rounds to every step; one that rounds to no step
    is refused).  Rates are checked here, not in the schema: the bound is time_step's.
    """
    dt = values['time_step']
    every = {}
    for key in ('pose_rate', 'clock_rate'):
        every[key] = round(1.0 / (values[key] * dt))
        if every[key] < 1:
            raise ConfigError(key, f'{values[key]} Hz exceeds 1 / time_step = {1.0 / dt:g} Hz')
    duration = values['duration']
    last_step = max(1, round(duration / dt)) if duration else None
    return Schedule(every['pose_rate'], every['clock_rate'], last_step)
