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
Two hosts: plant and controller in two network namespaces joined by a veth pair.

The loop runs over DDS with the UDP transport only; the link is cut for 2 s,
then restored.  The plant's watchdog zeroes the effort within command_timeout
of the cut.  The event-driven controller gets no joint states during the cut,
so it sends no commands; its joint_state_timeout makes it report the loss
(WARN in /diagnostics).  The first state after the restore has a stamp 2 s ahead
(> max_dt): the controller commands zero effort, holds off, then regulates
again with its estimates.  Both nodes then exit cleanly on SIGINT.  An
observer in each namespace reports what happens there.  The measured times
are printed (pytest -s) for the fault table of docs/safety.md.  Needs root (ip netns);
skipped otherwise.
"""

import os
import shutil
import subprocess
import sys
import threading
import time

from adaptive_regulator.nodes.spin import PROFILES
from conftest import wait_for
import pytest

PARAMS = 'config/paper_two_link.yaml'
COMMAND_TIMEOUT = 0.05      # the plant's default watchdog [s]
HOLD_OFF = 0.05             # the controller's default [s]
STATE_TIMEOUT = 0.1         # the controller's default joint_state_timeout [s]
CUT = 2.0                   # [s] the link is down this long
REGULATE = 8.0              # [s of joint-state time] of control before the cut and after it
REGULATE_AGAIN = 1.0        # [s] after the later cuts

# An observer run inside a namespace (python -c OBSERVER ROLE).  It prints one line per
# event, stamped with CLOCK_MONOTONIC, which network namespaces share with the test:
#   plant:      'effort MONO 0|1 STAMP' when the effort applied (in /joint_states) turns
#               zero/nonzero, with the stamp [ns] of that joint state
#   controller: 'state MONO T |e|' per ~/state record, 'command MONO 0|1 STAMP' per command
#               (zero or not; the stamp [ns] it answers, -1 for none), 'diag MONO LEVEL
#               MESSAGE' per /diagnostics status
OBSERVER = """
import sys
import time

from adaptive_regulator.nodes import topics
from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

applied = [None]


def on_joint_state(msg):
    active = int(any(msg.effort))
    if active != applied[0]:
        applied[0] = active
        print('effort', time.monotonic(), active, topics.stamp_ns(msg.header.stamp), flush=True)


def on_state(msg):
    print('state', time.monotonic(), msg.data[0], np.linalg.norm(msg.data[1:3]), flush=True)


def on_command(msg):
    stamp = topics.answered_stamp(msg)
    print('command', time.monotonic(), int(any(msg.data)), -1 if stamp is None else stamp,
          flush=True)


def on_diag(msg):
    for status in msg.status:
        if not status.name.startswith('regulator'):
            continue                 # the plant reports on /diagnostics too
        level = int.from_bytes(status.level, 'little')
        print('diag', time.monotonic(), level, status.message or '-', flush=True)


rclpy.init()
node = rclpy.create_node('observer_' + sys.argv[1])
if sys.argv[1] == 'plant':
    node.create_subscription(JointState, topics.JOINT_STATES, on_joint_state, topics.SENSOR_QOS)
