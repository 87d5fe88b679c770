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

"""The README documents every parameter, with the default the code uses."""

import pathlib
import re

from adaptive_regulator.params import CONTROLLER_PARAMS, PLANT_PARAMS
import pytest

README = (pathlib.Path(__file__).resolve().parent.parent / 'README.md').read_text()


@pytest.mark.parametrize('param', CONTROLLER_PARAMS + PLANT_PARAMS, ids=lambda p: p.name)
def test_parameter_row_in_readme(param):
    row = re.search(rf'^\| `{param.name}` \| `([^`]*)` \|', README, re.MULTILINE)
    assert row, f'README has no table row for {param.name}'
    default = param.default if isinstance(param.default, str) else \
        repr(param.default).replace("'", '')
    assert row.group(1) == default
