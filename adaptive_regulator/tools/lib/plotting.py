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
    """
    Write a PNG: |e| (log), e components, torques with +-bound, estimates; the filmstrip.

    The filmstrip (a row of small views of the true and the believed arm) is
    drawn when the trace has one (tools/bag_analysis.py filmstrip).
    """
    t = trace['t']
    film = trace.get('filmstrip')
    columns = len(film['t']) if film else 1
    fig = plt.figure(figsize=(9, 14 if film else 11))
    grid = fig.add_gridspec(5 if film else 4, columns,
                            height_ratios=[1, 1, 1, 1, 1.4] if film else None)
    axes = [fig.add_subplot(grid[0, :])]
    axes += [fig.add_subplot(grid[i, :], sharex=axes[0]) for i in (1, 2, 3)]
    for ax in axes[:3]:
        ax.tick_params(labelbottom=False)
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
    if film:
        draw_filmstrip([fig.add_subplot(grid[4, j]) for j in range(columns)], film)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def draw_filmstrip(axes, film):
    """Draw the true arm (blue) and the believed arm (orange) over x_d, one instant per axis."""
    points = np.concatenate(film['true'] + film['believed'] + [film['setpoint'][None]])
    # The two task axes the arms move most along (x, y for a planar arm).
    shown = np.sort(np.argsort(np.ptp(points, axis=0))[-2:])
    low, high = points[:, shown].min(axis=0), points[:, shown].max(axis=0)
    pad = 0.08 * (high - low).max()
    for ax, t, true, believed in zip(axes, film['t'], film['true'], film['believed']):
        for arm, color, label in ((true, 'tab:blue', 'true arm'),
                                  (believed, 'tab:orange', 'believed arm')):
            ax.plot(*arm[:, shown].T, '-o', color=color, ms=3, lw=2, label=label)
        ax.plot(*film['setpoint'][shown], '*', color='tab:green', ms=11, label='x_d')
        ax.set_xlim(low[0] - pad, high[0] + pad)
        ax.set_ylim(low[1] - pad, high[1] + pad)
        ax.set_aspect('equal')
        ax.set_title(f't = {t:.1f} s', fontsize='small')
        ax.tick_params(labelsize='x-small')
        ax.set_xlabel('xyz'[shown[0]] + ' [m]', fontsize='small')
    axes[0].set_ylabel('xyz'[shown[1]] + ' [m]', fontsize='small')
    handles, labels = axes[0].get_legend_handles_labels()
    axes[0].figure.legend(handles, labels, loc='lower center', ncol=3, fontsize='small',
                          title='the true arm and the arm the controller believes (phi_J_hat)')
