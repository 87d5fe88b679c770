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
Parameter schema and the ROS-form parameter YAML, shared by nodes and the reference sim.

One table per node: name, default, type, description, optional numeric
range.  The nodes declare ROS parameters from these tables; the reference
simulation reads the same YAML sections through ``load_sections``.
"""

from dataclasses import dataclass
import os

import numpy as np
import yaml

from .models import build_model
from .plant import FRICTION_MODELS, JointFriction, PlanarPlant
from .regulator import ConfigError, RegulatorConfig
from .urdf_model import rpy_matrix, urdf_file, UrdfArm


@dataclass(frozen=True)
class Param:
    """One parameter: its default fixes its type (float, int, bool, str or a list of them)."""

    name: str
    default: object
    description: str
    lower: float = None
    upper: float = None
    read_only: bool = False


CONTROLLER_NODE = 'regulator'
PLANT_NODE = 'sim'

CONTROLLER_PARAMS = (
    Param('joints', ['joint1', 'joint2'], 'Joint names, in the order of q, tau and the command.',
          read_only=True),
    Param('model', 'two_link', "Robot model: 'two_link' (Sec. V, eq. 50), 'planar' (n links) "
          "or 'urdf' (any serial revolute arm, from urdf_path).", read_only=True),
    Param('urdf_path', '', "model 'urdf': the arm's URDF file.", read_only=True),
    Param('base_link', '', "model 'urdf': the link the task space is fixed to.",
          read_only=True),
    Param('tip_link', '', "model 'urdf': the link whose frame carries the end effector.",
          read_only=True),
    Param('tool_offset', [0.0, 0.0, 0.0], "model 'urdf': nominal end-effector point in the "
          'tip_link frame [m] (its components can be uncertain: tool.x, tool.y, tool.z).',
          read_only=True),
    Param('camera_rpy', [0.0, 0.0, 0.0], "model 'urdf': known rotation of the camera frame "
          'from the base frame, roll-pitch-yaw [rad].', read_only=True),
    Param('kinematic_parameters', ['default'], "model 'urdf': the uncertain translation "
          "components that form phi_J ('<joint>.x', 'tool.z', ...); 'default' takes every "
          "nonzero one that moves. The other moving ones are lumped into a last entry 'known' "
          '(value 1, box [1, 1]).', read_only=True),
    Param('mass_scale_initial', 1.0, "model 'urdf': initial link-mass estimates as a multiple "
          "of the URDF's masses; phi_initial is derived from it and phi_j_initial.", 0.0, 100.0,
          read_only=True),
    Param('mass_scale_lower', 0.5, "model 'urdf': lower end of the link-mass box, times the "
          "URDF's masses; phi_lower and phi_upper are derived from the mass and phi_J boxes "
          '(eq. 7, interval arithmetic).', 0.0, 100.0),
    Param('mass_scale_upper', 1.5, "model 'urdf': upper end of the link-mass box, times the "
          "URDF's masses.", 0.0, 100.0),
    Param('gravity', 0.0, 'g [m/s^2] in the model regressor: along -y in the plane of a planar '
          "arm, along -z of base_link for model 'urdf'; 0: no gravity columns in Y.", 0.0, 100.0,
          read_only=True),
    Param('setpoint', [2.6, -0.08], 'Task-space setpoint x_d [m], eq. (10).'),
    Param('kp', [120.0, 80.0], 'Diagonal of Kp [N], one per task axis, eq. (11).'),
    Param('kv', [1.0, 1.0], 'Diagonal of Kv [N m], one per joint, eq. (11).'),
    Param('epsilon', 0.005, 'Adaptation weighting gain eps [1/s], eq. (15).', 1e-12, 1e3),
    Param('gamma_dynamic', [0.35, 0.025], 'Diagonal of Gamma0, one per entry of phi (or one '
          'for all), eq. (15).'),
    Param('gamma_kinematic', [0.015, 0.0015], 'Diagonal of Gamma1, one per entry of phi_J (or '
          'one for all).'),
    Param('phi_initial', [0.0, 0.0], 'Initial phi_hat: [theta_1..n (if gravity), Fs_1..n] '
          "(model 'urdf': derived, see mass_scale_initial).", read_only=True),
    Param('phi_lower', [0.0, 0.0], 'Lower bounds of the phi box, eq. (7).'),
    Param('phi_upper', [1.0, 1.0], 'Upper bounds of the phi box, eq. (7).'),
    Param('phi_j_initial', [1.0, 1.0], 'Initial phi_J_hat [m] (link lengths for planar arms).',
          read_only=True),
    Param('phi_j_lower', [0.1, 0.1], 'Lower bounds of the phi_J box [m], Property 6.'),
    Param('phi_j_upper', [3.0, 3.0], 'Upper bounds of the phi_J box [m], Property 6.'),
    Param('effort_limits', [1000.0, 1000.0], 'Actuator effort limits [N m]; the a-priori '
          'per-joint torque bound must not exceed them.'),
    Param('allow_exceeding_limits', False, 'Start even if the torque bound exceeds '
          'effort_limits (the guarantee is then lost).'),
    Param('sign_smoothing', 0.0, 'v_s in tanh(qdot / v_s) replacing sgn(qdot) in Y [rad/s]; '
          '0 means the exact sign.', 0.0, 10.0),
    # Input checks of the controller node (the reference simulation ignores them).
    Param('task_frame', 'world', 'frame_id a pose must have; others are ignored.'),
    Param('pose_timeout', 0.1, 'A pose older than this, against the joint-state stamp, gives '
          'the safe command [s].', 1e-6, 10.0),
    Param('hold_off', 0.05, 'After invalid inputs, control resumes once they have been valid '
          'this long [s, joint-state time].', 0.0, 10.0),
    Param('estimates_file', '', 'File that keeps phi_hat and phi_j_hat across restarts: loaded '
          'at start if it exists, saved atomically every save_period and at shutdown; empty: '
          'off.', read_only=True),
    Param('save_period', 1.0, 'Period of saving the estimates to estimates_file [s, wall '
          'clock].', 0.01, 3600.0, read_only=True),
    Param('joint_state_timeout', 0.1, 'No joint state for this long (a dead plant or a cut '
          'link) is reported: WARN in /diagnostics; the zero effort comes from the plant '
          'watchdog [s, wall clock].', 1e-3, 60.0, read_only=True),
    Param('max_dt', 0.1, 'A joint-state stamp jumping forward by more than this gives the safe '
          'command instead of one long adaptation step [s].', 1e-6, 10.0),
)

PLANT_PARAMS = (
    Param('urdf_path', '', 'URDF of the arm; empty: the built-in planar arm of uniform rods '
          'made from joint_names, link_lengths and link_masses.'),
    Param('tip_link', '', 'urdf_path: the link whose frame carries the end effector.'),
    Param('tool_offset', [0.0, 0.0, 0.0], 'urdf_path: the end-effector point in the tip_link '
          'frame [m].'),
    Param('camera_rpy', [0.0, 0.0, 0.0], 'Rotation of the camera (pose) frame from the base '
          'frame, roll-pitch-yaw [rad]; the pose is published in the camera frame.'),
    Param('joint_names', ['joint1', 'joint2'], 'Built-in arm: the joint names published in '
          '/joint_states (a URDF arm publishes the names of its URDF joints).'),
    Param('link_lengths', [1.8, 0.81], 'Built-in arm: true link lengths [m] (uniform rods).'),
    Param('link_masses', [3.0, 1.5], 'Built-in arm: true link masses [kg].'),
    Param('coulomb_friction', [0.0, 0.0], 'Static (Coulomb) friction F_s per joint [N m].'),
    Param('viscous_friction', [0.0, 0.0], 'Viscous friction per joint [N m s/rad].'),
    Param('friction_model', 'sign', "Coulomb model: 'sign' (F_s sgn(qdot)), 'tanh' "
          "(F_s tanh(qdot / friction_smoothing)) or 'stiction' (can hold a joint at rest)."),
    Param('friction_smoothing', 0.01, 'Velocity scale of the tanh friction model [rad/s].',
          1e-9, 10.0),
    Param('gravity', 0.0, "g [m/s^2]: along -y in the built-in arm's plane (0 for a horizontal "
          'arm), along -z of the base frame of a URDF arm.', 0.0, 100.0),
    Param('initial_positions', [0.5, -0.5], 'q(0) [rad].'),
    Param('initial_velocities', [0.0, 0.0], 'qdot(0) [rad/s].'),
    Param('time_step', 0.001, 'Fixed integration step [s].', 1e-6, 0.1),
    # Used by the PyBullet plant node only (the reference simulation ignores them).
    Param('mode', 'lockstep', "'realtime' (steps paced to the wall clock) or 'lockstep' "
          '(each step waits for the command that answers it).'),
    Param('command_timeout', 0.05, 'Watchdog: apply zero effort when no command is newer '
          'than this [s, wall clock].', 1e-4, 10.0),
    Param('lockstep_timeout', 1.0, 'Lockstep: longest wait for the command answering a '
          'step before the step proceeds under the watchdog rule [s, wall clock].', 1e-3, 60.0),
    Param('pose_rate', 1000.0, 'Rate of /end_effector/pose [Hz], at most 1 / time_step.',
          0.1, 1e6),
    Param('pose_noise_std', 0.0, 'Standard deviation of Gaussian noise on the pose [m].',
          0.0, 1.0),
    Param('pose_latency_steps', 0, 'Latency of the pose measurement, in plant steps.', 0, 10000),
    Param('pose_frame_id', 'world', 'frame_id of /end_effector/pose.'),
    Param('noise_seed', 0, 'Seed of the pose-noise generator.', 0, 2 ** 31 - 1),
    Param('wait_for_subscribers', 1, 'Lockstep: do not start stepping before /joint_states '
          'has this many matched subscribers (e.g. 2 for a controller and a recorder).', 0, 100),
    Param('gui', False, 'Open the PyBullet GUI (needs a display).'),
    Param('duration', 0.0, 'Stop after this much simulated time [s]; 0 runs until shut down.',
          0.0, 1e9),
)


def defaults(table):
    """Return {name: default} for a parameter table."""
    return {p.name: p.default for p in table}


def load_sections(*paths):
    """
    Read ROS parameter YAML files; return {node_name: {param: value}}.

    Later files override earlier ones, as repeated ``--params-file`` do.  The
    '/**' wildcard section is merged under every named node.
    """
    common, sections = {}, {}
    for path in paths:
        try:
            with open(path, encoding='utf-8') as stream:
                data = yaml.safe_load(stream) or {}
        except (OSError, yaml.YAMLError) as err:
            raise ConfigError('params_file', f'cannot read {path}: {err}') from err
        if not isinstance(data, dict):
            raise ConfigError('params_file', f'{path} is not a mapping of node sections')
        for node, body in data.items():
            if not isinstance(body, dict) or not isinstance(body.get('ros__parameters'), dict):
                raise ConfigError('params_file', f"{path}: section '{node}' has no "
                                  'ros__parameters mapping')
            target = common if node == '/**' else sections.setdefault(node.lstrip('/'), {})
            target.update(body['ros__parameters'])
    return {node: {**common, **values} for node, values in sections.items()}


def resolve(table, given, section):
    """Merge ``given`` over the table's defaults; reject unknown names and bad ranges."""
    known = defaults(table)
    unknown = sorted(set(given) - set(known))
    if unknown:
        raise ConfigError(unknown[0], f"unknown parameter in section '{section}' "
                          f'(known: {", ".join(sorted(known))})')
    values = {**known, **given}
    for p in table:
        v = values[p.name]
        if p.lower is not None and not (p.lower <= v <= p.upper):
            raise ConfigError(p.name, f'{v} is outside [{p.lower}, {p.upper}]')
    return values


