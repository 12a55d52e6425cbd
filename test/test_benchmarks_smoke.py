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
Every program in benchmarks/ and stress/ runs, on a tiny budget, so that none can rot.

Their figures are not checked here (they are measurements, not tests): only that each runs
to its end and says what it should. ``EVERY_MODULE`` names the test here that runs each
file, or the file that runs it (test_stress_fast.py runs goal_flood, random_soak,
bad_input, client_faults, signals and world_changes, with feasibility, figures and common;
Session.client of common runs client_proc). A new file without a run fails
``test_every_program_has_a_smoke_run``.
"""

import json
import math
import os
import subprocess
import sys

from benchmarks import quality, references, worlds
from grkoa_planner import Scenario
import numpy as np
import pytest

pytestmark = pytest.mark.apps  # left out of bash run.sh test-fast

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
STRESS_FAST = 'test/test_stress_fast.py'
EVERY_MODULE = {
    'benchmarks.check_points': 'test_check_points_runs',
    'benchmarks.cost_burst': 'test_cost_burst_runs',
    'benchmarks.fingerprints': 'test_fingerprints_write_and_compare',
    'benchmarks.make_forests': 'test_make_forests_writes_the_committed_forests',
    'benchmarks.make_site': 'test_make_site_writes_the_committed_site',
    'benchmarks.ompl_world': 'test_ompl_reference_and_like_for_like_peers',
    'benchmarks.params_parse': 'test_params_parse_runs',
    'benchmarks.peers': 'test_ompl_reference_and_like_for_like_peers',
    'benchmarks.plan_speed': 'test_plan_speed_runs',
    'benchmarks.quality': 'test_quality_module_runs',
    'benchmarks.references': 'test_references_module_writes_a_file',
    'benchmarks.site': 'test_site_runs',
    'benchmarks.stop_latency': 'test_stop_latency_runs',
    'benchmarks.sweep_overhead': 'test_sweep_overhead_runs',
    'benchmarks.worlds': 'test_worlds_module_runs',
    'stress.bad_input': STRESS_FAST,
    'stress.client_faults': STRESS_FAST,
    'stress.client_proc': 'stress/common.py',  # Session.client, for goal_flood and others
    'stress.common': STRESS_FAST,
    'stress.feasibility': STRESS_FAST,
    'stress.figures': STRESS_FAST,
    'stress.frame_flood': 'test_frame_flood_runs',
    'stress.goal_flood': STRESS_FAST,
    'stress.random_soak': STRESS_FAST,
    'stress.shutdown_answers': 'test_shutdown_answers_runs',
    'stress.signals': STRESS_FAST,
    'stress.startup_signals': 'test_startup_signals_runs',
    'stress.world_changes': STRESS_FAST,
}
# Modules that need the bench extra (OMPL) to import.
NEEDS_OMPL = {'benchmarks.ompl_world', 'benchmarks.peers'}
# Modules without a command line: libraries, and the two generators of committed files.
NO_COMMAND_LINE = {
    'stress.common',
    'stress.feasibility',
    'stress.figures',
    'benchmarks.make_forests',
    'benchmarks.make_site',
}


def _modules():
    out = set()
    for package in ('benchmarks', 'stress'):
        for name in os.listdir(os.path.join(ROOT, package)):
            if name.endswith('.py') and name != '__init__.py':
                out.add(f'{package}.{name[:-3]}')
    return out


def test_every_program_has_a_smoke_run():
    assert _modules() == set(EVERY_MODULE), sorted(_modules() ^ set(EVERY_MODULE))
    here = open(__file__, encoding='utf-8').read()
    for module, test in EVERY_MODULE.items():
        if test.endswith('.py'):  # run by that file
            with open(os.path.join(ROOT, test), encoding='utf-8') as fh:
                assert module.split('.')[1] in fh.read(), (module, test)
        else:
            assert f'def {test}(' in here, (module, test)


def test_every_program_runs_as_a_module_without_path_edits():
    """``python -m package.module --help`` for each, as __main__ (runpy, one process)."""
    for module in sorted(_modules()):
        with open(os.path.join(ROOT, *module.split('.')) + '.py', encoding='utf-8') as fh:
            assert 'sys.path' not in fh.read(), f'{module} edits sys.path'
    mains = sorted(_modules() - NEEDS_OMPL - NO_COMMAND_LINE)
    script = (
        'import runpy, sys\n'
        f'for m in {mains!r}:\n'
        '    sys.argv = [m, "--help"]\n'
        '    try:\n'
        '        runpy.run_module(m, run_name="__main__", alter_sys=True)\n'
        '    except SystemExit as e:\n'
        '        assert e.code in (0, None), (m, e.code)\n'
        '        print("HELP-OK", m)\n'
        '    else:\n'
        '        print("NO-EXIT", m)\n'
    )
    run = subprocess.run(
        [sys.executable, '-c', script],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        env=dict(os.environ, PYTHONPATH=''),
    )
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-3000:]
    ok = {line.split()[1] for line in run.stdout.splitlines() if line.startswith('HELP-OK')}
    assert ok == set(mains), sorted(set(mains) - ok)


def test_every_family_makes_valid_worlds_as_a_function_of_family_index_seed():
    for spec in worlds.population(per_family=3):
        params = worlds.parameters(spec)
        sc = Scenario.from_dict(params)
        sc.check_point('start', sc.start)
        sc.check_point('goal', sc.goal)
        assert params == worlds.generate(spec['family'], spec['index'], spec['seed'])
    a = worlds.generate('ridge', 0, 0)
    assert a != worlds.generate('ridge', 1, 0) and a != worlds.generate('ridge', 0, 1)
    assert len(worlds.population()) >= 100
    names = {s['name'] for s in worlds.named()}
    assert {'simple', 'complex', 'ridge_pass', 'narrow_gap'} <= names


def test_worlds_module_runs(capsys):
    assert worlds.main(['--per-family', '1']) == 0
    assert 'every one valid' in capsys.readouterr().out


def test_independent_spline_and_objective_agree_with_the_planner_without_threats():
    spec = worlds.named()[0]  # the simple forest: no threats
    sc, cost = references.make_cost(spec)
    x = np.random.default_rng(0).uniform(cost.lb, cost.ub, cost.lb.size)
    assert np.allclose(references.spline_path(sc.start, sc.goal, x), cost.path(x), atol=1e-9)
    ind = references.independent(spec, x)
    assert ind['length'] == pytest.approx(float(cost.terms(x[None]).length[0]), rel=1e-12)
    assert ind['band'] == 0.0
    # Fitted to the straight line, the spline is the straight line.
    line = references.fit(cost, np.array([sc.start, sc.goal]))
    assert references.independent(spec, line)['length'] == pytest.approx(
        float(np.linalg.norm(sc.goal - sc.start)), rel=1e-6
    )


def test_independent_band_is_at_most_the_planners_bound():
    spec = {s['name']: s for s in worlds.named()}['complex']
    sc, cost = references.make_cost(spec)
    r = references.de_task({'kind': 'de', 'world': spec, 'seed': 0, 'budget': 3000})
    assert r['cost'] is not None and r['evaluations'] >= 3000
    t = cost.terms(np.array(r['waypoints'])[None])
    assert r['cost'] == pytest.approx(float(t.cost[0]))
    assert r['independent_cost'] <= r['cost'] + 1e-9
    assert r['independent_cost'] >= float(t.length[0]) - 1e-9


def test_references_module_writes_a_file(tmp_path):
    out, log = tmp_path / 'refs.json', tmp_path / 'runs.jsonl'
    assert (
        references.main(
            [
                '--named',
                '--worlds',
                'simple',
                '--budget',
                '1',
                '--de-seeds',
                '2',
                '--ompl-seconds',
                '0',
                '--runs-log',
                str(log),
                '--out',
                str(out),
            ]
        )
        == 0
    )
    doc = json.loads(out.read_text())
    entry = doc['worlds']['simple']
    assert entry['cost'] is not None and entry['check_path'] and entry['independent_checker']
    assert [r['seed'] for r in entry['runs']] == [0, 1]
    assert 'de_spread_percent' in entry and doc['budget']['de_seeds'] == 2
    # Merged from the log: the same reference, and a budget that is the runs', not the
    # merging command's default.
    merged = tmp_path / 'merged.json'
    args = ['--named', '--worlds', 'simple', '--merge-only', '--runs-log', str(log)]
    assert references.main(args + ['--out', str(merged)]) == 0
    again = json.loads(merged.read_text())
    assert again['worlds']['simple']['cost'] == entry['cost']
    assert 'merged' in again['budget']
    assert again['budget']['budget_ratio_min'] == entry['budget_ratio']


def test_quality_module_runs(capsys):
    assert (
        quality.main(
            [
                '--worlds',
                'simple,ridge-00',
                '--population',
                '--seeds',
                '1',
                '--planners',
                'paper GRKOA',
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert 'paper GRKOA' in out and '2/2 by check_path' in out


def test_ompl_reference_and_like_for_like_peers(capsys):
    pytest.importorskip('ompl')
    spec = worlds.named()[0]
    r = references.ompl_task(
        {'kind': 'ompl', 'world': spec, 'seed': 1, 'seconds': 1.0, 'budget': 600}
    )
    # A time-limited search may find nothing on a busy machine; what it finds is confirmed.
    if r['cost'] is None:
        assert r['method'] == 'OMPL Informed RRT*: no path' and r['evaluations'] == 0
    else:
        assert r['feasible'] and r['evaluations'] >= 600 and 'fitted' in r['method']
    from benchmarks import peers

    assert (
        peers.main(
            ['--pipeline', '--worlds', 'simple', '--runs', '1', '--ompl-runs', '1', '--core', '-1']
        )
        == 0
    )
    out = capsys.readouterr().out
    assert '| OMPL BIT* | 1 |' in out and '| simple | pipeline (ours) |' in out


def test_peers_population_rows_resume_and_summary(tmp_path, capsys):
    pytest.importorskip('ompl')
    from benchmarks import peers

    rows = tmp_path / 'rows.jsonl'
    base = ['--pipeline', '--per-family', '1', '--runs', '1', '--ompl-runs', '1', '--core', '-1']
    base += ['--scale', '0.2', '--out', str(rows)]
    assert peers.main(base + ['--worlds', 'simple,ridge-00']) == 0
    records = [json.loads(line) for line in rows.read_text().splitlines()]
    assert [r['world'] for r in records] == ['simple', 'ridge-00']
    for r in records:
        assert r['scale'] == 0.2 and len(r['pipeline']) == 1
        assert r['limit'] == pytest.approx(0.2 * r['pipeline'][0]['wall'])
        for name in peers.LIKE_FOR_LIKE:
            (run,) = r[name]
            assert run['outcome'] in peers.OUTCOMES + ('ok',)
            assert run['feasible'] == (run['outcome'] == 'ok')
    capsys.readouterr()
    # Worlds already in the file are skipped: only valley-00 is run, all three summarised.
    assert peers.main(base + ['--worlds', 'simple,valley-00', '--no-per-world']) == 0
    assert [json.loads(line)['world'] for line in rows.read_text().splitlines()][-1] == 'valley-00'
    assert len(rows.read_text().splitlines()) == 3
    assert peers.main(['--pipeline', '--rows', str(rows)]) == 0
    out = capsys.readouterr().out
    assert out.count('| valley-00 | OMPL ') == len(peers.LIKE_FOR_LIKE)
    assert '3 worlds; the pipeline: ' in out and 'Worst worlds' in out
    # The verdict of one world: the pipeline's mean objective over the planner's.
    rec = {
        'pipeline': [{'objective': 10.0, 'feasible': True}],
        'BIT*': [{'objective': 8.0, 'feasible': True}, {'objective': 1.0, 'feasible': False}],
        'AORRTC': [{'objective': 1.0, 'feasible': False}],
    }
    assert peers.world_ratio(rec, 'BIT*') == (1.25, False)
    ratio, ok = peers.world_ratio(rec, 'AORRTC')
    assert math.isnan(ratio) and ok  # OMPL found no accepted path: the pipeline is not costlier
    with pytest.raises(SystemExit):
        peers.main(['--pipeline', '--worlds', 'nowhere', '--core', '-1'])


# ---- the other benchmarks, each on a tiny budget ---------------------------------------------
def test_check_points_runs(capfd):
    from benchmarks import check_points

    assert check_points.main(['--population', '4', '--spacing', '0.05']) == 0
    out = capfd.readouterr().out
    assert 'spacing 0.05: planned' in out, out


def test_fingerprints_write_and_compare(tmp_path, monkeypatch, capsys):
    from benchmarks import fingerprints

    real = fingerprints.plan

    def tiny(scenario, **kwargs):  # every plan of the list, at a toy size
        kwargs.update(population=6, iterations=2)
        return real(scenario, **kwargs)

    monkeypatch.setattr(fingerprints, 'plan', tiny)
    out = tmp_path / 'fp.json'
    assert fingerprints.main(['--json', str(out)]) == 0
    assert len(json.loads(out.read_text())) == 64
    assert fingerprints.main(['--compare', str(out)]) == 0  # repeatable, bit for bit
    assert '64 plans, 0 moved' in capsys.readouterr().out
    doc = json.loads(out.read_text())
    doc[sorted(doc)[0]] = '0' * 64
    out.write_text(json.dumps(doc))
    assert fingerprints.main(['--compare', str(out)]) == 1
    assert '64 plans, 1 moved' in capsys.readouterr().out


def test_make_forests_writes_the_committed_forests(tmp_path, monkeypatch):
    from benchmarks import make_forests

    monkeypatch.setattr(make_forests, 'HERE', str(tmp_path))
    make_forests.main()
    written = sorted(p.name for p in tmp_path.glob('*.yaml'))
    assert written
    for name in written:
        committed = os.path.join(ROOT, 'benchmarks', 'forests', name)
        assert (tmp_path / name).read_text() == open(committed, encoding='utf-8').read(), name


def test_make_site_writes_the_committed_site(tmp_path, monkeypatch):
    from benchmarks import make_site
    import rasterio

    monkeypatch.setattr(make_site, 'CONFIG', str(tmp_path))
    make_site.main()
    assert np.array_equal(
        np.load(tmp_path / 'site_grid.npy'), np.load(os.path.join(ROOT, 'config', 'site_grid.npy'))
    )
    with (
        rasterio.open(tmp_path / 'site_grid.tif') as new,
        rasterio.open(os.path.join(ROOT, 'config', 'site_grid.tif')) as old,
    ):
        assert new.crs == old.crs and new.transform == old.transform
        assert np.array_equal(new.read(1), old.read(1))


def test_plan_speed_runs(capsys):
    from benchmarks import plan_speed

    assert plan_speed.main(['--runs', '1', '--core', '-1', '--algorithms', 'pso']) == 0
    rows = [line for line in capsys.readouterr().out.splitlines() if '| pso |' in line]
    assert len(rows) == 2, rows  # both forests


def test_site_runs(capfd):
    from benchmarks import site

    assert site.main(['--sites', '300:10', '--plans', '1', '--core', '0']) == 0
    out = capfd.readouterr().out
    rows = [
        line
        for line in out.splitlines()
        if line.startswith('| 0.3 km at 10 m |')
        and ('| pipeline |' in line or '| paper |' in line)
    ]
    assert len(rows) == 2 and all('| 1/1 | 1/1 | 1/1 |' in r for r in rows), out


def test_sweep_overhead_runs(capsys):
    pytest.importorskip('distributed')
    from benchmarks import sweep_overhead

    assert sweep_overhead.main(['--trials', '1', '--workers', '1', '--rounds', '1']) == 0
    assert 'same records both ways (all but seconds): yes' in capsys.readouterr().out


@pytest.mark.ros
def test_params_parse_runs(ros_domain, capsys):
    from benchmarks import params_parse

    assert params_parse.main(['--sizes', '0', '--timeout', '60']) == 0
    (row,) = [line.split() for line in capsys.readouterr().out.splitlines()[1:]]
    assert row[0] == '0' and not row[2].startswith('>'), row


@pytest.mark.ros
def test_cost_burst_runs(ros_domain, capsys):
    from benchmarks import cost_burst

    assert cost_burst.main(['--plans', '1', '--depths', '1', '100']) == 0
    assert capsys.readouterr().out.strip()


@pytest.mark.ros
def test_stop_latency_runs(ros_domain, monkeypatch, capsys):
    from benchmarks import stop_latency

    small = stop_latency.Size('grkoa', 'single', population=8, waypoints=4, samples=40)
    for name in ('OPTIMISER_SIZES', 'PIPELINE_SIZES', 'NODE_SIZES'):
        monkeypatch.setattr(stop_latency, name, [small])
    # The set-up test's world: the forest itself (not a terrain at the set-up budget).
    monkeypatch.setattr(stop_latency, 'big_world', lambda height: stop_latency.forest_world())
    assert (
        stop_latency.main(
            [
                *('--runs', '1', '--delay', '0.05', '--fractions', '0.5', '--iterations', '1'),
                *('--idle-seconds', '0.5'),
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert 'stop -> plan() returns' in out and 'SIGINT mid-plan -> process exit' in out, out
    assert 'change answered' in out and 'node idle at its defaults: CPU' in out


# ---- the other stress scenarios, each small -------------------------------------------------
def _passes(report):
    text = report.text()
    print(text)
    assert report.ok, text


@pytest.mark.ros
def test_frame_flood_runs(ros_domain):
    from stress import frame_flood

    _passes(frame_flood.run(rate=5.0, seconds=1.0, size=5000, domain=ros_domain))


@pytest.mark.ros
def test_shutdown_answers_runs(ros_domain):
    from stress import shutdown_answers

    _passes(
        shutdown_answers.run(
            runs=1, callers=4, sets=1, domain=ros_domain, namespace='smoke_shutdown'
        )
    )


@pytest.mark.ros
def test_startup_signals_runs(ros_domain):
    from stress import startup_signals

    _passes(startup_signals.run(moments=('ready',), domain=ros_domain))
