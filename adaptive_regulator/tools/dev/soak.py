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
Long recorded runs, and the real-time loop under CPU load; prints the figures.

    soak [--realtime-seconds S] [--lockstep-seconds S]
    soak --load [--load-seconds S] [--rates HZ [HZ ...]]

The soak runs the demo's loop (docs/recording.md, "Soak"): the 1 kHz real-time
loop, then lockstep at full speed, each recorded, and reports per run the
joint states recorded against those the plant published, the samples the
middleware reported lost, the recorder's CPU per message and its lag.  With
--load it runs the real-time loop at each rate while two busy processes take
the 2 cores, and reports what docs/safety.md's fault table needs: exit codes,
commands within the bound, finite values, the watchdog, missed periods per
second from /diagnostics, and whether it settles.
"""

import json
import os
import pathlib
import subprocess
import sys
import threading
import time

import numpy as np
from rosbags.highlevel import AnyReader
import yaml

from ..lib.bag_trace import load_trace
from ..lib.dds_run import run_demo
from ..lib.processes import claim_domain
from ..lib.run_figures import summarize
from ..lib.runs import new_run_dir
from ..lib.scenario import find_config, load_scenario
from ...nodes import topics
from ...nodes.arguments import Parser, positive_float

CONFIG = 'config/paper_two_link.yaml'
TICKS = os.sysconf('SC_CLK_TCK')
RECORDER = 'adaptive_regulator.nodes.recorder'
BUSY = 'while True: pass'
SAMPLE_PERIOD = 0.5     # [s] between reads of the recorder's CPU time


class RecorderCpu:
    """Follow the CPU time (utime + stime) of this process's recorder child, from /proc."""

    def __init__(self):
        self.samples = []       # (wall time [ns], CPU time [s])
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop.wait(SAMPLE_PERIOD):
            for pid in os.listdir('/proc'):
                if not pid.isdigit():
                    continue
                try:
                    stat = pathlib.Path(f'/proc/{pid}/stat').read_text()
                    cmdline = pathlib.Path(f'/proc/{pid}/cmdline').read_bytes()
                except OSError:
                    continue
                # Fields after the ')' of the command name: ppid is the 2nd, utime the 12th.
                fields = stat.rsplit(')', 1)[1].split()
                if int(fields[1]) == os.getpid() and RECORDER.encode() in cmdline:
                    cpu = (int(fields[11]) + int(fields[12])) / TICKS
                    self.samples.append((time.time_ns(), cpu))

    def stop(self, since_ns):
        """Stop following; return the CPU time [s] the recorder used after ``since_ns``."""
        self._stop.set()
        self._thread.join()
        if not self.samples:
            return 0.0
        before = [cpu for t, cpu in self.samples if t <= since_ns]
        return self.samples[-1][1] - (before[-1] if before else 0.0)


def bag_figures(bag):
    """Return the per-topic counts, the lost samples, the joint-state stamps and the lags."""
    info = yaml.safe_load((pathlib.Path(bag) / 'metadata.yaml').read_text())
    info = info['rosbag2_bagfile_information']
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    lost = json.loads((info.get('custom_data') or {}).get('lost_samples', '{}'))
    stamps, lags, diagnostics, first = set(), [], {}, None
    with AnyReader([pathlib.Path(bag)], default_typestore=topics.TYPESTORE) as reader:
        wanted = (topics.JOINT_STATES, topics.DIAGNOSTICS)
        conns = [c for c in reader.connections if c.topic in wanted]
        for conn, received, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            sent = topics.stamp_ns(msg.header.stamp)
            first = first or received
            if conn.topic == topics.JOINT_STATES:
                stamps.add(sent)
                continue
            # /diagnostics is stamped with the wall clock when it is sent: received - sent
            # is how far the recorder is behind (the same clock, one machine).
            lags.append((received - sent) * 1e-9)
            for status in msg.status:
                if status.name.endswith(': plant'):
                    diagnostics.setdefault('samples', []).append(
                        {kv.key: float(kv.value) for kv in status.values})
    return (counts, lost, np.array(sorted(stamps)), np.array(lags),
            diagnostics.get('samples', []), first)


def soak_run(mode, seconds, rate=1000.0):
    """Run the recorded loop for ``seconds`` of simulated time; return its figures."""
    domain, claim = claim_domain()
    run = new_run_dir(f'soak-{mode}')
    cpu = RecorderCpu()
    start = time.perf_counter()
    try:
        bag = run_demo([find_config(CONFIG)], seconds, run, domain,
                       timeout=120 + 20 * seconds,
                       plant_args=['-p', f'mode:={mode}', '-p', f'time_step:={1.0 / rate}',
                                   '-p', f'pose_rate:={rate}'])
    except RuntimeError:
        cpu.stop(0)
        raise
    finally:
        claim.close()
    wall = time.perf_counter() - start
    counts, lost, stamps, lags, _, first = bag_figures(bag)
    recorder_cpu = cpu.stop(first)  # from its first message on: start-up left out
    steps = round(seconds * rate)
    recorded = np.round(stamps * rate * 1e-9).astype(int)
    messages = sum(counts.values())
    return {
        'mode': mode, 'simulated_s': seconds, 'wall_s': round(wall, 1), 'bag': str(bag),
        'joint_states_published': steps + 1,
        'joint_states_recorded': int(len(recorded)),
        'first_state_recorded': int(recorded[0]),
        'states_missing': int(steps + 1 - len(np.unique(recorded))),
        # The real-time plant steps from its start on, before the recorder has matched it.
        'states_missing_after_the_first': int(recorded[-1] - recorded[0] + 1
                                              - len(np.unique(recorded))),
        'lost_samples_reported': lost,
        'messages_recorded': messages,
        'recorder_cpu_s': round(recorder_cpu, 2),
        'recorder_cpu_us_per_message': round(recorder_cpu / messages * 1e6, 1),
        'recorder_lag_s': {'p50': round(float(np.percentile(lags, 50)), 4),
                           'p99': round(float(np.percentile(lags, 99)), 4),
                           'max': round(float(lags.max()), 4), 'samples': int(len(lags))},
    }


