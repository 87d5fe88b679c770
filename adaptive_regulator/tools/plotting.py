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

"""Plots like the paper's Figs. 1-2: task-space error, torques with the bound, estimates."""

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import numpy as np  # noqa: E402


def plot_run(trace, summary, path, title=''):
    """Write a four-panel PNG: |e| (log), e components, torques with +-bound, estimates."""
    t = trace['t']
    fig, axes = plt.subplots(4, 1, figsize=(9, 11), sharex=True)
    err = np.linalg.norm(trace['e'], axis=1)
    axes[0].semilogy(t, np.maximum(err, 1e-9), color='k')
    axes[0].axhline(1e-3, color='tab:red', ls=':', label='1 mm')
    axes[0].set_ylabel('|e| [m]')
    axes[0].legend(loc='upper right')
    for i in range(trace['e'].shape[1]):
        axes[1].plot(t, trace['e'][:, i], label=f'e{i + 1}')
    axes[1].set_ylabel('e [m]  (Fig. 1)')
    axes[1].legend(loc='upper right')
    bound = summary['torque_bound_per_joint']
    for i in range(trace['tau'].shape[1]):
        line, = axes[2].plot(t, trace['tau'][:, i], label=f'tau{i + 1}')
        for sign in (1, -1):
            axes[2].axhline(sign * bound[i], color=line.get_color(), ls='--', lw=0.8)
    axes[2].set_ylabel('tau [N m]  (Fig. 2)')
    # The bound is often 10x the peak: linear up to the peak, logarithmic beyond, so that
    # both the torques and the bound lines are on the axis.
    peak = max(max(summary['max_abs_effort']), 1e-9)
    top = 1.3 * max(max(bound), peak)
    axes[2].set_yscale('symlog', linthresh=peak)
    axes[2].set_ylim(-top, top)
    axes[2].legend(loc='upper right', fontsize='small', title='dashed: a-priori bound '
                   f'{[round(b, 1) for b in bound]} N m (log scale beyond the peak)')
    for key, style in (('phi_hat', '-'), ('phi_j_hat', '-.')):
        for i in range(trace[key].shape[1]):
            axes[3].plot(t, trace[key][:, i], ls=style, label=f'{key}[{i}]')
    for key in ('phi_true', 'phi_j_true'):
        for v in np.atleast_1d(trace.get(key, [])):
            axes[3].axhline(v, color='grey', ls=':', lw=0.8)
    axes[3].set_ylabel('estimates (dotted: true)')
    axes[3].set_xlabel('t [s]')
    axes[3].legend(loc='upper right', fontsize='small', ncol=2)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
