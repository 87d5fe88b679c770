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

"""The reference command writes its summary, trace and plot, or a fresh run folder."""

import csv
import json
import subprocess
import sys

REQUIRED = ('final_error_norm', 'settle_time_1mm', 'max_abs_effort', 'torque_bound_eq29',
            'torque_bound_per_joint', 'lyapunov_max_increase', 'phi_hat_final',
            'phi_j_hat_final', 'estimates_in_bounds')


def test_outputs_into_a_new_run_folder(tmp_path):
    env_root = tmp_path / 'runs'
    proc = subprocess.run(
        [sys.executable, '-m', 'adaptive_regulator.tools.commands.reference',
         'config/paper_two_link.yaml', '--duration', '0.5'], capture_output=True, text=True,
        timeout=120,
        env={**__import__('os').environ, 'ADAPTIVE_REGULATOR_RUNS': str(env_root)})
    assert proc.returncode == 0, proc.stderr
    folder = next(env_root.iterdir())
    assert str(folder) in proc.stdout
    summary = json.loads((folder / 'summary.json').read_text())
    assert all(key in summary for key in REQUIRED)
    assert summary['samples'] == 501
    assert (folder / 'plot.png').read_bytes()[:4] == b'\x89PNG'
    with open(folder / 'trace.csv') as stream:
        rows = list(csv.reader(stream))
    assert rows[0][:3] == ['t', 'q_0', 'q_1'] and len(rows) == 502
    assert 't =    0.0 s' in proc.stderr   # progress lines
