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

"""settings.py and the entry points that take it: plan(), grkoa-plan, grkoa-experiment."""

import contextlib
import csv
import dataclasses
import io
import json
import os
import subprocess

from grkoa_planner import errors, plan, Scenario
from grkoa_planner.apps.cli import experiment_main, plan_main
from grkoa_planner.path.cost import check_path
from grkoa_planner.planning.planner import build_problem, solve
from grkoa_planner.resources import config_path
from grkoa_planner.settings import check_resources, GRKOAHyper, KOAHyper, PlannerSettings, specs
import numpy as np
import pytest
import yaml

FOREST = config_path('simple_forest.yaml')


def forest_file(tmp_path, name='forest.yaml', **changes):
    """Write the simple forest's file with some keys changed (None: removed)."""
    with open(FOREST, encoding='utf-8') as fh:
        data = yaml.safe_load(fh)
    params = next(iter(data.values()))['ros__parameters']
    for key, value in changes.items():
        key = key.replace('__', '.')
        if value is None:
            params.pop(key, None)
        else:
            params[key] = value
    out = tmp_path / name
    out.write_text(yaml.safe_dump(data), encoding='utf-8')
    return str(out)


def cli(*args, module='plan'):
    """
    Run grkoa-plan (or, ``module='experiment'``, grkoa-experiment) on ``args``.

    In this process, through the entry point's function, its output captured: what a shell
    gets (exit code, stdout, stderr) without a new interpreter per call. test_cli runs the
    installed programs themselves.
    """
    out, err = io.StringIO(), io.StringIO()
    main = experiment_main if module == 'experiment' else plan_main
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(list(args))
        except SystemExit as exc:  # argparse's refusals and --help
            code = exc.code
    code = 0 if code is None else code
    return subprocess.CompletedProcess(list(args), code, out.getvalue(), err.getvalue())


def one_line_error(p):
    """Exit 2, one line on stderr, no traceback."""
    assert p.returncode == 2, (p.returncode, p.stderr)
    assert 'Traceback' not in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr
    return p.stderr


# ---- the model ---------------------------------------------------------------------------
def test_every_setting_is_declared_with_words_and_limits():
    names = [s.name for s in specs()]
    assert len(names) == len(set(names))
    for required in (
        'planner.algorithm',
        'planner.population',
        'planner.seed',
        'planner.refine',
        'planner.seeding',
        'planner.koa.update_order',
        'planner.grkoa.update_order',
        'planner.grkoa.levy_scale',
        'cost.check_spacing',
        'cost.threat_weight',
        'cost.penalty',
    ):
        assert required in names
    for s in specs():
        assert s.description and s.constraints, s.name
        assert 'ALGORITHMS' + '.md §' not in s.description.replace('docs/ALGORITHMS.md', '')
    beta = next(s for s in specs() if s.name == 'planner.grkoa.levy_beta')
    assert (beta.lo, beta.hi, beta.lo_open, beta.hi_open) == (0.0, 2.0, True, True)
    defaults = PlannerSettings()
    assert (defaults.refine, defaults.seeding, defaults.koa.update_order) == (
        True,
        'corridors',
        'snapshot',
    )


@pytest.mark.parametrize(
    'build, field',
    [
        (lambda: GRKOAHyper(levy_beta=2.0), 'planner.grkoa.levy_beta'),
        (lambda: GRKOAHyper(w_min=0.95), 'planner.grkoa.w_min'),
        (lambda: KOAHyper(update_order='random'), 'planner.koa.update_order'),
        (lambda: PlannerSettings(population=True), 'planner.population'),
        (lambda: PlannerSettings(seeding='grid'), 'planner.seeding'),
        (lambda: PlannerSettings().cost.replace(penalty=float('nan')), 'cost.penalty'),
    ],
)
def test_validation_names_the_field(build, field):
    with pytest.raises(errors.PlanInputError) as err:
        build()
    assert (err.value.field, err.value.code) == (field, errors.INVALID_PARAMETER)


def test_round_trip_and_unknown_keys():
    s = PlannerSettings.from_parameters(
        {'planner.grkoa.levy_scale': 0.05, 'cost.penalty': 10.0, 'uav.clearance': 1.0}
    )
    assert s.grkoa.levy_scale == 0.05 and s.cost.penalty == 10.0
    assert PlannerSettings.from_parameters(s.to_parameters()) == s
    with pytest.raises(errors.PlanInputError) as err:
        PlannerSettings.from_parameters({'planner.grkoa.levy_scael': 0.05})
    assert err.value.code == errors.UNKNOWN_PARAMETER
    assert 'did you mean planner.grkoa.levy_scale?' in str(err.value)


