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

"""docs/parameters.md is generated from the parameter tables and is up to date."""

import pathlib

from adaptive_regulator.params.schema import CONTROLLER_PARAMS, PLANT_PARAMS, type_name
from adaptive_regulator.tools.dev import param_docs

PAGE = pathlib.Path(__file__).resolve().parent.parent / 'docs' / 'parameters.md'


def test_page_is_what_the_generator_writes():
    assert PAGE.read_text(encoding='utf-8') == param_docs.render(), \
        'docs/parameters.md is stale: run python -m adaptive_regulator.tools.dev.param_docs'


def test_every_parameter_has_a_row_with_its_default():
    page = PAGE.read_text(encoding='utf-8')
    for p in CONTROLLER_PARAMS + PLANT_PARAMS:
        default = p.default if isinstance(p.default, str) else repr(p.default)
        assert f'| `{p.name}` | {type_name(p.default)} | `{default}` |' in page, p.name
