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
Where the time of a lockstep step goes: py-spy profiles of the real plant and controller.

    bench --profile [--seconds S]

The plant (sim_bridge.sim_node in lockstep) and the controller run as their own
processes, as in ``make demo``.  Once simulated time has started, py-spy samples
the Python stacks of both for S seconds.  Written into the run folder:
<node>.folded (collapsed stacks; speedscope.app and flamegraph.pl open them),
<node>.log and profile.png, where each node's busy time goes.  py-spy samples
without pausing the nodes (--nonblocking: its --native mode would pause them
while it unwinds, and the lockstep loop then stalls) and keeps only samples of
busy threads, so ``busy_share`` is about the share of one CPU each node uses.
"""

from collections import Counter
from pathlib import Path
import re
import shutil
import signal
import subprocess
import sys
import time

from ..lib.processes import private_env

RATE = 200      # [Hz] py-spy samples per second
TOP = 12        # frames shown per node
NODES = {'plant': ['sim_bridge.sim_node', '-p', 'mode:=lockstep', '-p', 'duration:=1000.0'],
         'controller': ['adaptive_regulator.nodes.regulator_node']}


def py_spy():
    """Return the path of the py-spy executable (beside this Python, else on PATH)."""
    beside = Path(sys.executable).parent / 'py-spy'
    found = str(beside) if beside.exists() else shutil.which('py-spy')
    if not found:
        raise RuntimeError('py-spy not found: it is pinned in requirements.txt '
                           '(pip install -r requirements.txt)')
    return found


UNREADABLE = '(a frame read while it changed)'


def self_time(folded, top=TOP):
    """
    Return (samples, [(function, share of samples), ...]): the ``top`` functions by self time.

    ``folded`` is py-spy's raw output, one 'frame;...;leaf count' line per stack.
    Frames are grouped by function and file, line numbers dropped.  Native code
    counts for the Python function that called it: rclpy's executor (taking
    messages and converting them) runs in C++ under spin_node.
    """
    counts, torn = Counter(), ''
    for line in folded.splitlines():
        stack, _, count = (torn + line).rpartition(' ')
        if not count.isdigit():
            # Non-blocking sampling can read a frame while it changes: its name is then
            # garbage that may hold newlines, and the sample ends on a later line.
            torn = f'{torn}{line}\n' if line else torn
            continue
        torn, leaf = '', stack.rsplit(';', 1)[-1]
        counts[UNREADABLE if '\n' in leaf else re.sub(r':\d+\)$', ')', leaf)] += int(count)
    samples = sum(counts.values())
    return samples, [(name, n / samples) for name, n in counts.most_common(top)]


def _wait_for_text(path, text, process, timeout=60.0):
    """Wait until the log at ``path`` holds ``text``; raise if ``process`` exits or time is up."""
    deadline = time.monotonic() + timeout
    while text not in path.read_text():
        if process.poll() is not None or time.monotonic() > deadline:
            raise RuntimeError(f"no '{text}' in {path}")
        time.sleep(0.1)


def profile(spy, params, seconds, folder, domain):
    """Profile the lockstep loop on ``params`` for ``seconds`` with py-spy at ``spy``."""
    env = private_env(domain)
    nodes = {}
    try:
        for name in ('controller', 'plant'):
            module, *extra = NODES[name]
            with open(folder / f'{name}.log', 'w') as log:
                nodes[name] = subprocess.Popen(
                    [sys.executable, '-m', module, '--ros-args', '--params-file', params,
                     *extra], env=env, stdout=log, stderr=subprocess.STDOUT)
        _wait_for_text(folder / 'plant.log', 'simulated time starts', nodes['plant'])
        print(f'sampling both nodes for {seconds:g} s at {RATE} Hz ...', flush=True)
        spies = {name: subprocess.Popen(
            [spy, 'record', '--pid', str(proc.pid), '--duration', str(seconds), '--rate',
             str(RATE), '--nonblocking', '--format', 'raw', '--output',
             str(folder / f'{name}.folded')],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            for name, proc in nodes.items()}
        for name, proc in spies.items():
            _, err = proc.communicate(timeout=seconds + 60)
            if proc.returncode:
                raise RuntimeError(f'py-spy could not sample the {name}: {err.strip()}')
    finally:
        for proc in nodes.values():
            proc.send_signal(signal.SIGINT)
            proc.wait(20)
    figures = {}
    for name in nodes:
        samples, top = self_time((folder / f'{name}.folded').read_text())
        if not samples:
            raise RuntimeError(f'py-spy took no sample of the busy {name}')
        figures[name] = {'samples': samples, 'busy_share': samples / (RATE * seconds),
                         'top': top}
    plot(figures, folder / 'profile.png')
    return figures


def plot(figures, path):
    """Draw each node's self time by Python function as horizontal bars into ``path``."""
    import matplotlib               # loaded only when a profile is drawn
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(len(figures), 1, figsize=(10, 2 + 0.35 * TOP * len(figures)))
    for ax, (name, node) in zip(axes, figures.items()):
        frames = [frame[:70] for frame, _ in node['top']][::-1]
        ax.barh(frames, [share * 100 for _, share in node['top']][::-1])
        ax.set_title(f'{name} (busy {node["busy_share"]:.0%} of the time): self time')
        ax.tick_params(axis='y', labelsize=7)
    axes[-1].set_xlabel('% of busy samples')
    fig.tight_layout()
    fig.subplots_adjust(left=0.4)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def table(figures):
    """Return the Markdown table of each node's self time by Python function."""
    rows = ['| node | Python function (self time) | share of busy samples |', '|---|---|---|']
    for name, fig in figures.items():
        rows += [f'| {name} (busy {fig["busy_share"]:.0%}) | `{frame}` | {share:.1%} |'
                 for frame, share in fig['top'][:8]]
    return '\n'.join(rows)
