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

import numpy as np
import yaml

from .models import build_model
from .plant import FRICTION_MODELS, PlanarPlant
from .regulator import ConfigError, RegulatorConfig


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
    Param('model', 'two_link', "Robot model: 'two_link' (Sec. V, eq. 50) or 'planar' (n links).",
          read_only=True),
    Param('gravity', 0.0, 'g [m/s^2] in the model regressor, acting along -y in the arm plane; '
          '0 for a horizontal arm (no gravity columns in Y).', 0.0, 100.0, read_only=True),
    Param('setpoint', [2.6, -0.08], 'Task-space setpoint x_d [m], eq. (10).'),
    Param('kp', [120.0, 80.0], 'Diagonal of Kp [N], one per task axis, eq. (11).'),
    Param('kv', [1.0, 1.0], 'Diagonal of Kv [N m], one per joint, eq. (11).'),
    Param('epsilon', 0.005, 'Adaptation weighting gain eps [1/s], eq. (15).', 1e-12, 1e3),
    Param('gamma_dynamic', [0.35, 0.025], 'Diagonal of Gamma0, one per entry of phi, eq. (15).'),
    Param('gamma_kinematic', [0.015, 0.0015], 'Diagonal of Gamma1, one per entry of phi_J.'),
    Param('phi_initial', [0.0, 0.0], 'Initial phi_hat: [theta_1..n (if gravity), Fs_1..n].',
          read_only=True),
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
    Param('max_dt', 0.1, 'A joint-state stamp jumping forward by more than this gives the safe '
          'command instead of one long adaptation step [s].', 1e-6, 10.0),
)

PLANT_PARAMS = (
    Param('joint_names', ['joint1', 'joint2'], 'Joint names published in /joint_states.'),
    Param('link_lengths', [1.8, 0.81], 'True link lengths [m] (uniform rods).'),
    Param('link_masses', [3.0, 1.5], 'True link masses [kg].'),
    Param('coulomb_friction', [0.0, 0.0], 'Static (Coulomb) friction F_s per joint [N m].'),
    Param('viscous_friction', [0.0, 0.0], 'Viscous friction per joint [N m s/rad].'),
    Param('friction_model', 'sign', "Coulomb model: 'sign' (F_s sgn(qdot)), 'tanh' "
          "(F_s tanh(qdot / friction_smoothing)) or 'stiction' (can hold a joint at rest)."),
    Param('friction_smoothing', 0.01, 'Velocity scale of the tanh friction model [rad/s].',
          1e-9, 10.0),
    Param('gravity', 0.0, 'g [m/s^2] acting along -y in the arm plane; 0 for a horizontal arm.',
          0.0, 100.0),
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
        model = build_model(values['model'], len(joints), values['gravity'])
    except ValueError as err:
        raise ConfigError('model', str(err)) from err
    keys = ('setpoint', 'kp', 'kv', 'epsilon', 'gamma_dynamic', 'gamma_kinematic',
            'phi_initial', 'phi_lower', 'phi_upper', 'phi_j_initial', 'phi_j_lower',
            'phi_j_upper', 'sign_smoothing', 'effort_limits')
    return RegulatorConfig.create(model, **{k: values[k] for k in keys})


def plant_from_params(values):
    """Build (PlanarPlant, q0, qdot0, dt) from plant parameter values."""
    n = len(values['joint_names'])
    arrays = {}
    for key in ('link_lengths', 'link_masses', 'coulomb_friction', 'viscous_friction',
                'initial_positions', 'initial_velocities'):
        arr = np.asarray(values[key], dtype=float)
        if arr.shape != (n,) or not np.all(np.isfinite(arr)):
            raise ConfigError(key, f'expected {n} finite values (one per joint), '
                              f'got {values[key]}')
        arrays[key] = arr
    for key in ('link_lengths', 'link_masses'):
        if np.any(arrays[key] <= 0):
            raise ConfigError(key, 'values must be > 0')
    for key in ('coulomb_friction', 'viscous_friction'):
        if np.any(arrays[key] < 0):
            raise ConfigError(key, 'values must be >= 0')
    if values['friction_model'] not in FRICTION_MODELS:
        raise ConfigError('friction_model', f"'{values['friction_model']}' is not one of "
                          f'{FRICTION_MODELS}')
    plant = PlanarPlant(arrays['link_lengths'], arrays['link_masses'],
                        arrays['coulomb_friction'], arrays['viscous_friction'],
                        float(values['gravity']), values['friction_model'],
                        float(values['friction_smoothing']))
    return plant, arrays['initial_positions'], arrays['initial_velocities'], values['time_step']
