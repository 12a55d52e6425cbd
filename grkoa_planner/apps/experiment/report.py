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
The experiment's numbers: the paper's metrics, summary.json, summary.md and trials.csv.

Metrics (docs/ALGORITHMS.md §5.3-7), per algorithm over its T runs: average, shortest and
sample variance (ddof=1, MATLAB's ``var``) of the trajectory length, the count of runs with
length <= 210 ("convergences"), the effective trajectory rate (% of runs whose path is
feasible), and mean and median cost. The paper's five rows cover **all** runs, feasible or
not; the ``feasible_*`` rows repeat the length statistics over the feasible runs only.

Paired tests (``paired_tests``): for one seed every algorithm starts from the same initial
population (the same generator, seeded with the seed, draws it first; the budget is the
same), so the runs of two algorithms on one seed are pairs, not independent samples. The
test is the two-sided Wilcoxon signed-rank test on the per-seed differences
(``scipy.stats.wilcoxon``), of the lengths and of the costs, and the p-values are
Holm-corrected over every test one command reports.

Trials are duck-typed: anything with the fields of ``experiment.Trial``.
"""

import csv
import math
import os
from typing import List, Optional, Sequence

import numpy as np

CONVERGED_LENGTH = 210.0  # the paper's "convergences <= 210" threshold

# The paper's Tables 2 (simple forest) and 3 (complex forest): MATLAB, pop 30, 50
# iterations, 100 trials; values in the order of PAPER_METRICS.
PAPER = {
    'simple': {
        'pso': (158.08, 152.94, 22.77, 100, 100),
        'woa': (171.78, 153.24, 325.78, 95, 99),
        'koa': (170.99, 158.86, 62.22, 100, 100),
        'grkoa': (158.45, 153.56, 11.51, 100, 100),
    },
    'complex': {
        'pso': (169.44, 156.78, 124.73, 96, 98),
        'woa': (195.54, 160.78, 820.84, 55, 76),
        'koa': (196.88, 163.58, 464.37, 78, 100),
        'grkoa': (168.92, 157.72, 76.92, 100, 100),
    },
}
PAPER_METRICS = ('mean_length', 'min_length', 'var_length', 'converged', 'effective_rate')

# (metric key, row label, format) of summary.md; the first five are the paper's rows.
ROWS = (
    ('mean_length', 'average trajectory', '{:.2f}'),
    ('min_length', 'shortest trajectory', '{:.2f}'),
    ('var_length', 'trajectory variance', '{:.2f}'),
    ('converged', f'convergences ≤ {CONVERGED_LENGTH:g}', '{:d}'),
    ('effective_rate', 'effective trajectory rate (%)', '{:.0f}'),
    ('feasible_mean_length', 'average trajectory, feasible runs only', '{:.2f}'),
    ('feasible_min_length', 'shortest trajectory, feasible runs only', '{:.2f}'),
    ('feasible_var_length', 'trajectory variance, feasible runs only', '{:.2f}'),
    ('feasible_converged', f'feasible and ≤ {CONVERGED_LENGTH:g}', '{:d}'),
    ('mean_cost', 'mean cost', '{:.2f}'),
    ('median_cost', 'median cost', '{:.2f}'),
    ('evaluations', 'evaluations per run', '{:d}'),
)
CSV_COLUMNS = (
    'forest',
    'algorithm',
    'seed',
    'length',
    'cost',
    'feasible',
    'seconds',
    'evaluations',
    'iterations',
    'min_clearance',
    'min_threat_distance',
    'reason',
    'waypoints',
)
NOTE = (
    "Each cell: ours, then the paper's MATLAB value in parentheses where it has one. "
    "The first five rows are the paper's; their length statistics cover **all** runs, "
    'feasible or not (the effective-rate row says how many were feasible). Variances '
    'are sample variances (ddof=1, MATLAB `var`). The rows below them cover the '
    'feasible runs only, then cost, budget and wall time.'
)


def compute_metrics(lengths, feasible, costs, threshold: float = CONVERGED_LENGTH) -> dict:
    """
    Compute the paper's metrics from per-trial lengths, feasibility and costs, each (T,).

    ``mean/min/var_length`` and ``converged`` cover **all** runs, feasible or not, as in
    the paper (whose effective-rate row counts the infeasible ones separately);
    ``feasible_*`` cover the feasible runs only. Variances are sample variances (ddof=1,
    MATLAB's ``var``); a statistic of too few runs (none, or one for a variance) is None.
    """
    L = np.asarray(lengths, dtype=float)
    ok = np.asarray(feasible, dtype=bool)
    c = np.asarray(costs, dtype=float)
    if not (L.ndim == 1 and L.shape == ok.shape == c.shape and L.size):
        raise ValueError(
            f'lengths {L.shape}, feasible {ok.shape} and costs {c.shape} '
            'must be equal, non-empty vectors'
        )

    def stats(x, prefix):
        return {
            prefix + 'mean_length': float(x.mean()) if x.size else None,
            prefix + 'min_length': float(x.min()) if x.size else None,
            prefix + 'var_length': float(x.var(ddof=1)) if x.size > 1 else None,
        }

    return {
        'runs': int(L.size),
        **stats(L, ''),
        'converged': int(np.count_nonzero(L <= threshold)),
        'effective_rate': float(100.0 * np.count_nonzero(ok) / L.size),
        'feasible_runs': int(np.count_nonzero(ok)),
        **stats(L[ok], 'feasible_'),
        'feasible_converged': int(np.count_nonzero(ok & (L <= threshold))),
        'mean_cost': float(c.mean()),
        'median_cost': float(np.median(c)),
    }


def paper_forest(name: str) -> Optional[str]:
    """Say which of the paper's forests a config name matches: 'simple', 'complex' or None."""
    stem = os.path.splitext(os.path.basename(name))[0].lower()
    hits = [k for k in PAPER if k in stem]
    return hits[0] if len(hits) == 1 else None


def jsonable(x):
    """Convert to plain JSON types; NaN and inf become None (JSON has neither)."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [jsonable(v) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    return x if x is None or isinstance(x, str) else str(x)


def summarize(
    forest: str, config: str, trials, algorithms: Sequence[str], settings: dict, hyper: dict = None
) -> dict:
    """
    Build summary.json of one forest; every key but ``run`` is independent of --jobs.

    ``hyper``: algorithm -> the hyper-parameters its trials used (default: the defaults).
    """
    from ...planning.optimizers import hyper_parameters

    table, seconds = {}, {}
    for a in algorithms:
        ts = [t for t in trials if t.algorithm == a]
        table[a] = compute_metrics(
            [t.length for t in ts], [t.feasible for t in ts], [t.cost for t in ts]
        )
        table[a]['evaluations'] = int(round(np.mean([t.evaluations for t in ts])))
        seconds[a] = float(np.mean([t.seconds for t in ts]))
    key = paper_forest(forest)
    return jsonable(
        {
            'forest': forest,
            'config': os.path.basename(config),
            'paper_forest': key,
            'settings': settings,
            'length_statistics_cover': 'mean/min/var_length and converged: all runs; '
            'feasible_*: feasible runs only',
            'algorithms': table,
            'hyper_parameters': hyper or {a: hyper_parameters(a) for a in algorithms},
            'paper': {a: dict(zip(PAPER_METRICS, v)) for a, v in PAPER.get(key, {}).items()},
            'run': {'mean_seconds': seconds},  # timing-dependent: left out of comparisons
        }
    )


def markdown_table(summary: dict) -> str:
    """Lay out the paper's table: one column per algorithm, 'ours (paper)' in each cell."""
    algs = list(summary['algorithms'])
    paper = summary['paper']
    s = summary['settings']
    lines = [
        f'## {summary["forest"]} ({summary["config"]})',
        '',
        f'{s["trials"]} trials per algorithm (seeds 0..{s["trials"] - 1}), population '
        f'{s["population"]}, {s["iterations"]} iterations, {s["waypoints"]} waypoints, '
        f'{s["samples"]} samples.',
        '',
        NOTE,
        '',
        '| metric | ' + ' | '.join(a.upper() for a in algs) + ' |',
        '|---|' + '---:|' * len(algs),
    ]
    for key, label, fmt in ROWS:
        cells = []
        for a in algs:
            v = summary['algorithms'][a].get(key)
            cell = '–' if v is None else fmt.format(v)
            if key in PAPER_METRICS and a in paper:
                cell += ' (' + fmt.format(paper[a][key]) + ')'
            cells.append(cell)
        lines.append(f'| {label} | ' + ' | '.join(cells) + ' |')
    ms = summary['run']['mean_seconds']
    lines.append(
        '| mean wall time (ms) | ' + ' | '.join(f'{1e3 * ms[a]:.1f}' for a in algs) + ' |'
    )
    return '\n'.join(lines) + '\n'


def write_trials_csv(path: str, trials):
    """Write one row per trial; floats in full precision; waypoints as 'x y z; x y z; ...'."""
    with open(path, 'w', newline='', encoding='utf-8') as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for t in trials:
            wp = '; '.join(' '.join(_full(v) for v in p) for p in t.waypoints)
            w.writerow(
                [
                    t.forest,
                    t.algorithm,
                    t.seed,
                    _full(t.length),
                    _full(t.cost),
                    bool(t.feasible),
                    _full(t.seconds),
                    t.evaluations,
                    t.iterations,
                    _full(t.min_clearance),
                    _full(t.min_threat_distance),
                    t.reason,
                    wp,
                ]
            )


def _full(x) -> str:
    """Shortest text that reads back as the same float ('inf' for infinity)."""
    return repr(float(x))


def holm(pvalues: Sequence[float]) -> List[float]:
    """Holm's step-down adjusted p-values, in the input order."""
    p = np.asarray(pvalues, dtype=float)
    m = p.size
    order = np.argsort(p, kind='stable')
    adjusted = np.empty(m)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[i]))
        adjusted[i] = running
    return adjusted.tolist()


