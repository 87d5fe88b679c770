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

"""The two values that cross the library's boundary: a Draw and a BatchResult."""

from dataclasses import dataclass

import numpy as np

from ..core.regulator import Estimates


def _rows(estimates, index):
    return Estimates(estimates.phi_hat[index], estimates.phi_j_hat[index])


@dataclass(frozen=True)
class Draw:
    """
    Plants to simulate: a plant batch, the initial estimates and q0 (at rest), row by row.

    plants is a TwoLinkBatch or UrdfPlants (anything with len() and slicing);
    estimates holds (N, p) and (N, p2) rows; q0 is (N, n).
    """

    plants: object
    estimates: Estimates
    q0: np.ndarray

    def __len__(self):
        """Return the number of plants."""
        return len(self.q0)

    def take(self, index):
        """Return the plants index (a slice or index array) of the draw."""
        return Draw(self.plants[index], _rows(self.estimates, index), self.q0[index])

    def with_estimates(self, estimates):
        """Return the same plants and q0 with other initial estimates."""
        return Draw(self.plants, estimates, self.q0)


@dataclass(frozen=True)
class BatchResult:
    """
    Per-plant figures of one simulated draw.

    final: |e| at the last sample [m]; last_above: the last sample index with
    |e| >= convergence.TOLERANCE (-1: never); peak: max |tau| per joint [N m];
    finite: False where the trace held a NaN or Inf; estimates: at the end.
    """

    final: np.ndarray
    last_above: np.ndarray
    peak: np.ndarray
    finite: np.ndarray
    estimates: Estimates

    def __len__(self):
        """Return the number of plants."""
        return len(self.final)

    def take(self, index):
        """Return the figures of the plants index."""
        return BatchResult(self.final[index], self.last_above[index], self.peak[index],
                           self.finite[index], _rows(self.estimates, index))

    @staticmethod
    def join(results):
        """Concatenate the results of consecutive slices of one draw."""
        est = Estimates(np.concatenate([r.estimates.phi_hat for r in results]),
                        np.concatenate([r.estimates.phi_j_hat for r in results]))
        return BatchResult(*(np.concatenate([getattr(r, name) for r in results])
                             for name in ('final', 'last_above', 'peak', 'finite')), est)
