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
Parameter files read by the rules of rcl's own parser, without rclpy.

A node gets its ``--params-file`` values from rcl_yaml_param_parser, which
walks libyaml's events and types each scalar with C's strtoll and strtod.
This module follows that parser event by event (rcl 9.2, src/parse.c) and
rclpy's choice of a node's values (rclpy/src/rclpy/node.cpp), so the tools
see the values, types and refusals a node sees; test_parameter_reading.py
checks it against a node, case by case.  The rules:

* A scalar is a string if quoted or tagged ``!!str``; else a bool if it is
  y, Y, yes, Yes, YES, true, True, TRUE, on, On or ON (the same with n, no,
  false, off for false); else an integer if strtoll reads all of it (``010``
  is octal 8, ``0x1F`` is 31); else a double if strtod reads all of it without
  a range error (``1e-9``, ``1.0e-9``, ``.5``, ``1.``, ``inf``, ``.inf``,
  ``0x1p-3``, and ``08`` is 8.0); else a string (``1e-310``, ``1e400``, ``~``,
  ``null``).  An unquoted empty value is refused.
* A list holds one type (``[1, 0.5]`` is refused); an empty list gives a
  parameter without a value (None here, NOT_SET in rclpy).
* Nested mappings join parameter names with '.', nested node keys with '/'.
* All files fill one table, in order: a section key keeps the place of its
  first appearance ('/**', 'regulator' and '/regulator' are three keys), a
  later file overwrites its values.  A node takes the values of every key
  that matches its name, key by key in that order, later keys winning.
* A parameter given two types (1 in one file, 1.5 in a later one) keeps both,
  and rclpy takes the first of bool, integer, double, string and then the
  lists: the integer 1.
"""

from decimal import Decimal
import difflib
from fractions import Fraction
import math
import re
import sys

import yaml

from ..core.errors import ConfigError

PARAMS_KEY = 'ros__parameters'
STR_TAG = 'tag:yaml.org,2002:str'
TRUE = frozenset('Y y yes Yes YES true True TRUE on On ON'.split())
FALSE = frozenset('N n no No NO false False FALSE off Off OFF'.split())
YAML_SPECIALS = frozenset(sign + word for sign in ('', '+', '-') for word in
                          ('.inf', '.Inf', '.INF')) | {'.nan', '.NaN', '.NAN'}
# The slots of one parameter in the order rclpy takes the first that is set.
SLOTS = ('bool', 'integer', 'double', 'string', 'bool[]', 'integer[]', 'double[]', 'string[]')
# Marks, among a parameter's slots, the file of an empty list it was given (no slot of rcl).
EMPTY = 'empty list in'
INT64 = (-2 ** 63, 2 ** 63 - 1)
# Below this, rounded to 53 bits, a double is tiny: strtod's ERANGE when also inexact.
TINY = Fraction(2) ** -1022 - Fraction(2) ** -1076

_SPACE = r'[ \t\n\v\f\r]*([+-]?)'       # what strtoll and strtod skip, then the sign
_INTEGER = re.compile(_SPACE + r'(0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)')
_DECIMAL = re.compile(_SPACE + r'((?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?)')
_HEX = re.compile(_SPACE + r'0[xX]([0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)'
                  r'(?:[pP]([+-]?[0-9]+))?')
_WORD = re.compile(_SPACE + r'(inf|infinity|nan(?:\([0-9A-Za-z_]*\))?)', re.IGNORECASE)
_TOKEN = re.compile(r'[A-Za-z_][A-Za-z0-9_]*')


def _strtoll(text):
    """Return the int64 that C's strtoll(text, &end, 0) reads from all of ``text``, or None."""
    match = _INTEGER.fullmatch(text)
    if not match:
        return None
    sign, digits = match.groups()
    base = 16 if digits[1:2] in ('x', 'X') else 8 if digits.startswith('0') else 10
    value = int(sign + (digits[2:] if base == 16 else digits), base)
    return value if INT64[0] <= value <= INT64[1] else None    # else ERANGE


