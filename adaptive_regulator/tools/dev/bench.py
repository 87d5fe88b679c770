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
5. Reference-simulation steps per second (law and plant each step, V after):
   the median of 5 runs; and the Monte-Carlo throughput (plant_steps_per_s) of the
   compiled two-link engine, beside the numpy regulator.step path in the same run;
   the iiwa's in the serial URDF engine, beside a bare PyBullet loop (bench_urdf.py).
"""

from contextlib import contextmanager
import json
import os
from pathlib import Path
import platform
import subprocess
import sys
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
from ..lib.processes import claim_domain, claim_fds, private_env, TRANSPORTS
from ..lib.runs import new_run_dir
from ..lib.scenario import find_config, load_scenario
from ..lib.signals import stops_cleanly
from ...batch import compiled as compiled_engine, two_link
from ...batch.convergence import steps_of
from ...batch.loop import reference_trace
from ...batch.simulate import simulate
from ...batch.workers import pool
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
CONTROLLER = ['adaptive_regulator.nodes.regulator_node']
STOP_GRACE = 3.0    # [s] for a peer to end on SIGTERM before SIGKILL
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


def timed_sim(**overrides):
    """Return a TimedSim on the paper scenario with parameter ``overrides``."""
    return TimedSim(cli_args=['--ros-args', '--params-file', PARAMS],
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
def stage_node(**overrides):
    """Yield (a TimedSim with ``overrides``, its one EventsExecutor); destroy both after."""
    node = timed_sim(**overrides)
    executor = EventsExecutor()
    executor.add_node(node)
    try:
        yield node, executor
    finally:
        executor.shutdown()
        node.destroy_node()


@contextmanager
def peer_process(peer, env):
    """Run ``python -m *peer`` on the paper scenario for the duration of the block."""
    process = subprocess.Popen([sys.executable, '-m', *peer, '--ros-args', '--params-file',
                                PARAMS], env=env, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL, pass_fds=claim_fds())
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
    'unanswered', 'missed_share'}.
    """
    stamps, times = (np.array([s[i] for s in sent[:-1]]) for i in (0, 1))
    deadline = np.array([t for _, t in sent[1:]])
    answer = np.full(len(stamps), np.inf)
    where = {stamp: i for i, stamp in enumerate(stamps)}
    for stamp, t in arrived:
        i = where.get(stamp)
        if i is not None and t < answer[i]:
            answer[i] = t
    answered = np.isfinite(answer)
    missed = int((answer >= deadline).sum())
    return (answer[answered] - times[answered]) * 1e6, {
        'states': len(stamps), 'missed': missed, 'unanswered': int((~answered).sum()),
        'missed_share': missed / max(1, len(stamps))}


def round_trips(peer, seconds, env, rate):
    """Run the plant in real time at ``rate`` [Hz] against a peer process; see pair_answers."""
    with peer_process(peer, env), stage_node(mode='realtime', time_step=1.0 / rate,
                                             pose_rate=float(rate)) as (node, executor):
        spin_for(executor, node, 30.0, until=lambda: len(node.arrived) > 100)
        sent0, arrived0 = len(node.sent), len(node.arrived)
        spin_for(executor, node, seconds)
        sent, arrived = node.sent[sent0:], node.arrived[arrived0:]
    return pair_answers(sent, arrived)


def latency_figures(rtt, misses):
    """Return the percentile figures of round trips ``rtt`` [us] and the misses."""
    figures = {f'rtt_p{p:g}_us'.replace('.', '_'): float(np.percentile(rtt, p))
               for p in PERCENTILES}
    figures.update(rtt_max_us=float(rtt.max()), samples=int(rtt.size), **misses)
    return figures


def core_times(updates=20000, idle=0.0):
    """
    Return per-update times [us] of the core step alone (regulator step, one sample).

    With ``idle`` [s] the process sleeps that long before each timed step, as a
    node waits between messages (on the test VM such a step is 2-4 times slower).
    """
    setup = load_scenario(PARAMS)
    config, est = setup.config, setup.estimates
    reg = DixonRegulator(config, est)
    q, qdot, x = SAMPLE
    core = np.empty(updates)
    for i in range(updates):
        if idle:
            time.sleep(idle)
        start = time.perf_counter()
        reg.step(q, qdot, x, 0.001)
        core[i] = time.perf_counter() - start
    return core * 1e6


def callback_times(updates=20000):
    """
    Return per-update times [us] of the whole joint-state callback, from the raw message.

    Each state is preceded by a fresh pose through the pose subscription's own callback
    (not timed), as the plant publishes them.
    """
    q, qdot, x = SAMPLE
    node = RegulatorNode(cli_args=['--ros-args', '--params-file', PARAMS])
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
            'geometry_msgs/msg/Pose'](position=point(x=x[0], y=x[1], z=0.0),
                                      orientation=quat(x=0.0, y=0.0, z=0.0, w=1.0)))
        on_pose(topics.TYPESTORE.serialize_cdr(pose, 'geometry_msgs/msg/PoseStamped'))
        msg = state(header=header(stamp=stamp, frame_id=''), name=['joint1', 'joint2'],
                    position=q, velocity=qdot, effort=np.zeros(0))
        raw = topics.TYPESTORE.serialize_cdr(msg, 'sensor_msgs/msg/JointState')
        start = time.perf_counter()
        on_raw(raw)
        callback[i] = time.perf_counter() - start
    node.destroy_node()
    return callback * 1e6


