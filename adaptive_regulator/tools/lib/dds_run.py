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
The loop as processes: recorder, controller and plant started on one domain, then stopped.

Used by `demo`, `soak` and the DDS tests.  Each child runs with this interpreter
on a private ROS_DOMAIN_ID with localhost-only discovery (processes.py), holds the
domain's claim and stops once this process has ended.  Its warnings and errors
are echoed with a prefix while the loop runs; every line is kept for the error
of a failed run.
"""

import os
import pathlib
import signal
import subprocess
import sys
import threading
import time

from rosbags.highlevel import AnyReader

from .processes import claim_fds, private_env
from ...nodes import topics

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


# The live view, started as the `view` command is: a process, as the nodes are, so the
# library names the command's module rather than importing it (docs/architecture.md).
VIEW = ['adaptive_regulator.tools.commands.view']
LAST_LINES = 10          # of a process that exited early, shown in the error
POLL = 0.05              # [s] between checks that the processes still run
STOP_GRACE = 0.5         # [s] after a failure: for the loop's processes to stop
RECORDER_GRACE = 2.0     # [s] after a failure or a signal: for the recorder to close its bag
QUIET = ('[DEBUG]', '[INFO]')   # log lines kept, not echoed
END = 'duration reached'        # the plant's last line of a run: the loop stops after it


def _echo(child, ended):
    """
    Copy a child's warnings, errors and plain lines with a prefix while the loop runs.

    Every line is kept.  Once the plant has said END (``ended``), what the loop says
    while it stops (a controller that sees no more joint states) is kept only.
    """
    for line in child.proc.stdout:
        child.lines.append(line)
        if child.name == 'sim' and END in line:
            ended.set()
        if not (ended.is_set() or line.startswith(QUIET)):
            print(f'[{child.name}] {line.rstrip()}', flush=True)


class Child:
    """A process the demo started: its name, Popen and the output lines it printed so far."""

    def __init__(self, name, args, env, ended):
        self.name, self.lines = name, []
        # Its own session: a terminal's Ctrl-C reaches the demo alone, which stops the
        # loop in order (_stop).  The claim's descriptor: the domain stays claimed while
        # the child lives (processes.claim_fds).
        self.proc = subprocess.Popen([sys.executable, '-m', *args], env=env, text=True,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     start_new_session=True, pass_fds=claim_fds())
        threading.Thread(target=_echo, args=(self, ended), daemon=True).start()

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
    Stop every child's process group with SIGINT, the recorder last; SIGKILL what is late.

    The recorder goes last: it must see everything, and the others wait at exit for
    its acknowledgements (nodes/spin.py).  After a clean run each has 20 s.  After a
    failure or a signal (tools/lib/signals.py) the loop's processes have STOP_GRACE
    seconds together, then the recorder RECORDER_GRACE to close its bag, so that the
    demo ends within 3 s.
    """
    if not children:
        return
    recorder, *loop = children
    for child in reversed(loop):
        _signal(child, signal.SIGINT)
        if clean:
            _wait_or_kill(child, 20.0)
    deadline = time.monotonic() + STOP_GRACE
    for child in loop:
        _wait_or_kill(child, max(0.0, deadline - time.monotonic()))
    _signal(recorder, signal.SIGINT)
    _wait_or_kill(recorder, 20.0 if clean else RECORDER_GRACE)


def _signal(child, signum):
    """Send ``signum`` to the child's process group, if any process of it is left."""
    try:
        os.killpg(child.proc.pid, signum)
    except ProcessLookupError:
        pass


def _wait_or_kill(child, seconds):
    try:
        child.proc.wait(seconds)
    except subprocess.TimeoutExpired:
        pass
    _signal(child, signal.SIGKILL)      # what is late, and what the child left in its group
    child.proc.wait()


def mode_args(mode, rate=None):
    """Return the plant's ``-p`` arguments of demo's --mode and --rate [Hz] (None: the YAML's)."""
    args = ['-p', f'mode:={mode}']
    if rate:
        args += ['-p', f'time_step:={1.0 / rate}', '-p', f'pose_rate:={rate}']
    return args


def run_demo(configs, duration, run, domain_id, storage='mcap', timeout=None, plant_args=(),
             view=None):
    """
    Run the loop over DDS and record it; return the bag path.

    ``plant_args`` are more ``-p name:=value`` arguments of the plant (after the
    lockstep defaults).  ``view``: a port to serve the live view on (the `view`
    command, VIEW), started before the loop with ``configs``; it reads the nodes'
    /monitor copies, so the plant waits for the same readers (docs/live_view.md).  Raises
    RuntimeError if a process exits before its time (with its exit code and last
    log lines; the others are stopped within STOP_GRACE + RECORDER_GRACE seconds)
    or if a step does not happen within its timeout.
    """
    env = private_env(domain_id)
    ros_args = ['--ros-args'] + [a for c in configs for a in ('--params-file', c)]
    bag = run / 'bag'
    children = []
    ok = False
    ended = threading.Event()
    try:
        # At debug level it says which publishers it matched: the waits below read that.
        recorder = Child('record', ['adaptive_regulator.nodes.recorder', '-o', str(bag),
                                    '--storage', storage,
                                    *(f'{t}:{m}' if m else t for t, m in RECORDED.items()),
                                    '--ros-args', '--log-level', 'recorder:=debug'],
                         env, ended)
        children.append(recorder)
        # Every typed topic is subscribed once the description alone is awaited.
        _wait(children, lambda: recorder.said(f'waiting for {topics.ROBOT_DESCRIPTION}'), 60.0,
              "the recorder's start")
        if view is not None:
            viewer = Child('view', [*VIEW, '--port', str(view), '--config', *configs], env,
                           ended)
            children.append(viewer)
            _wait(children, lambda: viewer.said('serving'), 60.0, "the view's server")
        # Every update's ~/state record: the analysis pairs one with each joint state.
        controller = Child('controller', ['adaptive_regulator.nodes.regulator_node',
                                          *ros_args, '-p', 'state_rate:=0.0'], env, ended)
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
                            '-p', 'wait_for_subscribers:=2',
                            *plant_args], env, ended)
        others = list(children)
        children.append(sim)
        deadline = time.monotonic() + (timeout or float('inf'))
        _wait(others, lambda: sim.said('simulated time starts') or sim.proc.poll() is not None,
              timeout or float('inf'), "the plant's start")
        print(f'loop running: recorder, controller{" and view" if view is not None else ""} '
              f'matched, plant stepping {duration:g} s of simulated time', flush=True)
        _wait(others, lambda: sim.proc.poll() is not None, deadline - time.monotonic(),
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
