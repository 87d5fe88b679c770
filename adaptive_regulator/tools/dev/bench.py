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
Benchmarks, one after another in one run: the latency figures are ratios to a bare echo.

    bench [--seconds S]      (make bench)
    bench --core             (3a and 5 only, no DDS)
    bench --profile          (py-spy profiles instead)
    bench --config FILE ...  (1-2, 3b and 4 with each file's arm, and 6)

1.-2. Real time at 1000, 500 and 250 Hz, the bare echo and the real loop taking
   turns at each rate: the plant node (realtime) against a process that
   answers each JointState with a Float64MultiArray naming its stamp (the same
   types, QoS and executor), then against the real controller.  Both are
   measured at the plant, each state paired with the command that names it
   (answers_ns): the round trip, and the missed periods (states answered after
   the next state went out, or never).
3. Controller compute per update: (a) the core step alone, hot and after 1 ms
   of sleep (as between the states of a 1 kHz loop), (b) the whole joint-state
   callback (decoding the raw message, the law, both publications).
4. The lockstep real-time factor at 1 ms steps, against the bare echo (the
   floor) and against the controller; the CPU time per step of each process.
With --config, each file's arm in turn (its regulator: and sim: sections) instead
of the paper's in stages 1-2, 3b and 4, which then also give, per stage, the
answer lag and the plant's cost per state split into its parts (the plant's own
counters); the other stages are left out, and a sixth is added:
6. The recorder's cost: it records demo's topics beside the controller, the plant
   in real time at 1 kHz; its share of a CPU, and the plant's missed periods.
5. Reference-simulation steps per second (law and plant each step, V after):
   the median of 5 runs; and the Monte-Carlo throughput (plant_steps_per_s) of the
   compiled two-link engine, beside the numpy regulator.step path in the same run;
   the iiwa's in the serial URDF engine, beside a bare PyBullet loop (bench_urdf.py).
"""

from contextlib import contextmanager
from functools import partial
import json
import os
from pathlib import Path
import platform
import subprocess
import sys
import tempfile
import time

import numba
import numpy as np
import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.logging import LoggingSeverity
from rclpy.parameter import Parameter
from rclpy.task import Future
from sim_bridge.sim_node import SimNode

from . import bench_profile
from .bench_urdf import urdf_rates
from ..lib.dds_run import RECORDED
from ..lib.processes import claim_domain, claim_fds, private_env, TRANSPORTS
from ..lib.runs import new_run_dir
from ..lib.scenario import find_config, load_scenario
from ..lib.signals import stops_cleanly
from ...batch import compiled as compiled_engine, two_link
from ...batch.convergence import steps_of
from ...batch.loop import reference_trace
from ...batch.simulate import simulate
from ...batch.workers import pool
from ...compiled.law import Regulator
from ...core.errors import ConfigError
from ...core.regulator import DixonRegulator
from ...nodes import topics
from ...nodes.arguments import domain_id, Parser, positive_float
from ...nodes.regulator_node import RegulatorNode

PARAMS = find_config('config/paper_two_link.yaml')
PERCENTILES = (50, 90, 99, 99.9)
RATES = (1000, 500, 250)    # [Hz] of the real-time runs; ros2_control loops run 100-1000 Hz
IDLE = 1e-3         # [s] sleep before each step of the cold core figure: as at 1 kHz
SECONDS = 10.0      # [s] default --seconds; the in-process stages scale with --seconds / this
ECHO = ['adaptive_regulator.tools.dev.bench_echo']
# The plant against the echo, which answers zero effort: without gravity the arm stays
# put (the iiwa's wrist, left to fall at 4 ms steps, spun past max_joint_speed).
ECHO_PLANT = {'gravity': 0.0}
CONTROLLER = ['adaptive_regulator.nodes.regulator_node']
STOP_GRACE = 3.0    # [s] for a peer to end on SIGTERM before SIGKILL
RECORDER = ['adaptive_regulator.nodes.recorder']
SAMPLE = (np.array([0.5, -0.5]), np.array([0.1, -0.2]), np.array([2.39, 0.86]))  # q, qdot, x


class TimedSim(SimNode):
    """The plant node, recording when each state goes out and when each command comes in."""

    def __init__(self, **kwargs):
        self.sent, self.arrived = [], []      # before SimNode publishes state 0
        super().__init__(**kwargs)

    def publish(self):
        """Publish as the plant does, then note the stamp and time of its joint state."""
        super().publish()
        self.sent.append((self.stepping.stamp_ns(), self.stepping.published_at))

    def on_command(self, msg):
        """Note the arrival time and the state named, then handle it as the plant does."""
        self.arrived.append((topics.answered_stamp(msg), time.monotonic()))
        super().on_command(msg)

    def reset_costs(self):
        """Start the plant's cost counters again (SimNode.step_costs)."""
        self.costs = dict.fromkeys(self.costs, 0)
        self.published_states = 0


