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

"""Bad configuration fails with a message that names the parameter."""

import subprocess
import sys

from adaptive_regulator.core.errors import ConfigError
from adaptive_regulator.params.build import plant_from_params, regulator_from_params
from adaptive_regulator.params.schema import CONTROLLER_PARAMS, PLANT_PARAMS, resolve
from adaptive_regulator.tools.lib.scenario import load_scenario
from adaptive_regulator.tools.lib.scenario import load_sections
import pytest
import yaml

BASE = 'config/paper_two_link.yaml'


def controller_values(**overrides):
    section = load_sections(BASE)['regulator']
    return resolve(CONTROLLER_PARAMS, {**section, **overrides}, 'regulator')


@pytest.mark.parametrize('overrides, name', [
    ({'phi_j_lower': [2.5, 0.05]}, 'phi_j_lower'),          # lower > upper
    ({'phi_lower': [0.0, 2.0]}, 'phi_lower'),
    ({'kv': [1.0, -1.0]}, 'kv'),                             # negative gain
    ({'kp': [120.0, 0.0]}, 'kp'),
    ({'gamma_kinematic': [0.015, -1.0]}, 'gamma_kinematic'),
    ({'epsilon': -0.1}, 'epsilon'),
    ({'kp': [120.0, 80.0, 1.0]}, 'kp'),                      # wrong length
    ({'phi_j_initial': [0.36]}, 'phi_j_initial'),
    ({'effort_limits': [500.0]}, 'effort_limits'),
    ({'setpoint': [3.0, 0.5]}, 'setpoint'),                  # outside reach of upper lengths
    ({'setpoint': [1.0, 0.0, 0.0]}, 'setpoint'),
    ({'phi_j_initial': [2.5, 0.162]}, 'phi_j_initial'),     # initial outside its box
    ({'model': 'scara'}, 'model'),
    ({'joints': ['a', 'a']}, 'joints'),
])
def test_bad_controller_parameter_is_named(overrides, name):
    with pytest.raises(ConfigError) as err:
        regulator_from_params(controller_values(**overrides))
    assert err.value.parameter == name
    assert str(err.value).startswith(name + ':')


IIWA = 'config/kuka_iiwa.yaml'
IIWA_JOINTS = load_sections(IIWA)['regulator']['joints']


@pytest.mark.parametrize('overrides, name', [
    ({'urdf_path': '/no/such/arm.urdf'}, 'urdf_path'),
    ({'tip_link': 'no_such_link'}, 'tip_link'),
    ({'kinematic_parameters': ['lbr_iiwa_joint_9.x']}, 'kinematic_parameters'),
    ({'camera_rpy': [0.0, 0.1]}, 'camera_rpy'),
    ({'joints': IIWA_JOINTS[::-1]}, 'joints'),                # not in chain order
    ({'mass_scale_initial': 1.4}, 'mass_scale_initial'),      # outside the mass box
    ({'phi_j_lower': [0.15, 0.16]}, 'phi_j_lower'),           # one per phi_J entry
    ({'gamma_dynamic': [1.0, 2.0]}, 'gamma_dynamic'),         # one for all, or 12
])
def test_bad_urdf_parameter_is_named(overrides, name):
    section = load_sections(IIWA)['regulator']
    values = resolve(CONTROLLER_PARAMS, {**section, **overrides}, 'regulator')
    with pytest.raises(ConfigError) as err:
        regulator_from_params(values)
    assert err.value.parameter == name, str(err.value)


def test_out_of_range_scalar_and_unknown_name_are_named():
    with pytest.raises(ConfigError, match='^sign_smoothing:'):
        controller_values(sign_smoothing=-1.0)
    with pytest.raises(ConfigError, match='^kpp:'):
        controller_values(kpp=[1.0, 2.0])


@pytest.mark.parametrize('overrides, name', [
    ({'link_masses': [3.0, -1.5]}, 'link_masses'),
    ({'link_lengths': [1.8]}, 'link_lengths'),
    ({'coulomb_friction': [0.5, -0.2]}, 'coulomb_friction'),
    ({'friction_model': 'lugre'}, 'friction_model'),
])
def test_bad_plant_parameter_is_named(overrides, name):
    section = {**load_sections(BASE)['sim'], **overrides}
    with pytest.raises(ConfigError, match=f'^{name}:'):
        plant_from_params(resolve(PLANT_PARAMS, section, 'sim'))


def test_a_box_with_equal_bounds_is_valid():
    config, est = regulator_from_params(controller_values(
        phi_j_lower=[1.8, 0.05], phi_j_upper=[1.8, 1.0], phi_j_initial=[1.8, 0.162]))
    assert config.phi_j_box.lower[0] == config.phi_j_box.upper[0] == est.phi_j_hat[0]


def test_later_files_override_earlier_ones(tmp_path):
    override = tmp_path / 'o.yaml'
    override.write_text(yaml.safe_dump({'regulator': {'ros__parameters': {'kv': [2.0, 3.0]}},
                                        '/**': {'ros__parameters': {'gravity': 0.0}}}))
    config = load_scenario(BASE, str(override))[0]
    assert config.kv.tolist() == [2.0, 3.0]
    with pytest.raises(ConfigError, match='^params_file:'):
        load_scenario(str(tmp_path / 'missing.yaml'))


def test_reference_command_reports_bad_parameter_and_exits_nonzero(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text(yaml.safe_dump({'regulator': {'ros__parameters': {'kv': [1.0, -1.0]}}}))
    proc = subprocess.run([sys.executable, '-m', 'adaptive_regulator.tools.commands.reference',
                           BASE,
                           str(bad)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert 'kv:' in proc.stderr
