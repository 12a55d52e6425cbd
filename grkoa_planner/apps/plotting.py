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
Plots of paths over the terrain: plan view with contours, and a 3-D view.

matplotlib is imported lazily with the Agg backend, so plotting works headless and the
rest of the package never pays for the import.
"""

import os

import numpy as np


def _pyplot():
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    return plt


def plot_paths(scenario, paths, out, title=''):
    """Write a PNG of ``paths`` ({label: (M, 3) array}) over the scenario's terrain."""
    plt = _pyplot()
    lo, hi = scenario.bounds_min, scenario.bounds_max
    gx = np.linspace(lo[0], hi[0], 121)
    gy = np.linspace(lo[1], hi[1], 121)
    XX, YY = np.meshgrid(gx, gy)
    ZZ = scenario.terrain_height(XX, YY)
    fig = plt.figure(figsize=(13, 5.8))
    ax2 = fig.add_subplot(1, 2, 1)
    cs = ax2.contourf(XX, YY, ZZ, levels=14, cmap='YlGn')
    ax2.contour(XX, YY, ZZ, levels=14, colors='k', linewidths=0.3, alpha=0.5)
    fig.colorbar(cs, ax=ax2, label='terrain height')
    ax3 = fig.add_subplot(1, 2, 2, projection='3d')
    ax3.plot_surface(XX, YY, ZZ, cmap='YlGn', alpha=0.55, linewidth=0, rstride=3, cstride=3)
    theta = np.linspace(0, 2 * np.pi, 48)
    # Explicit threats in red; with threats.from_hills, the hills' threats in purple.
    for k in range(scenario.n_effective_threats):
        cx, cy = scenario.effective_threats_x[k], scenario.effective_threats_y[k]
        r = scenario.effective_threats_radius[k]
        hill = k >= scenario.n_threats
        color = 'tab:purple' if hill else 'tab:red'
        first = k == (scenario.n_threats if hill else 0)
        ax2.fill(
            cx + r * np.cos(theta),
            cy + r * np.sin(theta),
            color=color,
            alpha=0.3 if hill else 0.45,
            label=('hill threat' if hill else 'threat') if first else None,
        )
        zc = np.linspace(lo[2], hi[2], 2)
        T, Z = np.meshgrid(theta, zc)
        ax3.plot_surface(
            cx + r * np.cos(T),
            cy + r * np.sin(T),
            Z,
            color=color,
            alpha=0.15 if hill else 0.25,
            linewidth=0,
        )
    colors = plt.rcParams['axes.prop_cycle'].by_key()['color']
    for i, (label, P) in enumerate(paths.items()):
        P = np.asarray(P)
        c = colors[i % len(colors)]
        ax2.plot(P[:, 0], P[:, 1], color=c, lw=1.8, label=label)
        ax3.plot(P[:, 0], P[:, 1], P[:, 2], color=c, lw=2.0, label=label)
    for ax in (ax2, ax3):
        s, g = scenario.start, scenario.goal
        if ax is ax2:
            ax.plot(*s[:2], 'ko', ms=6)
            ax.plot(*g[:2], 'k*', ms=11)
        else:
            ax.scatter(*s, color='k', s=25)
            ax.scatter(*g, color='k', marker='*', s=80)
    ax2.set(
        xlim=(lo[0], hi[0]),
        ylim=(lo[1], hi[1]),
        xlabel='x',
        ylabel='y',
        title='plan view',
        aspect='equal',
    )
    ax2.legend(loc='lower right', fontsize=8)
    ax3.set(
        xlim=(lo[0], hi[0]),
        ylim=(lo[1], hi[1]),
        zlim=(lo[2], hi[2]),
        xlabel='x',
        ylabel='y',
        zlabel='z',
        title='3-D view',
    )
    ax3.view_init(elev=28, azim=-128)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    folder = os.path.dirname(os.path.abspath(out))
    os.makedirs(folder, exist_ok=True)
    # A name without an extension is written as PNG under that very name (matplotlib
    # would otherwise append '.png' and write somewhere the caller did not name).
    fig.savefig(out, dpi=110, format=None if os.path.splitext(str(out))[1] else 'png')
    plt.close(fig)
    return out