def timed_sim(params=PARAMS, **overrides):
    """Return a TimedSim on parameter file ``params`` with parameter ``overrides``."""
    return TimedSim(cli_args=['--ros-args', '--params-file', params],
                    parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])


def spin_for(executor, node, seconds, until=None):
    """
    Spin ``executor`` (``node``'s, as spin_node spins it) for ``seconds`` or until ``until()``.

    ``until`` is polled at 100 Hz.  A stage keeps one executor for all its spins:
    a node moved to a new EventsExecutor can lose the event of a message that
    arrives meanwhile, and every later message is then taken one event late
    (docs/performance.md, "A message taken one event late").
    """
    done = Future()

    def check_until():
        if until and until() and not done.done():
            done.set_result(True)

    check = node.create_timer(0.01, check_until)
    executor.spin_until_future_complete(done, timeout_sec=seconds)
    node.destroy_timer(check)


@contextmanager
def stage_node(params=PARAMS, **overrides):
    """Yield (a TimedSim on ``params`` with ``overrides``, its EventsExecutor); destroy both."""
    node = timed_sim(params, **overrides)
    executor = EventsExecutor()
    executor.add_node(node)
    try:
        yield node, executor
    finally:
        executor.shutdown()
        node.destroy_node()


@contextmanager
def peer_process(peer, env, params=PARAMS, *ros_args):
    """Run ``python -m *peer`` on ``params`` (and ``ros_args``) for the duration of the block."""
    with module_process([*peer, '--ros-args', '--params-file', params, *ros_args],
                        env) as process:
        yield process


@contextmanager
def module_process(args, env):
    """Run ``python -m *args`` for the duration of the block, its output discarded."""
    process = subprocess.Popen([sys.executable, '-m', *args], env=env,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                               pass_fds=claim_fds())
    try:
        yield process
    finally:
        process.terminate()
        try:
            process.wait(STOP_GRACE)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def cpu_seconds(pid):
    """Return the user + system CPU time of process ``pid`` so far [s] (Linux /proc)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rpartition(')')[2].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def pair_answers(sent, arrived):
    """
    Pair each state with its answer by the stamp it names; return (round trips [us], misses).

    ``sent``: (stamp [ns], time [s]) of each state, in order; ``arrived``:
    (stamp named or None, time [s]) of each command.  A state's answer is the first
    command naming its stamp, whenever it came (not the first command after it:
    a peer that falls behind answers an older state).  The last state has no
    deadline and is left out.  Returns the round trips of the states answered,
    and {'states', 'missed' (answered after the next state went out, or never),
    'unanswered', 'missed_share', 'answer_lag_max' (the most states that went out
    after a state before its answer came), 'late_share' (of the answers, those
    that came after the next state)}.
    """
    stamps, times = (np.array([s[i] for s in sent[:-1]]) for i in (0, 1))
    every = np.array([t for _, t in sent])
    deadline = np.array([t for _, t in sent[1:]])
    answer = np.full(len(stamps), np.inf)
    where = {stamp: i for i, stamp in enumerate(stamps)}
    for stamp, t in arrived:
        i = where.get(stamp)
        if i is not None and t < answer[i]:
            answer[i] = t
    answered = np.isfinite(answer)
    missed = int((answer >= deadline).sum())
    lags = np.searchsorted(every, answer[answered], side='right') - 1 - np.flatnonzero(answered)
    return (answer[answered] - times[answered]) * 1e6, {
        'states': len(stamps), 'missed': missed, 'unanswered': int((~answered).sum()),
        'missed_share': missed / max(1, len(stamps)), 'answer_lag_max': int(lags.max(initial=0)),
        'late_share': float((lags > 0).sum() / max(1, lags.size))}


def round_trips(peer, seconds, env, rate, params=PARAMS, costs=None):
    """
    Run the plant in real time at ``rate`` [Hz] against a peer process; see pair_answers.

    ``costs`` (a dict) gets the plant's cost per state of each part [us] over the run.
    """
    with peer_process(peer, env, params), \
            stage_node(params, mode='realtime', time_step=1.0 / rate, pose_rate=float(rate),
                       **plant_overrides(peer)) as (node, executor):
        return measured_run(node, executor, seconds, costs)


def plant_overrides(peer):
    """Return the plant's parameter overrides against ``peer`` (ECHO_PLANT for the echo)."""
    return ECHO_PLANT if peer == ECHO else {}


