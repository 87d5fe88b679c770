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

Files are read by params.files, which follows rcl's own parser: a value has
the type a node gives it, and a file rcl refuses is refused here too.  Several
files merge as repeated ``--params-file`` do for a node (test_parameter_reading
checks both against a node).  As the nodes do, a simulation refuses an empty
list for one of a node's parameters and ignores the names of '/**' sections
that the node does not declare.  A relative path that does not exist from the
current folder is looked up among the shipped configs (``find_config``).
"""

import os
import pathlib
import sys
from typing import NamedTuple

import numpy as np

from ...core.errors import ConfigError
from ...core.regulator import Estimates, RegulatorConfig
from ...params.build import plant_from_params, regulator_from_params
from ...params.files import EMPTY, matches, node_values, read_table, sections
from ...params.schema import (CONTROLLER_NODE, CONTROLLER_PARAMS, PLANT_NODE, PLANT_PARAMS,
                              resolve, SUITE_NODES)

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


def load_sections(*paths):
    """
    Read ROS parameter files; return {node_name: {param: value}}, merged as the nodes merge.

    None is the value of a parameter given as an empty list.  ConfigError('params_file')
    for a file rcl refuses.
    """
    return sections(read_table(*paths, suite=SUITE_NODES))


def _node_section(entries, paths, node, table):
    """
    Return the values of ``node`` (a node of params.schema) in rcl's ``entries`` of ``paths``.

    As the node does, raise ConfigError for an empty list given to one of its
    parameters and drop the names of '/**' sections that it does not declare; then
    check the rest against its ``table`` (params.schema.resolve).
    """
    if node not in sections(entries):
        raise ConfigError('params_file', f"no '{node}:' section in {', '.join(paths)}")
    declared = {p.name for p in table}
    shared = {name for key, params in entries if key == '/**' for name, _ in params}
    for key, params in entries:
        for name, slots in params:
            if name in declared and EMPTY in slots and matches(key, '/' + node):
                raise ConfigError(name, f"an empty list in {slots[EMPTY]}, section '{key}', "
                                  'which ROS drops (the node would run on the default); give '
                                  'the values')
    given = node_values(entries, '/' + node)
    return resolve(table, {name: value for name, value in given.items()
                           if name in declared or name not in shared}, node)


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
    entries = read_table(*paths, suite=SUITE_NODES, readers=(CONTROLLER_NODE, PLANT_NODE))
    ctrl = _node_section(entries, paths, CONTROLLER_NODE, CONTROLLER_PARAMS)
    plant_values = _node_section(entries, paths, PLANT_NODE, PLANT_PARAMS)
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
    dt: float                   # the sim section's time_step (its default without one)


def load_regulator(*paths):
    """Return the RegulatorSetup of the regulator: section of parameter files."""
    paths = [find_config(p) for p in paths]
    entries = read_table(*paths, suite=SUITE_NODES, readers=(CONTROLLER_NODE, PLANT_NODE))
    ctrl = _node_section(entries, paths, CONTROLLER_NODE, CONTROLLER_PARAMS)
    config, estimates = regulator_from_params(ctrl)
    dt = _node_section(entries, paths, PLANT_NODE, PLANT_PARAMS)['time_step']
    return RegulatorSetup(config, estimates, ctrl['allow_exceeding_limits'],
                          list(ctrl['joints']), dt)