def regulator_from_params(values):
    """Build (RegulatorConfig, Estimates) from controller parameter values."""
    joints = list(values['joints'])
    if len(set(joints)) != len(joints) or not joints:
        raise ConfigError('joints', f'need distinct joint names, got {joints}')
    try:
        model = _model(values, len(joints))
    except (ValueError, OSError) as err:
        name, _, reason = str(err).partition(': ')
        name = _URDF_ARGUMENTS.get(name, name)
        raise ConfigError(name if name in values else 'model', reason or name) from err
    if values['model'] == 'urdf' and joints != list(model.joint_names):
        raise ConfigError('joints', f'must be the URDF chain joints in order: '
                          f'{list(model.joint_names)}')
    keys = ('setpoint', 'kp', 'kv', 'epsilon', 'phi_initial', 'phi_lower', 'phi_upper',
            'phi_j_initial', 'phi_j_lower', 'phi_j_upper', 'sign_smoothing', 'effort_limits')
    given = {k: values[k] for k in keys}
    for key, size in (('gamma_dynamic', model.p), ('gamma_kinematic', model.p2)):
        given[key] = values[key] * size if len(values[key]) == 1 else values[key]
    if values['model'] == 'urdf':
        given.update(_derived_phi_box(model, values))
    return RegulatorConfig.create(model, **given)


