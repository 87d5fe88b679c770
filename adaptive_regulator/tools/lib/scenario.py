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
Parameter files as the tools read them: the nodes' sections, checked and built.

Files are parsed by rclpy's own parameter-file reader, so a value has the type
a node would give it.  Several files merge as repeated ``--params-file`` do
for a node (test_scenario checks this against a node): the '/**' sections of
all files in order, then the node's own sections in order, later values
replacing earlier ones.  A relative path that does not exist from the current
folder is looked up among the shipped configs (``find_config``).
"""

import os
import pathlib
import sys
from typing import NamedTuple

import numpy as np
from rclpy.parameter import Parameter, parameter_dict_from_yaml_file
import yaml

from ...core.errors import ConfigError
from ...core.regulator import Estimates, RegulatorConfig
from ...nodes.parameters import plain
from ...params.build import plant_from_params, regulator_from_params
from ...params.schema import CONTROLLER_NODE, CONTROLLER_PARAMS, PLANT_NODE, PLANT_PARAMS, resolve

PACKAGE = 'adaptive_regulator'


def config_dirs():
    """Return the folders that may hold the shipped config/ files, most specific first."""
    source = pathlib.Path(__file__).resolve().parents[3]      # a source tree or editable install
    prefixes = [sys.prefix] + os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)
    dirs = [pathlib.Path(p) / 'share' / PACKAGE for p in prefixes if p]
    if (source / 'package.xml').is_file():
        dirs.insert(0, source)
    return dirs


def find_config(path):
    """
    Return ``path`` if it exists, else the shipped file it names ('config/X.yaml' or 'X.yaml').

    Raises ConfigError('params_file') naming the folders searched.
    """
    if os.path.exists(path) or os.path.isabs(path):
        return str(path)
    name = pathlib.Path(path)
    candidates = [d / name for d in config_dirs()] + [d / 'config' / name for d in config_dirs()]
    for candidate in candidates:
        if candidate.is_file():
            return str(candidate)
    raise ConfigError('params_file', f"no file '{path}' here nor among the shipped configs "
                      f'({", ".join(str(d / "config") for d in config_dirs())})')


def _node_keys(path):
    """Return the top-level keys of a parameter file; ConfigError if it is not one."""
    try:
        with open(path, encoding='utf-8') as stream:
            data = yaml.safe_load(stream) or {}
    except (OSError, yaml.YAMLError) as err:
        raise ConfigError('params_file', f'cannot read {path}: {err}') from err
    if not isinstance(data, dict):
        raise ConfigError('params_file', f'{path} is not a mapping of node sections')
    for key, body in data.items():
        if not isinstance(body, dict) or not isinstance(body.get('ros__parameters'), dict):
            raise ConfigError('params_file', f"{path}: section '{key}' has no "
                              'ros__parameters mapping')
    return list(data)


def _read_section(path, key):
    """Return {name: value} of one section, through rclpy's parameter-file reader."""
    try:
        messages = parameter_dict_from_yaml_file(path, target_nodes=[key])
        return plain({name: Parameter.from_parameter_msg(msg).value
                      for name, msg in messages.items()})
    except (RuntimeError, TypeError, ValueError) as err:
        raise ConfigError('params_file', f"{path}: section '{key}': {err}") from err


def load_sections(*paths):
    """Read ROS parameter files; return {node_name: {param: value}}, merged as the nodes merge."""
    common, sections = {}, {}
    for path in paths:
        for key in _node_keys(path):
            values = _read_section(path, key)
            target = common if key == '/**' else sections.setdefault(key.lstrip('/'), {})
            target.update(values)
    return {node: {**common, **values} for node, values in sections.items()}


class Setup(NamedTuple):
    """A parameter file's controller and plant, built: what the tools simulate."""

    config: RegulatorConfig
    estimates: Estimates
    plant: object               # PlanarPlant, or JointFriction for a URDF arm
    q0: np.ndarray
    qdot0: np.ndarray
    dt: float
    allow_exceeding_limits: bool
    joints: list
    mass_scale: tuple = None    # (mass_scale_lower, mass_scale_upper) of a URDF model


def load_scenario(*paths):
    """Return the Setup of parameter files with regulator: and sim: sections."""
    paths = [find_config(p) for p in paths]
    sections = load_sections(*paths)
    for node in (CONTROLLER_NODE, PLANT_NODE):
        if node not in sections:
            raise ConfigError('params_file', f"no '{node}:' section in {', '.join(paths)}")
    ctrl = resolve(CONTROLLER_PARAMS, sections[CONTROLLER_NODE], CONTROLLER_NODE)
    plant_values = resolve(PLANT_PARAMS, sections[PLANT_NODE], PLANT_NODE)
    config, estimates = regulator_from_params(ctrl)
    plant, q0, qdot0, dt = plant_from_params(plant_values)
    if plant.n != config.model.n:
        raise ConfigError('joints', f'plant has {plant.n} joints, controller {config.model.n}')
    mass_scale = (ctrl['mass_scale_lower'], ctrl['mass_scale_upper']) \
        if ctrl['model'] == 'urdf' else None
    return Setup(config, estimates, plant, q0, qdot0, dt, ctrl['allow_exceeding_limits'],
                 list(ctrl['joints']), mass_scale)


class RegulatorSetup(NamedTuple):
    """A parameter file's controller section, built: what `bound` checks."""

    config: RegulatorConfig
    estimates: Estimates
    allow_exceeding_limits: bool
    joints: list


def load_regulator(*paths):
    """Return the RegulatorSetup of the regulator: section of parameter files."""
    paths = [find_config(p) for p in paths]
    sections = load_sections(*paths)
    if CONTROLLER_NODE not in sections:
        raise ConfigError('params_file', f"no '{CONTROLLER_NODE}:' section in {', '.join(paths)}")
    ctrl = resolve(CONTROLLER_PARAMS, sections[CONTROLLER_NODE], CONTROLLER_NODE)
    config, estimates = regulator_from_params(ctrl)
    return RegulatorSetup(config, estimates, ctrl['allow_exceeding_limits'], list(ctrl['joints']))
