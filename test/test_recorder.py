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

"""The recorder against messages sent from the test, and load_trace on a hand-made bag."""

import contextlib
import json
import os
import pathlib
import signal
import sqlite3
import threading
import time

from adaptive_regulator.nodes import topics
from adaptive_regulator.nodes.recorder import DEPTH
from adaptive_regulator.tools.commands import analyze, bag_recover
from adaptive_regulator.tools.lib.bag_trace import load_trace
from adaptive_regulator.tools.lib.plotting import plot_run
from adaptive_regulator.tools.lib.run_figures import summarize
from adaptive_regulator.tools.lib.scenario import load_scenario
from conftest import wait_for
from geometry_msgs.msg import PoseStamped
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosbags.highlevel import AnyReader
from rosbags.interfaces import QosReliability
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
import yaml

PARAMS = str(pathlib.Path(__file__).resolve().parent.parent / 'config' / 'paper_two_link.yaml')
COUNT = 300
BEST_EFFORT = '/regulator/state'
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


class Output:
    """Collect a child's output lines in a thread, so waiting on them never blocks."""

    def __init__(self, proc):
        self.lines = []
        threading.Thread(target=lambda: self.lines.extend(proc.stdout), daemon=True).start()

    def has(self, text):
        return any(text in line for line in list(self.lines))


def publishers(node):
    """Return {topic: publisher}; the history holds every message, so reliable means lossless."""
    reliable = QoSProfile(depth=COUNT, reliability=ReliabilityPolicy.RELIABLE)
    return {topics.JOINT_STATES: node.create_publisher(JointState, topics.JOINT_STATES, reliable),
            topics.POSE: node.create_publisher(PoseStamped, topics.POSE, reliable),
            topics.COMMANDS: node.create_publisher(Float64MultiArray, topics.COMMANDS, reliable),
            BEST_EFFORT: node.create_publisher(Float64MultiArray, BEST_EFFORT,
                                               topics.SENSOR_QOS)}


def publish_all(pubs, ks=range(COUNT), acked=True):
    """Publish one message per topic for each k, carrying k; wait until they are acked."""
    for k in ks:
        state = JointState(name=['joint1', 'joint2'], position=[k, -k], velocity=[0.5 * k, 0.0])
        state.header.stamp.sec, state.header.stamp.nanosec = divmod(k * 10 ** 6, 10 ** 9)
        pose = PoseStamped(header=state.header)
        pose.pose.position.x = float(k)
        pubs[topics.JOINT_STATES].publish(state)
        pubs[topics.POSE].publish(pose)
        pubs[topics.COMMANDS].publish(Float64MultiArray(data=[float(k), 0.25 * k]))
        pubs[BEST_EFFORT].publish(Float64MultiArray(data=[float(k)]))
        time.sleep(0.001)
    for pub in pubs.values():
        assert not acked or pub.wait_for_all_acked(Duration(seconds=10))


def decoded(reader, conn, raw):
    """Return the k a test message carries."""
    msg = reader.deserialize(raw, conn.msgtype)
    if conn.topic == topics.JOINT_STATES:
        assert list(msg.name) == ['joint1', 'joint2'] and msg.position[1] == -msg.position[0]
        return msg.position[0]
    if conn.topic == topics.POSE:
        assert msg.header.stamp.nanosec == round(msg.pose.position.x * 10 ** 6)
        return msg.pose.position.x
    if conn.topic == topics.COMMANDS:
        assert msg.data[1] == 0.25 * msg.data[0]
    return msg.data[0]


def start_recorder(processes, bag, *options):
    """Start the recorder on the four test topics (one given with its type); return its output."""
    recorder = processes.python(
        '-m', 'adaptive_regulator.nodes.recorder', '-o', str(bag), *options,
        topics.JOINT_STATES, topics.POSE, f'{topics.COMMANDS}:std_msgs/msg/Float64MultiArray',
        BEST_EFFORT, '--ros-args', '--log-level', 'info')
    return recorder, Output(recorder)