def _strtod(text):
    """Return the double that glibc's strtod reads from all of ``text`` without ERANGE, or None."""
    match = _WORD.fullmatch(text)
    if match:
        sign, word = match.groups()
        value = float(word[:3])                 # inf or nan
        return -value if sign == '-' else value
    match = _HEX.fullmatch(text)
    if match:
        sign, digits, exponent = match.groups()
        whole, _, fraction = digits.partition('.')
        shift = int(exponent or 0) - 4 * len(fraction)
        exact = int(whole + fraction, 16) * Fraction(2) ** shift
        try:
            value = float.fromhex(f'{sign}0x{digits}p{exponent or 0}')
        except OverflowError:
            return None
    else:
        match = _DECIMAL.fullmatch(text)
        if not match:
            return None
        sign, digits = match.groups()
        exact = Decimal(digits)
        value = float(sign + digits)
    if math.isinf(value) or (value == 0 and exact != 0):
        return None                             # overflow or underflow: ERANGE
    if 0 < abs(value) <= sys.float_info.min:    # glibc: tiny after rounding, and inexact
        exact = Fraction(exact)
        if exact < TINY and exact != Fraction(abs(value)):
            return None
    return value


def beyond_doubles(text):
    """Whether ``text`` is a number that strtod refuses as out of range ('1e-310', '1e400')."""
    return _strtod(text) is None and bool(_DECIMAL.fullmatch(text) or _HEX.fullmatch(text))


def scalar_value(text, style=None, tag=None):
    """
    Return (slot, value) of one YAML scalar as rcl types it ('double', 1e-09).

    ``style`` is PyYAML's scalar style ("'" or '"' when quoted), ``tag`` its
    resolved tag.
    """
    if tag == STR_TAG or style in ("'", '"'):
        return 'string', text
    if text in TRUE or text in FALSE:
        return 'bool', text in TRUE
    integer = _strtoll(text)
    if integer is not None:
        return 'integer', integer
    if text in YAML_SPECIALS:
        word = float(text.lstrip('+-.'))
        return 'double', -word if text.startswith('-') else word
    double = _strtod(text)
    if double is not None:
        return 'double', double
    return 'string', text


def _name_problem(name):
    """Return why rcl refuses the section key ``name`` as a node name, or None (_validate_name)."""
    if name in ('/**', '/*'):
        return None
    namespace, slash, node = name.rpartition('/')
    full = namespace + slash if (namespace + slash).startswith('/') else '/' + namespace + slash
    tokens = full[1:-1].split('/') if slash and full != '/' else []
    if '' in tokens:
        return 'a repeated forward slash'
    for token in tokens + [node]:
        if token in ('*', '**'):
            continue
        if not token:
            return 'an empty node name'
        if not re.fullmatch(r'[A-Za-z0-9_]+', token):
            return f"'{token}' has characters other than letters, digits and '_'"
        if not _TOKEN.fullmatch(token):
            return f"'{token}' starts with a number"
    if len(node) > 255:
        return 'a node name longer than 255 characters'
    return None


class _Names:
    """rcl's namespace tracker: names joined by ``separator``, and how many were added."""

    def __init__(self, separator):
        self.separator, self.text, self.count = separator, None, 0

    def add(self, name):
        """Append ``name`` (add_name_to_ns)."""
        if self.count == 0:
            self.text = name
        else:
            self.text += ('' if self.text.endswith(self.separator) else self.separator) + name
        self.count += 1

    def remove(self):
        """Drop the text after the last separator (rem_name_from_ns)."""
        if self.count == 1:
            self.text = None
        elif self.count > 1 and self.separator in self.text:
            self.text = self.text[:self.text.rindex(self.separator)]
        self.count = max(self.count - 1, 0)


def _foreign(name, suite):
    """Return why section key ``name`` names no node of ``suite``, with the closest, or None."""
    node = name.rpartition('/')[2]
    if '*' in node or node in suite:
        return None
    close = difflib.get_close_matches(node, suite, n=1)
    hint = f"did you mean '{close[0]}'?" if close else \
        f"this suite's nodes are {', '.join(suite)}, and '/**' is every node"
    return f"'{name}' is not a node of this suite; {hint}"