def paired_tests(trials, forests: Sequence[str], pairs, metrics=('length', 'cost')) -> list:
    """
    Paired Wilcoxon signed-rank tests of column A against B, per forest and metric.

    Runs are paired by seed (same seed, same initial population). Each row: forest, a, b,
    metric, n pairs, mean and median of A - B, how often A < B and B < A, the two-sided
    p-value and its Holm adjustment over all rows. All-zero differences give p = 1.
    """
    from scipy.stats import wilcoxon

    rows = []
    for forest in forests:
        by = {}
        for t in trials:
            if t.forest == forest:
                by.setdefault(t.algorithm, {})[t.seed] = t
        for a, b in pairs:
            seeds = sorted(set(by.get(a, {})) & set(by.get(b, {})))
            if not seeds:
                continue
            for metric in metrics:
                x = np.array([getattr(by[a][s], metric) for s in seeds], dtype=float)
                y = np.array([getattr(by[b][s], metric) for s in seeds], dtype=float)
                d = x - y
                p = 1.0 if not np.any(d) else float(wilcoxon(x, y).pvalue)
                rows.append(
                    {
                        'forest': forest,
                        'a': a,
                        'b': b,
                        'metric': metric,
                        'pairs': len(seeds),
                        'mean_diff': float(d.mean()),
                        'median_diff': float(np.median(d)),
                        'a_better': int(np.count_nonzero(d < 0)),
                        'b_better': int(np.count_nonzero(d > 0)),
                        'p': p,
                    }
                )
    for row, adj in zip(rows, holm([r['p'] for r in rows])):
        row['p_holm'] = adj
    return jsonable(rows)


