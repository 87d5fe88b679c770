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
Summary and plot from a recorded bag: the same figures as the reference simulation.

    analyze BAG PARAMS.yaml [MORE.yaml ...] [--summary OUT.json] [--plot OUT.png]
        [--trace OUT.csv]

Samples are the joint states; each is joined, by its stamp, to the ~/state
record the controller published when it answered (which carries e, the
estimates and tau).  Outputs default to the bag's parent folder.
"""

import argparse
import pathlib
import sys

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores

from .analysis import summarize, write_summary, write_trace
from .reference import load_scenario
from .regulator import Estimates, lyapunov
from .topics import JOINT_STATES, split_state

STATE = '/regulator/state'


def _ns(stamp):
    return stamp.sec * 10 ** 9 + stamp.nanosec


def read_topics(bag_path, topics):
    """Return {topic: [message, ...]} in bag order for the topics present."""
    out = {t: [] for t in topics}
    with AnyReader([pathlib.Path(bag_path)],
                   default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic in out]
        for conn, _, raw in reader.messages(connections=conns):
            out[conn.topic].append(reader.deserialize(raw, conn.msgtype))
    return out


def load_trace(bag_path, config, plant=None, joints=None):
    """
    Return the trace dict of a recorded run (t, q, qdot, x, e, tau, phi_hat, phi_j_hat[, V]).

    ``joints`` picks and orders the joints by name (default: the message order).
    ``trace['samples_dropped']`` counts joint-state stamps without a state
    record (or the reverse); repeated stamps (state 0 while the plant waits
    for a controller) count once, with the last answer.
    """
    msgs = read_topics(bag_path, [JOINT_STATES, STATE])
    if not msgs[STATE]:
        raise ValueError(f'{bag_path} has no {STATE} messages')
    labels = msgs[STATE][0].layout.dim[0].label.split(',')
    records = {round(r['t'] * 1e9): r for r in
               (split_state(labels, m.data) for m in msgs[STATE])}
    states = {}
    for msg in msgs[JOINT_STATES]:
        idx = [list(msg.name).index(j) for j in joints] if joints else slice(None)
        states[_ns(msg.header.stamp)] = (np.asarray(msg.position)[idx],
                                         np.asarray(msg.velocity)[idx])
    stamps = sorted(set(states) & set(records))
    trace = {'t': np.array(stamps) * 1e-9,
             'q': np.array([states[s][0] for s in stamps]),
             'qdot': np.array([states[s][1] for s in stamps]),
             'e': np.array([records[s]['e'] for s in stamps]),
             'tau': np.array([records[s]['tau'] for s in stamps]),
             'phi_hat': np.array([records[s]['phi_hat'] for s in stamps]),
             'phi_j_hat': np.array([records[s]['phi_j_hat'] for s in stamps]),
             'samples_dropped': len(set(states) ^ set(records))}
    trace['x'] = trace['e'] + config.setpoint
    if plant is not None:
        phi, phi_j = plant.true_phi(config.model)
        mass = np.array([plant.terms(q, np.zeros(plant.n))[0] for q in trace['q']])
        est = Estimates(trace['phi_hat'], trace['phi_j_hat'])
        trace['V'] = lyapunov(config, est, trace['q'], trace['qdot'], trace['x'], mass,
                              phi, phi_j)
        trace['phi_true'], trace['phi_j_true'] = phi, phi_j
    return trace


def main(argv=None):
    """Command-line entry point; returns the process exit code."""
    parser = argparse.ArgumentParser(prog='analyze', description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('bag', help='rosbag2 folder (mcap or sqlite3)')
    parser.add_argument('params', nargs='+', help='the parameter YAML files of the run')
    parser.add_argument('--summary', help='JSON summary path')
    parser.add_argument('--plot', help='PNG plot path')
    parser.add_argument('--trace', help='CSV trace path')
    args = parser.parse_args(argv)
    folder = pathlib.Path(args.bag).resolve().parent
    try:
        config, _, plant, *_ = load_scenario(*args.params)
        trace = load_trace(args.bag, config, plant)
    except (ValueError, OSError) as err:
        print(f'error: {err}', file=sys.stderr)
        return 2
    from .plotting import plot_run
    summary = summarize(trace, config)
    summary['samples_dropped'] = trace['samples_dropped']
    paths = {'summary': args.summary or folder / 'summary.json',
             'plot': args.plot or folder / 'plot.png', 'trace': args.trace or folder / 'trace.csv'}
    write_summary(paths['summary'], summary)
    write_trace(paths['trace'], trace)
    plot_run(trace, summary, paths['plot'], title=f'bag: {args.bag}')
    for path in paths.values():
        print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