@contextlib.contextmanager
def sender(out):
    """Yield the publishers of a node in this process, once the recorder subscribes to all."""
    context = Context()
    rclpy.init(context=context, domain_id=int(os.environ['ROS_DOMAIN_ID']),
               signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node('sender', context=context)
        wait_for(lambda: out.has(f'waiting for {topics.JOINT_STATES}'), 30,
                 what='the recorder to start')
        pubs = publishers(node)
        wait_for(lambda: out.has('recording 4 topics') and
                 all(p.get_subscription_count() > 0 for p in pubs.values()), 30,
                 what='the recorder to subscribe')
        yield pubs
    finally:
        rclpy.try_shutdown(context=context)


def read_back(bag):
    """Return ({topic: offered reliabilities}, {topic: [(receive stamp, k)]}) of a bag."""
    with AnyReader([bag]) as reader:
        assert reader.connections[0].ext.serialization_format == 'cdr'
        qos = {c.topic: [q.reliability for q in c.ext.offered_qos_profiles]
               for c in reader.connections}
        sent = {}
        for conn, stamp, raw in reader.messages():
            sent.setdefault(conn.topic, []).append((stamp, decoded(reader, conn, raw)))
    return qos, sent


@pytest.mark.dds
@pytest.mark.parametrize('storage, sig', [('mcap', signal.SIGINT), ('sqlite3', signal.SIGINT),
                                          ('mcap', signal.SIGTERM)])
def test_records_every_message_in_order(processes, tmp_path, storage, sig):
    bag = tmp_path / 'bag'
    recorder, out = start_recorder(processes, bag, '--storage', storage)
    with sender(out) as pubs:
        publish_all(pubs)
    assert processes.stop(recorder, sig) == 0
    assert out.has('closed')
    qos, sent = read_back(bag)
    assert set(qos) == {topics.JOINT_STATES, topics.POSE, topics.COMMANDS, BEST_EFFORT}
    assert qos[topics.JOINT_STATES] == [QosReliability.RELIABLE]
    assert qos[BEST_EFFORT] == [QosReliability.BEST_EFFORT]
    # Subscribed before its publisher existed, yet the publisher's QoS is in the bag.
    assert qos[topics.COMMANDS] == [QosReliability.RELIABLE]
    for topic, records in sent.items():
        stamps, ks = np.array(records).T
        assert np.all(np.diff(stamps) >= 0) and np.all(np.diff(ks) > 0), topic
        if topic == BEST_EFFORT:            # best effort: in order, nearly all
            assert len(ks) >= 0.9 * COUNT and set(ks) <= set(range(COUNT))
        else:
            assert ks.tolist() == list(range(COUNT)), topic


def committed(bag, topic):
    """Return how many messages of ``topic`` the recorder's sqlite3 bag has committed."""
    with contextlib.closing(sqlite3.connect(f'file:{bag / "bag.db3"}?mode=ro', uri=True,
                                            timeout=5)) as db:
        return db.execute('SELECT count(*) FROM messages JOIN topics ON topic_id = topics.id '
                          'WHERE topics.name = ?', (topic,)).fetchone()[0]


@pytest.mark.dds
def test_sqlite3_bag_survives_sigkill(processes, tmp_path):
    bag = tmp_path / 'bag'
    recorder, out = start_recorder(processes, bag, '--storage', 'sqlite3',
                                   '--commit-period', '0.1')
    with sender(out) as pubs:
        publish_all(pubs)
        wait_for(lambda: committed(bag, topics.JOINT_STATES) == COUNT, 10,
                 what='the first batch to be committed')
        publish_all(pubs, range(COUNT, 2 * COUNT), acked=False)
        assert processes.stop(recorder, signal.SIGKILL) == -signal.SIGKILL
    with pytest.raises(FileNotFoundError):
        Reader(bag)                          # no metadata.yaml: unreadable as it is
    assert bag_recover.main([str(bag), '-o', str(tmp_path / 'fixed')]) == 0
    qos, sent = read_back(tmp_path / 'fixed')
    assert qos[topics.JOINT_STATES] == [QosReliability.RELIABLE]
    for topic, records in sent.items():
        ks = np.array(records)[:, 1]
        if topic == BEST_EFFORT:
            assert np.all(np.diff(ks) > 0)
        else:                                # everything committed, in order, no gaps
            assert len(ks) >= COUNT and ks.tolist() == list(range(len(ks))), topic
    print(f'recorder SIGKILL: {len(sent[topics.JOINT_STATES])} of {2 * COUNT} joint states '
          f'recovered, {COUNT} of them acknowledged and committed before the kill')
    assert bag_recover.main([str(tmp_path / 'fixed')]) == 2      # complete already


def test_recover_refuses_mcap(tmp_path, capsys):
    (tmp_path / 'bag').mkdir()
    (tmp_path / 'bag' / 'bag.mcap').write_bytes(b'\x89MCAP0\r\n')
    assert bag_recover.main([str(tmp_path / 'bag')]) == 2
    assert 'only sqlite3 bags' in capsys.readouterr().err


@pytest.mark.dds
def test_gives_up_without_publisher_and_rejects_unknown_types(processes, tmp_path):
    late = processes.python('-m', 'adaptive_regulator.nodes.recorder', '-o', str(tmp_path / 'a'),
                            '--wait', '0.5', '/nobody_publishes_this')
    bad = processes.python('-m', 'adaptive_regulator.nodes.recorder', '-o', str(tmp_path / 'b'),
                           '/x:std_msgs/msg/NoSuchType')
    assert late.wait(30) == 1 and (tmp_path / 'a' / 'metadata.yaml').exists()
    assert 'no publisher appeared for /nobody_publishes_this' in late.stdout.read()
    assert bad.wait(30) == 2 and not (tmp_path / 'b').exists()


# --- load_trace on a bag written here ---------------------------------------------------

MSG = TYPESTORE.types
START_NS = 10 ** 9            # stamps from 1 s, where sec + 1e-9 nanosec != ns * 1e-9
DT_NS = 10 ** 7
STEPS = 101
SETTLE_K = 60                 # |e| = 10 mm before, 0.5 mm from here on
NO_RECORD_K = 30              # the controller's record of this state is missing


def stamp(ns):
    return MSG['builtin_interfaces/msg/Time'](sec=ns // 10 ** 9, nanosec=ns % 10 ** 9)


def floats(values, label=''):
    size = len(values)
    dim = MSG['std_msgs/msg/MultiArrayDimension'](label=label, size=size, stride=size)
    return MSG['std_msgs/msg/Float64MultiArray'](
        layout=MSG['std_msgs/msg/MultiArrayLayout'](dim=[dim] if label else [], data_offset=0),
        data=np.array(values, dtype=float))


def design(k):
    """Return (q, e, tau, phi_hat, phi_j_hat) of step k."""
    e = [0.01, 0.0] if k < SETTLE_K else [0.0003, -0.0004]
    return ([0.5 + 0.01 * k, -0.5], e, [10.0 - 0.05 * k, 2.0 + 0.01 * k], [0.0, 0.01 * k],
            [1.0, 0.5])


def write_bag(path, config):
    """Write a bag as a lockstep run records it, with the awkward cases on purpose."""
    model = config.model
    labels = ','.join(topics.state_labels(model.m, model.p, model.p2, model.n))
    out = []                  # (receive time, topic, message)

    def answer(recv, k, stamp_ns, tau):
        q, e, _, phi, phi_j = design(k)
        out.append((recv, topics.COMMANDS, floats(tau)))
        if k != NO_RECORD_K:
            t = stamp_ns // 10 ** 9 + 1e-9 * (stamp_ns % 10 ** 9)   # as the controller does
            out.append((recv + 50_000, '/regulator/state',
                        floats([t, *e, *phi, *phi_j, 400.0, 100.0, *tau], labels)))

    recv = 5 * 10 ** 18
    out.append((recv - 10 ** 6, topics.COMMANDS, floats([0.0, 0.0])))  # before any pose
    for k in [0] + list(range(STEPS)):          # state 0 twice, as a waiting plant does
        q, _, tau, _, _ = design(k)
        ns = START_NS + k * DT_NS
        header = MSG['std_msgs/msg/Header'](stamp=stamp(ns), frame_id='')
        if k % 2 == 0:                          # poses at half the rate
            point = MSG['geometry_msgs/msg/Point'](x=2.0 + 1e-3 * k, y=0.5, z=0.0)
            pose = MSG['geometry_msgs/msg/Pose'](
                position=point, orientation=MSG['geometry_msgs/msg/Quaternion'](0, 0, 0, 1))
            out.append((recv - 50_000, topics.POSE,
                        MSG['geometry_msgs/msg/PoseStamped'](header=header, pose=pose)))
        out.append((recv, topics.JOINT_STATES, MSG['sensor_msgs/msg/JointState'](
            header=header, name=['joint2', 'joint1'], position=np.array(q[::-1]),
            velocity=np.array([0.0, 0.1]), effort=np.zeros(2))))
        # Some answers are received before the state they answer, as on a loaded machine.
        answer(recv + (-100_000 if k % 7 == 3 else 300_000), k, ns,
               [99.0, 99.0] if recv == 5 * 10 ** 18 else tau)
        recv += 10 ** 7
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {}
        for t, topic, msg in sorted(out, key=lambda r: r[0]):
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msg.__msgtype__, typestore=TYPESTORE)
            writer.write(conns[topic], t, TYPESTORE.serialize_cdr(msg, msg.__msgtype__))


def test_load_trace_of_a_hand_made_bag(tmp_path):
    setup = load_scenario(PARAMS)
    config, plant = setup.config, setup.plant
    write_bag(tmp_path / 'bag', config)
    trace = load_trace(tmp_path / 'bag', config, plant, joints=['joint1', 'joint2'])
    ks = [k for k in range(STEPS) if k != NO_RECORD_K]
    assert trace['samples_dropped'] == 1
    np.testing.assert_allclose(trace['t'], [1.0 + 0.01 * k for k in ks], rtol=0, atol=1e-12)
    for key, i in (('q', 0), ('e', 1), ('tau', 2), ('phi_hat', 3), ('phi_j_hat', 4)):
        np.testing.assert_array_equal(trace[key], [design(k)[i] for k in ks], err_msg=key)
    np.testing.assert_array_equal(trace['qdot'][0], [0.1, 0.0])
    np.testing.assert_allclose(trace['x'][:, 0], [2.0 + 1e-3 * (k - k % 2) for k in ks])
    assert trace['V'].shape == (len(ks),) and np.all(np.isfinite(trace['V']))
    # The filmstrip: the true and the believed arm at the measured q of its instants.
    film = trace['filmstrip']
    assert film['t'][0] == trace['t'][0] and film['t'][-1] == trace['t'][-1]
    first = np.flatnonzero(trace['t'] == film['t'][1])[0]
    for arm, lengths in ((film['true'][1], trace['phi_j_true']),
                         (film['believed'][1], trace['phi_j_hat'][first])):
        np.testing.assert_allclose(np.linalg.norm(np.diff(arm, axis=0), axis=1), lengths)
        np.testing.assert_allclose(arm[-1], config.model.forward_kinematics(trace['q'][first],
                                                                            lengths))
    plot_run(trace, summarize(trace, config), tmp_path / 'plot.png')
    assert (tmp_path / 'plot.png').stat().st_size > 0

    summary = summarize(trace, config)
    assert summary['samples'] == STEPS - 1
    assert summary['final_error_norm'] == pytest.approx(5e-4)
    assert summary['settle_time_1mm'] == pytest.approx(1.0 + 0.01 * SETTLE_K)
    assert summary['max_abs_effort'] == [10.0, 3.0]

    assert analyze.main([str(tmp_path / 'bag'), PARAMS,
                         '--summary', str(tmp_path / 's.json')]) == 0
    assert '"samples_dropped": 1' in (tmp_path / 's.json').read_text()


@pytest.mark.dds
def test_a_stalled_recorder_says_exactly_what_it_lost_per_topic(processes, tmp_path):
    """
    SIGSTOP for about 3 s while 3000 samples a topic go out from writers that keep 300.

    Over UDP, as every DDS test (processes.private_env): over shared memory, Fast DDS
    left the writers' last samples unacknowledged by the resumed recorder for 19 s to
    more than 30 s in 3 of 13 runs (2026-12-23), the shared-memory fault of docs/nodes.md,
    "A publish that blocks"; over UDP 0 of 8.  What this test checks is the recorder's count.
    """
    bag = tmp_path / 'bag'
    recorder, out = start_recorder(processes, bag)
    with sender(out) as pubs:
        publish_all(pubs, range(0, 500))
        os.kill(recorder.pid, signal.SIGSTOP)
        stalled = time.monotonic()
        publish_all(pubs, range(500, 3500), acked=False)
        stalled = time.monotonic() - stalled
        os.kill(recorder.pid, signal.SIGCONT)
        publish_all(pubs, range(3500, 4000))
    processes.stop(recorder)
    assert stalled >= 3.0
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    metadata = yaml.safe_load((bag / 'metadata.yaml').read_text())
    lost = json.loads(metadata['rosbag2_bagfile_information']['custom_data']['lost_samples'])
    print(f'stalled {stalled:.2f} s: recorded {counts}, lost {lost}')
    log = ''.join(out.lines)
    for topic in (topics.JOINT_STATES, topics.POSE, topics.COMMANDS):     # the reliable ones
        assert lost[topic] > 0 and counts[topic] + lost[topic] == 4000, (topic, counts, lost)
        assert f'{topic}: lost' in log


BURST = """
import sys, time
from adaptive_regulator.nodes import recorder, spin
if sys.argv[1] == 'limits':
    spin.use_profiles()
import rclpy
from std_msgs.msg import Float64MultiArray
rclpy.init()
node = rclpy.create_node('burst')
got = []
qos = recorder.reader_qos([])
node.create_subscription(Float64MultiArray, '/burst', lambda m: got.append(m.data[0]), qos)
pub = node.create_publisher(Float64MultiArray, '/burst', qos)
while not pub.get_subscription_count():
    time.sleep(0.01)
for i in range(int(sys.argv[2])):       # into the reader's history, none taken yet
    pub.publish(Float64MultiArray(data=[float(i)]))
last = time.monotonic()
while time.monotonic() - last < 1.0:
    n = len(got)
    rclpy.spin_once(node, timeout_sec=0.05)
    last = last if len(got) == n else time.monotonic()
print(len(got), int(got[0]), int(got[-1]))
"""


@pytest.mark.dds
def test_the_recorders_readers_hold_their_depth_not_fast_dds_5000(processes):
    """A burst of DEPTH + 2000 in one process: the newest DEPTH are kept; 5000 without."""
    env = {k: v for k, v in processes.env.items() if k != 'FASTRTPS_DEFAULT_PROFILES_FILE'}
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'  # without the UDP profile's whitelist
    sent = DEPTH + 2000
    out = {}
    for mode in ('limits', 'default'):
        proc = processes.python('-c', BURST, mode, str(sent), env=env)
        out[mode] = proc.communicate(timeout=60)[0].split()[-3:]
    assert out['limits'] == [str(DEPTH), str(sent - DEPTH), str(sent - 1)]
    assert out['default'] == ['5000', '0', '4999']     # why the profile exists