def measured_run(node, executor, seconds, costs=None):
    """Spin a real-time stage's plant for ``seconds`` after 100 answers; see round_trips."""
    # The physics failed (no duration is set here), or a joint passed its velocity limit.
    stopped = lambda: node.finished.done() or bool(node.protective_stop)     # noqa: E731
    spin_for(executor, node, 60.0, until=lambda: len(node.arrived) > 100 or stopped())
    sent0, arrived0 = len(node.sent), len(node.arrived)
    node.reset_costs()
    spin_for(executor, node, seconds, until=stopped)
    check_plant(node)
    if len(node.arrived) == arrived0:
        raise RuntimeError('the plant got no answer from its peer in the measured run')
    if costs is not None:
        costs.update(node.step_costs())
    return pair_answers(node.sent[sent0:], node.arrived[arrived0:])


class PlantStopped(RuntimeError):
    """A stage's plant stopped at simulated time ``t`` [s]: its physics failed, or a stop."""

    def __init__(self, t, why):
        super().__init__(f'the plant stopped at t = {t:.3f} s: {why} (its log above)')
        self.t, self.why = t, why


def check_plant(node):
    """Raise PlantStopped if a stage's plant stopped: failed physics or a protective stop."""
    if node.exit_code:
        raise PlantStopped(node.k * node.dt, 'its simulation diverged')
    if node.protective_stop:
        raise PlantStopped(node.k * node.dt, f'a protective stop ({node.protective_stop})')


def recorder_cost(seconds, env, params, rate=RATES[0]):
    """
    Return the recorder's CPU share and the plant's misses while it records the loop.

    The plant runs in real time at ``rate`` [Hz] against the controller (with every
    update's ~/state record, as demo runs it), holding the arm until the recorder
    has matched /joint_states too; the recorder records demo's topics into a
    temporary bag.  'cpu_share' is its user + system CPU time over the wall time
    (1.0: one core).
    """
    topics_ = [f'{t}:{m}' if m else t for t, m in RECORDED.items()]
    with tempfile.TemporaryDirectory() as folder, \
            module_process([*RECORDER, '-o', str(Path(folder) / 'bag'), '--storage', 'mcap',
                            *topics_], env) as recorder, \
            peer_process(CONTROLLER, env, params, '-p', 'state_rate:=0.0'), \
            stage_node(params, mode='realtime', time_step=1.0 / rate, pose_rate=float(rate),
                       wait_for_subscribers=2) as (node, executor):
        spin_for(executor, node, 60.0, until=lambda: len(node.arrived) > 100)
        cpu0, t0 = cpu_seconds(recorder.pid), time.monotonic()
        _, misses = measured_run(node, executor, seconds)       # started: measures at once
        share = (cpu_seconds(recorder.pid) - cpu0) / (time.monotonic() - t0)
    return {'rate_hz': rate, 'cpu_share': share, **misses}


def latency_figures(rtt, misses):
    """Return the percentile figures of round trips ``rtt`` [us] and the misses."""
    figures = {f'rtt_p{p:g}_us'.replace('.', '_'): float(np.percentile(rtt, p))
               for p in PERCENTILES}
    figures.update(rtt_max_us=float(rtt.max()), samples=int(rtt.size), **misses)
    return figures


def core_times(updates=20000, idle=0.0, regulator=Regulator):
    """
    Return per-update times [us] of the law's step alone (one sample).

    ``regulator`` is the compiled law the controller node runs, or the NumPy reference
    (DixonRegulator) as the baseline.  With ``idle`` [s] the process sleeps that long
    before each timed step, as a node waits between messages (on the test VM such a step
    is 2-4 times slower).
    """
    setup = load_scenario(PARAMS)
    config, est = setup.config, setup.estimates
    reg = regulator(config, est)
    q, qdot, x = SAMPLE
    core = np.empty(updates)
    for i in range(updates):
        if idle:
            time.sleep(idle)
        start = time.perf_counter()
        reg.step(q, qdot, x, 0.001)
        core[i] = time.perf_counter() - start
    return core * 1e6


