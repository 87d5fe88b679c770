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
The parameters of both nodes: one table per node, the single source of their schema.

Each entry gives the name, the default (which fixes the type), the description
and an optional numeric range.  The nodes declare their ROS parameters from
these tables, the tools check parameter files against them, and
docs/parameters.md is generated from them (tools/param_docs.py).
"""

from dataclasses import dataclass, replace
import difflib

from .files import beyond_doubles, scalar_value
from ..core.errors import ConfigError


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
    Param('state_rate', 100.0, 'Rate of the ~/state records [Hz, joint-state time]; 0: one per '
          'update, what a recording for bag analysis needs (demo and the launch file with '
          'record:=true set it). Off the command path: docs/performance.md.', 0.0, 1e6),
    Param('autostart', True, 'Configure and activate at start-up; false: start unconfigured '
          'and wait for the lifecycle transitions (docs/nodes.md#lifecycle).', read_only=True),
)

# The plant reads its parameters once, at start-up: all are read-only, so that a run-time
# set is refused rather than accepted and ignored.
PLANT_PARAMS = tuple(replace(p, read_only=True) for p in (
    Param('urdf_path', '', 'URDF of the arm; empty: the built-in planar arm of uniform rods '
          'made from joints, link_lengths and link_masses.'),
    Param('tip_link', '', 'urdf_path: the link whose frame carries the end effector.'),
    Param('tool_offset', [0.0, 0.0, 0.0], 'urdf_path: the end-effector point in the tip_link '
          'frame [m].'),
    Param('camera_rpy', [0.0, 0.0, 0.0], 'Rotation of the camera (pose) frame from the base '
          'frame, roll-pitch-yaw [rad]; the pose is published in the camera frame.'),
    Param('joints', ['joint1', 'joint2'], 'Built-in arm: the joint names published in '
          '/joint_states (a URDF arm publishes the names of its URDF joints).'),
    Param('link_lengths', [1.8, 0.81], 'Built-in arm: true link lengths [m] (uniform rods).'),
    Param('link_masses', [3.0, 1.5], 'Built-in arm: true link masses [kg].'),
    Param('effort_limits', [1000.0, 1000.0], "Built-in arm: the drives' torque limits [N m]; "
          'every command is saturated at them, as a drive does (a URDF arm uses its '
          "joints' <limit effort>).  1000 N m is the controller's default effort_limits."),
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
    Param('clock_rate', 100.0, 'Rate of /clock [Hz, simulated time], at most 1 / time_step: a '
          'use_sim_time node sees its time advance in steps of 1 / clock_rate '
          '(docs/nodes.md#sim).', 0.1, 1e6),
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
))


def defaults(table):
    """Return {name: default} for a parameter table."""
    return {p.name: p.default for p in table}


# Parameters renamed since an earlier release: old name -> new name.
RENAMED = {'joint_names': 'joints'}


def unknown_name(name, known, section):
    """Return the ConfigError for an undeclared parameter, with the closest declared name."""
    if name in RENAMED:
        hint = f"it was renamed '{RENAMED[name]}'"
    else:
        close = difflib.get_close_matches(name, known, n=1)
        hint = f"did you mean '{close[0]}'?" if close else \
            f'declared: {", ".join(sorted(known))}'
    return ConfigError(name, f"not a parameter of '{section}'; {hint}")


def type_name(default):
    """Return the ROS parameter type that a default fixes ('double[]', 'string', ...)."""
    names = {bool: 'bool', int: 'integer', float: 'double', str: 'string'}
    if isinstance(default, list):
        return names[type(default[0])] + '[]'
    return names[type(default)]


def _has_type(value, default):
    """Whether ``value`` has the type of ``default``, as rclpy's static typing requires."""
    if isinstance(default, list):
        return isinstance(value, list) and all(_has_type(v, default[0]) for v in value)
    return type(value) is type(default)


def type_advice(value, default):
    """Return the fix for ``value``, of the wrong type for ``default``: ' (write ...)' or ''."""
    if isinstance(default, list):
        if not isinstance(value, list):
            return f' (write a list: [{value!r}])' if _has_type(value, default[0]) else ''
        return next((type_advice(v, default[0]) for v in value
                     if not _has_type(v, default[0])), '')
    if type(default) is float and type(value) is int:
        return ' (write 1.0, not 1, for a double)'
    if type(default) is int and type(value) is float and value.is_integer():
        return f' (write {int(value)}, not {value!r}, for an integer)'
    if type(default) in (int, float) and isinstance(value, str):
        if scalar_value(value)[0] in ('integer', 'double'):
            return ' (ROS reads a number in quotes as a string: remove the quotes)'
        if beyond_doubles(value):
            return (' (ROS reads a number beyond the normal doubles, 2.2e-308 to 1.8e308 in '
                    'magnitude, as a string: write 0.0 or a number inside)')
    return ''


def resolve(table, given, section):
    """Merge ``given`` over the table's defaults; reject unknown names, wrong types, ranges."""
    known = defaults(table)
    unknown = sorted(set(given) - set(known))
    if unknown:
        raise unknown_name(unknown[0], known, section)
    for name, value in given.items():
        if not _has_type(value, known[name]):
            raise ConfigError(name, f'expected a {type_name(known[name])}, got {value!r}'
                              f'{type_advice(value, known[name])}')
    values = {**known, **given}
    for p in table:
        v = values[p.name]
        if p.lower is not None and not (p.lower <= v <= p.upper):
            raise ConfigError(p.name, f'{v} is outside [{p.lower}, {p.upper}]')
    return values