def _p(x) -> str:
    return f'{x:.2g}' if x < 0.01 else f'{x:.3f}'


def tests_markdown(rows) -> str:
    """The paired tests as a markdown table (A - B: negative means A is shorter/cheaper)."""
    lines = [
        '## Paired tests',
        '',
        'Two-sided Wilcoxon signed-rank tests on per-seed differences A - B (runs '
        'paired by seed: the same seed gives every algorithm the same initial '
        f'population); Holm-adjusted over the {len(rows)} tests of this table.',
        '',
        '| forest | A | B | metric | pairs | mean A - B | median A - B | A better | '
        'B better | p | p (Holm) |',
        '|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|',
    ]
    for r in rows:
        lines.append(
            f'| {r["forest"]} | {r["a"]} | {r["b"]} | {r["metric"]} | {r["pairs"]} '
            f'| {r["mean_diff"]:+.2f} | {r["median_diff"]:+.2f} | {r["a_better"]} '
            f'| {r["b_better"]} | {_p(r["p"])} | {_p(r["p_holm"])} |'
        )
    return '\n'.join(lines) + '\n'


def compact_table(trials, forests: Sequence[str], columns: Sequence[str]) -> str:
    """One row per column: per forest its mean length, mean cost, effective rate (%)."""
    head = (
        '| column | '
        + ' | '.join(f'{f}: mean length | mean cost | feasible %' for f in forests)
        + ' |'
    )
    lines = ['## All columns', '', head, '|---|' + '---:|---:|---:|' * len(forests)]
    for c in columns:
        cells = []
        for f in forests:
            ts = [t for t in trials if t.forest == f and t.algorithm == c]
            m = compute_metrics(
                [t.length for t in ts], [t.feasible for t in ts], [t.cost for t in ts]
            )
            cells.append(
                f'{m["mean_length"]:.2f} | {m["mean_cost"]:.2f} | {m["effective_rate"]:.0f}'
            )
        lines.append(f'| {c} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'
