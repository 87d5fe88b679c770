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

"""Declare ROS parameters from the tables in params.py, with descriptors and ranges."""

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

from .params import resolve


def declare_table(node, table):
    """
    Declare every parameter of ``table`` on ``node``; return {name: value}.

    Scalars with a range get a FloatingPointRange or IntegerRange, so `ros2 param describe`
    shows it and rclpy rejects out-of-range sets by itself.  Values are then
    checked once more by ``params.resolve`` (the same check the reference
    simulation applies).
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
    return resolve(table, plain({p.name: node.get_parameter(p.name).value for p in table}),
                   node.get_name())


def plain(values):
    """Turn rclpy's array values (array.array, numpy) into lists, leaving scalars as they are."""
    return {k: list(v) if hasattr(v, '__len__') and not isinstance(v, str) else v
            for k, v in values.items()}