def test_koa_refuses_an_unknown_update_order():
    sc = Scenario.from_yaml(FOREST)
    with pytest.raises(errors.PlanInputError) as err:
        plan(sc, algorithm='koa', hyper={'update_order': 'random'}, iterations=1)
    assert err.value.field == 'planner.koa.update_order'


# ---- plan(): the file's keys apply, arguments override them ---------------------------------
def test_plan_takes_the_files_settings(tmp_path):
    # The optimiser alone (the paper's mode): the pipeline's corridors and refinement can
    # reach the same path whatever the optimiser's settings.
    paper = {'refine': False, 'seeding': 'random'}
    base = plan(Scenario.from_yaml(FOREST), seed=3, **paper)
    for key, value in (
        ('planner.grkoa.levy_scale', 0.05),
        ('cost.penalty', 10.0),
        ('planner.population', 12),
    ):
        changed = plan(Scenario.from_yaml(forest_file(tmp_path, **{key: value})), seed=3, **paper)
        assert not np.array_equal(changed.path, base.path), key
    seeded = plan(Scenario.from_yaml(forest_file(tmp_path, **{'planner.seed': 3})), **paper)
    assert seeded.seed == 3 and np.array_equal(seeded.path, base.path)
    assert np.array_equal(
        plan(Scenario.from_yaml(forest_file(tmp_path, **{'planner.seed': 3}))).path,
        plan(Scenario.from_yaml(FOREST), seed=3).path,
    )


def test_explicit_arguments_override_the_file(tmp_path):
    sc = Scenario.from_yaml(
        forest_file(
            tmp_path, **{'planner.population': 12, 'planner.seed': 5, 'cost.penalty': 10.0}
        )
    )
    r = plan(sc, population=8, iterations=2, seed=1, cost_options={'penalty': 1e3})
    ref = plan(Scenario.from_yaml(FOREST), population=8, iterations=2, seed=1)
    assert r.evaluations == 8 * 3 and np.array_equal(r.path, ref.path)
    explicit = PlannerSettings(population=8, iterations=2, seed=1)
    assert np.array_equal(plan(sc, settings=explicit).path, ref.path)


def test_build_problem_and_solve_are_plan():
    sc = Scenario.from_yaml(FOREST)
    settings = PlannerSettings(algorithm='pso', seed=4, iterations=5)
    problem = build_problem(sc, settings=settings)
    calls = []

    def counted(X):
        calls.append(len(X))
        return problem.cost(X)

    r = solve(dataclasses.replace(problem, objective=counted))
    ref = plan(sc, algorithm='pso', seed=4, iterations=5)
    assert np.array_equal(r.path, ref.path) and sum(calls) == ref.evaluations


# ---- resource limits and physical limits ------------------------------------------------
@pytest.mark.parametrize(
    'settings, field',
    [
        (PlannerSettings(population=20000), 'planner.population'),
        (PlannerSettings(waypoints=1000, samples=1_000_000), 'planner.samples'),
    ],
)
def test_sizes_beyond_the_budget_are_refused_with_the_limit(settings, field):
    with pytest.raises(errors.PlanInputError) as err:
        check_resources(settings)
    assert (err.value.field, err.value.code) == (field, errors.RESOURCE_LIMIT)
    assert 'the limit is 1.00 GiB' in str(err.value)
    with pytest.raises(errors.PlanInputError) as err:
        plan(Scenario.from_yaml(FOREST), settings=settings)
    assert err.value.code == errors.RESOURCE_LIMIT


def narrow_hill_forest():
    """Return the simple forest's box with one narrow hill (spread 0.05, accepted)."""
    sc = Scenario.from_yaml(FOREST)
    return sc.replace(
        hills_x=[50.0],
        hills_y=[50.0],
        hills_height=[60.0],
        hills_spread_x=[0.05],
        hills_spread_y=[0.05],
    )


