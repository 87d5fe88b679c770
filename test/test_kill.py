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

"""A command killed with a signal leaves nothing running; its domain stays claimed until then."""

import fcntl
import os
import pathlib
import signal
import subprocess
import sys
import tempfile
import time
import uuid

from adaptive_regulator.nodes import topics
from conftest import wait_for
import pytest
from rosbags.highlevel import AnyReader

BIN = pathlib.Path(sys.executable).parent
GONE_WITHIN = 5.0       # [s] after the signal, for every process of the command
MARK = 'ADAPTIVE_REGULATOR_TEST_MARK'


def marked(mark):
    """Return the pids of the processes whose environment holds MARK=``mark``."""
    found = []
    for pid in filter(str.isdigit, os.listdir('/proc')):
        try:
            env = pathlib.Path(f'/proc/{pid}/environ').read_bytes()
        except OSError:         # gone meanwhile, or not ours
            continue
        if f'{MARK}={mark}'.encode() in env.split(b'\0'):
            found.append(int(pid))
    return found


class Command:
    """A command started with a marker in its environment, which all its children inherit."""

    def __init__(self, args, env, cwd=None):
        self.mark = uuid.uuid4().hex
        self.proc = subprocess.Popen(args, env={**env, MARK: self.mark}, cwd=cwd, text=True,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     start_new_session=True)
        self.lines = []

    def read_until(self, text, timeout):
        """Read its output until a line holds ``text``; fail after ``timeout`` seconds."""
        deadline = time.monotonic() + timeout
        for line in self.proc.stdout:
            self.lines.append(line)
            if text in line:
                return line
            assert time.monotonic() < deadline, f'no {text!r} within {timeout} s'
        pytest.fail(f'exited before {text!r}: {"".join(self.lines[-20:])}')

    def kill_and_check(self, sig=signal.SIGTERM, code=None):
        """
        Send ``sig``; assert that it and every process it started are gone in time.

        Return the seconds that took.  ``code``: its exit code (default 128 + ``sig``).
        """
        start = time.monotonic()
        self.proc.send_signal(sig)
        try:
            wait_for(lambda: not marked(self.mark), GONE_WITHIN,
                     what=f'every process of {self.proc.args[0]} to end')
        finally:
            for pid in marked(self.mark):     # what a failure left
                os.kill(pid, signal.SIGKILL)
        self.lines += self.proc.stdout.readlines()
        assert self.proc.wait(1) == (128 + sig if code is None else code), \
            ''.join(self.lines[-20:])
        return time.monotonic() - start


@pytest.mark.dds
def test_a_demo_killed_with_sigterm_stops_its_loop_and_closes_the_bag(ros_env, tmp_path):
    root = pathlib.Path(__file__).resolve().parents[1]
    demo = Command([str(BIN / 'demo'), '--duration', '60', '--config',
                    str(root / 'config/paper_two_link.yaml')], ros_env, cwd=tmp_path)
    demo.read_until('loop running', 120.0)
    time.sleep(1.0)         # a second of recorded loop
    assert len(marked(demo.mark)) == 4      # the demo, the recorder, the controller, the plant
    demo.kill_and_check()
    assert 'demo: SIGTERM: stopping what it started' in ''.join(demo.lines)
    bag = next(tmp_path.glob('runs/*-demo/bag'))
    assert (bag / 'metadata.yaml').exists()     # closed, not cut off
    with AnyReader([bag], default_typestore=topics.TYPESTORE) as reader:
        states = [c for c in reader.connections if c.topic == topics.JOINT_STATES]
        assert sum(1 for _ in reader.messages(connections=states)) > 100


def test_tune_killed_with_sigterm_ends_its_workers(tmp_path):
    root = pathlib.Path(__file__).resolve().parents[1]
    tune = Command([str(BIN / 'tune'), str(root / 'config/paper_two_link.yaml'), '--plants', '4',
                    '--holdout', '4', '--trials', '1000', '--workers', '2', '--duration', '2'],
                   dict(os.environ), cwd=tmp_path)
    tune.read_until('trials on', 60.0)
    wait_for(lambda: len(marked(tune.mark)) >= 3, 60.0, what='tune and its two workers')
    time.sleep(1.0)         # the workers at work on the first pieces
    tune.kill_and_check()


@pytest.mark.dds
def test_view_killed_with_sighup_ends(ros_env):
    view = Command([str(BIN / 'view'), '--port', '0'], ros_env)
    view.read_until('serving', 60.0)
    view.kill_and_check(signal.SIGHUP, code=0)      # a node's clean stop, as on SIGTERM


@pytest.mark.dds
@pytest.mark.parametrize('watched', [True, False])
def test_a_node_stops_once_the_run_that_started_it_has_ended(ros_env, watched):
    """A node a command started stops after its SIGKILL; one without RUN_PID (ros2 run) runs on."""
    root = pathlib.Path(__file__).resolve().parents[1]
    script = ('import os, subprocess, sys, time\n'
              'from adaptive_regulator.nodes.spin import RUN_PID\n'
              'from adaptive_regulator.tools.lib.processes import private_env\n'
              'env = private_env(int(os.environ["ROS_DOMAIN_ID"]))\n'
              f'env = env if {watched} else {{k: v for k, v in env.items() if k != RUN_PID}}\n'
              'subprocess.Popen([sys.executable, "-m", "adaptive_regulator.nodes.regulator_node",'
              f' "--ros-args", "--params-file", "{root}/config/paper_two_link.yaml"], env=env)\n'
              'time.sleep(120)\n')
    run = Command([sys.executable, '-c', script], ros_env)
    run.read_until('active: commanding', 60.0)
    run.proc.kill()
    run.proc.wait()
    try:
        if watched:
            wait_for(lambda: not marked(run.mark), GONE_WITHIN, what='the node to stop')
        else:
            time.sleep(GONE_WITHIN)
            assert len(marked(run.mark)) == 1
    finally:
        for pid in marked(run.mark):
            os.kill(pid, signal.SIGKILL)


def test_a_domain_stays_claimed_while_a_child_of_the_claimant_lives():
    """
    The claim of a killed command lasts as long as the processes it started.

    Without pass_fds=claim_fds(), a test could claim the domain of a killed demo
    whose controller still ran, and that orphan answered the test's plant.
    """
    script = ('import subprocess, sys, time\n'
              'from adaptive_regulator.tools.lib.processes import claim_domain, claim_fds\n'
              'domain, _ = claim_domain()\n'
              'child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"],'
              ' pass_fds=claim_fds())\n'
              'print(domain, child.pid, flush=True)\n'
              'time.sleep(60)\n')
    parent = subprocess.Popen([sys.executable, '-c', script], stdout=subprocess.PIPE, text=True)
    domain, child = map(int, parent.stdout.readline().split())
    path = os.path.join(tempfile.gettempdir(), f'adaptive_regulator-domain-{domain}.lock')
    with open(path, 'w') as lock:
        try:
            parent.kill()
            parent.wait()
            assert not taken(lock)          # the claimant is gone, its child holds the claim
        finally:
            os.kill(child, signal.SIGKILL)
        wait_for(lambda: taken(lock), 5.0, what='the claim to end with the child')


def taken(lock):
    """Return whether this process could take the exclusive flock of ``lock`` (kept if so)."""
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    return True