# UrdfArm's argument names, as the parameters that set them (for error messages).
_URDF_ARGUMENTS = {'uncertain': 'kinematic_parameters', 'camera_rotation': 'camera_rpy'}


def _model(values, n):
    """Build the RobotModel that ``values['model']`` names."""
    if values['model'] != 'urdf':
        return build_model(values['model'], n, values['gravity'])
    names = list(values['kinematic_parameters'])
    if not os.path.isfile(urdf_file(values['urdf_path'])):
        raise ConfigError('urdf_path', f"no URDF file at '{values['urdf_path']}'")
    if len(values['camera_rpy']) != 3:
        raise ConfigError('camera_rpy', 'expected roll, pitch and yaw, got '
                          f"{values['camera_rpy']}")
    return UrdfArm(urdf_path=values['urdf_path'], base_link=values['base_link'],
                   tip_link=values['tip_link'], tool_offset=values['tool_offset'],
                   uncertain=None if names == ['default'] else names,
                   camera_rotation=rpy_matrix(values['camera_rpy']), gravity=values['gravity'])


def _derived_phi_box(model, values):
    """Return phi_initial, phi_lower and phi_upper of a URDF model from the mass scales."""
    if not values['mass_scale_lower'] <= values['mass_scale_initial'] <= \
            values['mass_scale_upper']:
        raise ConfigError('mass_scale_initial', 'must lie in [mass_scale_lower, '
                          'mass_scale_upper]')
    for key in ('phi_j_initial', 'phi_j_lower', 'phi_j_upper'):
        if len(values[key]) != model.p2:
            raise ConfigError(key, f'expected {model.p2} values, one per phi_J entry '
                              f'{list(model.phi_j_names)}')
    lower, upper = model.phi_bounds(model.masses * values['mass_scale_lower'],
                                    model.masses * values['mass_scale_upper'],
                                    values['phi_j_lower'], values['phi_j_upper'])
    initial = model.phi_values(masses=model.masses * values['mass_scale_initial'],
                               phi_j=values['phi_j_initial'])
    return {'phi_initial': initial, 'phi_lower': lower, 'phi_upper': upper}


