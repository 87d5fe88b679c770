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

"""The reference command: its figures by hand, the library's run, and the README's table."""

import csv
import json
import os
import subprocess
import sys

from conftest import PAPER, reference_run
import numpy as np
import pytest

DURATION = 0.5
NORM_KP = np.hypot(120.0, 80.0)


def by_hand_at_t0():
    """
    Return (x(0), tau(0)) of the paper scenario, written out (eq. 11, eq. 50).

    q(0) = [0.5, -0.5] on the plant's lengths [1.80, 0.81] m gives x(0); at rest with
    phi_hat(0) = 0, tau(0) = -Jhat^T Kp Tanh(e) with Jhat from phi_J_hat(0) = [0.36, 0.162].
    """
    q1, q12 = 0.5, 0.0
    x0 = np.array([1.80 * np.cos(q1) + 0.81 * np.cos(q12), 1.80 * np.sin(q1) + 0.81 * np.sin(q12)])
    xi = np.array([120.0, 80.0]) * np.tanh(x0 - [2.6, -0.08])
    l1, l2 = 0.36, 0.162
    jhat = np.array([[-l1 * np.sin(q1) - l2 * np.sin(q12), -l2 * np.sin(q12)],
                     [l1 * np.cos(q1) + l2 * np.cos(q12), l2 * np.cos(q12)]])
    return x0, -jhat.T @ xi


def test_outputs_into_a_new_run_folder_with_the_figures_by_hand(tmp_path):
    env_root = tmp_path / 'runs'
    proc = subprocess.run(
        [sys.executable, '-m', 'adaptive_regulator.tools.commands.reference', PAPER,
         '--duration', str(DURATION)], capture_output=True, text=True, timeout=120,
        env={**os.environ, 'ADAPTIVE_REGULATOR_RUNS': str(env_root)})
    assert proc.returncode == 0, proc.stderr
    (folder,) = env_root.iterdir()
    assert str(folder) in proc.stdout
    assert 't =    0.0 s' in proc.stderr   # progress lines
    assert (folder / 'plot.png').read_bytes()[:4] == b'\x89PNG'
    summary = json.loads((folder / 'summary.json').read_text())
    with open(folder / 'trace.csv') as stream:
        rows = list(csv.DictReader(stream))

    x0, tau0 = by_hand_at_t0()
    assert len(rows) == summary['samples'] == 501 and float(rows[-1]['t']) == DURATION
    first = {key: float(value) for key, value in rows[0].items()}
    np.testing.assert_allclose([first['x_0'], first['x_1']], x0, rtol=1e-12)
    np.testing.assert_allclose([first['tau_0'], first['tau_1']], tau0, rtol=1e-12)
    assert summary['initial_error_norm'] == pytest.approx(np.linalg.norm(x0 - [2.6, -0.08]),
                                                          rel=1e-12)
    # Property 11 for the YAML's boxes: per joint 1 + ||Kp|| (2 + 1) + 1 and 1 + ||Kp|| + 1;
    # eq. (29): ||Y|| sqrt(2) + kp_max 2 sqrt(2) sqrt(2^2 + 1^2) + kv sqrt(2).
    np.testing.assert_allclose(summary['torque_bound_per_joint'],
                               [2 + 3 * NORM_KP, 2 + NORM_KP], rtol=1e-12)
    assert summary['torque_bound_eq29'] == pytest.approx(
        2 * np.sqrt(2) + 120 * 2 * np.sqrt(2) * np.sqrt(5), rel=1e-12)
    # The peak of the whole 40 s run comes in the first steps (README's table):
    # joint 2's is tau(0), joint 1's the next step's.
    assert summary['max_abs_effort'][1] == pytest.approx(abs(tau0[1]), rel=1e-12)
    np.testing.assert_allclose(summary['max_abs_effort'], [32.457, 9.546], atol=5e-4)
    assert summary['effort_within_bound'] and summary['estimates_in_bounds']
    assert summary['lyapunov_max_increase'] < 0.0
    # The command writes what the library computes, sample for sample.
    _, _, trace, library = reference_run(PAPER, duration=DURATION)
    assert {key: summary[key] for key in library} == json.loads(json.dumps(library))
    # Its own additions: the gain conditions (32)-(33), which the Sec. V gains fail
    # (docs/design.md); delta_2 = max|L1| + 2 max|L2| bounds the rows of |Jhat|.
    assert set(summary) - set(library) == {'gain_conditions', 'wall_time_s'}
    conditions = summary['gain_conditions']
    assert conditions['delta_2'] == 2.0 + 2 * 1.0
    assert not conditions['eq32_holds'] and not conditions['eq33_holds']
    np.testing.assert_allclose([[float(row['tau_0']), float(row['tau_1'])] for row in rows],
                               trace['tau'], rtol=1e-12)


def test_the_paper_run_gives_the_readme_table(paper_reference):
    """README.md, 'The paper's scenario': final |e| at 40 s, settle time, peak |tau|."""
    summary = paper_reference[3]
    assert round(summary['final_error_norm'] * 1e3, 6) == 0.021822      # mm
    assert summary['settle_time_1mm'] == 15.923                          # s
    assert np.round(summary['max_abs_effort'], 3).tolist() == [32.457, 9.546]
