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
The main demo: plant and controller as two processes over DDS, recorded, then analysed.

    demo [--config A.yaml [B.yaml ...]] [--duration S] [--view [PORT]]

Runs on a private ROS_DOMAIN_ID with localhost-only discovery.  The
recorder starts first, then the controller, then the plant in lockstep,
which waits until the controller and the recorder both subscribe.  When the
plant's simulated duration is over, the bag is read back and the summary,
trace and plot are written into a new folder under runs/.  With --view, the
live view (tools/view.py) serves the run to the Foxglove app from the start.
"""

import argparse
import os
import pathlib
import signal
import subprocess
import sys
import threading
import time

from rosbags.highlevel import AnyReader

from .analysis import headline, summarize, write_outputs
from .bag_analysis import load_trace
from .processes import claim_domain, private_env
from .runs import new_run_dir
from .scenario import find_config, load_scenario
from ..core.bounds import check_effort_limits
from ..nodes import topics

RECORDED = {topics.JOINT_STATES: 'sensor_msgs/msg/JointState',
            topics.POSE: 'geometry_msgs/msg/PoseStamped',
            topics.COMMANDS: 'std_msgs/msg/Float64MultiArray',
            topics.STATE: 'std_msgs/msg/Float64MultiArray',
            topics.CLOCK: 'rosgraph_msgs/msg/Clock',
            topics.DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
            topics.MARKERS: 'visualization_msgs/msg/MarkerArray',
            topics.PLANT_MARKERS: 'visualization_msgs/msg/MarkerArray',
            # No type: subscribed once the plant offers it, transient local as offered, so
            # the one description it publishes at start-up is delivered late (docs/recording.md).
            topics.ROBOT_DESCRIPTION: None}


LAST_LINES = 10          # of a process that exited early, shown in the error
POLL = 0.05              # [s] between checks that the processes still run
STOP_GRACE = 0.5         # [s] after a failure: for the loop's processes to stop
RECORDER_GRACE = 1.0     # [s] after a failure: for the recorder to close its bag


def _echo(proc, name, lines):
    """Copy a child's output line by line with a prefix, keeping the lines."""
    for line in proc.stdout:
        lines.append(line)
        print(f'[{name}] {line.rstrip()}', flush=True)


class Child:
    """A process the demo started: its name, Popen and the output lines it printed so far."""

    def __init__(self, name, args, env):
        self.name, self.lines = name, []
        self.proc = subprocess.Popen([sys.executable, '-m', *args], env=env, text=True,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     start_new_session=True)
        threading.Thread(target=_echo, args=(self.proc, name, self.lines), daemon=True).start()

    def said(self, text):
        """Whether the process has printed a line containing ``text``."""
        return any(text in line for line in self.lines)

    def exit_report(self, code):
        """Return the one-paragraph report of an exit: code and last log lines."""
        time.sleep(0.1)     # the echo thread takes the last lines from the pipe
        tail = ''.join(f'    {line}' for line in self.lines[-LAST_LINES:])
        return f'{self.name} exited with code {code}; its last lines:\n{tail}'


def _wait(children, done, timeout, what):
    """
    Wait until ``done()``, while every child still runs; raise at once if one exits.

    Polled every POLL seconds, so an early exit ends the wait within that time.
    """
    deadline = time.monotonic() + timeout
    while not done():
        for child in children:
            code = child.proc.poll()
            if code is not None:
                raise RuntimeError(f'before {what}: {child.exit_report(code)}')
        if time.monotonic() > deadline:
            raise RuntimeError(f'no {what} within {timeout:g} s')
        time.sleep(POLL)


def _stop(children, clean):
    """
    Stop every running child with SIGINT, the recorder last; SIGKILL what is late.

    The recorder goes last: it must see everything, and the others wait at exit for
    its acknowledgements (nodes/spin.py).  After a clean run each has 20 s.  After a
    failure the loop's processes have STOP_GRACE seconds together, then the recorder
    RECORDER_GRACE to close its bag, so that the demo ends within 2 s.
    """
    recorder, *loop = children
    loop = [child for child in loop if child.proc.poll() is None]
    for child in reversed(loop):
        os.killpg(child.proc.pid, signal.SIGINT)
        if clean:
            _wait_or_kill(child, 20.0)
    deadline = time.monotonic() + STOP_GRACE
    for child in loop:
        _wait_or_kill(child, max(0.0, deadline - time.monotonic()))
    if recorder.proc.poll() is None:
        os.killpg(recorder.proc.pid, signal.SIGINT)
        _wait_or_kill(recorder, 20.0 if clean else RECORDER_GRACE)


def _wait_or_kill(child, seconds):
    try:
        child.proc.wait(seconds)
    except subprocess.TimeoutExpired:
        os.killpg(child.proc.pid, signal.SIGKILL)
        child.proc.wait()


