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

"""The figures of a simulated draw: settled share, settle times, the bound check, the report."""

import numpy as np

from .convergence import converged, settle_times, steps_of
from ..core.bounds import bound_breakdown

PERCENTILES = (5, 50, 95, 100)


class BoundExceeded(RuntimeError):
    """A torque sample exceeded the controller's a-priori bound: a failed run, exit 1."""


def check_bound(peak, bound, finite, offset=0):
    """
    Raise BoundExceeded naming the worst sample if a finite plant's peak |tau| exceeds ``bound``.

    Returns the worst peak / bound per joint over the plants marked ``finite``; the
    others are failures counted apart.  ``offset`` numbers the plants of a chunk.
    """
    ratio = np.where(np.asarray(finite)[:, None], peak, 0.0) / bound
    if np.any(ratio > 1.0):
        i, j = np.unravel_index(np.argmax(ratio), ratio.shape)
        raise BoundExceeded(f'plant {offset + i}, joint {j + 1}: |tau| = {peak[i, j]:.3f} N m '
                            f'exceeds the a-priori bound {bound[j]:.3f} N m '
                            f'({int(np.sum(np.any(ratio > 1.0, axis=1)))} plants in this chunk)')
    return ratio.max(axis=0)


def moved(start, end, box):
    """Return the mean |change| of each estimate over the run, as a fraction of its box."""
    width = np.where(box.upper > box.lower, box.upper - box.lower, 1.0)
    change = np.abs(end - start) / width
    return np.nanmean(np.where(np.isfinite(change), change, np.nan), axis=0).tolist()


def figures(config, draw, result, dt, duration):
    """
    Return the figures of one simulated ``draw`` (its BatchResult ``result``) over ``duration``.

    converged: the settled share (convergence.py); settle: settle times [s] (nan:
    never); p50/p95 of the settled plants' times; worst peak / a-priori bound per
    joint; the non-finite count; how far the estimates moved in their boxes.
    """
    settle = settle_times(result, dt, steps_of(duration, dt))
    ok = converged(settle, result.finite, duration)
    bound = bound_breakdown(config).total
    worst = (np.where(result.finite[:, None], result.peak, 0.0) / bound).max(axis=0)
    times = settle[ok]
    return {'converged': float(ok.mean()), 'settle': settle,
            'p50': float(np.percentile(times, 50)) if times.size else None,
            'p95': float(np.percentile(times, 95)) if times.size else None,
            'worst_peak_over_bound': worst.tolist(), 'nonfinite': int((~result.finite).sum()),
            'moved_phi': moved(draw.estimates.phi_hat, result.estimates.phi_hat, config.phi_box),
            'moved_phi_j': moved(draw.estimates.phi_j_hat, result.estimates.phi_j_hat,
                                 config.phi_j_box)}


def report(result, settle, worst, duration):
    """Return the summary figures of a run (montecarlo's summary.json); non-finite: unsettled."""
    finite = np.asarray(result.finite, dtype=bool)
    final = np.where(finite, result.final, np.inf)
    ok = converged(settle, finite, duration)

    def pct(values, scale=1.0):
        return dict(zip(map(str, PERCENTILES), (scale * np.percentile(values, PERCENTILES))
                        .tolist() if values.size else [None] * len(PERCENTILES)))
    return {'plants': int(len(final)),
            'converged_fraction': float(ok.mean()),
            'settle_time_percentiles_s': pct(settle[ok]),
            'final_error_percentiles_mm': pct(final[finite], 1000.0),   # over the finite plants
            'worst_peak_over_bound': np.asarray(worst).tolist(),
            'nonfinite_plants': int(np.sum(~finite)),
            'nonfinite_first': [int(i) for i in np.flatnonzero(~finite)[:10]]}