class _Reader:
    """One file's events applied to the shared table, as rcl's parse_file_events does."""

    def __init__(self, path, table, suite=None):
        self.path, self.table, self.suite = path, table, suite
        self.keys = []          # this file's section keys, in order
        self.node_ns, self.param_ns = _Names('/'), _Names('.')
        self.is_key, self.is_seq, self.seq_slot = True, False, None
        self.in_params, self.depth, self.new_map = False, 0, False
        self.params, self.index, self.line, self.node_line = None, 0, 0, 0
        self.named = None       # the index of the parameter the last key named, if any

    def refuse(self, cause, fix):
        """Raise the ConfigError of a file rcl refuses: where, the cause, the fix."""
        raise ConfigError('params_file', f'{self.path}, line {self.line}: {cause}; {fix}')

    def event(self, event):
        """Apply one libyaml event."""
        self.line = event.start_mark.line + 1
        if isinstance(event, yaml.ScalarEvent):
            if self.is_key:
                self.key(event.value)
                self.is_key = False
            else:
                self.value(event)
                self.is_key = not self.is_seq
        elif isinstance(event, yaml.SequenceStartEvent):
            if self.is_key or not self.in_params:
                self.refuse('a list where a node name or a parameter name belongs',
                            f"give lists as values under '<node>: {PARAMS_KEY}:'")
            self.is_seq, self.seq_slot = True, None
        elif isinstance(event, yaml.SequenceEndEvent):
            if self.is_seq and self.seq_slot is None and self.named is not None:
                self.params[self.named][1].setdefault(EMPTY, self.path)
            self.is_seq, self.is_key = False, True
        elif isinstance(event, yaml.MappingStartEvent):
            self.depth += 1
            self.is_key = True
            # The mapping that ros__parameters opens starts no parameter namespace.
            self.new_map = not (self.in_params and self.depth - self.node_ns.count == 3)
        elif isinstance(event, yaml.MappingEndEvent):
            if self.in_params and self.param_ns.count:
                self.param_ns.remove()
            elif self.in_params:
                self.in_params = False
            elif self.depth == self.node_ns.count + 1:
                self.node_ns.remove()
            self.depth -= 1
        elif isinstance(event, yaml.AliasEvent):
            self.refuse('a YAML alias (*name), which ROS does not read',
                        'write the value out in full')

    def key(self, text):
        """Take a key: a node name until ros__parameters, then a parameter name (parse_key)."""
        if not text:
            self.refuse('an empty key', 'name the node or the parameter')
        if not self.in_params:
            if not text.startswith(PARAMS_KEY):    # rcl compares only the first 15 characters
                self.node_ns.add(text)
                self.node_line = self.line
                return
            if self.node_ns.count == 0:
                self.refuse(f"'{PARAMS_KEY}' without a node name above it",
                            "put it under the node's name, or '/**' for every node")
            name = self.node_ns.text
            problem = _name_problem(name)
            if problem:
                self.refuse(f"'{name}' is not a node name ({problem})",
                            "use letters, digits and '_', '/' between namespaces, "
                            "'/**' for every node")
            foreign = self.suite is not None and _foreign(name, self.suite)
            if foreign:
                raise ConfigError('params_file', f'{self.path}, line {self.node_line}: {foreign}')
            self.keys.append(name)
            self.params = next((params for key, params in self.table if key == name), None)
            if self.params is None:
                self.params = []
                self.table.append((name, self.params))
            self.node_ns.remove()
            self.in_params, self.named = True, None
            return
        if self.new_map:
            if self.index >= len(self.params):
                self.refuse('a mapping where a parameter name belongs', 'name the parameter')
            self.param_ns.text = self.params[self.index][0]
            self.param_ns.count += 1
            self.new_map = False
        prefix = self.param_ns.text
        self.index = self.find(text if prefix is None else prefix)
        if prefix is not None:
            self.params[self.index][0] = f'{prefix}.{text}'
        self.named = self.index

    def find(self, name):
        """Return the index of parameter ``name`` of the current node, adding it if new."""
        for index, (known, _) in enumerate(self.params):
            if known == name:
                return index
        self.params.append([name, {}])
        return len(self.params) - 1

    def value(self, event):
        """Store one scalar value, or one list entry, in the current parameter (parse_value)."""
        name = self.params[self.index][0] \
            if self.in_params and self.index < len(self.params) else None
        if name is None:
            self.refuse(f"a value outside a '{PARAMS_KEY}' mapping",
                        f"write '<node>: {{{PARAMS_KEY}: {{<name>: <value>}}}}'")
        if event.value == '' and event.style not in ("'", '"'):
            self.refuse(f"'{name}' has no value", "give one ('' for an empty string), or "
                        'delete the line')
        slot, value = scalar_value(event.value, event.style, event.tag)
        slots = self.params[self.index][1]
        if not self.is_seq:
            slots[slot] = value
        elif self.seq_slot is None:
            self.seq_slot = slot
            slots[slot + '[]'] = [value]
        elif slot == self.seq_slot:
            slots[slot + '[]'].append(value)
        elif {slot, self.seq_slot} == {'integer', 'double'}:
            self.refuse(f"the list '{name}' mixes integers and doubles, which ROS refuses",
                        'write every number with a decimal point (1.0, not 1)')
        else:
            self.refuse(f"the list '{name}' mixes {self.seq_slot} and {slot} values, which "
                        'ROS refuses', "give one type (quote every entry for strings: '1')")


