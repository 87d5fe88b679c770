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
The batch-simulation library: many plants under one law, as every command runs them.

- types: a Draw (plants, estimates, q0) and a BatchResult (per-plant figures);
- two_link, urdf_plants: the plant batches (drawn from the boxes) and their steppers;
- loop: the closed loop of core.regulator over any stepper (numpy and PyBullet);
- compiled: the numba kernel of the two-link loop;
- simulate: the one entry point, which picks the engine a batch supports;
- convergence: the rule (1 mm, held 1 s) that every figure of "settled" uses;
- families, workers: what two-link plants vary; where the pieces run.
"""

# PyBullet imported without its banner, in workers too (sim_bridge/pybullet_arm.py).
import sim_bridge  # noqa: F401
