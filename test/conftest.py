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

from adaptive_regulator.batch.loop import closed_loop, reference_trace
from adaptive_regulator.batch.urdf_plants import PyBulletStepper
from adaptive_regulator.core.regulator import DixonRegulator, Estimates
from adaptive_regulator.nodes.spin import UDP_PROFILES
from adaptive_regulator.tools.lib.processes import claim_domain, private_env
from adaptive_regulator.tools.lib.run_figures import summarize
from adaptive_regulator.tools.lib.scenario import load_scenario
import numpy as np
import pytest
from sim_bridge.pybullet_arm import PyBulletArm

PAPER = 'config/paper_two_link.yaml'
LOOP_KEYS = ('q', 'qdot', 'x', 'e', 'tau', 'phi_hat', 'phi_j_hat')    # pybullet_loop's arrays

# The test process's own nodes get the profile of the processes the tests start (UDPv4 on
# 127.0.0.1, processes.private_env), before any participant exists here: Fast DDS reads
# the file once per process.  With the default 3 s heartbeat, a sender's samples were
# acknowledged up to 19 s after a stalled reader resumed (docs/testing.md).
os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = UDP_PROFILES


def five_joint_urdf(kinds=('revolute',) * 5, branch=False, effort=True):
    """
    Return the URDF of a 5-joint spatial arm no config ships: yaw, two pitches, roll, pitch.

    Rods of their own lengths and masses, and a fixed 'flange' without <inertial>
    (massless by the URDF specification).  ``kinds`` the joint types, ``branch`` the
    joint type of a 0.3 kg camera on link l2 (False: none), ``effort`` False leaves out
    joint j3's <limit effort>.
    """
    lengths, masses = (0.32, 0.45, 0.38, 0.12, 0.08), (3.2, 2.6, 1.9, 0.8, 0.4)
    axes, limits = ('0 0 1', '0 1 0', '0 1 0', '0 0 1', '0 1 0'), (120, 120, 60, 15, 15)
    parts = ['<robot name="five">', '<link name="base"/>']
    for k, (length, mass) in enumerate(zip(lengths, masses)):
        rod = mass * length ** 2 / 12
        parts.append(f'<link name="l{k + 1}"><inertial><origin xyz="0 0 {length / 2}"/>'
                     f'<mass value="{mass}"/><inertia ixx="{rod:.6f}" iyy="{rod:.6f}" '
                     f'izz="{mass * 0.03 ** 2 / 2:.6f}" ixy="0" ixz="0" iyz="0"/></inertial>'
                     '</link>')
        limit = f'effort="{limits[k]}" ' if effort or k != 2 else ''
        parts.append(f'<joint name="j{k + 1}" type="{kinds[k]}">'
                     f'<parent link="{"base" if k == 0 else f"l{k}"}"/><child link="l{k + 1}"/>'
                     f'<origin xyz="0 0 {0.05 if k == 0 else lengths[k - 1]}"/>'
                     f'<axis xyz="{axes[k]}"/><limit {limit}lower="-2.9" upper="2.9" '
                     'velocity="3"/></joint>')
    parts.append('<link name="flange"/><joint name="flange_joint" type="fixed"><parent '
                 f'link="l5"/><child link="flange"/><origin xyz="0 0 {lengths[-1]}"/></joint>')
    if branch:
        parts.append('<link name="camera"><inertial><mass value="0.3"/><inertia ixx="0.001" '
                     'iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>'
                     f'<joint name="camera_mount" type="{branch}"><parent link="l2"/>'
                     '<child link="camera"/><origin xyz="0.05 0 0.2"/><axis xyz="0 0 1"/>'
                     '<limit effort="1" lower="-1" upper="1" velocity="1"/></joint>')
    return '\n'.join(parts + ['</robot>'])


def reference_run(*paths, duration):
    """Return (config, plant, trace, summary) of the reference simulation of ``paths``."""
    setup = load_scenario(*paths)
    trace = reference_trace(setup, duration)
    return setup.config, setup.plant, trace, summarize(trace, config=setup.config)


def pybullet_loop(arm, config, estimates, dt, steps):
    """
    Run the nodes' lockstep loop without DDS: PyBulletArm stepped by batch.loop.closed_loop.

    The camera sees the arm's tool point, noise-free and without latency (the YAML
    defaults).  Returns the trace of ``steps`` states as load_trace names them: q,
    qdot, x, e, tau and the estimates after each update.
    """
    reg = DixonRegulator(config, Estimates(estimates.phi_hat[None], estimates.phi_j_hat[None]))
    rows = {key: [] for key in LOOP_KEYS}

    def observe(k, q, qdot, x, tau, e):
        for key, value in zip(LOOP_KEYS, (q, qdot, x, e, tau, reg.estimates.phi_hat,
                                          reg.estimates.phi_j_hat)):
            rows[key].append(value[0])
    stepper = PyBulletStepper([arm], m=config.model.m)
    closed_loop(reg, stepper, dt, steps, observe)
    stepper.close()
    return {'t': np.arange(steps) * dt, **{key: np.array(rows[key]) for key in LOOP_KEYS}}


def assert_same_loop(trace, alone):
    """
    Assert that a bag's trace (load_trace) is the pybullet_loop trace ``alone``, sample by sample.

    Within 1e-9: room for a BLAS that sums in another order (test_dds_loop.py has the
    measured differences).
    """
    assert len(trace['t']) == len(alone['t'])
    for key in LOOP_KEYS:
        np.testing.assert_allclose(trace[key], alone[key], rtol=0, atol=1e-9, err_msg=key)


def scenario_arm(setup):
    """Return the PyBulletArm the plant node builds for a load_scenario ``setup``."""
    plant = setup.plant
    if getattr(plant, 'urdf_path', ''):     # at the plant's default gravity, 9.81 m/s^2
        return PyBulletArm(plant.urdf_path, plant.tip_link, plant.tool_offset,
                           [0.0, 0.0, -9.81], plant, setup.q0, setup.qdot0, setup.dt)
    return PyBulletArm.planar(plant, setup.joints, setup.q0, setup.qdot0, setup.dt)


def scenario_loop(*paths, duration):
    """Return the pybullet_loop trace of the scenario of ``paths`` over ``duration`` [s]."""
    setup = load_scenario(*paths)
    return pybullet_loop(scenario_arm(setup), setup.config, setup.estimates, setup.dt,
                         int(round(duration / setup.dt)) + 1)


@pytest.fixture(scope='session')
def paper_reference():
    """Return the paper scenario's 40 s in the reference simulation, run once per session."""
    return reference_run(PAPER, duration=40.0)


@pytest.fixture
def ros_env(monkeypatch):
    """
    Set a private ROS_DOMAIN_ID and localhost-only discovery; return the environment.

    The environment of processes.private_env, as demo gives its nodes (UDPv4 on
    127.0.0.1).  The domain is claimed for the test's duration
    (processes.claim_domain), so neither concurrent test runs nor a demo or bench on
    the machine cross-talk with it.
    """
    domain, lock = claim_domain()
    for name, value in private_env(domain).items():
        if os.environ.get(name) != value:
            monkeypatch.setenv(name, value)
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
