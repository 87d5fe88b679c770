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

"""The layers: each imports only the ones below it, and the core runs without ROS or PyBullet."""

import ast
import os
import pathlib
import shutil
import subprocess
import sys

from adaptive_regulator.core.models import TwoLinkArm
from adaptive_regulator.core.regulator import RegulatorConfig, step
from importlinter.cli import lint_imports
import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
CORE = ('errors', 'models', 'urdf_model', 'regulator', 'bounds', 'plant')


def test_layer_contract_of_setup_cfg():
    """Layers tools > batch > sim_bridge > nodes > compiled > params > core; a pure core."""
    assert lint_imports(config_filename=str(ROOT / 'setup.cfg'), no_cache=True) == 0


@pytest.mark.parametrize('module, line, broken', [
    ('adaptive_regulator/tools/commands/bound.py', 'from . import tune', 'no user command'),
    ('adaptive_regulator/batch/loop.py', 'from ..tools.lib import runs', 'tools > batch'),
    ('adaptive_regulator/tools/lib/runs.py', 'from ..commands import bound', 'commands | dev'),
    ('adaptive_regulator/core/models.py', 'import pybullet', 'the core imports neither'),
    ('adaptive_regulator/compiled/law.py', 'from ..nodes import topics', 'nodes > compiled'),
    ('adaptive_regulator/compiled/law.py', 'import rclpy', 'the core imports neither'),
])
def test_the_contract_breaks_on_a_forbidden_import(tmp_path, module, line, broken):
    """A copy of the tree with one forbidden import added fails the contract it breaks."""
    for package in ('adaptive_regulator', 'sim_bridge'):
        shutil.copytree(ROOT / package, tmp_path / package,
                        ignore=shutil.ignore_patterns('__pycache__'))
    shutil.copy(ROOT / 'setup.cfg', tmp_path)
    with open(tmp_path / module, 'a', encoding='utf-8') as stream:
        stream.write(f'\n{line}  # noqa\n')
    proc = subprocess.run([sys.executable, '-c', 'import sys; from importlinter.cli import '
                           "lint_imports; sys.exit(lint_imports('setup.cfg', no_cache=True))"],
                          cwd=tmp_path, env={**os.environ, 'PYTHONPATH': str(tmp_path)},
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0, proc.stdout
    assert f'{broken}' in proc.stdout and 'BROKEN' in proc.stdout, proc.stdout


def test_core_runs_where_rclpy_and_pybullet_cannot_be_imported():
    """Import every core module and run one step of the law with rclpy and pybullet blocked."""
    script = '\n'.join([
        'import sys',
        "for name in ('rclpy', 'pybullet', 'pybullet_data'):",
        '    sys.modules[name] = None    # any import of them now raises ImportError',
        *(f'import adaptive_regulator.core.{name}' for name in CORE),
        'from adaptive_regulator.core.models import TwoLinkArm',
        'from adaptive_regulator.core.regulator import RegulatorConfig, step',
        'config, est = RegulatorConfig.create(',
        '    TwoLinkArm(), setpoint=[2.0, 0.3], kp=[120, 80], kv=[1, 1], epsilon=0.005,',
        '    gamma_dynamic=[1, 1], gamma_kinematic=[1, 1], phi_initial=[0, 0],',
        '    phi_lower=[0, 0], phi_upper=[1, 1], phi_j_initial=[1.5, 0.7],',
        '    phi_j_lower=[0.1, 0.1], phi_j_upper=[2, 1])',
        'import numpy as np',
        '_, tau, _ = step(config, est, np.array([0.5, -0.5]), np.zeros(2), np.array([2.3, 0.8]),',
        '                 0.001)',
        'print(repr(tau.tolist()))',
        'try:',
        '    import adaptive_regulator.nodes.topics    # a layer that needs rclpy',
        "    print('nodes imported')",
        'except ImportError:',
        "    print('nodes refused')",
    ])
    proc = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                          cwd=ROOT, timeout=60)
    assert proc.returncode == 0, proc.stderr
    tau, blocked = proc.stdout.splitlines()[-2:]
    assert blocked == 'nodes refused'           # the block is real: rclpy cannot be imported
    config, est = RegulatorConfig.create(
        TwoLinkArm(), setpoint=[2.0, 0.3], kp=[120, 80], kv=[1, 1], epsilon=0.005,
        gamma_dynamic=[1, 1], gamma_kinematic=[1, 1], phi_initial=[0, 0], phi_lower=[0, 0],
        phi_upper=[1, 1], phi_j_initial=[1.5, 0.7], phi_j_lower=[0.1, 0.1],
        phi_j_upper=[2, 1])
    _, expected, _ = step(config, est, np.array([0.5, -0.5]), np.zeros(2),
                          np.array([2.3, 0.8]), 0.001)
    np.testing.assert_allclose(ast.literal_eval(tau), expected, rtol=0, atol=1e-12)   # the law ran