def read_table(*paths, suite=None, readers=()):
    """
    Return rcl's table of ``paths``: [(section key, [[name, {slot: value}], ...]), ...].

    Keys in the order of their first appearance, as rcl keeps them for all the
    ``--params-file`` of a process.  Raises ConfigError('params_file') for a file
    rcl refuses.  Stricter than rcl, which takes any node name: with ``suite``
    (node names), a key whose node is none of them nor a wildcard is refused,
    with the closest name (a typo 'regulater:' would otherwise be dropped); with
    ``readers`` (the nodes that read the files), so is a file that sets nothing
    for any of them.
    """
    table = []
    loader = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)     # libyaml, rcl's parser
    for path in paths:
        try:
            with open(path, 'rb') as stream:
                data = stream.read()
        except OSError as err:
            raise ConfigError('params_file', f'cannot read {path}: {err.strerror}; check the '
                              'path') from None
        reader = _Reader(path, table, suite)
        try:
            for event in yaml.parse(data, Loader=loader):
                reader.event(event)
        except yaml.YAMLError as err:
            mark = getattr(err, 'problem_mark', None)
            where = f', line {mark.line + 1}' if mark else ''
            problem = getattr(err, 'problem', None) or str(err).splitlines()[0]
            raise ConfigError('params_file', f'{path}{where}: not YAML ({problem}); fix the '
                              'syntax') from None
        if readers and not sets_for(reader.keys, readers):
            raise ConfigError('params_file', f"{path} sets nothing for {' or '.join(readers)}; "
                              f"give it a '{readers[0]}:' section (or '/**'), or leave the "
                              'file out')
    return table


def sets_for(keys, nodes):
    """Whether any of the section ``keys`` applies to one of ``nodes`` (names without '/')."""
    return any(matches(key, '/' + node) for key in keys for node in nodes)


def value_of(slots):
    """Return the value rclpy takes from a parameter's slots: the first set, else None."""
    return next((slots[slot] for slot in SLOTS if slot in slots), None)


def matches(key, node):
    """Whether the section ``key`` ('/**', 'regulator', '/ns/*') applies to node '/ns/name'."""
    pattern = key if key.startswith('/') else '/' + key
    return re.fullmatch(pattern.replace('/*', r'(/\w+)'), node, re.ASCII) is not None


def node_values(table, node):
    """Return {name: value} that the node of full name ``node`` ('/regulator') is given."""
    values = {}
    for key, params in table:
        if matches(key, node):
            values.update((name, value_of(slots)) for name, slots in params)
    return values


def sections(table):
    """
    Return {node: {name: value}} of a table, as each node named in it is given them.

    The nodes are the section keys without a wildcard, without the leading '/'
    ('regulator', 'ns/sim'); a value is None where rcl keeps a parameter without
    one (an empty list).
    """
    nodes = dict.fromkeys(key.lstrip('/') for key, _ in table if '*' not in key)
    return {node: node_values(table, '/' + node) for node in nodes}


def load_files(*paths):
    """Return the sections of parameter files, {node: {name: value}}, merged as rcl merges."""
    return sections(read_table(*paths))
