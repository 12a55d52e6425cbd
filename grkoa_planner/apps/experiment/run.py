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
The paper's experiment: T trials of each algorithm on each forest, in parallel.

``grkoa-experiment --config simple_forest.yaml --config complex_forest.yaml --out DIR``
runs seeds ``0..T-1`` of every algorithm on every forest on one budget (population N, K
iterations: ``N (K + 1)`` evaluations for every algorithm) and writes one folder per
forest: ``summary.md`` (the paper's Tables 2-3 layout, the paper's numbers beside ours),
``summary.json``, ``trials.csv``, ``convergence.png``, ``trajectories.png`` and
``lengths.png`` (see experiment_report.py and experiment_plots.py), plus ``DIR/summary.md``
with every forest's table.

Settings the paper leaves open are changed per command, not by editing files:
``--set KEY=VALUE`` overrides a scenario parameter (``threats.hill_radius_scale=0.5``) or an
algorithm's hyper-parameter for every run of it (``planner.grkoa.vmax_frac=0.05``), and
``--variant LABEL=ALGO:KEY=VALUE,...`` adds a column ``LABEL`` that runs ``ALGO`` with
those hyper-parameters (``--variant grkoa-v0.05=grkoa:vmax_frac=0.05``), so a whole
sensitivity table is one command. After the tables, ``DIR/tests.md`` (and ``tests.json``)
holds paired Wilcoxon signed-rank tests on the per-seed lengths and costs (``--pairs``,
by default the first column against each other one), Holm-corrected over all of them, and
``DIR/compact.md`` one row per column and forest.

Where the trials run (batch.py): in this process (``--jobs 1``), on a local process pool
(``--jobs N``, by default one process per core), or on a Dask cluster (``--scheduler
ADDRESS``, or ``--scheduler local`` for a LocalCluster of ``--jobs`` workers). Each
finished trial is appended at once to ``DIR.partial/trials.jsonl``; the outputs are
written when every trial is in and replace ``DIR`` as a whole (output.py). Ctrl-C keeps
the finished trials, and ``--resume`` runs only the others.

Determinism: a trial depends only on its task (the scenario's parameters, algorithm,
hyper-parameters, seed, population, iterations): it owns a ``numpy.random.Generator``
seeded with its seed and shares no state with the others, and the trials are sorted by
(forest, algorithm, seed) before any statistic is taken. So on one set of library versions,
every key of ``summary.json`` except ``run`` (wall times, job count, versions), and every
column of ``trials.csv`` except ``seconds``, are the same bit for bit whatever ``--jobs``
or ``--scheduler``, and after a ``--resume``.
"""

import argparse
from dataclasses import dataclass
import functools
import hashlib
import json
import os
import sys
import time
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from .batch import (
    add_arguments as add_batch_arguments,
    check_arguments as check_batch_arguments,
    options as batch_options,
    TaskError,
)
from .output import OutputFolder
from .progress import make_progress
from .report import (
    compact_table,
    CONVERGED_LENGTH,
    markdown_table,
    paired_tests,
    summarize,
    tests_markdown,
    write_trials_csv,
)
from ...resources import config_path
from ...settings import PAPER_MODE

DEFAULT_ALGORITHMS = ('grkoa', 'koa', 'pso', 'woa')
DEFAULT_CONFIGS = ('simple_forest.yaml', 'complex_forest.yaml')
PIPELINE_SUFFIX = '+pipeline'


@dataclass(frozen=True, eq=False)
class Trial:
    """One plan of the experiment, reduced to what the outputs need."""

    forest: str
    algorithm: str
    seed: int
    length: float
    cost: float
    feasible: bool
    seconds: float
    evaluations: int
    iterations: int
    min_clearance: float
    min_threat_distance: float
    reason: str
    history: np.ndarray  # (iterations + 1,) best cost after init and each iteration
    path: np.ndarray  # (M, 3) smoothed path
    waypoints: np.ndarray  # (n, 3) optimised waypoints


def column_algorithm(columns, column: str):
    """(algorithm, hyper-parameter overrides) of a column; ``X+pipeline`` runs X's."""
    if column in columns:
        return columns[column]
    if column.endswith(PIPELINE_SUFFIX):
        return column[: -len(PIPELINE_SUFFIX)], {}
    return column, {}


