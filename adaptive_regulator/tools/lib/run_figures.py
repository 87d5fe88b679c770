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

"""Summary figures of a run, the same for the reference simulation and a bag."""

import csv
import json
import sys

import numpy as np

from ...batch.convergence import settle_time
from ...core.bounds import torque_bound_eq29, torque_bound_per_joint


def summarize(trace, config):
    """Return the JSON-ready summary of a trace (keys listed in docs/recording.md)."""
    err = np.linalg.norm(trace['e'], axis=1)
    bound = torque_bound_per_joint(config)
    peak = np.abs(trace['tau']).max(axis=0)
    summary = {
        'duration_s': float(trace['t'][-1] - trace['t'][0]),
        'samples': int(len(trace['t'])),
        'initial_error_norm': float(err[0]),
        'final_error_norm': float(err[-1]),
        'settle_time_1mm': settle_time(trace['t'], err),
        'max_abs_effort': peak.tolist(),
        'torque_bound_eq29': torque_bound_eq29(config),
        'torque_bound_per_joint': bound.tolist(),
        'effort_within_bound': bool(np.all(np.abs(trace['tau']) <= bound)),
        'phi_hat_final': trace['phi_hat'][-1].tolist(),
        'phi_j_hat_final': trace['phi_j_hat'][-1].tolist(),
        'estimates_in_bounds': bool(
            all(config.phi_box.contains(v) for v in trace['phi_hat'])
            and all(config.phi_j_box.contains(v) for v in trace['phi_j_hat'])),
        'lyapunov_max_increase': None,
    }
    if 'answer_lags' in trace:      # lockstep pairing: 0 for every state (docs/nodes.md)
        lags = trace['answer_lags']
        summary['answer_lag_steps_max'] = int(np.abs(lags).max()) if lags.size else None
        summary['answer_lag_steps_nonzero'] = int(np.count_nonzero(lags))
        summary['answer_lags_checked'] = int(lags.size)
    if 'skipped_states' in trace:   # states the controller never answered (docs/nodes.md)
        summary['skipped_states'] = trace['skipped_states']
    if 'V' in trace:
        summary['lyapunov_max_increase'] = float(np.diff(trace['V']).max())
        summary['lyapunov_initial'] = float(trace['V'][0])
    else:
        summary['lyapunov_unavailable'] = trace.get('V_unavailable', 'no true plant')
    return summary


def headline(summary):
    """Return the one-line result of a run: final error, settle time, peak torque."""
    settle = summary['settle_time_1mm']
    settle = 'not within the run' if settle is None else f'{settle:.3f} s'
    return (f'final |e| = {summary["final_error_norm"] * 1000:.3f} mm, settle(1 mm) = '
            f'{settle}, peak |tau| = '
            f'{[round(v, 2) for v in summary["max_abs_effort"]]} N m (a-priori bound '
            f'{[round(v, 1) for v in summary["torque_bound_per_joint"]]})')


def write_outputs(trace, summary, title, summary_path=None, trace_path=None, plot_path=None):
    """Write whichever of the summary JSON, trace CSV and plot PNG has a path; say where."""
    if summary_path:
        write_summary(summary_path, summary)
    if trace_path:
        write_trace(trace_path, trace)
    if plot_path:
        from .plotting import plot_run      # matplotlib only when a plot is asked for
        plot_run(trace, summary, plot_path, title=title)
    for path in (summary_path, trace_path, plot_path):
        if path:
            print(f'wrote {path}', file=sys.stderr)


def write_summary(path, summary):
    """Write the summary as indented JSON."""
    with open(path, 'w', encoding='utf-8') as stream:
        json.dump(summary, stream, indent=2)
        stream.write('\n')


def write_trace(path, trace):
    """Write the per-sample arrays of a trace as CSV, one column per component."""
    keys = [k for k in ('t', 'q', 'qdot', 'x', 'e', 'tau', 'phi_hat', 'phi_j_hat', 'V')
            if k in trace]
    columns, header = [], []
    for key in keys:
        arr = np.asarray(trace[key])
        arr = arr[:, None] if arr.ndim == 1 else arr
        columns.append(arr)
        header += [key] if arr.shape[1] == 1 and key in ('t', 'V') else \
            [f'{key}_{i}' for i in range(arr.shape[1])]
    with open(path, 'w', newline='', encoding='utf-8') as stream:
        writer = csv.writer(stream)
        writer.writerow(header)
        writer.writerows(np.hstack(columns).tolist())