def test_terrain_check_points_beyond_the_budget_are_refused_naming_the_spacing():
    # N = 300, check_spacing 0.001 and one narrow hill: each segment near the hill splits
    # into millimetre pieces (GBs of check points before the budget counted them).
    sc = narrow_hill_forest()
    settings = PlannerSettings(population=300).replace(
        cost=PlannerSettings().cost.replace(check_spacing=0.001)
    )
    check_resources(settings)  # the sizes alone fit
    with pytest.raises(errors.PlanInputError) as err:
        check_resources(settings, scenario=sc)
    assert (err.value.field, err.value.code) == ('cost.check_spacing', errors.RESOURCE_LIMIT)
    assert 'check_spacing=0.001' in str(err.value) and 'the limit is 2e+07' in str(err.value)
    with pytest.raises(errors.PlanInputError) as err:
        plan(sc, population=300, cost_options={'check_spacing': 0.001})
    assert err.value.field == 'cost.check_spacing'
    # A coarser spacing, and the forests' own settings, are accepted.
    check_resources(settings.replace(cost=settings.cost.replace(check_spacing=0.01)), scenario=sc)
    for name in ('simple_forest.yaml', 'complex_forest.yaml'):
        check_resources(PlannerSettings(), scenario=Scenario.from_yaml(config_path(name)))
    # The refinement's second try with more waypoints has longer paths to check.
    coarse = settings.replace(population=30, cost=settings.cost.replace(check_spacing=0.02))
    check_resources(coarse, scenario=sc)
    with pytest.raises(errors.PlanInputError, match='planner.more_waypoints=60'):
        check_resources(coarse.replace(more_waypoints=60), scenario=sc)
    check_resources(coarse.replace(more_waypoints=60, refine=False), scenario=sc)


def test_memory_of_the_check_points_is_counted_per_group():
    from grkoa_planner.limits import CHECK_POINTS
    from grkoa_planner.settings import plan_memory, row_check_points

    sc = Scenario.from_yaml(config_path('complex_forest.yaml'))
    s = PlannerSettings()
    # 6 legs of at most the box diagonal (287.2), at spacing 1, plus the 100 samples.
    assert row_check_points(s, sc) == 1724 + 100
    small, big = plan_memory(s, sc), plan_memory(s.replace(population=100_000), sc)
    assert small['check_points'] == 128 * 30 * 1824
    assert big['check_points'] == 128 * CHECK_POINTS  # one group of rows at a time
    assert 'check_points' not in plan_memory(s)


def test_the_refinement_and_its_more_waypoints_are_counted():
    from grkoa_planner.settings import plan_memory

    s = PlannerSettings(samples=10000, waypoints=5)
    more = s.replace(more_waypoints=90)
    assert plan_memory(more)['spline'] == 8 * 10000 * 92  # the finer spline's basis
    assert plan_memory(more)['refine'] == 8 * 3 * 10000 * 90 * 2
    assert plan_memory(more.replace(refine=False))['refine'] == 0
    assert plan_memory(more.replace(refine=False))['spline'] == 8 * 10000 * 7


def test_pso_may_have_a_population_grkoa_may_not():
    check_resources(PlannerSettings(algorithm='pso', population=20000, samples=100))
    with pytest.raises(errors.PlanInputError):
        check_resources(PlannerSettings(algorithm='grkoa', population=20000))


def test_curvature_bound_is_bounded_and_still_an_upper_bound(monkeypatch):
    from grkoa_planner.world import hills as hills_module

    sc = Scenario.from_yaml(config_path('complex_forest.yaml'))
    fine = sc.curvature_bound
    monkeypatch.setattr(hills_module, 'CURVATURE_WORK', 5000)  # force a coarse lattice
    monkeypatch.setattr(hills_module, 'CURVATURE_CHUNK', 999)  # and many chunks
    coarse = sc.replace(uav_diameter=1.0).curvature_bound
    assert coarse >= fine and np.isfinite(coarse)
    # A 1.5 km box with 10 000 hills: the lattice coarsens instead of needing gigabytes.
    rng = np.random.default_rng(0)
    big = Scenario(
        hills_x=rng.uniform(0, 1500, 10000),
        hills_y=rng.uniform(0, 1500, 10000),
        hills_height=rng.uniform(0, 50, 10000),
        hills_spread_x=np.full(10000, 20.0),
        hills_spread_y=np.full(10000, 20.0),
        bounds_max=(1500.0, 1500.0, 250.0),
        start=(1.0, 1.0, 240.0),
        goal=(1400.0, 1400.0, 240.0),
    )
    monkeypatch.undo()
    assert np.isfinite(big.curvature_bound)


