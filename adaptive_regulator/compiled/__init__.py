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
The compiled law (numba), below both the nodes and the batch engines.

core/regulator.py is the readable reference; ``law.py`` is the same sample step
compiled, which the controller node calls once per joint state and the batch engines
call once per plant and sample (docs/performance.md, "The compiled law").
"""
