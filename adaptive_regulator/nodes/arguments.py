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
The command line of every command and node: one parser class and the value types.

A bad value ends the program while it parses its arguments, before it starts
anything: one line that names the flag, exit code 2, no traceback
(docs/commands.md).  Here, in the nodes layer, so that the recorder and the
node executables use the same types as the tools.
"""

import argparse
import math
import os
import sys

PARAMETERS_PAGE = 'docs/parameters.md'
DOMAIN_IDS = (0, 232)       # the ROS_DOMAIN_IDs rcl accepts on Linux


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line: ``error: PROG: argument --X: why``."""

    def error(self, message: str):
        """Print the one line and exit with code 2."""
        self.exit(2, f'error: {self.prog}: {message} (see {self.prog} --help)\n')


def _number(kind, text, allowed, what):
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected {what}, got {text!r}') from None
    if not (math.isfinite(value) and allowed(value)):
        raise argparse.ArgumentTypeError(f'expected {what}, got {text!r}')
    return value


def positive_float(text: str) -> float:
    """Return a finite number > 0 (a duration, a rate, a period)."""
    return _number(float, text, lambda v: v > 0, 'a number > 0')


def non_negative_float(text: str) -> float:
    """Return a finite number >= 0."""
    return _number(float, text, lambda v: v >= 0, 'a number >= 0')


def finite_float(text: str) -> float:
    """Return a finite number (a coordinate)."""
    return _number(float, text, lambda v: True, 'a finite number')


def positive_int(text: str) -> int:
    """Return an integer >= 1 (a count)."""
    return _number(int, text, lambda v: v >= 1, 'an integer >= 1')


def non_negative_int(text: str) -> int:
    """Return an integer >= 0 (a seed)."""
    return _number(int, text, lambda v: v >= 0, 'an integer >= 0')


def port(text: str) -> int:
    """Return a TCP port, 1-65535."""
    return _number(int, text, lambda v: 1 <= v <= 65535, 'a port in 1-65535')


def port_or_any(text: str) -> int:
    """Return a TCP port, 1-65535, or 0 for any free one."""
    return _number(int, text, lambda v: 0 <= v <= 65535, 'a port in 1-65535, or 0 for any')


def domain_id(text: str) -> int:
    """Return a ROS_DOMAIN_ID that rcl accepts."""
    low, high = DOMAIN_IDS
    return _number(int, text, lambda v: low <= v <= high, f'a ROS_DOMAIN_ID in {low}-{high}')


def output_path(text: str) -> str:
    """Return the path of a file to write, in a folder that exists."""
    if not os.path.isdir(os.path.dirname(os.path.abspath(text))):
        raise argparse.ArgumentTypeError(f"no folder for '{text}'")
    return text


def new_path(text: str) -> str:
    """Return a path that does not exist yet."""
    if os.path.exists(text):
        raise argparse.ArgumentTypeError(f"'{text}' exists already")
    return text


def node_arguments(prog: str, description: str, argv: list) -> int | None:
    """
    Check a node executable's own arguments, those before --ros-args (it takes none).

    Return None to start the node; else the exit code after the usage (0, for -h or
    --help) or a one-line refusal (2, for anything else: a ROS argument given without
    --ros-args would be ignored, and the node started with the defaults).  The caller
    then starts no node and no rclpy context.
    """
    own = argv[1:argv.index('--ros-args')] if '--ros-args' in argv else argv[1:]
    if {'-h', '--help'} & set(own):
        print(f'usage: {prog} [-h] [--ros-args [-p NAME:=VALUE ...] [--params-file FILE.yaml] '
              f'[-r FROM:=TO ...]]\n\n{description}\n\nEverything after --ros-args is '
              f"ROS's; the parameters, their defaults and ranges: {PARAMETERS_PAGE}.")
        return 0
    if own:
        print(f"error: {prog}: unrecognized argument '{own[0]}': the node takes no options of "
              f'its own; put ROS arguments after --ros-args (see {prog} --help, '
              f'{PARAMETERS_PAGE})', file=sys.stderr)
        return 2
    return None