def test_a_needle_hill_is_refused_and_check_path_fails_closed():
    sc = Scenario.from_yaml(FOREST)
    with pytest.raises(errors.PlanInputError) as err:
        sc.replace(hills_spread_x=np.full(sc.n_hills, 1e-300))
    assert err.value.field == 'terrain.hills.spread_x'
    # Had a NaN curvature bound got through, it must not switch the terrain check off.
    r = plan(sc, seed=0, iterations=3)
    under = r.path.copy()
    under[1:-1, 2] -= 50.0
    needle = sc.replace(uav_diameter=1.0)
    needle.__dict__['curvature_bound'] = float('nan')
    assert not check_path(needle, under).feasible
    # check_path needs no global bound (world/hills.py proves each segment with the
    # bounds of the hills near it), so a broken one changes no verdict.
    assert check_path(needle, r.path).feasible == check_path(sc, r.path).feasible


def test_a_huge_bound_is_refused_naming_the_field(tmp_path):
    f = forest_file(tmp_path, **{'bounds.max': [1e300, 100.0, 250.0]})
    with pytest.raises(errors.PlanInputError) as err:
        Scenario.from_yaml(f)
    assert err.value.field == 'bounds.max' and 'forest.yaml' in str(err.value)
    assert 'bounds.max' in one_line_error(cli('--config', f))


# ---- the file loader ----------------------------------------------------------------------
def test_unknown_keys_are_refused_with_a_suggestion(tmp_path):
    f = forest_file(tmp_path, **{'uav.clearence': 30.0, 'planner.grkoa.levy_scael': 0.1})
    with pytest.raises(errors.PlanInputError) as err:
        Scenario.from_yaml(f)
    assert err.value.code == errors.UNKNOWN_PARAMETER
    text = str(err.value)
    assert 'uav.clearence (did you mean uav.clearance?)' in text
    assert 'planner.grkoa.levy_scael (did you mean planner.grkoa.levy_scale?)' in text
    for p in (
        cli('--config', f),
        cli('--config', f, '--out', str(tmp_path / 'o'), module='experiment'),
    ):
        assert 'uav.clearence' in one_line_error(p)


@pytest.mark.slow
def test_aliases_oversize_and_binary_files_are_refused(tmp_path):
    bomb = tmp_path / 'bomb.yaml'
    lines = ['a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1]']
    lines += [f'a{i}: &a{i} [' + ', '.join([f'*a{i - 1}'] * 9) + ']' for i in range(1, 12)]
    bomb.write_text('\n'.join(lines) + '\n')
    big = tmp_path / 'big.yaml'
    big.write_text('# padding\n' * 200_000)
    binary = tmp_path / 'binary.yaml'
    binary.write_bytes(b'\x89PNG\r\n\x1a\n\xff\xfe\x00' * 10)
    for path in (bomb, big, binary):
        with pytest.raises(errors.PlanInputError) as err:
            Scenario.from_yaml(path)
        assert err.value.code == errors.BAD_CONFIG_FILE and path.name in str(err.value)
        assert path.name in one_line_error(cli('--config', str(path)))


# ---- grkoa-plan ----------------------------------------------------------------------------
@pytest.mark.slow
def test_grkoa_plan_takes_the_files_settings(tmp_path):
    def run(f, *extra):
        # The paper's planner: the refinement would take both paths to the same optimum.
        p = cli(
            '--config',
            f,
            '--iterations',
            '5',
            '--json',
            '--no-refine',
            '--seeding',
            'random',
            *extra,
        )
        assert p.returncode == 0, p.stderr
        return json.loads(p.stdout)

    seeded = run(forest_file(tmp_path, **{'planner.seed': 4}))
    assert seeded['seed'] == 4
    assert run(forest_file(tmp_path, **{'planner.seed': 4}), '--seed', '2')['seed'] == 2
    penalty = run(forest_file(tmp_path, 'p.yaml', **{'planner.seed': 4, 'cost.penalty': 5.0}))
    assert penalty['path'] != seeded['path']
    levy_file = forest_file(
        tmp_path, 'l.yaml', **{'planner.seed': 4, 'planner.grkoa.levy_scale': 0.1}
    )
    levy = run(levy_file)
    assert levy['path'] != seeded['path']
    assert 'overrides' in cli('--help').stdout