def plant_from_params(values):
    """
    Build (plant, q0, qdot0, dt) from plant parameter values.

    plant is a PlanarPlant for the built-in arm and a JointFriction (the URDF
    holds the rest) for a urdf_path arm, whose joint count PyBulletArm checks.
    """
    urdf = bool(values['urdf_path'])
    n = len(values['initial_positions'] if urdf else values['joint_names'])
    arrays = {}
    body = () if urdf else ('link_lengths', 'link_masses')    # a URDF holds its own
    for key in body + ('coulomb_friction', 'viscous_friction', 'initial_positions',
                       'initial_velocities', 'tool_offset', 'camera_rpy'):
        arr = np.asarray(values[key], dtype=float)
        size = 3 if key in ('tool_offset', 'camera_rpy') else n
        if arr.shape != (size,) or not np.all(np.isfinite(arr)):
            raise ConfigError(key, f'expected {size} finite values, got {values[key]}')
        arrays[key] = arr
    if urdf and not values['tip_link']:
        raise ConfigError('tip_link', 'a urdf_path arm needs the link of its end effector')
    for key in body:
        if np.any(arrays[key] <= 0):
            raise ConfigError(key, 'values must be > 0')
    for key in ('coulomb_friction', 'viscous_friction'):
        if np.any(arrays[key] < 0):
            raise ConfigError(key, 'values must be >= 0')
    if values['friction_model'] not in FRICTION_MODELS:
        raise ConfigError('friction_model', f"'{values['friction_model']}' is not one of "
                          f'{FRICTION_MODELS}')
    friction = (arrays['coulomb_friction'], arrays['viscous_friction'])
    options = (values['friction_model'], float(values['friction_smoothing']))
    if urdf:
        plant = JointFriction(*friction, *options)
    else:
        plant = PlanarPlant(arrays['link_lengths'], arrays['link_masses'], *friction,
                            float(values['gravity']), *options)
    return plant, arrays['initial_positions'], arrays['initial_velocities'], values['time_step']