def _scenario(path: str, overrides: Tuple[Tuple[str, Any], ...] = ()):
    """
    Load a scenario with the --set overrides (flat values), once per file content.

    Keyed by what the file holds, not by its name alone: a process that runs the
    experiment again after the file changed (a script, a test) reads the new one.
    """
    try:
        with open(path, 'rb') as fh:
            digest = hashlib.sha256(fh.read()).hexdigest()
    except OSError:
        digest = ''  # Scenario.from_yaml says what is wrong with the path
    return _scenario_of(path, digest, overrides)


@functools.lru_cache(maxsize=16)
def _scenario_of(path: str, digest: str, overrides: Tuple[Tuple[str, Any], ...]):
    from ...world.scenario import Scenario

    scenario = Scenario.from_yaml(path)
    if overrides:
        scenario = Scenario.from_dict({**scenario.to_parameters(), **dict(overrides)})
    return scenario


@functools.lru_cache(maxsize=16)
def _scenario_from(parameters: str):
    """Build a scenario from its parameters' JSON once per worker process."""
    from ...world.scenario import Scenario

    return Scenario.from_dict(json.loads(parameters))


def trial_tasks(
    forests: Mapping[str, Any],
    algorithms: Sequence[str],
    trials: int,
    population: Optional[int],
    iterations: Optional[int],
    columns: Optional[Mapping[str, Tuple[str, Dict[str, Any]]]] = None,
) -> List[dict]:
    """
    Return one batch task per (forest, column, seed), in that order.

    ``forests`` maps a forest name to its Scenario (--set applied); each task carries that
    scenario's parameters, the column's algorithm, hyper-parameters and mode (the paper's
    algorithm alone, or the pipeline for ``X+pipeline``), the budget and the seed: all a
    worker needs (``run_trial``). ``population``/``iterations`` None: the forest file's
    planner.* keys, else the defaults. ``columns`` maps a column to (algorithm, hyper).
    """
    columns = columns or {}
    tasks = []
    for forest, scenario in forests.items():
        parameters = scenario.to_parameters()
        for column in algorithms:
            name, hyper = column_algorithm(columns, column)
            # 'grkoa+pipeline' (--refine): the planning pipeline around the same algorithm;
            # every other column is the paper's algorithm alone, whatever the file says.
            mode = (
                {'refine': True, 'seeding': 'corridors'}
                if column.endswith(PIPELINE_SUFFIX)
                else dict(PAPER_MODE)
            )
            for seed in range(trials):
                tasks.append(
                    {
                        'id': f'{forest}/{column}/{seed}',
                        'forest': forest,
                        'column': column,
                        'algorithm': name,
                        'hyper': dict(hyper),
                        'mode': mode,
                        'population': population,
                        'iterations': iterations,
                        'seed': seed,
                        'scenario': parameters,
                    }
                )
    return tasks


def run_trial(task: dict) -> dict:
    """Plan one task of ``trial_tasks``; return its record (plain data, see Trial)."""
    from ...planning.planner import plan, UNSET

    scenario = _scenario_from(json.dumps(task['scenario'], sort_keys=True))
    r = plan(
        scenario,
        algorithm=task['algorithm'],
        population=UNSET if task['population'] is None else task['population'],
        iterations=UNSET if task['iterations'] is None else task['iterations'],
        seed=task['seed'],
        hyper=task['hyper'] or None,
        **task['mode'],
    )
    return {
        'forest': task['forest'],
        'algorithm': task['column'],
        'seed': task['seed'],
        'length': float(r.length),
        'cost': float(r.cost),
        'feasible': bool(r.feasible),
        'seconds': float(r.seconds),
        'evaluations': int(r.evaluations),
        'iterations': len(r.history) - 1,
        'min_clearance': float(r.check.min_clearance),
        'min_threat_distance': float(r.check.min_threat_distance),
        'reason': r.reason,
        'history': np.asarray(r.history, dtype=float).tolist(),
        'path': np.asarray(r.path, dtype=float).tolist(),
        'waypoints': np.asarray(r.waypoints, dtype=float).tolist(),
    }