def callback_times(updates=20000, params=PARAMS):
    """
    Return per-update times [us] of the whole joint-state callback, from the raw message.

    Each state is preceded by a fresh pose through the pose subscription's own callback
    (not timed), as the plant publishes them.  The paper arm's state is SAMPLE; another
    arm's is its initial state at rest, its pose the setpoint.
    """
    q, qdot, x = SAMPLE
    names = ['joint1', 'joint2']
    if params != PARAMS:
        setup = load_scenario(params)
        q, qdot, x, names = setup.q0, 0.0 * setup.q0, setup.config.setpoint, setup.joints
    x = np.pad(x, (0, 3 - len(x)))
    node = RegulatorNode(cli_args=['--ros-args', '--params-file', params])
    node.get_logger().set_level(LoggingSeverity.WARN)    # no progress lines from fake data
    on_raw, on_pose = node.joint_state_subscription.callback, node.pose_subscription.callback
    types = topics.TYPESTORE.types
    header, time_ = types['std_msgs/msg/Header'], types['builtin_interfaces/msg/Time']
    state, pose_type = types['sensor_msgs/msg/JointState'], types['geometry_msgs/msg/PoseStamped']
    point, quat = types['geometry_msgs/msg/Point'], types['geometry_msgs/msg/Quaternion']
    frame = node.get_parameter('task_frame').value
    callback = np.empty(updates)
    for i in range(updates):
        stamp = time_(sec=i // 1000, nanosec=i % 1000 * 1_000_000)
        pose = pose_type(header=header(stamp=stamp, frame_id=frame), pose=types[
            'geometry_msgs/msg/Pose'](position=point(x=x[0], y=x[1], z=x[2]),
                                      orientation=quat(x=0.0, y=0.0, z=0.0, w=1.0)))
        on_pose(topics.TYPESTORE.serialize_cdr(pose, 'geometry_msgs/msg/PoseStamped'))
        msg = state(header=header(stamp=stamp, frame_id=''), name=names,
                    position=q, velocity=qdot, effort=np.zeros(0))
        raw = topics.TYPESTORE.serialize_cdr(msg, 'sensor_msgs/msg/JointState')
        start = time.perf_counter()
        on_raw(raw)
        callback[i] = time.perf_counter() - start
    node.destroy_node()
    return callback * 1e6


def lockstep(peer, seconds, env, params=PARAMS, costs=None):
    """
    Run the lockstep plant against a peer process; return its real-time factor and costs.

    The CPU time of each process over the run, per step, shows how the wall time
    of a step divides: the plant and its peer take turns.  ``costs``: as in round_trips.
    """
    with peer_process(peer, env, params) as process, \
            stage_node(params, mode='lockstep', duration=seconds + 1.0,
                       **plant_overrides(peer)) as (node, executor):
        spin_for(executor, node, 30.0, until=lambda: node.k > 0)
        node.reset_costs()
        k0, timeouts0, t0 = node.k, node.stepping.lockstep_timeouts, time.monotonic()
        cpu0 = time.process_time(), cpu_seconds(process.pid)
        # Bounded: a peer that stalls (lockstep_timeout on every step) ends with its figures.
        spin_for(executor, node, 3 * seconds + 30.0,
                 until=lambda: node.k - k0 >= round(seconds / node.dt))
        wall, steps = time.monotonic() - t0, node.k - k0
        check_plant(node)
        plant_cpu = time.process_time() - cpu0[0]
        peer_cpu = cpu_seconds(process.pid) - cpu0[1]
        figures = {'rtf': steps * node.dt / wall,
                   'timeouts': node.stepping.lockstep_timeouts - timeouts0,
                   'wall_us_per_step': wall / steps * 1e6,
                   'plant_cpu_us_per_step': plant_cpu / steps * 1e6,
                   'peer_cpu_us_per_step': peer_cpu / steps * 1e6}
        if costs is not None:
            costs.update(node.step_costs())
    return figures


def reference_rate(seconds=5.0, repeats=5):
    """Return the median reference-simulation steps per second over ``repeats`` runs."""
    setup = load_scenario(PARAMS)
    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        trace = reference_trace(setup, seconds)
        rates.append(len(trace['t']) / (time.perf_counter() - start))
    return float(np.median(rates))


def run(seconds, domain, controller=CONTROLLER, transport=TRANSPORTS[0]):
    """
    Run all five benchmarks on ROS_DOMAIN_ID ``domain``; return the bench.json dictionary.

    ``controller`` is the peer of the loop and lockstep figures, as ``python -m`` arguments;
    ``transport`` the DDS transport of every process (processes.private_env).
    """
    env = private_env(domain, transport)
    os.environ.update(env)          # the in-process plant is configured as the plant process
    rclpy.init()
    try:
        realtime = realtime_stages(seconds, env, controller, '1-2/5')
        echo, loop = realtime[str(RATES[0])]['echo'], realtime[str(RATES[0])]['loop']
        print('3/5 controller compute ...', flush=True)
        scale = seconds / SECONDS
        core, callback = core_times(_count(20000, scale)), callback_times(_count(20000, scale))
        after_idle = core_times(_count(2000, scale), idle=IDLE)
        steps = lockstep_stages(seconds, env, controller, '4/5')
    finally:
        rclpy.try_shutdown()
    print('5/5 reference simulation ...', flush=True)
    for key in ('rtt_p50_us', 'rtt_p99_us'):
        loop[key.replace('rtt', 'ratio').replace('_us', '')] = loop[key] / echo[key]
    return {**core_figures(core, scale), 'echo': echo, 'loop': loop,
            'core_compute_after_idle_p50_us': float(np.percentile(after_idle, 50)),
            **percentiles('callback', callback), 'realtime': realtime,
            'lockstep_rtf': steps['controller']['rtf'], 'lockstep': steps,
            'lockstep_ratio_to_echo': steps['controller']['rtf'] / steps['echo']['rtf']}


def realtime_stages(seconds, env, controller, label, params=PARAMS, diverging=False):
    """
    Return {rate: {'echo', 'loop': latency_figures}} of the real-time runs on ``params``.

    Each stage's figures hold the plant's cost per state of each part [us], 'plant_cost_us'.
    With ``diverging`` a stage whose plant stopped is {'stopped_at_s': t, 'stopped': why}
    (an arm's gains can be unstable at the slower rates), else it raises PlantStopped.
    """
    realtime = {}
    for rate in RATES:
        realtime[str(rate)] = {}
        for name, peer in (('echo', ECHO), ('loop', controller)):
            print(f'{label} {"bare echo" if name == "echo" else "real loop"}, {seconds} s '
                  f'at {rate} Hz ...', flush=True)
            costs = {}
            try:
                figures = latency_figures(*round_trips(peer, seconds, env, rate, params,
                                                       costs))
            except PlantStopped as err:
                if not diverging:
                    raise
                realtime[str(rate)][name] = {'stopped_at_s': err.t, 'stopped': err.why}
                continue
            realtime[str(rate)][name] = dict(figures, plant_cost_us=costs)
    return realtime


def lockstep_stages(seconds, env, controller, label, params=PARAMS):
    """Return {'echo', 'controller': lockstep figures, with 'plant_cost_us'} on ``params``."""
    print(f'{label} lockstep against the echo, then the controller, {seconds} s simulated '
          'each ...', flush=True)
    steps = {}
    for name, peer in (('echo', ECHO), ('controller', controller)):
        costs = {}
        steps[name] = dict(lockstep(peer, seconds, env, params, costs), plant_cost_us=costs)
    return steps


def percentiles(name, times):
    """Return {name_p50_us, name_p99_us} of ``times`` [us]."""
    return {f'{name}_p{p}_us': float(np.percentile(times, p)) for p in (50, 99)}


def run_arms(configs, seconds, domain, controller=CONTROLLER, transport=TRANSPORTS[0]):
    """
    Run stages 1-2, 3b, 4 and 6 with each parameter file's arm; return bench.json's dict.

    As run(), on ROS_DOMAIN_ID ``domain``; {'arms': {file: figures}} beside the machine.
    """
    env = private_env(domain, transport)
    os.environ.update(env)          # the in-process plant is configured as the plant process
    arms = {}
    rclpy.init()
    try:
        for config in configs:
            params = find_config(config)
            print(f'{config}:', flush=True)
            realtime = realtime_stages(seconds, env, controller, '1-2/6', params,
                                       diverging=True)
            print('3/6 controller callback ...', flush=True)
            callback = callback_times(_count(20000, seconds / SECONDS), params)
            steps = lockstep_stages(seconds, env, controller, '4/6', params)
            print(f'6/6 the recorder, {seconds} s at {RATES[0]} Hz ...', flush=True)
            arms[config] = {'realtime': realtime, 'lockstep': steps,
                            **percentiles('callback', callback),
                            'recorder': recorder_cost(seconds, env, params)}
    finally:
        rclpy.try_shutdown()
    return {'machine': machine(), 'arms': arms}


def arms_table(result):
    """Return the Markdown tables of a ``bench --config`` result, one section per arm."""
    rows = []
    for config, arm in result['arms'].items():
        stages = [(f'{rate} Hz, {name}', fig) for rate, peers in arm['realtime'].items()
                  for name, fig in peers.items()]
        stopped = [(stage, fig) for stage, fig in stages if 'stopped_at_s' in fig]
        stages = [(stage, fig) for stage, fig in stages if 'stopped_at_s' not in fig]
        rows += [f'### {config}', '',
                 '| real time | missed periods | round trip p50 / p99 [us] | answer lag max '
                 '[steps] | late answers | plant cost / state [us] |',
                 '|---|---|---|---|---|---|']
        rows += [f'| {stage} | {fig["missed_share"]:.2%} ({fig["missed"]} of {fig["states"]}) '
                 f'| {fig["rtt_p50_us"]:.0f} / {fig["rtt_p99_us"]:.0f} | '
                 f'{fig["answer_lag_max"]} | {fig["late_share"]:.2%} | '
                 f'{sum(fig["plant_cost_us"].values()):.1f} |' for stage, fig in stages]
        rows += [f'| {stage} | the plant stopped at t = {fig["stopped_at_s"]:.3f} s: '
                 f'{fig["stopped"]} | | | | |' for stage, fig in stopped]
        steps = arm['lockstep']
        rows += ['', '| lockstep against | real-time factor | wall / step [us] | plant CPU / '
                 'step [us] | peer CPU / step [us] | timeouts |', '|---|---|---|---|---|---|']
        rows += [f'| {name} | {fig["rtf"]:.2f} | {fig["wall_us_per_step"]:.0f} | '
                 f'{fig["plant_cpu_us_per_step"]:.0f} | {fig["peer_cpu_us_per_step"]:.0f} | '
                 f'{fig["timeouts"]} |' for name, fig in steps.items()]
        stages += [(f'lockstep, {name}', fig) for name, fig in steps.items()]
        parts = list(stages[0][1]['plant_cost_us'])
        rows += ['', '| plant cost per state [us] | ' + ' | '.join(parts) + ' |',
                 '|---|' + '---|' * len(parts)]
        rows += [f'| {stage} | ' + ' | '.join(
            f'{fig["plant_cost_us"][part]:.1f}' for part in parts) + ' |'
            for stage, fig in stages]
        recorder = arm['recorder']
        rows += ['', '| figure | value |', '|---|---|',
                 f'| controller callback p50 / p99 [us] | {arm["callback_p50_us"]:.1f} / '
                 f'{arm["callback_p99_us"]:.1f} |',
                 f'| recorder at {recorder["rate_hz"]} Hz: CPU share of one core | '
                 f'{recorder["cpu_share"]:.1%} |',
                 f'| recorder at {recorder["rate_hz"]} Hz: missed periods of the loop | '
                 f'{recorder["missed_share"]:.2%} ({recorder["missed"]} of '
                 f'{recorder["states"]}) |', '']
    return '\n'.join(rows)


def _count(default, scale):
    """Return ``default`` scaled by ``scale``, at least 100 (a p99 needs as many)."""
    return max(100, int(default * scale))


def core_figures(core, scale=1.0):
    """
    Return the machine, the core step times ``core`` [us] and the simulation rates.

    ``scale`` (--seconds / SECONDS) scales the simulated seconds and plants of the rates.
    """
    return {'machine': machine(),
            'core_compute_p50_us': float(np.percentile(core, 50)),
            'core_compute_p99_us': float(np.percentile(core, 99)),
            'core_numpy_p50_us': float(np.percentile(
                core_times(_count(2000, scale), regulator=DixonRegulator), 50)),
            'reference_steps_per_s': reference_rate(5.0 * scale),
            **montecarlo_rates(_count(20000, scale), numpy_plants=_count(5000, scale)),
            **urdf_rates(plants=max(8, int(64 * scale)))}


def machine():
    """Return the machine's CPUs, processor, Python and load, as bench.json records them."""
    return {'cpus': os.cpu_count(), 'processor': platform.processor(),
            'python': platform.python_version(), 'load_1min': os.getloadavg()[0]}


def montecarlo_rates(plants=20000, seconds=1.0, numpy_plants=5000, numpy_seconds=0.2):
    """
    Return the Monte-Carlo throughput of the compiled engine and, as the baseline, numpy.

    Both run the paper's two-link arm on plants drawn as `montecarlo` draws them (friction
    on, seed 0) in this process; the engine's warm-up (compile or cache load) is timed
    apart and left out of plant_steps_per_s (docs/performance.md).
    """
    setup = load_scenario(PARAMS)
    config, dt = setup.config.with_setpoint(two_link.SETPOINT), setup.dt
    draw = two_link.draw(config, setup.plant.link_masses, plants, np.random.default_rng(0))[0]
    warm = compiled_engine.warm_up()
    steps = steps_of(seconds, dt)
    start = time.perf_counter()
    simulate(config, draw, dt, steps, 'compiled')
    compiled = plants * steps / (time.perf_counter() - start)
    with pool() as executor:            # the path of montecarlo and tune: local workers
        simulate(config, draw, dt, 2, 'compiled', executor)     # start them
        start = time.perf_counter()
        simulate(config, draw, dt, steps, 'compiled', executor)
        workers = plants * steps / (time.perf_counter() - start)
    steps = steps_of(numpy_seconds, dt)
    start = time.perf_counter()
    simulate(config, draw.take(slice(0, numpy_plants)), dt, steps, 'numpy')
    baseline = numpy_plants * steps / (time.perf_counter() - start)
    return {'plant_steps_per_s': compiled, 'plant_steps_per_s_workers': workers,
            'plant_steps_per_s_numpy': baseline,
            'engine_warm_up_s': warm, 'engine_threads': numba.get_num_threads()}


def table(result):
    """Return the Markdown table of a bench result (of a --core result: its two rows)."""
    full = 'echo' in result
    rows = []
    if full:
        echo, loop = result['echo'], result['loop']
        keys = ('rtt_p50_us', 'rtt_p90_us', 'rtt_p99_us', 'rtt_p99_9_us', 'rtt_max_us')
        rows += ['| round trip [us] | p50 | p90 | p99 | p99.9 | max |',
                 '|---|---|---|---|---|---|']
        rows += [f'| {name} | ' + ' | '.join(f'{fig[k]:.0f}' for k in keys) + ' |'
                 for name, fig in (('bare echo', echo), ('real loop', loop))]
        rows += [f'| loop / echo | {loop["ratio_p50"]:.2f} | | {loop["ratio_p99"]:.2f} | | |', '']
        rates = result['realtime']
        rows += ['| missed periods, loop / echo | ' + ' | '.join(f'{r} Hz' for r in rates) + ' |',
                 '|---|' + '---|' * len(rates)]
        rows += [f'| {what} | ' + ' | '.join(
            f'{fmt(rates[r]["loop"])} / {fmt(rates[r]["echo"])}' for r in rates) + ' |'
            for what, fmt in (('share of states', lambda f: f'{f["missed_share"]:.2%}'),
                              ('missed of states', lambda f: f'{f["missed"]} of {f["states"]}'),
                              ('round trip p50 [us]', lambda f: f'{f["rtt_p50_us"]:.0f}'),
                              ('round trip p99 [us]', lambda f: f'{f["rtt_p99_us"]:.0f}'))]
        rows.append('')
        rows += ['| lockstep at 1 ms against | real-time factor | wall / step [us] | '
                 'plant CPU / step [us] | peer CPU / step [us] | timeouts |',
                 '|---|---|---|---|---|---|']
        rows += [f'| {name} | {fig["rtf"]:.2f} | {fig["wall_us_per_step"]:.0f} | '
                 f'{fig["plant_cpu_us_per_step"]:.0f} | {fig["peer_cpu_us_per_step"]:.0f} | '
                 f'{fig["timeouts"]} |'
                 for name, fig in (('bare echo', result['lockstep']['echo']),
                                   ('controller', result['lockstep']['controller']))]
        rows.append('')
    rows += ['| figure | value |', '|---|---|',
             f'| core compute p50 / p99 [us] (compiled law) | '
             f'{result["core_compute_p50_us"]:.1f} / {result["core_compute_p99_us"]:.1f} |',
             f'| core compute p50 [us], the NumPy reference | '
             f'{result["core_numpy_p50_us"]:.1f} |']
    if full:
        rows += [f'| core compute p50 after {IDLE * 1e3:g} ms idle [us] | '
                 f'{result["core_compute_after_idle_p50_us"]:.1f} |',
                 f'| whole callback p50 / p99 [us] | {result["callback_p50_us"]:.1f} / '
                 f'{result["callback_p99_us"]:.1f} |',
                 f'| lockstep real-time factor (1 ms steps) | {result["lockstep_rtf"]:.2f} |',
                 f'| lockstep, controller / echo | {result["lockstep_ratio_to_echo"]:.2f} |']
    rows.append(f'| reference simulation [steps/s] | {result["reference_steps_per_s"]:.0f} |')
    rows.append(f'| Monte-Carlo, compiled engine [plant-steps/s] | '
                f'{result["plant_steps_per_s"]:.3g} ({result["engine_threads"]} threads; '
                f'warm-up {result["engine_warm_up_s"]:.1f} s) |')
    rows.append(f'| Monte-Carlo, compiled engine on local workers [plant-steps/s] | '
                f'{result["plant_steps_per_s_workers"]:.3g} |')
    rows.append(f'| Monte-Carlo, numpy regulator.step [plant-steps/s] | '
                f'{result["plant_steps_per_s_numpy"]:.3g} |')
    rows.append(f'| iiwa, serial engine / bare PyBullet loop [plant-steps/s] | '
                f'{result["urdf_plant_steps_per_s"]:.3g} / '
                f'{result["urdf_bare_pybullet_plant_steps_per_s"]:.3g} |')
    return '\n'.join(rows)


@stops_cleanly
def main(argv=None):
    """Run the benchmarks; return the exit code."""
    argv = sys.argv[1:] if argv is None else argv
    parser = Parser(prog='bench',
                    description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--seconds', type=positive_float, default=SECONDS,
                        help='length of each latency and lockstep run [s]; the in-process '
                        'stages scale with it (%(default)s: 20 000 timed updates, 5 s per '
                        'reference run, 20 000 Monte-Carlo plants)')
    parser.add_argument('--domain-id', type=domain_id,
                        help='ROS_DOMAIN_ID to use (default: one that no other demo, bench '
                        'or test run here has claimed)')
    parser.add_argument('--controller', default=CONTROLLER[0], metavar='MODULE',
                        help='the controller of the loop and lockstep figures, run as '
                        '"python -m MODULE --ros-args --params-file ..." (default: %(default)s)')
    parser.add_argument('--transport', choices=TRANSPORTS, default=TRANSPORTS[0],
                        help='DDS transport: UDPv4 on 127.0.0.1 alone (%(default)s, as demo '
                        "runs), or rmw_fastrtps's shared memory and UDPv4 on localhost "
                        '(docs/nodes.md, "A publish that blocks")')
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument('--core', action='store_true',
                      help='only the figures without DDS, in seconds: core_compute_p50_us, '
                      'core_compute_p99_us (3a), reference_steps_per_s and plant_steps_per_s (5), '
                      'the iiwa in the serial engine and a bare PyBullet loop')
    mode.add_argument('--profile', action='store_true',
                      help='instead of the figures, py-spy profiles of the plant and the '
                      'controller in lockstep for --seconds (whole seconds): profile.json, '
                      'profile.png and collapsed stacks')
    mode.add_argument('--config', nargs='+', metavar='FILE',
                      help="stages 1-2, 3b and 4 with each file's arm (its regulator: and "
                      "sim: sections) instead of the paper's, with the answer lag and the "
                      "plant's cost per state split into its parts, and the recorder's cost "
                      'at 1 kHz (no stage 3a or 5)')
    args = parser.parse_args(argv)
    try:
        for config in args.config or ():
            load_scenario(config)       # a bad file fails here, before any stage
    except ConfigError as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    if args.domain_id is None:
        args.domain_id, _claim = claim_domain()     # held until this process exits
    if args.profile:
        try:
            spy = bench_profile.py_spy()      # before any run folder exists
        except RuntimeError as err:
            parser.error(str(err))
        folder = new_run_dir('profile')
        try:
            figures = bench_profile.profile(spy, PARAMS, max(1, round(args.seconds)), folder,
                                            args.domain_id)
        except RuntimeError as err:
            print(f'error: {err}', file=sys.stderr)
            return 1
        (folder / 'profile.json').write_text(json.dumps(figures, indent=2) + '\n')
        print(bench_profile.table(figures))
        print(f'wrote {folder.resolve() / "profile.png"}')
        return 0
    folder = new_run_dir('bench')
    scale = args.seconds / SECONDS
    if args.core:
        result = core_figures(core_times(_count(20000, scale)), scale)
    else:
        stages = partial(run_arms, args.config) if args.config else run
        try:
            result = dict(stages(args.seconds, args.domain_id, [args.controller],
                                 args.transport), transport=args.transport)
        except RuntimeError as err:
            print(f'error: {err}', file=sys.stderr)
            return 1
    (folder / 'bench.json').write_text(json.dumps(result, indent=2) + '\n')
    text = arms_table(result) if args.config else table(result)
    (folder / 'bench.md').write_text(text + '\n')
    print(text)
    print(f'wrote {folder.resolve() / "bench.json"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