def run_demo(configs, duration, run, domain_id, storage='mcap', timeout=None, plant_args=(),
             view=None):
    """
    Run the loop over DDS and record it; return the bag path.

    ``plant_args`` are more ``-p name:=value`` arguments of the plant (after the
    lockstep defaults).  ``view``: a port to serve the live view on (tools/view.py),
    started before the loop, a third reader of /joint_states for the plant to wait
    for.  Raises RuntimeError if a process exits before its time (with its exit code
    and last log lines; the others are stopped within STOP_GRACE + RECORDER_GRACE
    seconds) or if a step does not happen within its timeout.
    """
    env = private_env(domain_id)
    ros_args = ['--ros-args'] + [a for c in configs for a in ('--params-file', c)]
    bag = run / 'bag'
    children = []
    ok = False
    try:
        recorder = Child('record', ['adaptive_regulator.nodes.recorder', '-o', str(bag),
                                    '--storage', storage,
                                    *(f'{t}:{m}' if m else t for t, m in RECORDED.items())],
                         env)
        children.append(recorder)
        # Every typed topic is subscribed once the description alone is awaited.
        _wait(children, lambda: recorder.said(f'waiting for {topics.ROBOT_DESCRIPTION}'), 60.0,
              "the recorder's start")
        if view is not None:
            viewer = Child('view', ['adaptive_regulator.tools.view', '--port', str(view),
                                    '--config', *configs], env)
            children.append(viewer)
            _wait(children, lambda: viewer.said('serving'), 60.0, "the view's server")
        # Every update's ~/state record: the analysis pairs one with each joint state.
        controller = Child('controller', ['adaptive_regulator.nodes.regulator_node',
                                          *ros_args, '-p', 'state_rate:=0.0'], env)
        children.append(controller)
        # No plant before the controller has configured and activated (a refusal ends here).
        _wait(children, lambda: controller.said('active: commanding'), 60.0,
              "the controller's activation")
        # The plant waits for the controller and the recorder on /joint_states; the
        # recorder must also have matched the controller's outputs before time starts.
        for topic in (topics.COMMANDS, topics.STATE):
            _wait(children, lambda: recorder.said(f'{topic}: 1 publisher(s) matched'), 60.0,
                  f'a {topic} publisher')
        sim = Child('sim', ['sim_bridge.sim_node', *ros_args, '-p', f'duration:={duration}',
                            '-p', 'mode:=lockstep',
                            '-p', f'wait_for_subscribers:={2 if view is None else 3}',
                            *plant_args], env)
        others = list(children)
        children.append(sim)
        _wait(others, lambda: sim.proc.poll() is not None, timeout or float('inf'),
              'the end of the simulated time')
        if sim.proc.returncode != 0:
            raise RuntimeError(sim.exit_report(sim.proc.returncode))
        ok = True
    finally:
        _stop(children, ok)
    return bag


def plant_diagnostics(bag):
    """Return the plant's last /diagnostics values in the bag ({} if it sent none)."""
    values = {}
    with AnyReader([pathlib.Path(bag)], default_typestore=topics.TYPESTORE) as reader:
        conns = [c for c in reader.connections if c.topic == topics.DIAGNOSTICS]
        for conn, _, raw in reader.messages(connections=conns):
            for status in reader.deserialize(raw, conn.msgtype).status:
                if status.name.endswith(': plant'):
                    values = {kv.key: float(kv.value) for kv in status.values}
    return values


def main(argv=None):
    """Command-line entry point; returns the process exit code."""
    parser = argparse.ArgumentParser(prog='demo',
                                     description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--config', nargs='+', default=['config/paper_two_link.yaml'],
                        help='parameter YAML files (later ones override earlier ones)')
    parser.add_argument('--duration', type=float, default=40.0, help='simulated time [s]')
    parser.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap')
    parser.add_argument('--mode', choices=('lockstep', 'realtime'), default='lockstep',
                        help="the plant's mode: lockstep (reproducible) or realtime (paced to "
                        'the wall clock, as on hardware)')
    parser.add_argument('--rate', type=float, metavar='HZ',
                        help='plant and pose rate [Hz] (default: the time_step of the YAML)')
    parser.add_argument('--domain-id', type=int,
                        help='ROS_DOMAIN_ID to use (default: one that no other demo, bench '
                        'or test run here has claimed)')
    parser.add_argument('--view', type=int, nargs='?', const=8765, metavar='PORT',
                        help='serve the run live to the Foxglove app on ws://localhost:PORT '
                        '(default 8765; docs/live_view.md)')
    args = parser.parse_args(argv)
    if args.domain_id is None:
        args.domain_id, _claim = claim_domain()     # held until this process exits
    try:
        args.config = [find_config(path) for path in args.config]
        setup = load_scenario(*args.config)
        config, plant = setup.config, setup.plant
        check_effort_limits(config, setup.allow_exceeding_limits)   # as the controller will
    except ValueError as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    run = new_run_dir('demo')
    print(f'domain {args.domain_id}, localhost only; {args.duration} s simulated', flush=True)
    start = time.perf_counter()
    try:
        plant_args = ['-p', f'mode:={args.mode}']
        if args.rate:
            plant_args += ['-p', f'time_step:={1.0 / args.rate}', '-p', f'pose_rate:={args.rate}']
        bag = run_demo(args.config, args.duration, run, args.domain_id, args.storage,
                       timeout=60 + 20 * args.duration, plant_args=plant_args, view=args.view)
    except (RuntimeError, subprocess.TimeoutExpired) as err:
        print(f'error: {err}', file=sys.stderr)
        return 1
    wall = time.perf_counter() - start
    trace = load_trace(bag, config, plant)
    summary = summarize(trace, config)
    summary.update(wall_time_s=wall, samples_dropped=trace['samples_dropped'], bag=str(bag),
                   mode=args.mode, plant_diagnostics=plant_diagnostics(bag))
    write_outputs(trace, summary, 'DDS loop: ' + ' + '.join(args.config), run / 'summary.json',
                  run / 'trace.csv', run / 'plot.png')
    print(f'{headline(summary)}; {wall:.1f} s wall')
    print(f'outputs: {run.resolve()}')
    if args.mode == 'lockstep' and (summary['answer_lag_steps_nonzero']
                                    or not summary['answer_lags_checked']):
        print(f"error: the lockstep pairing slipped: {summary['answer_lag_steps_nonzero']} of "
              f"{summary['answer_lags_checked']} states were answered late (at most "
              f"{summary['answer_lag_steps_max']} steps); see docs/nodes.md, 'Modes'",
              file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