else:
    node.create_subscription(Float64MultiArray, topics.STATE, on_state, topics.SENSOR_QOS)
    node.create_subscription(Float64MultiArray, topics.COMMANDS, on_command, topics.SENSOR_QOS)
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diag, 10)
print('ready', time.monotonic(), flush=True)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
"""


def _ip(*args):
    subprocess.run(['ip', *args], check=True, capture_output=True, text=True, timeout=10)


class Link:
    """Two namespaces, a veth pair between them; cut() and restore() the link."""

    def __init__(self, tag):
        self.ctl, self.sim = f'ar_ctl_{tag}', f'ar_sim_{tag}'
        self.ctl_if, self.sim_if = f'arc{tag}', f'ars{tag}'     # <= 15 characters
        self.subnet = f'10.200.{tag % 250 + 1}'

    def connect(self):
        """Join the two namespaces with the veth pair; set addresses, routes, links up."""
        _ip('link', 'add', self.ctl_if, 'netns', self.ctl, 'type', 'veth',
            'peer', 'name', self.sim_if, 'netns', self.sim)
        for ns, dev, host in ((self.ctl, self.ctl_if, 1), (self.sim, self.sim_if, 2)):
            _ip('-n', ns, 'addr', 'add', f'{self.subnet}.{host}/24', 'dev', dev)
            _ip('-n', ns, 'link', 'set', 'lo', 'up')
            _ip('-n', ns, 'link', 'set', dev, 'up')
            self._multicast_route(ns, dev)

    @staticmethod
    def _multicast_route(ns, dev):
        # The namespaces have no default route: without this one, joining and sending to
        # DDS's discovery group 239.255.0.1 fail (ENODEV, ENETUNREACH) and nothing is found.
        _ip('-n', ns, 'route', 'replace', '224.0.0.0/4', 'dev', dev)

    def remove(self):
        """Delete both namespaces (which deletes the veth pair); ignore what does not exist."""
        for ns in (self.ctl, self.sim):
            subprocess.run(['ip', 'netns', 'del', ns], capture_output=True, timeout=10)

    def cut(self):
        """Take the plant's end down; the controller's end loses its carrier: no frames."""
        _ip('-n', self.sim, 'link', 'set', self.sim_if, 'down')

    def restore(self):
        """Bring the plant's end up again, with the route that 'down' removed."""
        _ip('-n', self.sim, 'link', 'set', self.sim_if, 'up')
        self._multicast_route(self.sim, self.sim_if)


@pytest.fixture
def link():
    """Yield a Link between two fresh namespaces; remove them at teardown."""
    if os.geteuid() != 0 or shutil.which('ip') is None:
        pytest.skip('needs root and iproute2 (ip netns)')
    link = Link(os.getpid())
    try:
        try:
            for ns in (link.ctl, link.sim):
                _ip('netns', 'add', ns)
        except subprocess.CalledProcessError as err:
            pytest.skip(f'ip netns add failed: {err.stderr.strip()}')
        link.connect()
        yield link
    finally:
        link.remove()


def _collect(proc, into, parse=None):
    """Append the lines of ``proc`` (parsed where ``parse`` is given) to ``into``, in a thread."""
    def read():
        for line in proc.stdout:
            into.append(parse(line) if parse else line)
    thread = threading.Thread(target=read, daemon=True)
    thread.start()
    return thread


def _event(line):
    """Parse an observer line into (kind, monotonic time, values...); others are 'said'."""
    try:
        kind, mono, *rest = line.split(maxsplit=3)
        if kind == 'state':
            return kind, float(mono), float(rest[0]), float(rest[1])
        if kind == 'diag':
            return kind, float(mono), int(rest[0]), rest[1].strip()
        return (kind, float(mono), *(int(v) for v in rest))
    except (IndexError, ValueError):
        return 'said', 0.0, line


@pytest.mark.dds
def test_link_cut_for_two_seconds_then_restored(link, processes, ros_env):
    """Cut the veth between plant and controller for 2 s: safe, then control again."""
    cut_and_restore(link, processes, ros_env, 1)


@pytest.mark.stress
def test_twenty_cuts_never_apply_a_stale_command(link, processes, ros_env):
    """The same, 20 times in a row (make stress): no command from before a cut, ever."""
    cut_and_restore(link, processes, ros_env, 20)


