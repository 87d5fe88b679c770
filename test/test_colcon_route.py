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
The full-ROS route: colcon build, then the installed executables close the loop.

The executables run as ``ros2 run`` would run them (found through the ament
index, in a shell that sourced install/setup.sh), from a folder outside the
repository.  PYTHONPYCACHEPREFIX makes every process leave a .pyc for each
source file it imports under that prefix, which shows whether the package came
from the install space or from the editable install of this tree.
"""

import os
import pathlib
import shlex
import shutil
import subprocess
import sys
from xml.etree import ElementTree

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
PACKAGE = 'adaptive_regulator'
SOURCES = ('package.xml', 'setup.py', 'setup.cfg', 'resource', 'adaptive_regulator',
           'sim_bridge', 'config', 'launch')
COLCON = pathlib.Path(sys.executable).parent / 'colcon'

pytestmark = pytest.mark.dds


def test_package_xml_is_well_formed():
    """A malformed package.xml (a '--' in a comment) is no ROS package to colcon."""
    root = ElementTree.parse(ROOT / 'package.xml').getroot()
    assert root.findtext('name') == PACKAGE


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    """Return a colcon workspace with this package built and installed."""
    ws = tmp_path_factory.mktemp('colcon') / 'ws'
    for name in SOURCES:
        source, target = ROOT / name, ws / 'src' / PACKAGE / name
        if source.is_dir():
            shutil.copytree(source, target, ignore=shutil.ignore_patterns('__pycache__'))
        else:
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(source, target)
    assert COLCON.exists(), f'no {COLCON}: pip install -r requirements.txt'
    proc = subprocess.run([str(COLCON), 'build', '--base-paths', 'src',
                           '--event-handlers', 'console_direct-'], cwd=ws, timeout=120,
                          env={**os.environ, 'COLCON_HOME': str(ws / '.colcon')},
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return ws


def in_workspace(ws, *args):
    """Return bash args that source install/setup.sh, then exec ``args``."""
    command = ' '.join(shlex.quote(str(arg)) for arg in args)
    return ['bash', '-c', f'. {shlex.quote(str(ws / "install" / "setup.sh"))} && exec {command}']


def test_install_layout(workspace):
    prefix = workspace / 'install' / PACKAGE
    for name in ('controller', 'sim', 'record'):
        executable = prefix / 'lib' / PACKAGE / name
        assert executable.is_file() and os.access(executable, os.X_OK), executable
    share = prefix / 'share' / PACKAGE
    assert (share / 'config' / 'paper_two_link.yaml').is_file()
    assert (share / 'launch' / 'regulation.launch.py').is_file()
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / PACKAGE).is_file()


def test_installed_executables_close_the_loop(workspace, processes, tmp_path):
    code = f'import ament_index_python as a; print(a.get_package_prefix("{PACKAGE}"))'
    lookup = subprocess.run(in_workspace(workspace, sys.executable, '-c', code), cwd=tmp_path,
                            capture_output=True, text=True, timeout=30)
    prefix = pathlib.Path(lookup.stdout.strip())
    assert prefix == workspace / 'install' / PACKAGE, lookup.stdout + lookup.stderr

    params = prefix / 'share' / PACKAGE / 'config' / 'paper_two_link.yaml'
    pycache = tmp_path / 'pycache'
    env = {**processes.env, 'PYTHONPYCACHEPREFIX': str(pycache)}
    env.pop('PYTHONDONTWRITEBYTECODE', None)

    def run(executable, *args):
        return processes.start(in_workspace(workspace, prefix / 'lib' / PACKAGE / executable,
                                            '--ros-args', '--params-file', params, *args),
                               cwd=tmp_path, env=env)

    controller = run('controller')
    sim = run('sim', '-p', 'duration:=2.0')
    try:
        sim.wait(timeout=60)
    except subprocess.TimeoutExpired:
        pass
    sim_rc, controller_rc = sim.returncode, processes.stop(controller)
    processes.stop(sim)
    sim_log, controller_log = sim.stdout.read(), controller.stdout.read()
    # Lockstep: simulated time advances only on commands, so reaching 2 s needs the controller.
    assert sim_rc == 0, f'sim:\n{sim_log}\ncontroller:\n{controller_log}'
    assert 'duration reached at t = 2.000 s' in sim_log
    assert controller_rc == 0 and 't =    0.0 s' in controller_log, controller_log

    site = next(prefix.glob('lib/python3*/site-packages'))
    for module in ('adaptive_regulator/nodes/regulator_node', 'sim_bridge/sim_node'):
        assert list(pycache.glob(f'{site.relative_to("/")}/{module}.*.pyc')), module
        assert not list(pycache.glob(f'{ROOT.relative_to("/")}/{module}.*.pyc')), module
