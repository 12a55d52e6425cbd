# Copyright 2026 grkoa_planner developers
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
The experiment's figures: convergence curves, length box plots, best paths per algorithm.

Each function takes the trials of one forest (``experiment.Trial``), already sorted, and
writes one PNG. matplotlib is imported lazily with the Agg backend (see plotting.py).
"""

import numpy as np

from ..plotting import _pyplot, plot_paths


def _by_algorithm(trials, algorithms):
    return {a: [t for t in trials if t.algorithm == a] for a in algorithms}


def convergence(trials, algorithms, out, forest):
    """
    Median best cost per iteration with its interquartile band, per algorithm.

    Left: every iteration, log-scale y (the first populations carry large penalties).
    Right: the last 80 % of the iterations, linear y, where the algorithms separate.
    """
    plt = _pyplot()
    fig, (ax, zoom) = plt.subplots(1, 2, figsize=(12.0, 4.6))
    lo, hi = np.inf, -np.inf
    for a, ts in _by_algorithm(trials, algorithms).items():
        H = np.stack([t.history for t in ts])  # (T, K + 1)
        q25, med, q75 = np.percentile(H, [25, 50, 75], axis=0)
        k = np.arange(H.shape[1])
        k0 = H.shape[1] // 5
        lo, hi = min(lo, q25[k0:].min()), max(hi, q75[k0:].max())
        for axis in (ax, zoom):
            (line,) = axis.plot(k, med, lw=1.8, label=f'{a.upper()} (final median {med[-1]:.1f})')
            axis.fill_between(k, q25, q75, color=line.get_color(), alpha=0.18, lw=0)
    ax.set_yscale('log')
    ax.set(xlabel='iteration', ylabel='best cost (median, IQR band)', title='all iterations')
    pad = 0.05 * (hi - lo) + 1e-9
    zoom.set(
        xlim=(k0, k[-1]),
        ylim=(lo - pad, hi + pad),
        xlabel='iteration',
        title=f'from iteration {k0} (linear)',
    )
    for axis in (ax, zoom):
        axis.grid(True, which='both', alpha=0.3)
    zoom.legend(fontsize=8)
    fig.suptitle(f'{forest}: convergence over {len(ts)} trials per algorithm')
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def lengths(trials, algorithms, out, forest, threshold):
    """Box plot of the trajectory lengths of all runs; infeasible runs marked with x."""
    plt = _pyplot()
    groups = _by_algorithm(trials, algorithms)
    fig, ax = plt.subplots(figsize=(1.6 * len(groups) + 3.0, 4.6))
    data = [[t.length for t in ts] for ts in groups.values()]
    ax.boxplot(data, showfliers=False)
    ax.set_xticks(range(1, len(groups) + 1), [a.upper() for a in groups])
    rng = np.random.default_rng(0)  # jitter only; fixed for output
    for i, ts in enumerate(groups.values(), start=1):
        L = np.array([t.length for t in ts])
        ok = np.array([t.feasible for t in ts])
        x = i + rng.uniform(-0.18, 0.18, L.size)
        ax.scatter(
            x[ok], L[ok], s=7, color='tab:green', alpha=0.5, label='feasible' if i == 1 else None
        )
        ax.scatter(
            x[~ok],
            L[~ok],
            s=16,
            marker='x',
            color='tab:red',
            label='infeasible' if i == 1 else None,
        )
    ax.axhline(threshold, color='k', ls='--', lw=0.8, label=f'{threshold:g} (paper)')
    ax.set(ylabel='trajectory length', title=f'{forest}: lengths of all runs')
    ax.grid(True, axis='y', alpha=0.3)
    ax.legend(fontsize=8, loc='upper left')
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def trajectories(scenario, trials, algorithms, out, forest):
    """
    Each algorithm's best run over the terrain, plan view and 3-D.

    The best run is the feasible one of lowest cost; an algorithm without a feasible run
    shows its lowest-cost run, labelled infeasible.
    """
    paths = {}
    for a, ts in _by_algorithm(trials, algorithms).items():
        best = min(ts, key=lambda t: (not t.feasible, t.cost, t.seed))
        flag = '' if best.feasible else ', infeasible'
        paths[f'{a.upper()} L={best.length:.2f} (seed {best.seed}{flag})'] = best.path
    return plot_paths(
        scenario, paths, out, title=f'{forest}: best feasible path of each algorithm'
    )