def load_run(rate, seconds):
    """Run the recorded real-time loop at ``rate`` Hz with two busy processes; return figures."""
    busy = [subprocess.Popen([sys.executable, '-c', BUSY]) for _ in range(2)]
    try:
        figures = soak_run('realtime', seconds, rate)
    finally:
        for proc in busy:
            proc.kill()
            proc.wait()
    bag = figures['bag']
    setup = load_scenario(find_config(CONFIG))
    trace = load_trace(bag, setup.config, setup.plant)
    summary = summarize(trace, setup.config)
    diagnostics = bag_figures(bag)[4]
    bound = np.array(summary['torque_bound_per_joint'])
    commands, states_finite, applied = [], True, {}
    with AnyReader([pathlib.Path(bag)], default_typestore=topics.TYPESTORE) as reader:
        wanted = (topics.COMMANDS, topics.JOINT_STATES)
        conns = [c for c in reader.connections if c.topic in wanted]
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == topics.COMMANDS:
                commands.append(msg.data)
            else:
                states_finite &= bool(np.isfinite(msg.position).all()
                                      and np.isfinite(msg.velocity).all())
                applied[topics.stamp_ns(msg.header.stamp)] = tuple(msg.effort)
    commands = np.array(commands)
    # The watchdog: each state carries the effort of the step before it, which is either
    # a command the controller sent or the zero of a command older than command_timeout.
    efforts = [applied[k] for k in sorted(applied)]
    sent = set(map(tuple, commands.tolist()))
    zero = np.array([not any(e) for e in efforts])
    active = np.flatnonzero(~zero)
    watched = zero[active[0]:] if active.size else zero[:0]    # from the first command on
    edges = np.diff(np.concatenate([[0], watched.astype(int), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    missed = [d['missed_periods_per_s'] for d in diagnostics]
    zero_rates = [d['zero_effort_steps_per_s'] for d in diagnostics]
    last = diagnostics[-1] if diagnostics else {}
    return {
        'rate_hz': rate, 'wall_s': figures['wall_s'], 'bag': bag,
        'commands': int(len(commands)),
        'commands_within_bound': bool(np.all(np.abs(commands) <= bound)),
        'all_finite': bool(np.isfinite(commands).all()) and states_finite,
        'missed_periods_per_s': {'mean': round(float(np.mean(missed)), 1),
                                 'max': round(float(np.max(missed)), 1)},
        'zero_effort_steps_per_s': {'mean': round(float(np.mean(zero_rates)), 1),
                                    'max': round(float(np.max(zero_rates)), 1)},
        'applied_is_a_command_or_zero': all(e in sent or not any(e) for e in efforts),
        'watchdog_episodes_after_the_first_command': int(len(starts)),
        'watchdog_longest_episode_steps': int(max((e - b for b, e in zip(starts, ends)),
                                                  default=0)),
        'safe_commands': int(np.count_nonzero(~commands.any(axis=1))),
        'zero_effort_steps': int(last.get('zero_effort_steps', 0)),
        'steps': int(last.get('step', 0)),
        'real_time_factor_min': round(min(d['real_time_factor'] for d in diagnostics), 2),
        'final_error_mm': round(summary['final_error_norm'] * 1e3, 4),
        'settle_time_1mm': summary['settle_time_1mm'],
        'samples_dropped': trace['samples_dropped'],
    }


def main(argv=None):
    """Command-line entry point; prints one JSON object per run, returns the exit code."""
    parser = Parser(prog='soak', description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--realtime-seconds', type=positive_float, default=600.0,
                        help='simulated (= wall) time of the 1 kHz real-time soak [s]')
    parser.add_argument('--lockstep-seconds', type=positive_float, default=300.0,
                        help='simulated time of the lockstep soak [s]')
    parser.add_argument('--load', action='store_true',
                        help='run the real-time loop under CPU load instead of the soak')
    parser.add_argument('--load-seconds', type=positive_float, default=40.0)
    parser.add_argument('--rates', type=positive_float, nargs='+', default=[1000.0, 500.0, 250.0])
    args = parser.parse_args(argv)
    print(f'load average at the start: {os.getloadavg()}', flush=True)
    if args.load:
        runs = [lambda r=rate: load_run(r, args.load_seconds) for rate in args.rates]
    else:
        runs = [lambda: soak_run('realtime', args.realtime_seconds),
                lambda: soak_run('lockstep', args.lockstep_seconds)]
    code = 0
    for run in runs:
        try:
            print(json.dumps(run()), flush=True)
        except RuntimeError as err:     # a process exited early: the run failed
            print(f'error: {err}', file=sys.stderr, flush=True)
            code = 1
        print(f'load average: {os.getloadavg()}', flush=True)
    return code


if __name__ == '__main__':
    sys.exit(main())