def trial_of(record: dict) -> Trial:
    """Return the Trial of a ``run_trial`` record."""
    fields = {k: record[k] for k in Trial.__dataclass_fields__}
    fields['history'] = np.asarray(record['history'], dtype=float)
    fields['path'] = np.asarray(record['path'], dtype=float).reshape(-1, 3)
    fields['waypoints'] = np.asarray(record['waypoints'], dtype=float).reshape(-1, 3)
    return Trial(**fields)


def run_trials(
    forests: Mapping[str, Any],
    algorithms: Sequence[str],
    trials: int,
    population: Optional[int],
    iterations: Optional[int],
    columns: Optional[Mapping[str, Tuple[str, Dict[str, Any]]]] = None,
    **batch,
) -> List[Trial]:
    """
    Run every (forest, column, seed) and return the trials sorted by those three.

    ``forests`` maps a forest name to its Scenario; ``batch`` are the options of
    ``batch.iter_batch`` (``jobs``, ``scheduler``, ``journal``, ``resume``, ``progress``):
    where the trials run changes none of their numbers but ``seconds``.
    """
    from .batch import run_batch

    records = run_batch(
        run_trial,
        trial_tasks(forests, algorithms, trials, population, iterations, columns),
        **batch,
    )
    return [trial_of(r) for r in records]  # the tasks' order: forest, column, seed


def _parser():
    p = argparse.ArgumentParser(
        prog='grkoa-experiment',
        description="The GRKOA paper's experiment: T trials of each algorithm on each "
        "forest, with the paper's tables, convergence curves and paths.",
        epilog='Settings: a flag given here overrides the same planner.* key of each '
        '--config file, which overrides the built-in default; every other planner.* '
        'and cost.* key of the file applies as it does in the node. The algorithms '
        'are --algorithms and the seeds 0..T-1, whatever the file says.',
    )
    p.add_argument(
        '--config',
        action='append',
        metavar='FILE',
        help='scenario file, repeat for several forests; bundled names work '
        f'(default: {" and ".join(DEFAULT_CONFIGS)})',
    )
    p.add_argument('--trials', type=int, default=100, help='seeds 0..T-1 (default 100)')
    p.add_argument(
        '--algorithms',
        default=','.join(DEFAULT_ALGORITHMS),
        help='comma-separated; ablation variants allowed (default %(default)s)',
    )
    p.add_argument(
        '--population',
        type=int,
        default=None,
        help="population N (default: each file's planner.population, else 30, the paper)",
    )
    p.add_argument(
        '--iterations',
        type=int,
        default=None,
        help="iterations K (default: each file's planner.iterations, else 50, the paper)",
    )
    p.add_argument(
        '--set',
        action='append',
        default=[],
        metavar='KEY=VALUE',
        dest='overrides',
        help='override a scenario parameter of every forest '
        '(threats.from_hills=true, threats.hill_radius_scale=0.5) or a '
        'hyper-parameter of every run of an algorithm and its variants '
        '(planner.grkoa.vmax_frac=0.05, planner.koa.update_order=sequential); '
        'VALUE is read as YAML; repeatable',
    )
    p.add_argument(
        '--variant',
        action='append',
        default=[],
        metavar='LABEL=ALGO:K=V,...',
        help='add a column LABEL that runs ALGO with hyper-parameters K=V '
        '(e.g. grkoa-v0.05=grkoa:vmax_frac=0.05); repeatable; the columns '
        'follow --algorithms unless --algorithms names them',
    )
    p.add_argument(
        '--pairs',
        default=None,
        metavar='A:B,...',
        help='column pairs for the paired tests (default: the first column '
        'against each other one)',
    )
    p.add_argument(
        '--refine',
        action='store_true',
        help='add a column ALGO+pipeline per column for the planning pipeline '
        "(corridor seeding + gradient refinement, plan()'s default) around "
        "the same algorithm; the plain columns stay the paper's algorithms",
    )
    p.add_argument(
        '--out',
        required=True,
        metavar='DIR',
        help='output folder, replaced as a whole when the run ends (new, empty, '
        'or an earlier output of grkoa-experiment); meanwhile DIR.partial '
        'holds the finished trials for --resume',
    )
    add_batch_arguments(p, 'trials')
    return p


