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

"""The schema's units and ranges: every element of an array checked, the descriptors carry them."""

import math

from adaptive_regulator.core.errors import ConfigError
from adaptive_regulator.nodes.parameters import describe
from adaptive_regulator.params.build import regulator_from_params, schedule_from_params
from adaptive_regulator.params.schema import CONTROLLER_PARAMS, PLANT_PARAMS, resolve
from adaptive_regulator.tools.lib.scenario import load_sections
import pytest

PAPER = load_sections('config/paper_two_link.yaml')
IIWA = load_sections('config/kuka_iiwa.yaml')


def test_every_number_has_a_unit_and_every_parameter_a_range_or_none_by_type():
    for p in CONTROLLER_PARAMS + PLANT_PARAMS:
        if p.numeric:
            assert p.unit and p.range_text(), p.name
        else:
            assert not p.unit, p.name


@pytest.mark.parametrize('name', ['kp', 'kv', 'gamma_dynamic', 'gamma_kinematic',
                                  'effort_limits'])
@pytest.mark.parametrize('bad', [0.0, -1.0, math.nan, math.inf])
def test_a_gain_element_that_is_not_positive_and_finite_is_refused_by_name(name, bad):
    given = list(PAPER['regulator'][name])
    given[-1] = bad
    with pytest.raises(ConfigError) as err:
        resolve(CONTROLLER_PARAMS, {**PAPER['regulator'], name: given}, 'regulator')
    assert err.value.parameter == name
    assert f'at index {len(given) - 1}' in err.value.reason


def test_the_smallest_positive_gain_is_accepted():
    values = resolve(CONTROLLER_PARAMS, {**PAPER['regulator'], 'gamma_kinematic': [1e-300]},
                     'regulator')
    config, _ = regulator_from_params(values)
    assert config.gamma_kinematic.tolist() == [1e-300, 1e-300]


@pytest.mark.parametrize('table, section, name, value', [
    (PLANT_PARAMS, 'sim', 'mode', 'fast'),
    (PLANT_PARAMS, 'sim', 'friction_model', 'lugre'),
    (CONTROLLER_PARAMS, 'regulator', 'model', 'scara'),
    (PLANT_PARAMS, 'sim', 'link_masses', [3.0, 0.0]),
    (PLANT_PARAMS, 'sim', 'viscous_friction', [0.0, -0.1]),
    (PLANT_PARAMS, 'sim', 'initial_positions', [0.5, math.nan]),
    (CONTROLLER_PARAMS, 'regulator', 'phi_j_upper', [2.0, math.inf]),
])
def test_choices_and_element_ranges_are_checked_by_resolve(table, section, name, value):
    with pytest.raises(ConfigError, match=f'^{name}:'):
        resolve(table, {**PAPER[section], name: value}, section)


@pytest.mark.parametrize('name, rate', [('pose_rate', 2000.0), ('clock_rate', 5000.0)])
def test_a_rate_above_one_per_step_is_refused_by_the_factory(name, rate):
    values = resolve(PLANT_PARAMS, {**PAPER['sim'], name: rate}, 'sim')
    with pytest.raises(ConfigError, match=f'^{name}: {rate} Hz exceeds 1 / time_step'):
        schedule_from_params(values)


def test_the_schedule_counts_steps():
    values = resolve(PLANT_PARAMS, {**PAPER['sim'], 'pose_rate': 500.0, 'clock_rate': 250.0,
                                    'duration': 2.0}, 'sim')
    assert tuple(schedule_from_params(values)) == (2, 4, 2000)
    # Rounded as the node publishes: 1500 Hz at 1 kHz is every step, 300 Hz every 3.
    values = resolve(PLANT_PARAMS, {**PAPER['sim'], 'pose_rate': 1500.0, 'clock_rate': 300.0},
                     'sim')
    assert tuple(schedule_from_params(values))[:2] == (1, 3)
    assert schedule_from_params(resolve(PLANT_PARAMS, PAPER['sim'], 'sim')).last_step is None


@pytest.mark.parametrize('name, value', [('phi_lower', [0.0, 0.0, 0.0]),
                                         ('phi_upper', [1.0]), ('phi_initial', [0.5, 0.5])])
def test_a_urdf_model_refuses_the_phi_box_it_derives(name, value):
    values = resolve(CONTROLLER_PARAMS, {**IIWA['regulator'], name: value}, 'regulator')
    with pytest.raises(ConfigError, match=f"^{name}: model 'urdf' derives"):
        regulator_from_params(values)


def test_descriptors_carry_element_ranges_with_the_open_end_above_zero():
    kp = describe(next(p for p in CONTROLLER_PARAMS if p.name == 'kp'))
    (fp_range,) = kp.floating_point_range
    assert fp_range.from_value == math.nextafter(0.0, 1.0) and fp_range.to_value == 1e6
    assert kp.additional_constraints == 'unit: N; range: (0, 1e+06] per element'
    seed = describe(next(p for p in PLANT_PARAMS if p.name == 'noise_seed'))
    assert (seed.integer_range[0].from_value, seed.integer_range[0].to_value) == (0, 2 ** 31 - 1)
    mode = describe(next(p for p in PLANT_PARAMS if p.name == 'mode'))
    assert mode.additional_constraints == "range: one of 'realtime', 'lockstep'"