@pytest.mark.slow
def test_grkoa_plan_checks_the_plot_path_before_planning(tmp_path):
    afile = tmp_path / 'afile'
    afile.write_text('x')
    for target in (str(tmp_path), str(afile / 'x.png')):
        err = one_line_error(cli('--plot', target, '--iterations', '100000'))
        assert '--plot' in err
    out = tmp_path / 'noext'
    p = cli('--plot', str(out), '--iterations', '2', '--seed', '0')
    assert p.returncode == 0, p.stderr
    assert out.read_bytes()[:4] == b'\x89PNG' and not os.path.exists(str(out) + '.png')


# ---- grkoa-experiment ----------------------------------------------------------------------
@pytest.mark.slow
def test_grkoa_experiment_takes_the_files_settings(tmp_path):
    def trials(f, out):
        p = cli(
            '--config',
            f,
            '--trials',
            '2',
            '--algorithms',
            'grkoa',
            '--jobs',
            '1',
            '--iterations',
            '3',
            '--out',
            str(tmp_path / out),
            module='experiment',
        )
        assert p.returncode == 0, p.stderr
        with open(tmp_path / out / 'forest' / 'trials.csv', newline='') as fh:
            return [(r['length'], r['cost']) for r in csv.DictReader(fh)]

    plain = trials(forest_file(tmp_path), 'a')
    assert trials(forest_file(tmp_path), 'b') == plain
    assert trials(forest_file(tmp_path, **{'planner.grkoa.levy_scale': 0.1}), 'c') != plain
    assert trials(forest_file(tmp_path, **{'cost.penalty': 5.0}), 'd') != plain
    summary = json.loads((tmp_path / 'c' / 'forest' / 'summary.json').read_text())
    assert summary['hyper_parameters']['grkoa']['levy_scale'] == 0.1


@pytest.mark.slow
def test_grkoa_experiment_checks_out_and_caps_jobs(tmp_path):
    afile = tmp_path / 'afile'
    afile.write_text('x')
    err = one_line_error(cli('--out', str(afile), '--trials', '100', module='experiment'))
    assert '--out' in err and 'afile' in err
    p = cli(
        '--config',
        FOREST,
        '--trials',
        '1',
        '--algorithms',
        'pso',
        '--iterations',
        '1',
        '--jobs',
        '1000',
        '--out',
        str(tmp_path / 'o'),
        module='experiment',
    )
    assert p.returncode == 0, p.stderr
    assert '--jobs 1000 capped at' in p.stderr
    too_big = forest_file(tmp_path, **{'planner.population': 20000})
    err = one_line_error(
        cli('--config', too_big, '--out', str(tmp_path / 'o2'), module='experiment')
    )
    assert 'planner.population' in err and 'limit' in err


def test_plan_and_scenario_errors_carry_codes():
    sc = Scenario.from_yaml(FOREST)
    cases = [
        (lambda: plan(sc, goal=sc.start), 'goal', errors.GOAL_EQUALS_START),
        (lambda: plan(sc, start=(10.0, 10.0, 999.0)), 'start', errors.START_OUTSIDE_BOUNDS),
        (lambda: plan(sc, goal=(94.0, 89.0, float('nan'))), 'goal', errors.NOT_FINITE),
        (lambda: plan(sc, algorithm='annealing'), 'planner.algorithm', errors.INVALID_PARAMETER),
        (lambda: plan('forest'), 'scenario', errors.INVALID_PARAMETER),
        (lambda: plan(sc, refine=1), 'planner.refine', errors.INVALID_PARAMETER),
        (lambda: plan(sc, seeding='lattice'), 'planner.seeding', errors.INVALID_PARAMETER),
        (lambda: sc.replace(clearence=3.0), 'clearence', errors.UNKNOWN_PARAMETER),
        (lambda: sc.replace(hills_x=[1.0]), 'terrain.hills.x', errors.INCONSISTENT_PARAMETERS),
        (
            lambda: Scenario.from_dict({'bounds.min': [0.0, 0.0, 0.0]}),
            'terrain.hills.x',
            errors.MISSING_PARAMETER,
        ),
    ]
    for build, field, code in cases:
        with pytest.raises(errors.PlanInputError) as err:
            build()
        assert (err.value.field, err.value.code) == (field, code), str(err.value)