def cut_and_restore(link, processes, ros_env, cycles):
    """Run the loop, then cut and restore the link ``cycles`` times, checking each time."""
    # SUBNET: LOCALHOST would keep discovery on lo, which does not reach the other
    # namespace.  UDPv4 only: both namespaces see the same /dev/shm; with shared memory
    # allowed, whether a sample crosses the link would depend on how Fast DDS decides that
    # a peer is on the same host.  No update crosses during the cut (asserted below): the
    # loop really runs over UDP on the veth.  The project's profile, not the tests' UDP one:
    # that one whitelists 127.0.0.1.
    env = dict(ros_env, ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET',
               FASTDDS_BUILTIN_TRANSPORTS='UDPv4', FASTRTPS_DEFAULT_PROFILES_FILE=PROFILES)

    def start(ns, *args):
        return processes.start(['ip', 'netns', 'exec', ns, sys.executable, *args], env=env)

    plant_events, ctl_events, sim_said, ctl_said = [], [], [], []

    def events(source, kind, since=-1.0, end=float('inf')):
        return [e for e in list(source) if e[0] == kind and since < e[1] < end]

    _collect(start(link.sim, '-c', OBSERVER, 'plant'), plant_events, _event)
    _collect(start(link.ctl, '-c', OBSERVER, 'controller'), ctl_events, _event)
    try:
        wait_for(lambda: events(plant_events, 'ready') and events(ctl_events, 'ready'), 30,
                 what='the observers')
    except pytest.fail.Exception as err:
        pytest.fail(f'{err}: ' + ''.join(e[2] for e in plant_events + ctl_events
                                         if e[0] == 'said'))
    sim = start(link.sim, '-m', 'sim_bridge.sim_node', '--ros-args', '--params-file', PARAMS,
                '-p', 'mode:=realtime', '-p', f'command_timeout:={COMMAND_TIMEOUT}')
    readers = [(sim, _collect(sim, sim_said))]
    started = time.monotonic()
    controller = start(link.ctl, '-m', 'adaptive_regulator.nodes.regulator_node', '--ros-args',
                       '--params-file', PARAMS, '-p', 'state_rate:=0.0')   # every update
    readers.append((controller, _collect(controller, ctl_said)))

    def until(predicate, timeout, what):
        """Wait as wait_for does, but fail at once if a node exits; then show their output."""
        def ready():
            assert sim.poll() is None and controller.poll() is None, 'a node exited'
            return predicate()
        try:
            return wait_for(ready, timeout, what=what)
        except (AssertionError, pytest.fail.Exception) as err:
            for proc, reader in readers:
                if proc.poll() is not None:
                    reader.join(timeout=2.0)    # the rest of what it said
            said = '\n'.join(f'{name} said:\n' + ''.join(lines[-10:])
                             for name, lines in (('sim', sim_said), ('controller', ctl_said)))
            pytest.fail(f'{err}\n{said}')

    def states(since=0.0):
        return events(ctl_events, 'state', since)

    first_state = until(states, 60, 'the loop to close')[0]
    until(lambda: states()[-1][2] - first_state[2] >= REGULATE, 30,
          f'{REGULATE} s of control')
    applied = events(plant_events, 'effort')
    assert applied and applied[-1][2] == 1, 'the plant applies no command'
    before = states()[-1]

    stale_all = []
    for cycle in range(cycles):
        regulate = REGULATE if cycle == 0 else REGULATE_AGAIN
        cut = time.monotonic()
        link.cut()
        cut_done = time.monotonic()
        zero = until(lambda: events(plant_events, 'effort', cut), CUT, 'zero effort')[0]
        time.sleep(max(0.0, cut + CUT - time.monotonic()))
        restored, said_before = time.monotonic(), len(ctl_said)
        link.restore()
        # Nothing crossed during the cut, either way: the loop really went over the veth.
        crossed = events(ctl_events, 'command', cut_done + 0.1, restored)
        assert not crossed, f'{len(crossed)} commands during the cut'
        assert not events(plant_events, 'effort', zero[1], restored), 'effort during the cut'
        diag_cut = sorted({e[3] for e in events(ctl_events, 'diag', cut_done, restored)})
        # The controller itself goes safe: WARN in /diagnostics within joint_state_timeout
        # (+ its 50 ms watch period) of the last joint state it had, which its last ~/state
        # record marks: states still flow while the `ip` call that cuts the link runs.
        warned = [e for e in events(ctl_events, 'diag', cut, restored) if e[2] == 1]
        assert warned and warned[0][3].startswith('no joint state'), diag_cut
        last_update = [e for e in states() if e[1] < warned[0][1]][-1]
        assert warned[0][1] - last_update[1] <= STATE_TIMEOUT + 0.1, (
            f'warned {warned[0][1] - cut:.3f} s after the cut began, '
            f'{last_update[1] - cut:.3f} s after it the last update')

        again = until(lambda: states(restored), 10, 'control again')[0]
        commands = events(ctl_events, 'command', restored)
        assert commands[0][2] == 0, 'the first command after the restore is not the safe one'
        # Expected: 'joint-state stamp jumped forward by ~2 s (> max_dt)'.
        reason = until(lambda: [line.split('zero effort): ')[1].strip()
                                for line in ctl_said[said_before:] if 'zero effort): ' in line], 5,
                       'the reason for the safe command')[0]
        assert 'stamp' in reason, reason
        until(lambda: states()[-1][2] - again[2] >= regulate, 30,
              f'{regulate} s of control after the restore')
        after = states()[-1]
        diag_after = until(lambda: events(ctl_events, 'diag', again[1] + 1.1), 5,
                           'diagnostics after the restore')
        # The plant's effort since the restore.  Control cannot be back before hold_off of safe
        # commands, counted in joint-state stamps from the state the first of them answers:
        # effort at a state before that is a command from before the cut, which DDS delivered
        # late.  (Not in wall time: states that queued during the cut can reach the
        # controller in a burst, and it passes hold_off within a few ms.)  Later gaps are the
        # watchdog's (commands more than command_timeout apart).
        resumable = commands[0][3] + round(HOLD_OFF / 2 * 1e9)
        plant_after = events(plant_events, 'effort', restored)
        stale = [(on[1], off[1] if off else float('inf'))
                 for on, off in zip(plant_after, plant_after[1:] + [None])
                 if on[2] == 1 and on[3] < resumable]
        resumed = next((e for e in plant_after if e[2] == 1 and e[3] >= resumable), None)
        assert resumed, f'no effort at the plant after the restore but stale {stale}'
        plant_again, held = resumed[1], (resumed[3] - commands[0][3]) * 1e-6   # [s], [ms]
        gaps = len(events(plant_events, 'effort', plant_again)) // 2

        assert zero[2] == 0 and zero[1] - cut <= COMMAND_TIMEOUT + 0.1     # watchdog, generous
        assert again[1] - restored < 5.0
        if cycle == 0:
            assert after[3] < again[3] and after[3] < before[3], 'no better regulation'
        assert diag_after[-1][2:] == (0, 'regulating')
        ms = [f'{(t - restored) * 1e3:.0f}' for t in (commands[0][1], again[1], plant_again)]
        late = ''.join(f'a command from before the cut from {(on - restored) * 1e3:.0f} to '
                       f'{(off - restored) * 1e3:.0f} ms, ' for on, off in stale)
        print(f'\ncycle {cycle}: two hosts (veth, UDP only), link cut for {CUT:.0f} s: first '
              f'update {first_state[1] - started:.2f} s after the controller start; the plant '
              f'applies zero '
              f'effort {(zero[1] - cut) * 1e3:.0f} ms after the cut, the controller reports safe '
              f'{(warned[0][1] - cut) * 1e3:.0f} ms after it; no commands during the cut '
              f'(/diagnostics: {", ".join(diag_cut)}); after the restore: {late}zero commands at '
              f'{ms[0]} ms ({reason}), control again at {ms[1]} ms (effort at the '
              f'plant at {ms[2]} ms, {held:.0f} ms of stamps after the state of the first zero '
              f'command, then {gaps} watchdog gaps); |e| {before[3] * 1e3:.2f} mm at '
              f'the cut, {again[3] * 1e3:.2f} mm at the restore, {after[3] * 1e3:.2f} mm '
              f'{regulate:.0f} s later')
        stale_all += stale
        before = after
    # No command from before a cut is ever applied after the restore (docs/safety.md).
    assert not stale_all, f'{len(stale_all)} stale commands applied: {stale_all}'
    assert sim.poll() is None and controller.poll() is None, 'a node died'
    assert processes.stop(controller) == 0, ''.join(ctl_said[-20:])
    assert processes.stop(sim) == 0, ''.join(sim_said[-20:])
    said = ''.join(ctl_said + sim_said)
    for bad in ('Traceback', '[ERROR]', '[FATAL]'):
        assert bad not in said, said[-3000:]