def lockstep(peer, seconds, env):
    """
    Run the lockstep plant against a peer process; return its real-time factor and costs.

    The CPU time of each process over the run, per step, shows how the wall time
    of a step divides: the plant and its peer take turns.
    """
    with peer_process(peer, env) as process, \
            stage_node(mode='lockstep', duration=seconds + 1.0) as (node, executor):
        spin_for(executor, node, 30.0, until=lambda: node.k > 0)
        k0, timeouts0, t0 = node.k, node.stepping.lockstep_timeouts, time.monotonic()
        cpu0 = time.process_time(), cpu_seconds(process.pid)
        # Bounded: a peer that stalls (lockstep_timeout on every step) ends with its figures.
        spin_for(executor, node, 3 * seconds + 30.0,
                 until=lambda: node.k - k0 >= round(seconds / node.dt))
        wall, steps = time.monotonic() - t0, node.k - k0
        plant_cpu = time.process_time() - cpu0[0]
        peer_cpu = cpu_seconds(process.pid) - cpu0[1]
        figures = {'rtf': steps * node.dt / wall,
                   'timeouts': node.stepping.lockstep_timeouts - timeouts0,
                   'wall_us_per_step': wall / steps * 1e6,
                   'plant_cpu_us_per_step': plant_cpu / steps * 1e6,
                   'peer_cpu_us_per_step': peer_cpu / steps * 1e6}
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
        realtime = {}
        for rate in RATES:
            for name, peer in (('echo', ECHO), ('loop', controller)):
                print(f'1-2/5 {"bare echo" if name == "echo" else "real loop"}, {seconds} s '
                      f'at {rate} Hz ...', flush=True)
                realtime[rate, name] = latency_figures(*round_trips(peer, seconds, env, rate))
        echo, loop = realtime[RATES[0], 'echo'], realtime[RATES[0], 'loop']
        print('3/5 controller compute ...', flush=True)
        scale = seconds / SECONDS
        core, callback = core_times(_count(20000, scale)), callback_times(_count(20000, scale))
        after_idle = core_times(_count(2000, scale), idle=IDLE)
        print(f'4/5 lockstep against the echo, then the controller, {seconds} s simulated '
              'each ...', flush=True)
        steps = {'echo': lockstep(ECHO, seconds, env),
                 'controller': lockstep(controller, seconds, env)}
    finally:
        rclpy.try_shutdown()
    print('5/5 reference simulation ...', flush=True)
    for key in ('rtt_p50_us', 'rtt_p99_us'):
        loop[key.replace('rtt', 'ratio').replace('_us', '')] = loop[key] / echo[key]
    return {**core_figures(core, scale), 'echo': echo, 'loop': loop,
            'core_compute_after_idle_p50_us': float(np.percentile(after_idle, 50)),
            'callback_p50_us': float(np.percentile(callback, 50)),
            'callback_p99_us': float(np.percentile(callback, 99)),
            'realtime': {str(rate): {name: realtime[rate, name] for name in ('echo', 'loop')}
                         for rate in RATES},
            'lockstep_rtf': steps['controller']['rtf'], 'lockstep': steps,
            'lockstep_ratio_to_echo': steps['controller']['rtf'] / steps['echo']['rtf']}


def _count(default, scale):
    """Return ``default`` scaled by ``scale``, at least 100 (a p99 needs as many)."""
    return max(100, int(default * scale))


def core_figures(core, scale=1.0):
    """
    Return the machine, the core step times ``core`` [us] and the simulation rates.

    ``scale`` (--seconds / SECONDS) scales the simulated seconds and plants of the rates.
    """
    return {'machine': {'cpus': os.cpu_count(), 'processor': platform.processor(),
                        'python': platform.python_version(), 'load_1min': os.getloadavg()[0]},
            'core_compute_p50_us': float(np.percentile(core, 50)),
            'core_compute_p99_us': float(np.percentile(core, 99)),
            'reference_steps_per_s': reference_rate(5.0 * scale),
            **montecarlo_rates(_count(20000, scale), numpy_plants=_count(5000, scale)),
            **urdf_rates(plants=max(8, int(64 * scale)))}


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
             f'| core compute p50 / p99 [us] | {result["core_compute_p50_us"]:.1f} / '
             f'{result["core_compute_p99_us"]:.1f} |']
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
    args = parser.parse_args(argv)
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
    result = core_figures(core_times(_count(20000, scale)), scale) if args.core else \
        dict(run(args.seconds, args.domain_id, [args.controller], args.transport),
             transport=args.transport)
    (folder / 'bench.json').write_text(json.dumps(result, indent=2) + '\n')
    text = table(result)
    (folder / 'bench.md').write_text(text + '\n')
    print(text)
    print(f'wrote {folder.resolve() / "bench.json"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
