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

"""Declare ROS parameters from the tables in params/schema.py, with descriptors and ranges."""

import sys

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
import yaml

from ..params.schema import resolve, unknown_name


def declare_table(node, table):
    """
    Declare every parameter of ``table`` on ``node``; return {name: value}.

    Scalars with a range get a FloatingPointRange or IntegerRange, so `ros2 param describe`
    shows it and rclpy rejects out-of-range sets by itself.  Values are then
    checked once more by ``params.resolve`` (the same check the reference
    simulation applies).  A value given for this node (parameter file or -p)
    under a name that nothing declared raises ConfigError with the closest name:
    rclpy alone would ignore it, and the node would run on the default.  Names
    of '/**' sections are exempt: they are meant for every node, each taking its own.
    """
    for p in table:
        descriptor = ParameterDescriptor(description=p.description, read_only=p.read_only)
        if p.lower is not None and isinstance(p.default, float):
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(p.lower), to_value=float(p.upper))]
        elif p.lower is not None and isinstance(p.default, int):
            descriptor.integer_range = [IntegerRange(
                from_value=int(p.lower), to_value=int(p.upper), step=1)]
        node.declare_parameter(p.name, p.default, descriptor)
    # rclpy keeps the overrides meant for this node (its own and the '/**' ones) here.
    given = getattr(node, '_parameter_overrides', {})
    shared = wildcard_names(sys.argv)
    undeclared = sorted(name for name in given if not node.has_parameter(name)
                        and name not in shared and not name.startswith('qos_overrides.'))
    if undeclared:
        raise unknown_name(undeclared[0], [p.name for p in table], node.get_name())
    return resolve(table, plain({p.name: node.get_parameter(p.name).value for p in table}),
                   node.get_name())


def wildcard_names(argv):
    """Return the names set under '/**' in the parameter files that ``argv`` names."""
    names = set()
    for flag, path in zip(argv, argv[1:]):
        if flag == '--params-file':
            try:
                with open(path, encoding='utf-8') as stream:
                    names.update(yaml.safe_load(stream)['/**']['ros__parameters'])
            except (OSError, yaml.YAMLError, KeyError, TypeError):
                pass    # no '/**' section (rcl has already refused a file it cannot read)
    return names


def plain(values):
    """Turn rclpy's array values (array.array, numpy) into lists, leaving scalars as they are."""
    return {k: list(v) if hasattr(v, '__len__') and not isinstance(v, str) else v
            for k, v in values.items()}
