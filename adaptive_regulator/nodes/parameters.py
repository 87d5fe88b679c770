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

import math
import sys

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException
import yaml

from ..core.errors import ConfigError
from ..params.files import read_table, sets_for
from ..params.schema import resolve, SUITE_NODES, type_advice, type_name, unknown_name


def declare_table(node, table, cli_args=None):
    """
    Declare every parameter of ``table`` on ``node``; return {name: value}.

    A range becomes a FloatingPointRange or IntegerRange (``describe``), so `ros2 param
    describe` shows it and rclpy rejects out-of-range scalar sets by itself.  Values are then
    checked once more by ``params.resolve`` (the same check the reference
    simulation applies).  What rclpy alone would let pass raises ConfigError
    naming the parameter, where it was given and the fix: a name that nothing
    declares (the node would run on the default), a value of the wrong type, and
    an empty list (which rcl drops).  Names of '/**' sections are exempt from the
    first check: they are meant for every node, each taking its own.  What the node
    was given is read from its arguments (the process's and ``cli_args``, as rcl
    reads them), not from rclpy's internals.  A file section named for no node of
    this suite is refused as the tools refuse it (params/files.py); a file that sets
    nothing for this node is logged as a warning, not refused: the launch and `demo`
    give every node every file.
    """
    argv = sys.argv + list(cli_args or [])
    check_files(node, argv)
    sections = file_sections(argv, node.get_name())
    given = {name: value for _, _, values in sections for name, value in values.items()}
    given.update(_overrides(argv))
    for p in table:
        descriptor = describe(p)
        for path, _, values in sections:
            if values.get(p.name) == []:
                raise ConfigError(p.name, f'an empty list in {path}, which ROS drops (the '
                                  f'node would run on the default {p.default}); give the '
                                  'values')
        try:
            node.declare_parameter(p.name, p.default, descriptor)
        except InvalidParameterTypeException:
            value = given.get(p.name)
            raise ConfigError(p.name, f'expected a {type_name(p.default)}, got {value!r} '
                              f'{_where(p.name, sections)}{type_advice(value, p.default)}'
                              ) from None
    shared = {name for _, key, values in sections if key == '/**' for name in values}
    undeclared = sorted(name for name in given if not node.has_parameter(name)
                        and name not in shared and not name.startswith('qos_overrides.'))
    if undeclared:
        err = unknown_name(undeclared[0], [p.name for p in table], node.get_name())
        raise ConfigError(err.parameter, f'{err.reason} ({_where(err.parameter, sections)})')
    return resolve(table, plain({p.name: node.get_parameter(p.name).value for p in table}),
                   node.get_name())


def describe(p):
    """
    Return the ParameterDescriptor of Param ``p``: its range, unit and choices.

    A double or integer range goes on arrays too, where it bounds each element
    (rclcpp checks arrays so; rclpy checks scalars only, and resolve checks both).
    An open lower end (> 0) is the next double above it.  Unit, range and choices
    are also spelled out in additional_constraints.
    """
    descriptor = ParameterDescriptor(description=p.description, read_only=p.read_only,
                                     additional_constraints=constraints(p))
    sample = p.default[0] if isinstance(p.default, list) else p.default
    if p.lower is not None and isinstance(sample, float):
        lower = math.nextafter(p.lower, math.inf) if p.open_lower else float(p.lower)
        descriptor.floating_point_range = [FloatingPointRange(from_value=lower,
                                                              to_value=float(p.upper))]
    elif p.lower is not None and isinstance(sample, int):
        descriptor.integer_range = [IntegerRange(
            from_value=int(p.lower) + int(p.open_lower), to_value=int(p.upper), step=1)]
    return descriptor


def constraints(p):
    """Return 'unit: N m; range: (0, 1e+06] per element'-style text, or '' if none applies."""
    parts = [f'unit: {p.unit}'] if p.unit else []
    if p.range_text():
        each = ' per element' if isinstance(p.default, list) and p.numeric else ''
        parts.append(f'range: {p.range_text()}{each}')
    return '; '.join(parts)


def _overrides(argv):
    """Return {name: value} of the -p NAME:=VALUE arguments of ``argv`` after --ros-args."""
    out, ros = {}, False
    for flag, text in zip(argv, argv[1:] + ['']):
        ros = (ros or flag == '--ros-args') and flag != '--'
        if ros and flag in ('-p', '--param') and ':=' in text:
            name, _, value = text.rpartition(':=')
            out[name.rsplit(':', 1)[-1]] = yaml.safe_load(value)
    return out


def check_files(node, argv):
    """
    Refuse a --params-file section named for no node (ConfigError); warn of a file idle here.

    The nodes are the suite's and ``node``'s own name, which a remapping may have changed;
    a file is idle when it sets nothing for ``node``.
    """
    for flag, path in zip(argv, argv[1:]):
        if flag == '--params-file':
            keys = [key for key, _ in read_table(path, suite=(*SUITE_NODES, node.get_name()))]
            if not sets_for(keys, [node.get_fully_qualified_name().lstrip('/')]):
                node.get_logger().warning(f'{path} sets nothing for this node (its sections: '
                                          f"{', '.join(keys) or 'none'})")


def file_sections(argv, node_name):
    """
    Return [(path, key, {name: value})] of the sections meant for ``node_name``.

    They are the '/**' and the node's own sections of the parameter files that
    ``argv`` names with --params-file, in order.  rcl has read the files already
    and refused any it cannot parse.
    """
    found = []
    for flag, path in zip(argv, argv[1:]):
        if flag != '--params-file':
            continue
        try:
            with open(path, encoding='utf-8') as stream:
                data = yaml.safe_load(stream)
        except (OSError, yaml.YAMLError):
            continue
        for key, body in (data or {}).items():
            if key in ('/**', node_name, '/' + node_name) and isinstance(body, dict):
                found.append((path, key, body.get('ros__parameters') or {}))
    return found


def _where(name, sections):
    """Return where ``name`` was given: the last file section that sets it, else -p."""
    files = [f"in {path}, section '{key}'" for path, key, values in sections if name in values]
    return files[-1] if files else 'given with -p'


def plain(values):
    """Turn rclpy's array values (array.array, numpy) into lists, leaving scalars as they are."""
    return {k: list(v) if hasattr(v, '__len__') and not isinstance(v, str) else v
            for k, v in values.items()}