def _fail(message: str) -> int:
    print(f'grkoa-experiment: error: {message}', file=sys.stderr)
    return 2


def _yaml_value(text: str):
    import yaml

    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text


def _key_values(text: str, what: str) -> Dict[str, Any]:
    """'k=v,k=v' -> {k: v}, values read as YAML; ValueError naming ``what``."""
    out = {}
    for item in filter(None, (t.strip() for t in text.split(','))):
        key, eq, value = item.partition('=')
        if not eq or not key.strip():
            raise ValueError(f'{what}: {item!r} is not KEY=VALUE')
        out[key.strip()] = _yaml_value(value.strip())
    return out


def _not_flat(value) -> str:
    """'' for a scalar or a flat list of scalars, else the offending value as text."""
    scalar = (bool, int, float, str, type(None))
    if isinstance(value, scalar):
        return ''
    if isinstance(value, list) and all(isinstance(v, scalar) for v in value):
        return ''
    return repr(value)


def _check_options(args, algorithms):
    """
    Parse --set, --variant and --pairs.

    Return (columns, overrides, column mapping, pairs) or an error message: ``overrides``
    are the scenario keys of --set, the mapping gives every column its (algorithm, hyper).
    """
    from ...planning.optimizers import (
        ALGORITHM_NAMES,
        hyper_parameters,
        make_optimizer,
        OPTIMIZERS,
        VARIANTS,
    )
    from ...world.scenario import PARAMETER_NAMES

    scenario_keys = set(PARAMETER_NAMES.values()) | {'frame_id'}
    overrides, planner = {}, {}
    for text in args.overrides:
        key, eq, value = text.partition('=')
        key = key.strip()
        if not eq:
            return f'--set {text!r} is not KEY=VALUE'
        value = _yaml_value(value.strip())
        problem = _not_flat(value)
        if problem:
            return (
                f'--set {text!r}: {key} takes a number, a string, a boolean or a flat list '
                f'of them, not {problem}'
            )
        if key in scenario_keys:
            # A tuple, not a list: the overrides key the per-process scenario cache.
            overrides[key] = tuple(value) if isinstance(value, list) else value
            continue
        parts = key.split('.')
        if (
            len(parts) == 3
            and parts[0] == 'planner'
            and parts[1] in OPTIMIZERS
            and parts[2] in hyper_parameters(parts[1])
        ):
            planner.setdefault(parts[1], {})[parts[2]] = value
            continue
        return (
            f'--set {text!r}: {key!r} is neither a scenario parameter nor '
            'planner.<algorithm>.<hyper-parameter> of ' + ', '.join(OPTIMIZERS)
        )
    variants = {}
    for text in args.variant:
        label, eq, rest = text.partition('=')
        label = label.strip()
        base, _, kv = rest.partition(':')
        base = base.strip()
        if not eq or not label or base not in ALGORITHM_NAMES:
            return (
                f'--variant {text!r} must be LABEL=ALGO:KEY=VALUE,... with ALGO one of '
                f'{", ".join(ALGORITHM_NAMES)}'
            )
        if label in ALGORITHM_NAMES or label in variants:
            return f'--variant {text!r}: the label {label!r} is already taken'
        try:
            variants[label] = (base, _key_values(kv, f'--variant {text!r}'))
        except ValueError as exc:
            return str(exc)
    columns = list(algorithms) + [v for v in variants if v not in algorithms]
    unknown = [a for a in columns if a not in ALGORITHM_NAMES and a not in variants]
    if unknown:
        return (
            f'--algorithms {args.algorithms!r}: unknown name(s) '
            f'{", ".join(map(repr, unknown))}; choose from '
            f'{", ".join(ALGORITHM_NAMES)} or a --variant label'
        )
    mapping = {}
    for col in columns:
        name, hyper = variants.get(col, (col, {}))
        base = VARIANTS[name][0] if name in VARIANTS else name
        hyper = {**planner.get(base, {}), **hyper}
        try:
            make_optimizer(name, **hyper)
        except ValueError as exc:
            return f'column {col!r}: {exc}'
        if col != name or hyper:
            mapping[col] = (name, hyper)
    if args.pairs is None:
        pairs = [(columns[0], c) for c in columns[1:]]
    else:
        pairs = []
        for item in filter(None, (t.strip() for t in args.pairs.split(','))):
            a, colon, b = item.partition(':')
            if not colon or a not in columns or b not in columns or a == b:
                return (
                    f'--pairs {args.pairs!r}: {item!r} must be A:B with two different '
                    f'columns of {", ".join(columns)}'
                )
            pairs.append((a, b))
    return columns, tuple(sorted(overrides.items(), key=lambda kv: kv[0])), mapping, pairs


