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

"""Shared fixtures: a private DDS domain per test and processes that are always cleaned up."""

import os
import signal
import subprocess
import sys
import time

from adaptive_regulator.tools.analysis import summarize
from adaptive_regulator.tools.processes import claim_domain
from adaptive_regulator.tools.reference import simulate
from adaptive_regulator.tools.scenario import load_scenario
import pytest

PAPER = 'config/paper_two_link.yaml'


def reference_run(*paths, duration):
    """Return (config, plant, trace, summary) of the reference simulation of ``paths``."""
    config, est, plant, q0, qdot0, dt, *_ = load_scenario(*paths)
    trace = simulate(config, est, plant, q0, qdot0, dt, duration)
    return config, plant, trace, summarize(trace, config)


@pytest.fixture(scope='session')
def paper_reference():
    """Return the paper scenario's 40 s in the reference simulation, run once per session."""
    return reference_run(PAPER, duration=40.0)


@pytest.fixture
def ros_env(monkeypatch):
    """
    Set a private ROS_DOMAIN_ID and localhost-only discovery; return the environment.

    The domain is claimed for the test's duration (processes.claim_domain), so neither
    concurrent test runs nor a demo or bench on the machine cross-talk with it.
    """
    domain, lock = claim_domain()
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.setenv('PYTHONUNBUFFERED', '1')
    yield dict(os.environ)
    lock.close()


class Processes:
    """Start processes in their own sessions; kill every one of them at teardown."""

    def __init__(self, env):
        self.env = env
        self.procs = []

    def start(self, args, **kwargs):
        """Start ``args`` (a list); '-m module' style runs with this interpreter."""
        proc = subprocess.Popen(args, env=kwargs.pop('env', self.env), start_new_session=True,
                                stdout=kwargs.pop('stdout', subprocess.PIPE),
                                stderr=kwargs.pop('stderr', subprocess.STDOUT), text=True,
                                **kwargs)
        self.procs.append(proc)
        return proc

    def python(self, *args, **kwargs):
        """Start ``python args...`` with the interpreter running the tests."""
        return self.start([sys.executable, *args], **kwargs)

    def stop(self, proc, sig=signal.SIGINT, timeout=10.0):
        """Send ``sig`` to the process group, wait, escalate to SIGKILL; return the exit code."""
        if proc.poll() is None:
            try:
                os.killpg(proc.pid, sig)
            except ProcessLookupError:
                pass
            try:
                proc.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(5)
        return proc.returncode

    def cleanup(self):
        """Kill whatever is still running."""
        for proc in self.procs:
            self.stop(proc, signal.SIGTERM, timeout=5.0)
            if proc.stdout:
                proc.stdout.close()


@pytest.fixture
def processes(ros_env):
    """Yield a Processes starter bound to the private ROS environment."""
    procs = Processes(ros_env)
    yield procs
    procs.cleanup()


def wait_for(predicate, timeout, interval=0.05, what='condition'):
    """Poll ``predicate`` until it is truthy; fail the test after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(interval)
    pytest.fail(f'timed out after {timeout} s waiting for {what}')
