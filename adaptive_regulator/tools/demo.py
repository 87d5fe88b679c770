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

    demo [--config A.yaml [B.yaml ...]] [--duration S]

Runs on a private ROS_DOMAIN_ID with localhost-only discovery.  The
recorder starts first, then the controller, then the plant in lockstep,
which waits until the controller and the recorder both subscribe.  When the
plant's simulated duration is over, the bag is read back and the summary,
trace and plot are written into a new folder under runs/.
"""

import argparse
import os
import random
import signal
import subprocess
import sys
import threading
import time

from .analysis import headline, summarize, write_outputs
from .bag_analysis import load_trace
from .processes import private_env
from .runs import new_run_dir
from .scenario import find_config, load_scenario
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


def _echo(proc, name, lines):
    """Copy a child's output line by line with a prefix, keeping the lines."""
    for line in proc.stdout:
        lines.append(line)
        print(f'[{name}] {line.rstrip()}', flush=True)


def _wait_for_line(proc, lines, text, timeout=60.0):
    """Wait until ``proc`` has printed a line containing ``text``; raise if it cannot."""
    deadline = time.monotonic() + timeout
    while not any(text in line for line in lines):
        if proc.poll() is not None or time.monotonic() > deadline:
            raise RuntimeError(f"no '{text}' from the recorder")
        time.sleep(0.05)


def run_demo(configs, duration, run, domain_id, storage='mcap', timeout=None):
    """Run the loop over DDS and record it; return the bag path (raises on failure)."""
    env = private_env(domain_id)
    ros_args = ['--ros-args'] + [a for c in configs for a in ('--params-file', c)]
    bag = run / 'bag'
    procs = []

    def start(name, args):
        proc = subprocess.Popen([sys.executable, '-m', *args], env=env, text=True,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                start_new_session=True)
        procs.append(proc)
        lines = []
        threading.Thread(target=_echo, args=(proc, name, lines), daemon=True).start()
        return proc, lines

    try:
        recorder, said = start('record', ['adaptive_regulator.nodes.recorder', '-o', str(bag),
                                          '--storage', storage,
                                          *(f'{t}:{m}' if m else t
                                            for t, m in RECORDED.items())])
        # Every typed topic is subscribed once the description alone is awaited.
        _wait_for_line(recorder, said, f'waiting for {topics.ROBOT_DESCRIPTION}')
        start('controller', ['adaptive_regulator.nodes.regulator_node', *ros_args])
        # The plant waits for the controller and the recorder on /joint_states; the
        # recorder must also have matched the controller's outputs before time starts.
        for topic in (topics.COMMANDS, topics.STATE):
            _wait_for_line(recorder, said, f'{topic}: 1 publisher(s) matched')
        sim, _ = start('sim', ['sim_bridge.sim_node', *ros_args, '-p', f'duration:={duration}',
                               '-p', 'mode:=lockstep', '-p', 'wait_for_subscribers:=2'])
        code = sim.wait(timeout)
        if code != 0:
            raise RuntimeError(f'the plant exited with code {code}')
    finally:
        for proc in reversed(procs):       # the recorder last, so it sees everything
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGINT)
                try:
                    proc.wait(20)
                except subprocess.TimeoutExpired:
                    os.killpg(proc.pid, signal.SIGKILL)
    return bag


def main(argv=None):
    """Command-line entry point; returns the process exit code."""
    parser = argparse.ArgumentParser(prog='demo',
                                     description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--config', nargs='+', default=['config/paper_two_link.yaml'],
                        help='parameter YAML files (later ones override earlier ones)')
    parser.add_argument('--duration', type=float, default=40.0, help='simulated time [s]')
    parser.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap')
    parser.add_argument('--domain-id', type=int, default=random.randint(1, 101),
                        help='ROS_DOMAIN_ID to use (default: a random one)')
    args = parser.parse_args(argv)
    try:
        args.config = [find_config(path) for path in args.config]
        config, _, plant, *_ = load_scenario(*args.config)
    except ValueError as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    run = new_run_dir('demo')
    print(f'domain {args.domain_id}, localhost only; {args.duration} s simulated', flush=True)
    start = time.perf_counter()
    try:
        bag = run_demo(args.config, args.duration, run, args.domain_id, args.storage,
                       timeout=60 + 20 * args.duration)
    except (RuntimeError, subprocess.TimeoutExpired) as err:
        print(f'error: {err}', file=sys.stderr)
        return 1
    wall = time.perf_counter() - start
    trace = load_trace(bag, config, plant)
    summary = summarize(trace, config)
    summary.update(wall_time_s=wall, samples_dropped=trace['samples_dropped'], bag=str(bag))
    write_outputs(trace, summary, 'DDS loop: ' + ' + '.join(args.config), run / 'summary.json',
                  run / 'trace.csv', run / 'plot.png')
    print(f'{headline(summary)}; {wall:.1f} s wall')
    print(f'outputs: {run.resolve()}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