def _check_args(args):
    """Return (algorithms, {forest: (path, Scenario)}, options), or an error message."""
    from ...planning.optimizers import ALGORITHM_NAMES

    algorithms = [a.strip() for a in args.algorithms.split(',') if a.strip()]
    labels = set()
    for text in args.variant:
        labels.add(text.partition('=')[0].strip())
    bad = [a for a in algorithms if a not in ALGORITHM_NAMES and a not in labels]
    if bad or not algorithms:
        return (
            f'--algorithms {args.algorithms!r}: unknown name(s) '
            f'{", ".join(map(repr, bad)) or "(none given)"}; choose from '
            f'{", ".join(ALGORITHM_NAMES)}'
        )
    if len(set(algorithms)) != len(algorithms):
        return f'--algorithms {args.algorithms!r} names an algorithm twice'
    for name, low in (('trials', 1), ('population', 2), ('iterations', 1)):
        value = getattr(args, name)
        if value is not None and value < low:
            return f'--{name}={value} must be >= {low}'
    from ...errors import PlanInputError
    from ...resources import check_output_dir

    try:
        check_output_dir(args.out, '--out')
    except PlanInputError as exc:
        return str(exc)
    problem = check_batch_arguments(args)
    if problem:
        return problem
    options = _check_options(args, algorithms)
    if isinstance(options, str):
        return options
    if getattr(args, 'refine', False):
        # One pipeline column per column, paired with it: the same algorithm and settings.
        columns, overrides, mapping, pairs = options
        piped = [c + PIPELINE_SUFFIX for c in columns]
        mapping = dict(mapping)
        for c, p in zip(columns, piped):
            if c in mapping:
                mapping[p] = mapping[c]
        options = (
            list(columns) + piped,
            overrides,
            mapping,
            list(pairs) + list(zip(columns, piped)),
        )
    algorithms, overrides = options[0], options[1]
    forests = {}
    for name in args.config or DEFAULT_CONFIGS:
        try:
            path = os.path.abspath(config_path(name))
            scenario = _scenario(path, overrides)
        except ValueError as exc:
            return f'--config {name!r}: {exc}'
        forest = os.path.splitext(os.path.basename(path))[0]
        problem = _check_plannable(scenario, algorithms, args, options[2])
        if problem:
            return f'--config {name!r}: {problem}'
        if forest in forests:
            return f'--config {name!r}: a forest named {forest!r} is given twice'
        forests[forest] = (path, scenario)
    return algorithms, forests, options


