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
The controller node: JointState + measured pose in, bounded effort commands out.

One command per new joint state (event-driven), computed with the newest
pose; the adaptation integrates over the dt between joint-state stamps.  A
managed (lifecycle) node, configured and activated at start-up unless
``autostart`` is false (docs/nodes.md#lifecycle).
Run: ``ros2 run adaptive_regulator controller --ros-args --params-file F.yaml``
(or the ``controller`` console script on a pip install).
"""

import math
import sys
import time

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, PoseStamped
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from visualization_msgs.msg import MarkerArray

from . import cdr, estimates_file, markers, topics
from .arguments import node_arguments
from .input_guard import InputGuard
from .parameters import declare_table, plain
from .spin import spin_node
from ..compiled.law import Regulator
from ..core.bounds import check_effort_limits, torque_bound_per_joint
from ..core.errors import ConfigError
from ..params.build import regulator_from_params
from ..params.schema import CONTROLLER_NODE, CONTROLLER_PARAMS, resolve

PROGRESS_EVERY = 5.0  # [s of joint-state time] between progress log lines
WATCH_PERIOD = 0.05   # [s, wall clock] between checks that joint states still come


def _stamp(msg):
    return msg.sec + 1e-9 * msg.nanosec


class SkippedStates:
    """
    Count the joint states the controller never saw: the gaps between the stamps it answers.

    The plant's period is the smallest step between successive stamps seen so far; a gap
    of k periods skipped k - 1 states (the newest-only subscription, topics.NEWEST_QOS,
    dropped them while the controller was busy).  A stamp that goes back starts anew.
    """

    def __init__(self):
        self.count, self.period, self.last = 0, math.inf, None

    def see(self, t):
        """Take the stamp ``t`` [s] of the joint state about to be answered."""
        if self.last is not None and t > self.last:
            step = t - self.last
            self.period = min(self.period, step)
            self.count += max(0, round(step / self.period) - 1)
        self.last = t


class RegulatorNode(LifecycleNode):
    """
    Dixon (2007) adaptive regulator as a managed ROS 2 node (default name 'regulator').

    unconfigured: parameters declared; configure: the whole configuration checked,
    the model and bound built, saved estimates loaded; active: commands flow;
    deactivate: the safe command once, then nothing, estimates kept; cleanup and
    shutdown: estimates saved (docs/nodes.md#lifecycle).
    """

    def __init__(self, **kwargs):
        super().__init__(CONTROLLER_NODE, **kwargs)
        self._values = declare_table(self, CONTROLLER_PARAMS, kwargs.get('cli_args'))
        self._reg = self._bound = self._refusal = None
        self._active = False
        self._estimates_file = self._values['estimates_file']
        self._joints = list(self._values['joints'])
        self._index_cache = {}
        self._x = self._x_stamp = None
        self._q = self._q_ns = None             # the last joint state acted on, for the markers
        self._safe = np.zeros(len(self._joints))
        self._guard = self._new_guard()
        self._state_time = time.monotonic()     # wall-clock arrival of the last joint state
        self._peak = np.zeros(len(self._joints))
        self._next_progress = 0.0
        self._state_t = -math.inf               # stamp of the last ~/state record
        self._state_label = ''                  # its component names (on configure)
        self._updates = 0
        self._skipped = SkippedStates()

        self._cmd_pub = self.create_publisher(Float64MultiArray, topics.COMMANDS,
                                              topics.PUBLISH_QOS)
        self._state_pub = self.create_publisher(Float64MultiArray, '~/state', topics.PUBLISH_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, 10)
        self._marker_pub = self.create_publisher(MarkerArray, '~/markers', markers.DEPTH)
        rate = self._values['monitor_rate']
        self._cmd_monitor = topics.Monitor(self, Float64MultiArray, topics.COMMANDS, rate)
        self._state_monitor = topics.Monitor(self, Float64MultiArray,
                                             self._state_pub.topic_name, rate)
        # The pose first: when both are ready, executors take them in creation order,
        # and the plant publishes the pose of step k before its joint state.
        self.pose_subscription = topics.subscribe_decoded(
            self, PoseStamped, topics.POSE, self._on_pose, topics.NEWEST_QOS, cdr.read_pose)
        self.joint_state_subscription = topics.subscribe_decoded(
            self, JointState, topics.JOINT_STATES, self._on_joint_state, topics.NEWEST_QOS,
            cdr.JointStateReader())
        self.create_subscription(PointStamped, '~/setpoint', self._on_setpoint, 10)
        # Validate a whole update without side effects, then apply what was accepted (the
        # set/post-set split of rclpy), so that a rejected update leaves the node as it was.
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.create_timer(1.0, self._publish_diagnostics)
        self.create_timer(WATCH_PERIOD, self._watch_joint_states)
        self.create_timer(1.0 / markers.RATE, self._publish_markers)
        if self._estimates_file:
            self.create_timer(self._values['save_period'], self._save_estimates)

        if self._values['autostart']:
            # A refusal here is the process's one line and exit code 2 (nodes/spin.py).
            if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                raise self._refusal
            self.trigger_activate()

    # --- lifecycle (docs/nodes.md#lifecycle) ------------------------------------------

    def _new_guard(self):
        v = self._values
        return InputGuard(v['pose_timeout'], v['hold_off'], v['max_dt'], v['joint_state_timeout'])

    def on_configure(self, state):
        """Check the whole configuration, build the model and bound, load saved estimates."""
        try:
            config, estimates = regulator_from_params(self._values)
            bound = check_effort_limits(config, self._values['allow_exceeding_limits'])
            saved = estimates_file.load(self._estimates_file, config) \
                if self._estimates_file else None
        except ConfigError as err:
            self._refusal = err
            if not self._values['autostart']:
                self.get_logger().error(f'configure refused: {err}')
            return TransitionCallbackReturn.FAILURE
        if saved is not None:
            estimates = saved
            self.get_logger().info(f'estimates loaded from {self._estimates_file}: phi_hat '
                                   f'{saved.phi_hat.tolist()}, '
                                   f'phi_j_hat {saved.phi_j_hat.tolist()}')
        # The compiled law, equal to core/regulator.py's (test_compiled_law); the first start
        # in a fresh clone compiles it, later ones load numba's cache (docs/performance.md).
        self._reg, self._bound, self._refusal = Regulator(config, estimates), bound, None
        model = config.model
        self._state_label = ','.join(topics.state_labels(model.m, model.p, model.p2, model.n))
        self.get_logger().info(
            f'joints {self._joints}, setpoint {config.setpoint.tolist()} m; a-priori per-joint '
            f'torque bound {np.round(self._bound, 2).tolist()} N m (effort_limits '
            f'{self._values["effort_limits"]})')
        self.get_logger().info(f'phi_J = {list(model.phi_j_names)}, phi = {list(model.phi_names)}')
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state):
        """Let commands flow; the inputs are judged afresh, as at a start."""
        self._guard = self._new_guard()
        self._state_time = time.monotonic()
        self._active = True
        self.get_logger().info('active: commanding')
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state):
        """Publish the safe command once, then nothing; the estimates stay."""
        self._active = False
        # It names the last state answered: a lockstep plant, already a state further, drops it
        # and steps on its watchdog's zero effort (docs/nodes.md, "Lifecycle").
        self._publish_command(self._safe, self._q_ns)
        self.get_logger().info('inactive: safe command (zero effort) sent once; estimates kept')
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state):
        """Save the estimates (if estimates_file is set) and drop the configuration."""
        self._release()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state):
        """Save the estimates (if estimates_file is set); nothing is commanded any more."""
        self._active = False
        self._release()
        return TransitionCallbackReturn.SUCCESS

    def _release(self):
        if self._reg is not None and self._estimates_file:
            self._save_estimates()
            self.get_logger().info(f'estimates saved to {self._estimates_file}')
        self._reg = self._bound = None

    # --- measurements -----------------------------------------------------------------

    def _on_pose(self, msg):
        if msg.frame_id != self._values['task_frame']:
            self.get_logger().warning(f"pose ignored: frame_id '{msg.frame_id}' is not "
                                      f"task_frame '{self._values['task_frame']}'",
                                      throttle_duration_sec=2.0)
            return
        x = msg.position[:len(self._values['setpoint'])]
        if not all(map(math.isfinite, x)):
            self.get_logger().warning('pose ignored: NaN or Inf values', throttle_duration_sec=2.0)
            return
        self._x, self._x_stamp = np.array(x), _stamp(msg)

    def _indices(self, msg):
        """Return the indices of the configured joints in ``msg``, or None if they do not map."""
        key = (msg.name, len(msg.position), len(msg.velocity))
        if key not in self._index_cache:
            where = {name: i for i, name in enumerate(msg.name)}
            ok = (len(where) == len(msg.name) == len(msg.position) == len(msg.velocity)
                  and all(j in where for j in self._joints))
            self._index_cache[key] = np.array([where[j] for j in self._joints]) if ok else None
        return self._index_cache[key]

    def _watch_joint_states(self):
        if not self._active:
            return
        # No command of its own: in lockstep it would count as the answer to a state, and
        # the plant's watchdog already applies zero effort when commands stop.
        lost = self._guard.stale(time.monotonic() - self._state_time)
        if lost:
            self.get_logger().warning(f'safe: {lost}')
            self._publish_diagnostics()

    def _on_joint_state(self, msg):
        if not self._active:
            return
        self._state_time = time.monotonic()
        idx = self._indices(msg)
        t, ns = _stamp(msg), topics.stamp_ns(msg)
        self._skipped.see(t)
        q = qdot = None
        if idx is not None:
            q, qdot = np.asarray(msg.position)[idx], np.asarray(msg.velocity)[idx]
        act, dt = self._guard.check(t, q, qdot, self._x, self._x_stamp)
        if not act:
            self._publish_command(self._safe, ns)
            self.get_logger().warning(f'safe command (zero effort): {self._guard.reason}',
                                      throttle_duration_sec=1.0)
            return
        tau, e = self._reg.step(q, qdot, self._x, dt)
        self._q, self._q_ns = q, ns
        self._publish_command(tau, ns)
        self._publish_state(t, e, tau, ns)
        self._updates += 1
        np.maximum(self._peak, np.abs(tau), out=self._peak)
        if t >= self._next_progress:
            self._next_progress = t + PROGRESS_EVERY
            self.get_logger().info(f't = {t:6.1f} s   |e| = {np.linalg.norm(e) * 1e3:9.3f} mm   '
                                   f'peak |tau| = {np.round(self._peak, 2).tolist()} N m')

    def _publish_command(self, tau, ns):
        """Publish ``tau`` as the answer to the joint state stamped ``ns`` [ns] (None: none)."""
        command = topics.float64_array_cdr(tau, '' if ns is None else topics.ANSWERS + str(ns))
        self._cmd_pub.publish(command)
        if ns is not None and self._cmd_monitor.due(ns):
            self._cmd_monitor.publish(command)

    def _publish_state(self, t, e, tau, ns):
        """Publish the ~/state record of the update stamped ``ns`` (``t`` [s]) if one is due."""
        rate = self._values['state_rate']
        # 1 ns of slack: stamps are sums of float seconds; a stamp that went back starts anew.
        due = not rate or not self._state_t <= t < self._state_t + 1.0 / rate - 1e-9
        monitored = self._state_monitor.due(ns)
        if not (due or monitored):
            return
        est = self._reg.estimates
        record = topics.float64_array_cdr(
            np.concatenate(([t], e, est.phi_hat, est.phi_j_hat, self._bound, tau)),
            self._state_label)
        if due:
            self._state_t = t
            self._state_pub.publish(record)
        if monitored:
            self._state_monitor.publish(record)

    # --- run-time changes -------------------------------------------------------------

    def _on_setpoint(self, msg):
        """Move x_d through the parameter `setpoint`: one check and one path for both ways."""
        frame = msg.header.frame_id
        if frame and frame != self._values['task_frame']:
            self.get_logger().warning(f"setpoint rejected: frame_id '{frame}' is not "
                                      f"task_frame '{self._values['task_frame']}'")
            return
        p = msg.point
        point = [p.x, p.y, p.z][:len(self._values['setpoint'])]
        if self.set_parameters([Parameter('setpoint', value=point)])[0].successful:
            self.get_logger().info(f'new setpoint {point} m')

    def _updated(self, params):
        """
        Return (values, config, bound) after ``params``; raise ConfigError if it is refused.

        Configured, the running estimates must fit the new boxes and the new bound
        the limits.  Unconfigured, only types and ranges are checked: configure
        checks the whole (config and bound are then None).
        """
        changed = {p.name: p.value for p in params}
        values = resolve(CONTROLLER_PARAMS, plain({**self._values, **changed}), self.get_name())
        if self._reg is None:
            return values, None, None
        config, _ = regulator_from_params(values, self._reg.estimates, '/'.join(sorted(changed)))
        return values, config, check_effort_limits(config, values['allow_exceeding_limits'])

    def _validate_parameters(self, params):
        """On-set callback: accept the update as a whole or give the reason; change nothing."""
        try:
            self._updated(params)
        except ConfigError as err:
            self.get_logger().warning(f'parameter update rejected: {err}')
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params):
        """Post-set callback: apply an update that _validate_parameters accepted."""
        self._values, config, bound = self._updated(params)
        if self._reg is None:
            return
        self._reg.config, self._bound = config, bound
        self.get_logger().info(f'parameters updated; torque bound '
                               f'{np.round(self._bound, 2).tolist()} N m')

    def _save_estimates(self):
        if self._reg is not None:
            estimates_file.save(self._estimates_file, self._reg.estimates)

    def destroy_node(self):
        """Save the estimates (if configured and estimates_file is set), then destroy the node."""
        self._release()
        super().destroy_node()

    def _publish_markers(self):
        """Setpoint, measured end effector, believed arm: a timer, off the control path."""
        if self._reg is None or self._q is None:
            return
        config, frame = self._reg.config, self._values['task_frame']
        stamp = Time(sec=self._q_ns // 10**9, nanosec=self._q_ns % 10**9)
        believed = config.model.chain_points(self._q, self._reg.estimates.phi_j_hat)
        shown = markers.arm('believed', frame, stamp, believed)
        shown.append(markers.point('setpoint', frame, stamp, config.setpoint))
        if self._x is not None:
            shown.append(markers.point('measured', frame, stamp, self._x))
        self._marker_pub.publish(markers.array(shown))

    # --- health -----------------------------------------------------------------------

    def _publish_diagnostics(self):
        status = DiagnosticStatus(level=DiagnosticStatus.OK, name=f'{self.get_name()}: regulator',
                                  hardware_id='adaptive_regulator')
        if self._reg is None:
            status.level = DiagnosticStatus.WARN
            status.message = 'unconfigured' + (f': {self._refusal}' if self._refusal else '')
        elif not self._active:
            status.message = 'inactive: no commands'
        else:
            status.message = self._guard.reason or 'regulating'
            if self._guard.reason:
                status.level = DiagnosticStatus.WARN
        bound = [] if self._reg is None else torque_bound_per_joint(self._reg.config)
        status.values = [KeyValue(key='updates', value=str(self._updates)),
                         KeyValue(key='skipped_states', value=str(self._skipped.count)),
                         KeyValue(key='torque_bound_per_joint',
                                  value=str(np.round(bound, 3).tolist())),
                         KeyValue(key='effort_limits', value=str(self._values['effort_limits'])),
                         KeyValue(key='peak_abs_effort',
                                  value=str(np.round(self._peak, 3).tolist()))]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(msg)


def main(args=None):
    """Spin the controller until SIGINT/SIGTERM; exit code 2 on a bad configuration."""
    code = node_arguments('controller', __doc__.split('\n\n')[0].strip(),
                          sys.argv if args is None else args)
    if code is not None:
        return code
    return spin_node(RegulatorNode, CONTROLLER_NODE, args)


if __name__ == '__main__':
    sys.exit(main())
