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
The live view (`view`) against a real Foxglove WebSocket client, and the layout.

One demo run without the view and one with it: a client that reads everything,
one that drops its connection mid-run and one that never reads.  What the reader
got, decoded by mcap-ros2-support, is what the bag of the same run holds; the
loop's trace is the run without the view's, sample by sample (lockstep).
"""

import contextlib
import json
import os
from pathlib import Path
import re
import socket
import struct
import subprocess
import sys
import threading
import time
import types

from adaptive_regulator.core.models import build_model
from adaptive_regulator.nodes import topics
from adaptive_regulator.params.build import urdf_file
from adaptive_regulator.params.schema import defaults, PLANT_PARAMS
from adaptive_regulator.tools.lib.bag_trace import load_trace
from adaptive_regulator.tools.lib.dds_run import RECORDED, run_demo, VIEW
from adaptive_regulator.tools.lib.live_view import BOXES, Frames, SERVED, TF
from adaptive_regulator.tools.lib.processes import claim_domain, private_env
from adaptive_regulator.tools.lib.run_figures import summarize
from adaptive_regulator.tools.lib.scenario import load_scenario
from mcap.reader import make_reader
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect
import yaml

BASE = 'config/paper_two_link.yaml'
DURATION = 3.0      # [s] simulated, each run
LAYOUT = Path(__file__).resolve().parents[1] / 'config' / 'foxglove_layout.json'
# foxglove-sdk 0.30 speaks the protocol's current name only; the app offers both.
SUBPROTOCOLS = ['foxglove.sdk.v1', 'foxglove.websocket.v1']
MESSAGE_DATA = 0x01     # the server's binary opcode of a message
QUIT_AFTER = 500        # messages the quitter reads before it drops its connection: mid-run
SCRIPT_TOPICS = '/studio_script/'   # the outputs of the layout's user scripts
MONITOR_RATE = defaults(PLANT_PARAMS)['monitor_rate']    # [Hz of stamps] the view's 1 kHz copies


def free_port():
    """Return a TCP port that is free on 127.0.0.1 now."""
    with socket.socket() as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


class Client:
    """A Foxglove WebSocket client: the handshake, the channels, subscribe to all, read."""

    def __init__(self, stack, port, deadline, receive_buffer=None):
        """
        Connect once the server accepts, read serverInfo and the advertised channels.

        The connection is closed with ``stack`` (a contextlib.ExitStack).

        ``receive_buffer`` [bytes] shrinks the socket's buffer (set before connecting),
        so that a client that stops reading fills it within a few messages.
        """
        while True:
            sock = socket.socket()
            if receive_buffer:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, receive_buffer)
            try:
                sock.connect(('127.0.0.1', port))
                break
            except ConnectionRefusedError:
                sock.close()
                assert time.monotonic() < deadline, f'nothing serves on port {port}'
                time.sleep(0.05)
        self.ws = stack.enter_context(connect(
            f'ws://127.0.0.1:{port}', sock=sock, subprotocols=SUBPROTOCOLS,
            max_queue=1 if receive_buffer else 16, open_timeout=30))
        assert self.ws.subprotocol == SUBPROTOCOLS[0]
        self.info, self.channels = None, {}     # channel id: advertised channel
        while self.info is None or set(SERVED) - {c['topic'] for c in self.channels.values()}:
            message = json.loads(self.ws.recv(timeout=30))
            if message['op'] == 'serverInfo':
                self.info = message
            elif message['op'] == 'advertise':
                self.channels.update({c['id']: c for c in message['channels']})
        self.messages = []      # (topic, log time [ns], payload)

    def subscribe_all(self):
        """Subscribe to every channel, subscription id = channel id."""
        self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
            {'id': cid, 'channelId': cid} for cid in self.channels]}))

    def read(self, count=None):
        """Keep the message frames until the server closes (or ``count`` of them)."""
        try:
            for frame in self.ws:
                if isinstance(frame, bytes) and frame[0] == MESSAGE_DATA:
                    sub, log_time = struct.unpack_from('<IQ', frame, 1)
                    self.messages.append((self.channels[sub]['topic'], log_time, frame[13:]))
                    if count is not None and len(self.messages) >= count:
                        return
        except ConnectionClosed:
            pass

    def drop(self):
        """Drop the TCP connection without a closing handshake."""
        self.ws.socket.shutdown(socket.SHUT_RDWR)
        self.ws.socket.close()

    def decoders(self):
        """Return {topic: decode(payload)}: mcap-ros2-support for ros2msg, json for json."""
        out = {}
        for cid, channel in self.channels.items():
            if channel['encoding'] == 'json':
                out[channel['topic']] = json.loads
            else:
                assert (channel['encoding'], channel['schemaEncoding']) == ('cdr', 'ros2msg')
                out[channel['topic']] = DecoderFactory().decoder_for('cdr', Schema(
                    id=cid, name=channel['schemaName'], encoding='ros2msg',
                    data=channel['schema'].encode()))
        return out


def bag_messages(bag):
    """Return {topic: [decoded message, ...]} of the bag, read by mcap-ros2-support."""
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    out = {}
    with open(bag / info['relative_file_paths'][0], 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, _, decoded in reader.iter_decoded_messages():
            out.setdefault(channel.topic, []).append(decoded)
    return out


def plain(value):
    """Return a decoded message as nested dicts and lists (the decoder's classes have no ==)."""
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    fields = getattr(value, '__slots__', None) or getattr(value, '__dict__', None)
    if fields is None or isinstance(value, (str, bytes)):
        return value
    return {name: plain(getattr(value, name)) for name in fields}


def key(topic, message):
    """Return what names one message of ``topic`` in a run: its stamp, or the stamp it answers."""
    if topic == topics.STATE:
        return message.data[0]
    if topic == topics.COMMANDS:
        return message.layout.dim[0].label
    if topic in (topics.MARKERS, topics.PLANT_MARKERS):
        return tuple((m.ns, m.id, m.header.stamp.sec, m.header.stamp.nanosec)
                     for m in message.markers)
    if topic == topics.ROBOT_DESCRIPTION:
        return message.data
    return message.header.stamp.sec, message.header.stamp.nanosec


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    """Run the demo without the view, then with it and three clients; return what they saw."""
    domain, lock = claim_domain()
    try:
        unviewed = run_demo([BASE], DURATION, tmp_path_factory.mktemp('plain'), domain,
                            timeout=60 + 10 * DURATION)
        port, result = free_port(), {}

        def demo():
            try:
                result['bag'] = run_demo([BASE], DURATION, tmp_path_factory.mktemp('viewed'),
                                         domain, timeout=60 + 10 * DURATION, view=port)
            except RuntimeError as err:
                result['error'] = err

        thread = threading.Thread(target=demo)
        thread.start()
        deadline = time.monotonic() + 60
        with contextlib.ExitStack() as stack:
            reader, quitter = Client(stack, port, deadline), Client(stack, port, deadline)
            staller = Client(stack, port, deadline, receive_buffer=4096)
            for client in (reader, quitter, staller):
                client.subscribe_all()
            threads = [threading.Thread(target=reader.read),
                       threading.Thread(target=quitter.read, args=(QUIT_AFTER,))]
            for each in threads:
                each.start()
            threads[1].join()
            quitter.drop()
            thread.join()
            threads[0].join(30)
    finally:
        lock.close()
    assert 'error' not in result, result.get('error')
    config, _, plant, *_ = load_scenario(BASE)
    return {'plain': unviewed, 'viewed': result['bag'], 'config': config, 'plant': plant,
            'reader': reader, 'quitter': quitter,
            'traces': [load_trace(bag, config, plant) for bag in (unviewed, result['bag'])]}


@pytest.mark.dds
def test_the_reader_gets_what_the_bag_holds(runs):
    """Every message the client decoded is in the same run's bag, value for value."""
    reader = runs['reader']
    assert reader.info['name'] == 'adaptive_regulator view'
    decode = reader.decoders()
    # A key can name several messages: the marker timer can fire twice on one joint
    # state while the measured pose or the estimates move (CI saw it at stamp 0).
    recorded = {}
    for topic, messages in bag_messages(runs['viewed']).items():
        if topic in SERVED:
            for m in messages:
                recorded.setdefault(topic, {}).setdefault(key(topic, m), []).append(plain(m))
    got = {}
    for topic, _, payload in reader.messages:
        got.setdefault(topic, []).append(decode[topic](payload))
    assert set(got) == set(SERVED) | {BOXES}
    for topic in set(SERVED) - {TF}:
        for message in got[topic]:
            assert plain(message) in recorded[topic][key(topic, message)], topic
    # The plant's monitor copies: one state per 1 / MONITOR_RATE s of stamps, few lost.
    stamps = np.array([topics.stamp_ns(m.header.stamp) for m in got[topics.JOINT_STATES]])
    assert len(stamps) >= 0.9 * DURATION * MONITOR_RATE
    assert np.all(stamps % round(1e9 / MONITOR_RATE) == 0), stamps
    assert got[BOXES][0] == {'phi_lower': runs['config'].phi_box.lower.tolist(),
                             'phi_upper': runs['config'].phi_box.upper.tolist(),
                             'phi_j_lower': runs['config'].phi_j_box.lower.tolist(),
                             'phi_j_upper': runs['config'].phi_j_box.upper.tolist()}


def origins(message):
    """Return {child frame: its origin in the root's parent frame} of one TFMessage."""
    local = {t.child_frame_id: (t.header.frame_id, t.transform) for t in message.transforms}

    def pose(frame):
        if frame not in local:
            return np.zeros(3), Rotation.identity()
        parent, tf = local[frame]
        offset, turn = pose(parent)
        r, v = tf.rotation, tf.translation
        turned = turn * Rotation.from_quat([r.x, r.y, r.z, r.w])
        return offset + turn.apply([v.x, v.y, v.z]), turned
    return {frame: pose(frame)[0] for frame in local}


@pytest.mark.dds
def test_the_frames_are_the_true_arm_at_the_joint_states(runs):
    """/tf puts each link frame where the plant's link lengths and q of the same stamp put it."""
    reader = runs['reader']
    decode = reader.decoders()
    states = {key(topics.JOINT_STATES, m): m for m in bag_messages(runs['viewed'])[
        topics.JOINT_STATES]}
    lengths = runs['plant'].link_lengths
    model = build_model('planar', len(lengths))
    frames = [decode[TF](payload) for topic, _, payload in reader.messages if topic == TF]
    assert len(frames) > 10
    for message in frames:
        assert {t.header.frame_id for t in message.transforms} == {'world', 'base', 'link1'}
        stamp = message.transforms[0].header.stamp
        state = states[stamp.sec, stamp.nanosec]
        points = model.chain_points(np.array(state.position), np.asarray(lengths))
        found = origins(message)
        for j in range(len(lengths)):
            np.testing.assert_allclose(found[f'link{j + 1}'][:2], points[j][:2], atol=1e-12)


def test_the_frames_of_a_urdf_arm_are_its_chain():
    """For the iiwa, the link frames of /tf are where UrdfArm.chain_points puts them."""
    model = load_scenario('config/kuka_iiwa.yaml').config.model
    frames = Frames(Path(urdf_file(model.urdf_path)).read_text(), 'world',
                    model.camera_rotation)
    rng = np.random.default_rng(1)
    for q in rng.uniform(-np.pi, np.pi, (5, model.n)):
        message = types.SimpleNamespace(transforms=[types.SimpleNamespace(
            child_frame_id=child, header=types.SimpleNamespace(frame_id=parent),
            transform=types.SimpleNamespace(
                translation=types.SimpleNamespace(x=v[0], y=v[1], z=v[2]),
                rotation=types.SimpleNamespace(**dict(zip('xyzw', r.as_quat())))))
            for parent, child, v, r in frames.transforms(dict(zip(model.joint_names, q)))])
        found = origins(message)
        points = model.chain_points(q, model.phi_j_values())
        for f, link in enumerate(model.link_names):
            np.testing.assert_allclose(found[link], points[f + 1], rtol=0, atol=1e-12)


@pytest.mark.dds
def test_clients_that_quit_or_stall_leave_the_loop_as_it_was(runs):
    """The run with the view and its three clients is the run without it, sample by sample."""
    assert len(runs['quitter'].messages) == QUIT_AFTER
    unviewed, viewed = runs['traces']
    for name in ('t', 'q', 'e', 'tau', 'phi_hat', 'phi_j_hat'):
        np.testing.assert_array_equal(viewed[name], unviewed[name], err_msg=name)
    first, second = (summarize(trace, runs['config']) for trace in runs['traces'])
    assert first == second


def layout_topics(layout):
    """Return every topic name the layout's panels and user scripts refer to."""
    text = json.dumps(layout['configById'])
    found = set(re.findall(r'"(/[A-Za-z_][\w/]*)(?:\.|")', text))
    for script in layout['userNodes'].values():
        inputs = re.search(r'inputs\s*=\s*\[([^\]]*)\]', script['sourceCode']).group(1)
        found |= set(re.findall(r'"(/[\w/]+)"', inputs))
    return found


@pytest.mark.dds
def test_the_layout_opens_the_demo_bag(runs):
    """Every topic the layout names is in a demo bag, or served by the view, or a script's."""
    layout = json.loads(LAYOUT.read_text())
    referenced = layout_topics(layout)
    recorded = set(bag_messages(runs['plain']))
    assert recorded == set(RECORDED)
    assert {topics.MARKERS, topics.PLANT_MARKERS, topics.STATE} <= referenced
    outputs = {script['sourceCode'].split('export const output = "')[1].split('"')[0]
               for script in layout['userNodes'].values()}
    assert all(o.startswith(SCRIPT_TOPICS) for o in outputs)
    assert referenced - recorded - outputs <= {TF, BOXES}, referenced - recorded - outputs


def test_a_taken_port_is_one_line_naming_the_fix():
    """The view exits with code 2 and one line when its port is taken."""
    domain, lock = claim_domain()
    with socket.socket() as taken, lock:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        port = taken.getsockname()[1]
        done = subprocess.run([sys.executable, '-m', *VIEW, '--port', str(port)],
                              env=private_env(domain), capture_output=True, text=True,
                              timeout=60)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and f'127.0.0.1:{port}' in lines[0] and '--port' in lines[0]


def said(proc, text, timeout):
    """Whether ``proc`` prints a line containing ``text`` within ``timeout`` s (its output)."""
    lines, found = [], threading.Event()

    def collect():
        for line in proc.stdout:
            lines.append(line)
            if text in line:
                found.set()
    threading.Thread(target=collect, daemon=True).start()
    return found.wait(timeout), lines


@pytest.mark.dds
def test_a_loop_without_copies_is_named_and_full_rate_reads_it(processes):
    """A plant with monitor_rate 0: the view's one line names why and the fix; --full-rate."""
    processes.python('-m', 'sim_bridge.sim_node', '--ros-args', '--params-file', BASE,
                     '-p', 'mode:=lockstep', '-p', 'monitor_rate:=0.0')   # state 0, 10 Hz
    plain = processes.python('-m', *VIEW, '--port', '0')
    port = free_port()
    processes.python('-m', *VIEW, '--port', str(port), '--full-rate')
    with contextlib.ExitStack() as stack:
        client = Client(stack, port, time.monotonic() + 60)
        client.subscribe_all()
        deadline = time.monotonic() + 30
        while topics.JOINT_STATES not in {topic for topic, *_ in client.messages}:
            assert time.monotonic() < deadline, 'no /joint_states through --full-rate'
            client.read(count=len(client.messages) + 1)
    ok, lines = said(plain, '/joint_states has a publisher but /monitor/joint_states none',
                     60)
    assert ok, ''.join(lines)
    assert 'set monitor_rate, or start view with --full-rate' in lines[-1]
    assert processes.stop(plain) == 0


PAIRS, SECONDS = 8, 8.0     # interleaved A/B pairs of the bench, simulated seconds each
# The bench's client niceness (default 0, as an app's): 10 measures the view alone.
CLIENT_NICE = int(os.environ.get('VIEW_BENCH_CLIENT_NICE', '0'))


def read_everything(port, nice):
    """Read every channel until the server closes, in a thread at ``nice``; return the client."""
    out = []

    def run():
        os.nice(nice)       # this thread and the client's own, which it starts (Linux)
        with contextlib.ExitStack() as stack:
            out.append(Client(stack, port, time.monotonic() + 60))
            out[0].subscribe_all()
            out[0].read()
    reader = threading.Thread(target=run)
    reader.start()
    reader.join()
    return out[0]


def real_time_factor(bag):
    """Return the run's lockstep real-time factor: joint-state time over the recorder's clock."""
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    stamps = []
    with open(bag / info['relative_file_paths'][0], 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, _, message, decoded in reader.iter_decoded_messages(topics=[topics.JOINT_STATES]):
            stamps.append((topics.stamp_ns(decoded.header.stamp), message.log_time))
    (sim0, wall0), (sim1, wall1) = stamps[0], stamps[-1]
    return (sim1 - sim0) / (wall1 - wall0)


@pytest.mark.stress
@pytest.mark.dds
def test_the_view_costs_the_lockstep_loop_under_5_percent(tmp_path):
    """
    The demo's lockstep real-time factor with the view and a reading client, and without.

    Interleaved pairs of demo runs (plant, controller and recorder as processes, as a
    user runs them), each run's factor from its bag: the median of the pairs' ratios
    must be 0.95 or more.
    """
    domain, lock = claim_domain()
    rows = []
    with lock:
        for pair in range(PAIRS):
            without = real_time_factor(run_demo([BASE], SECONDS, tmp_path / f'a{pair}', domain,
                                                timeout=60 + 10 * SECONDS))
            port, result = free_port(), {}
            thread = threading.Thread(target=lambda: result.update(bag=run_demo(
                [BASE], SECONDS, tmp_path / f'b{pair}', domain, timeout=60 + 10 * SECONDS,
                view=port)))
            thread.start()
            client = read_everything(port, CLIENT_NICE)
            thread.join()
            viewed = real_time_factor(result['bag'])
            rows.append((without, viewed, len(client.messages)))
            print(f'lockstep RTF without the view {without:.3f}, with it {viewed:.3f} (ratio '
                  f'{viewed / without:.3f}; the client got {rows[-1][2]} messages)', flush=True)
    ratios = [viewed / without for without, viewed, _ in rows]
    print(f'client nice {CLIENT_NICE}; ratio median {np.median(ratios):.3f}, quartiles '
          f'{np.percentile(ratios, 25):.3f} {np.percentile(ratios, 75):.3f} over {PAIRS} '
          'pairs; RTF medians without '
          f'{np.median([r[0] for r in rows]):.3f}, with {np.median([r[1] for r in rows]):.3f}; '
          f'load average {os.getloadavg()}', flush=True)
    assert all(got > SECONDS * MONITOR_RATE for *_, got in rows)
    assert np.median(ratios) >= 0.95