def _check_plannable(scenario, algorithms, args, columns=None) -> str:
    """Build every column's problem once (no optimisation): '' or the refusal."""
    from ...planning.optimizers import make_optimizer
    from ...planning.planner import build_problem, resolve_settings, UNSET

    columns = columns or {}
    for a in algorithms:
        name, hyper = column_algorithm(columns, a)
        try:
            s = resolve_settings(
                scenario,
                algorithm=name,
                seed=0,
                population=UNSET if args.population is None else args.population,
                iterations=UNSET if args.iterations is None else args.iterations,
            )
            problem = build_problem(scenario, settings=s, hyper=hyper or None)
            make_optimizer(name, problem.hyper)
        except ValueError as exc:
            return str(exc)
    return ''


def _write_forest(
    folder, forest, path, scenario, trials, algorithms, args, jobs, options=None
) -> str:
    """Write one forest's summary.json, summary.md, trials.csv and plots; return the table."""
    from . import plots

    os.makedirs(folder, exist_ok=True)
    from ...planning.planner import resolve_settings, UNSET

    s = resolve_settings(
        scenario,
        population=UNSET if args.population is None else args.population,
        iterations=UNSET if args.iterations is None else args.iterations,
    )
    settings = {
        'trials': args.trials,
        'population': s.population,
        'iterations': s.iterations,
        'algorithms': algorithms,
        'waypoints': s.waypoints,
        'samples': s.samples,
        'cost': s.cost.options(),
        'converged_threshold': CONVERGED_LENGTH,
    }
    columns = {}
    if options is not None:
        _, overrides, columns, _ = options
        if overrides:
            settings['set'] = dict(overrides)
        if columns:
            settings['columns'] = {
                c: {'algorithm': a, 'hyper': h} for c, (a, h) in columns.items()
            }
    hyper = {}
    for a in algorithms:
        name, given = column_algorithm(columns, a)
        hyper[a] = {**s.hyper(name).to_dict(), **given}
    summary = summarize(forest, path, trials, algorithms, settings, hyper)
    summary['run'].update(
        {'jobs': jobs, 'python': sys.version.split()[0], 'numpy': np.__version__}
    )
    if args.scheduler is not None:
        summary['run']['scheduler'] = args.scheduler
    with open(os.path.join(folder, 'summary.json'), 'w', encoding='utf-8') as fh:
        json.dump(summary, fh, indent=2)
        fh.write('\n')
    table = markdown_table(summary)
    with open(os.path.join(folder, 'summary.md'), 'w', encoding='utf-8') as fh:
        fh.write(table)
    write_trials_csv(os.path.join(folder, 'trials.csv'), trials)
    plots.convergence(trials, algorithms, os.path.join(folder, 'convergence.png'), forest)
    plots.lengths(
        trials, algorithms, os.path.join(folder, 'lengths.png'), forest, CONVERGED_LENGTH
    )
    plots.trajectories(
        scenario, trials, algorithms, os.path.join(folder, 'trajectories.png'), forest
    )
    return table


def _is_output(path: str) -> bool:
    """Say whether ``path`` holds an earlier grkoa-experiment output (its summary.md)."""
    try:
        with open(os.path.join(path, 'summary.md'), encoding='utf-8') as fh:
            return fh.readline().startswith('# grkoa-experiment')
    except (OSError, UnicodeDecodeError):
        return False


