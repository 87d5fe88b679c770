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
The ament linters as tests: flake8, pep257 and the copyright header.

Each linter runs in a fresh interpreter: flake8 forks its workers, and a fork of
this process, after earlier tests started threads (rclpy, numba), can crash.
"""

import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
PATHS = [str(ROOT / p) for p in ('adaptive_regulator', 'sim_bridge', 'test', 'launch',
                                 'setup.py')]


def run_linter(module, function):
    """Run ``module.function(argv=PATHS)`` in a new interpreter; return (exit code, output)."""
    code = f'import sys; from {module} import {function}; sys.exit({function}(argv={PATHS!r}))'
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=600)
    return proc.returncode, proc.stdout + proc.stderr


@pytest.mark.linter
def test_flake8():
    rc, output = run_linter('ament_flake8.main', 'main')
    assert rc == 0, f'flake8 errors:\n{output}'


@pytest.mark.linter
def test_pep257():
    rc, output = run_linter('ament_pep257.main', 'main')
    assert rc == 0, f'pep257 errors:\n{output}'


@pytest.mark.linter
def test_copyright():
    """ament_copyright where installed (full ROS), else the same header check by hand."""
    try:
        from ament_copyright.main import main
    except ImportError:
        missing = [str(p) for path in PATHS for p in
                   (pathlib.Path(path).rglob('*.py') if pathlib.Path(path).is_dir()
                    else [pathlib.Path(path)])
                   if 'Licensed under the Apache License, Version 2.0' not in p.read_text()
                   or not p.read_text().startswith('# Copyright ')]
        assert not missing, 'files without the Apache-2.0 header: ' + ', '.join(missing)
    else:
        assert main(argv=PATHS + ['exclude', '.venv']) == 0
