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

Each entry gives the name, the default (which fixes the type), the description,
the unit and the range: numeric bounds, applied to every element of a list, or
the allowed strings.  The nodes declare their ROS parameters from these tables,
the tools check parameter files against them, and docs/parameters.md is
generated from them (tools/dev/param_docs.py).

Units follow the model (docs/design.md), with Tanh(e) read as tanh(e / 1 m), a
pure number.  phi holds friction levels Fs [N m] and, with gravity, first mass
moments theta [kg m] (Y phi = G(q) + Fs sgn(qdot) [N m], eq. 6); phi_J holds
lengths [m] (Property 6).  The update d(phi_hat)/dt = -Gamma0 Y^T (qdot + eps
Jhat^T Tanh(e)) (eq. 15) gives Gamma0 the unit of phi over that of its Y column:
N m for an Fs entry (its column is sgn(qdot)), kg s^2 for a theta entry (its
column is g cos(.) [m/s^2]); eps Jhat^T Tanh(e) adds to qdot [rad/s] with Jhat^T
Tanh(e) in m, so eps is in 1/(m s).  d(phi_J_hat)/dt = Gamma1 Y_J(q, Kp
Tanh(e))^T qdot with Y_J(q, Kp Tanh(e)) phi_J = Jhat^T Kp Tanh(e) [N m] (eq. 13)
gives Gamma1 in m/N.  The same units make every term of V (eq. 35) an energy
(kp ln cosh(e) through the same 1 m).
"""

from dataclasses import dataclass, replace
import difflib
import math

from .files import beyond_doubles, scalar_value
from ..core.errors import ConfigError
from ..core.plant import FRICTION_MODELS


def _number(value):
    """Format a bound: integers in full, floats in the shortest form."""
    return str(value) if isinstance(value, int) else f'{value:g}'


@dataclass(frozen=True)
class Param:
    """
    One parameter: its default fixes its type (float, int, bool, str or a list of them).

    ``lower`` and ``upper`` bound a number, or each element of a list of numbers;
    ``open_lower`` excludes ``lower`` itself (a gain must be > 0).  A number
    without bounds must be finite.  ``choices`` are the allowed strings.  ``unit``
    is the SI unit ('1' for a pure number, '' where none applies).
    """

    name: str
    default: object
    description: str
    lower: float = None
    upper: float = None
    read_only: bool = False
    unit: str = ''
    choices: tuple = ()
    open_lower: bool = False

    @property
    def numeric(self):
        """Whether the value (or each element) is a number."""
        sample = self.default[0] if isinstance(self.default, list) else self.default
        return isinstance(sample, (int, float)) and not isinstance(sample, bool)

    def range_text(self):
        """Return the range as the docs show it: '(0, 1e+06]', 'finite', 'one of ...'."""
        if self.choices:
            return 'one of ' + ', '.join(f"'{c}'" for c in self.choices)
        if not self.numeric:
            return ''
        if self.lower is None:
            return 'finite'
        return f"{'(' if self.open_lower else '['}{_number(self.lower)}, " \
               f'{_number(self.upper)}]'

    def check(self, value):
        """Raise ConfigError naming the parameter unless ``value`` (each element) is in range."""
        items = value if isinstance(value, list) else [value]
        for i, item in enumerate(items):
            where = f' at index {i} of {value}' if isinstance(value, list) else ''
            if self.choices and item not in self.choices:
                raise ConfigError(self.name, f"'{item}'{where} is not {self.range_text()}")
            if not self.numeric:
                continue
            if not math.isfinite(item):
                raise ConfigError(self.name, f'{item}{where} is not finite')
            if self.lower is not None and not (
                    (self.lower < item if self.open_lower else self.lower <= item)
                    and item <= self.upper):
                raise ConfigError(self.name, f'{item}{where} is outside {self.range_text()}')


CONTROLLER_NODE = 'regulator'
PLANT_NODE = 'sim'
# Every node of this suite that a parameter file may name: a section of another name is a
# typo, refused (params/files.py); 'recorder' (nodes/recorder.py), 'view' (tools/lib/live_view.py).
SUITE_NODES = (CONTROLLER_NODE, PLANT_NODE, 'recorder', 'view')
MODELS = ('two_link', 'planar', 'urdf')
SIM_MODES = ('realtime', 'lockstep')
GAIN_MAX = 1e6      # upper end of kp, kv and effort_limits: catches a typo, not a design limit
RATE_MAX = 1e9      # upper end of the Gammas, which span many decades (docs/tuning.md)
# What a user does instead of a zero Gamma (which the ranges refuse).
HOLD = ('> 0 per entry, so an adaptation cannot be switched off with 0.  To hold an '
        'estimate, give it a box of one value ({box}: equal bounds mean known, and the '
        'torque bound then uses that value); to slow it, a very small gain (1e-9).  '
        '`verdict` compares the gains with each adaptation off (docs/verdict.md) and `tune` '
        'searches the Gammas over decades (docs/tuning.md).')
# model 'urdf' derives the phi box; these three are refused there (params/build.py).
URDF_DERIVED = ('phi_initial', 'phi_lower', 'phi_upper')
# model 'urdf': the static-friction box, N m per joint (params/build.py friction_box).
FRICTION_BOX = ('friction_initial', 'friction_lower', 'friction_upper')
FRICTION_NOTE = ('  One value stands for every joint.  friction_initial = friction_lower = '
                 'friction_upper = 0 (the default) is friction off: phi then has no Fs '
                 'entries (docs/urdf_arms.md, "Static friction").')
URDF_NOTE = ("  Model 'urdf': derived from mass_scale_{scale} and the phi_J box, and an error "
             'if set (remove it from the file).')

CONTROLLER_PARAMS = (
    Param('joints', ['joint1', 'joint2'], 'Joint names, in the order of q, tau and the command.',
          read_only=True),
    Param('model', 'two_link', "Robot model: 'two_link' (Sec. V, eq. 50), 'planar' (n links) "
          "or 'urdf' (any serial revolute arm, from urdf_path).", read_only=True,
          choices=MODELS),
    Param('urdf_path', '', "model 'urdf': the arm's URDF file; 'pybullet_data/...' is read "
          'inside the installed pybullet_data package (pip install pybullet).', read_only=True),
    Param('base_link', '', "model 'urdf': the link the task space is fixed to.",
          read_only=True),
    Param('tip_link', '', "model 'urdf': the link whose frame carries the end effector.",
          read_only=True),
    Param('tool_offset', [0.0, 0.0, 0.0], "model 'urdf': nominal end-effector point in the "
          'tip_link frame (its components can be uncertain: tool.x, tool.y, tool.z).',
          read_only=True, unit='m'),
    Param('camera_rpy', [0.0, 0.0, 0.0], "model 'urdf': known rotation of the camera frame "
          'from the base frame, roll-pitch-yaw.', read_only=True, unit='rad'),
    Param('kinematic_parameters', ['default'], "model 'urdf': the uncertain translation "
          "components that form phi_J ('<joint>.x', 'tool.z', ...); 'default' takes every "
          "nonzero one that moves. The other moving ones are lumped into a last entry 'known' "
          '(value 1, box [1, 1]).', read_only=True),
    Param('mass_scale_initial', 1.0, "model 'urdf': initial link-mass estimates as a multiple "
          "of the URDF's masses; phi_initial is derived from it and phi_j_initial.", 0.0, 100.0,
          read_only=True, unit='1'),
    Param('mass_scale_lower', 0.5, "model 'urdf': lower end of the link-mass box, times the "
          "URDF's masses; phi_lower and phi_upper are derived from the mass and phi_J boxes "
          '(eq. 7, interval arithmetic).', 0.0, 100.0, unit='1'),
    Param('mass_scale_upper', 1.5, "model 'urdf': upper end of the link-mass box, times the "
          "URDF's masses.", 0.0, 100.0, unit='1'),
    Param('friction_initial', [0.0], "model 'urdf': initial static-friction estimates "
          'Fs_hat_i, the last n entries of phi_initial (their column in Y is sgn(qdot_i), '
          'eq. 6, or its tanh with sign_smoothing); within [friction_lower, friction_upper].'
          + FRICTION_NOTE, 0.0, 1e4, read_only=True, unit='N m'),
    Param('friction_lower', [0.0], "model 'urdf': lower end of the Fs box (eq. 7), the last "
          'n entries of phi_lower.' + FRICTION_NOTE, 0.0, 1e4, unit='N m'),
    Param('friction_upper', [0.0], "model 'urdf': upper end of the Fs box, the last n "
          'entries of phi_upper: the friction part of the a-priori torque bound, and the '
          "range `tune` draws each plant's coulomb_friction from." + FRICTION_NOTE,
          0.0, 1e4, unit='N m'),
    Param('gravity', 0.0, 'g in the model regressor: along -y in the plane of a planar arm, '
          "along -z of base_link for model 'urdf'; 0: no gravity columns in Y.", 0.0, 100.0,
          read_only=True, unit='m/s^2'),
    Param('setpoint', [2.6, -0.08], 'Task-space setpoint x_d, eq. (10); must lie inside the '
          'reach of the phi_J box.', unit='m'),
    Param('kp', [120.0, 80.0], 'Diagonal of Kp, one per task axis, eq. (11): the force that '
          'Jhat^T turns into the torque Jhat^T Kp Tanh(e); > 0 (gain conditions (32)-(33): '
          'docs/design.md).', 0.0, GAIN_MAX, unit='N',
          open_lower=True),
    Param('kv', [1.0, 1.0], 'Diagonal of Kv, one per joint, eq. (11): the damping torque '
          'Kv Tanh(qdot); > 0.', 0.0, GAIN_MAX, unit='N m', open_lower=True),
    Param('epsilon', 0.005, 'Adaptation weighting gain eps, eq. (15): eps Jhat^T Tanh(e) '
          '(Jhat^T Tanh(e) in m) is added to qdot; > 0, and (33) bounds it from above.',
          0.0, 1e3, unit='1/(m s)', open_lower=True),
    Param('gamma_dynamic', [0.35, 0.025], 'Diagonal of Gamma0, one per entry of phi (or one '
          'for all), eq. (15); ' + HOLD.format(box='phi_lower = phi_upper = phi_initial'),
          0.0, RATE_MAX, unit='N m per Fs entry, kg s^2 per moment (theta) entry',
          open_lower=True),
    Param('gamma_kinematic', [0.015, 0.0015], 'Diagonal of Gamma1, one per entry of phi_J (or '
          'one for all), eq. (15); ' + HOLD.format(
              box='phi_j_lower = phi_j_upper = phi_j_initial'),
          0.0, RATE_MAX, unit='m/N', open_lower=True),
    Param('phi_initial', [0.0, 0.0], 'Initial phi_hat: [theta_1..n (if gravity), Fs_1..n] '
          "(model 'urdf': the base gravity parameters, then Fs_1..n if friction is on)."
          + URDF_NOTE.format(scale='initial'), read_only=True,
          unit='N m per Fs entry, kg m per moment (theta) entry'),
    Param('phi_lower', [0.0, 0.0], 'Lower bounds of the phi box, eq. (7).'
          + URDF_NOTE.format(scale='lower'), unit='as phi_initial'),
    Param('phi_upper', [1.0, 1.0], 'Upper bounds of the phi box, eq. (7).'
          + URDF_NOTE.format(scale='upper'), unit='as phi_initial'),
    Param('phi_j_initial', [1.0, 1.0], 'Initial phi_J_hat (link lengths for planar arms; '
          "model 'urdf': joint-origin and tool components, and 'known' = 1).", read_only=True,
          unit='m'),
    Param('phi_j_lower', [0.1, 0.1], 'Lower bounds of the phi_J box, Property 6.', unit='m'),
    Param('phi_j_upper', [3.0, 3.0], 'Upper bounds of the phi_J box, Property 6.', unit='m'),
    Param('effort_limits', [1000.0, 1000.0], 'Actuator effort limits; the a-priori per-joint '
          'torque bound must not exceed them.', 0.0, GAIN_MAX, unit='N m', open_lower=True),
    Param('allow_exceeding_limits', False, 'Start even if the torque bound exceeds '
          'effort_limits (the guarantee is then lost).'),
    Param('sign_smoothing', 0.0, 'v_s in tanh(qdot / v_s) replacing sgn(qdot) in Y; 0 means '
          'the exact sign.', 0.0, 10.0, unit='rad/s'),
    # Input checks of the controller node (the reference simulation ignores them).
    Param('task_frame', 'world', 'frame_id a pose must have; others are ignored.'),
    Param('pose_timeout', 0.1, 'A pose older than this, against the joint-state stamp, gives '
          'the safe command.', 1e-6, 10.0, unit='s'),
    Param('hold_off', 0.05, 'After invalid inputs, control resumes once they have been valid '
          'this long.', 0.0, 10.0, unit='s (joint-state time)'),
    Param('estimates_file', '', 'File that keeps phi_hat and phi_j_hat across restarts: loaded '
          'at start if it exists, saved atomically every save_period and at shutdown; empty: '
          'off.', read_only=True),
    Param('save_period', 1.0, 'Period of saving the estimates to estimates_file.', 0.01,
          3600.0, read_only=True, unit='s (wall clock)'),
    Param('joint_state_timeout', 0.1, 'No joint state for this long (a dead plant or a cut '
          'link) is reported: WARN in /diagnostics; the zero effort comes from the plant '
          'watchdog.', 1e-3, 60.0, read_only=True, unit='s (wall clock)'),
    Param('max_dt', 0.1, 'A joint-state stamp jumping forward by more than this gives the safe '
          'command instead of one long adaptation step.', 1e-6, 10.0, unit='s'),
    Param('state_rate', 100.0, 'Rate of the ~/state records; 0: one per update, what a '
          'recording for bag analysis needs (demo and the launch file with record:=true set '
          'it). Off the command path: docs/performance.md.', 0.0, 1e6,
          unit='Hz (joint-state time)'),
    Param('monitor_rate', 100.0, 'Rate of the copies of /effort_controller/commands and '
          '~/state on /monitor/... that a live view reads instead of the 1 kHz topics; 0: '
          'none (docs/nodes.md#monitor).', 0.0, 1e6, read_only=True,
          unit='Hz (joint-state time)'),
    Param('autostart', True, 'Configure and activate at start-up; false: start unconfigured '
          'and wait for the lifecycle transitions (docs/nodes.md#lifecycle).', read_only=True),
)

# The plant reads its parameters once, at start-up: all are read-only, so that a run-time
# set is refused rather than accepted and ignored.
PLANT_PARAMS = tuple(replace(p, read_only=True) for p in (
    Param('urdf_path', '', 'URDF of the arm; empty: the built-in planar arm of uniform rods '
          "made from joints, link_lengths and link_masses.  'pybullet_data/...' is read inside "
          'the pybullet_data package.'),
    Param('tip_link', '', 'urdf_path: the link whose frame carries the end effector.'),
    Param('tool_offset', [0.0, 0.0, 0.0], 'urdf_path: the end-effector point in the tip_link '
          'frame.', unit='m'),
    Param('camera_rpy', [0.0, 0.0, 0.0], 'Rotation of the camera (pose) frame from the base '
          'frame, roll-pitch-yaw; the pose is published in the camera frame.', unit='rad'),
    Param('joints', ['joint1', 'joint2'], 'Built-in arm: the joint names published in '
          '/joint_states (a URDF arm publishes the names of its URDF joints).'),
    Param('link_lengths', [1.8, 0.81], 'Built-in arm: true link lengths (uniform rods).',
          0.0, 100.0, unit='m', open_lower=True),
    Param('link_masses', [3.0, 1.5], 'Built-in arm: true link masses.', 0.0, 1e4, unit='kg',
          open_lower=True),
    Param('effort_limits', [1000.0, 1000.0], "Built-in arm: the drives' torque limits; every "
          "command is saturated at them, as a drive does (a URDF arm uses its joints' <limit "
          "effort>).  1000 N m is the controller's default effort_limits.", 0.0, GAIN_MAX,
          unit='N m', open_lower=True),
    Param('coulomb_friction', [0.0, 0.0], 'Static (Coulomb) friction F_s per joint.', 0.0, 1e4,
          unit='N m'),
    Param('viscous_friction', [0.0, 0.0], 'Viscous friction per joint.', 0.0, 1e4,
          unit='N m s/rad'),
    Param('friction_model', 'sign', "Coulomb model: 'sign' (F_s sgn(qdot)), 'tanh' "
          "(F_s tanh(qdot / friction_smoothing)) or 'stiction' (can hold a joint at rest).",
          choices=FRICTION_MODELS),
    Param('friction_smoothing', 0.01, 'Velocity scale of the tanh friction model.',
          1e-9, 10.0, unit='rad/s'),
    Param('gravity', 0.0, "g: along -y in the built-in arm's plane (0 for a horizontal arm), "
          'along -z of the base frame of a URDF arm.', 0.0, 100.0, unit='m/s^2'),
    Param('initial_positions', [0.5, -0.5], 'q(0).', unit='rad'),
    Param('initial_velocities', [0.0, 0.0], 'qdot(0).', unit='rad/s'),
    Param('time_step', 0.001, 'Fixed integration step.', 1e-6, 0.1, unit='s'),
    # Used by the PyBullet plant node only (the reference simulation ignores them).
    Param('mode', 'lockstep', "'realtime' (steps paced to the wall clock) or 'lockstep' "
          '(each step waits for the command that answers it).', choices=SIM_MODES),
    Param('command_timeout', 0.05, 'Watchdog: apply zero effort when no command is newer '
          'than this.', 1e-4, 10.0, unit='s (wall clock)'),
    Param('lockstep_timeout', 1.0, 'Lockstep: longest wait for the command answering a '
          'step before the step proceeds under the watchdog rule.', 1e-3, 60.0,
          unit='s (wall clock)'),
    Param('max_joint_speed', 100.0, 'The velocity limit of a joint whose URDF gives no <limit '
          "velocity> (the built-in arm's): a joint beyond its limit is a protective stop, "
          'the arm held at rest until ~/reset (docs/nodes.md#protective-stop).  Failed '
          'physics is told by the energy, not the speed (docs/nodes.md#physics-failure).',
          0.0, 1e9, unit='rad/s', open_lower=True),
    Param('pose_rate', 1000.0, 'Rate of /end_effector/pose, at most 1 / time_step; rounded '
          'to a whole number of steps per pose.', 0.1, 1e6, unit='Hz'),
    Param('clock_rate', 100.0, 'Rate of /clock, at most 1 / time_step: a use_sim_time node '
          'sees its time advance in steps of 1 / clock_rate (docs/nodes.md#sim).', 0.1, 1e6,
          unit='Hz (simulated time)'),
    Param('monitor_rate', 100.0, 'Rate of the copies of /joint_states and /end_effector/pose '
          'on /monitor/... that a live view reads instead of the 1 kHz topics; 0: none '
          '(docs/nodes.md#monitor).', 0.0, 1e6, unit='Hz (simulated time)'),
    Param('pose_noise_std', 0.0, 'Standard deviation of Gaussian noise on the pose.',
          0.0, 1.0, unit='m'),
    Param('pose_latency_steps', 0, 'Latency of the pose measurement, in plant steps.', 0, 10000,
          unit='1'),
    Param('pose_frame_id', 'world', 'frame_id of /end_effector/pose.'),
    Param('noise_seed', 0, 'Seed of the pose-noise generator.', 0, 2 ** 31 - 1, unit='1'),
    Param('wait_for_subscribers', 1, 'Do not start stepping (realtime: release the held '
          'arm) before /joint_states has this many matched subscribers (e.g. 2 for a '
          'controller and a recorder).', 0, 100, unit='1'),
    Param('gui', False, 'Open the PyBullet GUI (needs a display).'),
    Param('duration', 0.0, 'Stop after this much simulated time; 0 runs until shut down.',
          0.0, 1e9, unit='s'),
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
        p.check(values[p.name])
    return values