def _write_outputs(folder, forests, trials, algorithms, args, jobs, options):
    """Write every output into ``folder``; return (tables, compact table, tests table)."""
    pairs = options[3]
    tables = [
        _write_forest(
            os.path.join(folder, forest),
            forest,
            path,
            scenario,
            [t for t in trials if t.forest == forest],
            algorithms,
            args,
            jobs,
            options,
        )
        for forest, (path, scenario) in forests.items()
    ]
    with open(os.path.join(folder, 'summary.md'), 'w', encoding='utf-8') as fh:
        fh.write('# grkoa-experiment\n\n' + '\n'.join(tables))
    tests = paired_tests(trials, list(forests), pairs)
    with open(os.path.join(folder, 'tests.json'), 'w', encoding='utf-8') as fh:
        json.dump(tests, fh, indent=2)
        fh.write('\n')
    tests_md = tests_markdown(tests)
    compact = compact_table(trials, list(forests), algorithms)
    with open(os.path.join(folder, 'tests.md'), 'w', encoding='utf-8') as fh:
        fh.write(tests_md)
    with open(os.path.join(folder, 'compact.md'), 'w', encoding='utf-8') as fh:
        fh.write(compact)
    return tables, compact, tests_md


def main(argv=None) -> int:
    """Run ``grkoa-experiment``; return the exit status (2 bad arguments, 130 Ctrl-C)."""
    from .batch import read_journal
    from ...errors import PlanInputError

    args = _parser().parse_args(argv)
    t0 = time.perf_counter()
    checked = _check_args(args)
    if isinstance(checked, str):
        return _fail(checked)
    algorithms, forests, options = checked
    out = OutputFolder(args.out, '--out', owns=_is_output)
    try:
        found = out.prepare(resume=args.resume)
    except PlanInputError as exc:
        return _fail(str(exc))
    if found:
        print(
            f'grkoa-experiment: --resume: {found} finished trials in {out.journal}; those '
            'with the same inputs are kept'
            if args.resume
            else f'grkoa-experiment: starting over; the {found} finished trials of an earlier '
            f'run in {out.journal} are dropped (--resume keeps them)',
            file=sys.stderr,
        )
    batch = batch_options(args, out.journal, 'grkoa-experiment')
    jobs = batch['jobs'] if args.scheduler in (None, 'local') else 0
    total = len(forests) * len(algorithms) * args.trials
    try:
        trials = run_trials(
            {f: sc for f, (_, sc) in forests.items()},
            algorithms,
            args.trials,
            args.population,
            args.iterations,
            options[2],
            progress=make_progress('trials'),
            **batch,
        )
        t_trials = time.perf_counter() - t0
        tables, compact, tests_md = _write_outputs(
            out.result, forests, trials, algorithms, args, jobs, options
        )
        out.commit()
    except KeyboardInterrupt:
        kept = len(read_journal(out.journal))
        print(
            f'\ngrkoa-experiment: interrupted; {kept} of {total} trials are kept in '
            f'{out.journal}, and {args.out} is as it was: run the same command with '
            '--resume to run only the others',
            file=sys.stderr,
        )
        return 130
    except PlanInputError as exc:  # --scheduler: no Dask, or no scheduler there
        out.abandon()
        return _fail(str(exc))
    except TaskError as exc:
        print(
            f'grkoa-experiment: error: {exc}; the finished trials are kept in '
            f'{out.journal} (--resume)',
            file=sys.stderr,
        )
        return 1
    wall = time.perf_counter() - t0
    print('\n'.join(tables))
    print(compact)
    print(tests_md)
    print(f'wrote {", ".join(os.path.join(args.out, f) for f in forests)}')
    where = (
        f'{jobs} job{"s" if jobs > 1 else ""}'
        if args.scheduler is None
        else f'Dask scheduler {args.scheduler}'
    )
    print(
        f'total wall time {wall:.1f} s ({len(trials)} trials in {t_trials:.1f} s with '
        f'{where}, outputs in {wall - t_trials:.1f} s)'
    )
    return 0
