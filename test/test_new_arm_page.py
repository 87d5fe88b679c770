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
docs/new_arm.md runs as written: its walkthrough line by line, then its robot block.

The robot block runs against the `sim` node standing in for the robot, started on the
same file.
"""

import glob
import json
import os
import pathlib
import re
import subprocess
import sys

import pytest
import yaml

PAGE = pathlib.Path(__file__).resolve().parent.parent / 'docs' / 'new_arm.md'
MARK = '<!-- walkthrough:'


def blocks():
    """Return the lines of the page's walkthrough block and of its robot block."""
    text = PAGE.read_text()
    found = re.findall(r'```bash\n(.*?)```', text[text.index(MARK):], re.S)
    return [block.strip().splitlines() for block in found[:2]]


@pytest.mark.dds
def test_the_page_runs_as_written(processes, tmp_path):
    walkthrough, robot = blocks()
    assert [line.split()[0] for line in walkthrough] == \
        ['new_config', 'bound', 'tune', 'demo', 'analyze']
    env = dict(processes.env, PATH=os.path.dirname(sys.executable) + os.pathsep
               + processes.env['PATH'])
    env.pop('ADAPTIVE_REGULATOR_RUNS', None)        # the page's runs/ in the folder
    processes.env = env
    for line in walkthrough:
        done = subprocess.run(['bash', '-c', line], cwd=tmp_path, env=env, timeout=900,
                              capture_output=True, text=True)
        assert done.returncode == 0, f'{line}\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}'
    summary = json.loads(pathlib.Path(glob.glob(str(tmp_path / 'runs/*-demo/summary.json'))[0])
                         .read_text())
    assert summary['final_error_norm'] < 1e-3

    assert [line.split()[0] for line in robot] == ['controller', 'record']
    started = {line.split()[0]: processes.start(['bash', '-c', f'exec {line}'], cwd=tmp_path)
               for line in robot}
    sim = processes.start(['sim', '--ros-args', '--params-file', 'my_arm.yaml',
                           '-p', 'duration:=2.0', '-p', 'wait_for_subscribers:=2'],
                          cwd=tmp_path)
    assert sim.wait(timeout=300) == 0
    assert processes.stop(started['record']) == 0
    assert processes.stop(started['controller']) == 0
    assert 'active: commanding' in started['controller'].stdout.read()
    info = yaml.safe_load((tmp_path / 'my_run' / 'metadata.yaml').read_text())
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['rosbag2_bagfile_information']['topics_with_message_count']}
    assert set(counts) == set(robot[1].split()[3:]) and min(counts.values()) > 0, counts
