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

import pathlib
import subprocess
import sys

from importlinter.cli import lint_imports

ROOT = pathlib.Path(__file__).resolve().parent.parent
CORE = ('errors', 'models', 'urdf_model', 'regulator', 'bounds', 'plant')


def test_layer_contract_of_setup_cfg():
    """Layers tools > sim_bridge > nodes > params > core; the core forbids rclpy and pybullet."""
    assert lint_imports(config_filename=str(ROOT / 'setup.cfg'), no_cache=True) == 0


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
        "print('tau', list(tau))",
        "print('rclpy' in sys.modules and sys.modules['rclpy'] is not None)",
    ])
    proc = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                          cwd=ROOT, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[-1] == 'False'
    assert proc.stdout.startswith('tau [')
