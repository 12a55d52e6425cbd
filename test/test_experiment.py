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

"""grkoa-experiment: files and columns, metrics by hand, --jobs invariance, bad input."""

import csv
import json
import os
import subprocess
import sys

from grkoa_planner.apps.experiment import main
from grkoa_planner.apps.experiment.report import compute_metrics
import pytest

pytestmark = pytest.mark.apps  # left out of bash run.sh test-fast

FORESTS = ('simple_forest', 'complex_forest')
FILES = (
    'summary.md',
    'summary.json',
    'trials.csv',
    'convergence.png',
    'trajectories.png',
    'lengths.png',
)
COLUMNS = ('forest', 'algorithm', 'seed', 'length', 'cost', 'feasible', 'seconds', 'evaluations')
SMALL = ['--config', 'simple_forest.yaml', '--config', 'complex_forest.yaml', '--iterations', '8']


def _read_csv(path):
    with open(path, newline='', encoding='utf-8') as fh:
        return list(csv.DictReader(fh))


def _summary(folder):
    with open(os.path.join(folder, 'summary.json'), encoding='utf-8') as fh:
        return json.load(fh)


@pytest.fixture(scope='module')
def small_run(tmp_path_factory):
    """3 trials of the four algorithms on both forests, one job."""
    out = str(tmp_path_factory.mktemp('small'))
    assert main(SMALL + ['--trials', '3', '--jobs', '1', '--out', out]) == 0
    return out


def test_small_run_writes_every_file_with_the_right_columns(small_run):
    assert os.path.isfile(os.path.join(small_run, 'summary.md'))
    for forest in FORESTS:
        folder = os.path.join(small_run, forest)
        for name in FILES:
            path = os.path.join(folder, name)
            assert os.path.getsize(path) > 0, path
            if name.endswith('.png'):
                with open(path, 'rb') as fh:
                    assert fh.read(8) == b'\x89PNG\r\n\x1a\n', path
        rows = _read_csv(os.path.join(folder, 'trials.csv'))
        assert set(COLUMNS) <= set(rows[0]), rows[0].keys()
        assert len(rows) == 4 * 3
        assert {r['forest'] for r in rows} == {forest}
        for alg in ('grkoa', 'koa', 'pso', 'woa'):
            assert sorted(int(r['seed']) for r in rows if r['algorithm'] == alg) == [0, 1, 2]
        assert {int(r['evaluations']) for r in rows} == {30 * 9}  # same budget for all
        summary = _summary(folder)
        assert list(summary['algorithms']) == ['grkoa', 'koa', 'pso', 'woa']
        grkoa = [r for r in rows if r['algorithm'] == 'grkoa']
        m = summary['algorithms']['grkoa']
        assert m['mean_length'] == pytest.approx(sum(float(r['length']) for r in grkoa) / 3)
        assert m['effective_rate'] == pytest.approx(
            100 * sum(r['feasible'] == 'True' for r in grkoa) / 3
        )


def test_summary_md_has_the_paper_layout_and_the_matching_forest_numbers(small_run):
    with open(os.path.join(small_run, 'simple_forest', 'summary.md'), encoding='utf-8') as fh:
        simple = fh.read()
    with open(os.path.join(small_run, 'complex_forest', 'summary.md'), encoding='utf-8') as fh:
        complex_ = fh.read()
    for text in (simple, complex_):
        assert '| metric | GRKOA | KOA | PSO | WOA |' in text
        for row in (
            'average trajectory',
            'shortest trajectory',
            'trajectory variance',
            'convergences ≤ 210',
            'effective trajectory rate (%)',
            'mean wall time (ms)',
            'mean cost',
        ):
            assert f'| {row} |' in text, row
    # GRKOA's average trajectory in Table 2 (simple) and Table 3 (complex).
    assert '(158.45)' in simple and '(168.92)' not in simple
    assert '(168.92)' in complex_ and '(158.45)' not in complex_


def test_metrics_match_hand_computed_values():
    lengths = [150.0, 160.0, 220.0, 200.0]
    feasible = [True, True, False, True]
    costs = [150.0, 161.0, 1220.0, 205.0]
    m = compute_metrics(lengths, feasible, costs)
    # All runs: mean 182.5; deviations -32.5 -22.5 37.5 17.5 -> squares sum 3275, / 3.
    assert m['runs'] == 4
    assert m['mean_length'] == pytest.approx(182.5)
    assert m['min_length'] == 150.0
    assert m['var_length'] == pytest.approx(3275.0 / 3.0)
    assert m['converged'] == 3  # 150, 160, 200 <= 210
    assert m['effective_rate'] == pytest.approx(75.0)
    assert all(type(v) in (int, float) for v in m.values())  # plain, JSON-ready numbers
    # Feasible runs only: 150, 160, 200 -> mean 170, deviations -20 -10 30 -> 1400 / 2.
    assert m['feasible_runs'] == 3
    assert m['feasible_mean_length'] == pytest.approx(170.0)
    assert m['feasible_min_length'] == 150.0
    assert m['feasible_var_length'] == pytest.approx(700.0)
    assert m['feasible_converged'] == 3
    assert m['mean_cost'] == pytest.approx(434.0)
    assert m['median_cost'] == pytest.approx(183.0)
    # The threshold is inclusive, and an undefined statistic is None, not NaN.
    assert compute_metrics([210.0, 210.5], [False, False], [1.0, 2.0])['converged'] == 1
    none = compute_metrics([210.0, 230.0], [False, True], [1.0, 2.0])
    assert none['feasible_mean_length'] == 230.0 and none['feasible_var_length'] is None
    assert compute_metrics([160.0], [False], [1e3])['feasible_mean_length'] is None
    with pytest.raises(ValueError, match='equal'):
        compute_metrics([1.0, 2.0], [True], [1.0, 2.0])


def test_jobs_1_and_2_give_identical_summaries(tmp_path, capsys):
    args = SMALL + ['--trials', '4', '--algorithms', 'grkoa,grkoa-no-levy,koa-matlab,woa']
    one, two = str(tmp_path / 'one'), str(tmp_path / 'two')
    assert main(args + ['--jobs', '1', '--out', one]) == 0
    assert main(args + ['--jobs', '2', '--out', two]) == 0
    assert '32/32' in capsys.readouterr().err  # the progress bar, on stderr
    for forest in FORESTS:
        a, b = _summary(os.path.join(one, forest)), _summary(os.path.join(two, forest))
        assert a['run']['jobs'] == 1 and b['run']['jobs'] == 2
        a.pop('run'), b.pop('run')
        assert a == b
        assert list(a['algorithms']) == ['grkoa', 'grkoa-no-levy', 'koa-matlab', 'woa']
        ra = _read_csv(os.path.join(one, forest, 'trials.csv'))
        rb = _read_csv(os.path.join(two, forest, 'trials.csv'))
        for r in ra + rb:
            r.pop('seconds')
        assert ra == rb


def test_bad_algorithm_name_exits_nonzero_naming_it(tmp_path):
    out = tmp_path / 'out'
    cmd = [
        sys.executable,
        '-c',
        'import sys; from grkoa_planner.apps.cli import experiment_main;'
        ' sys.exit(experiment_main())',
        '--algorithms',
        'grkoa,grkoa-nope',
        '--trials',
        '1',
        '--out',
        str(out),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert 'Traceback' not in proc.stderr  # a message, not a crash
    assert "grkoa-experiment: error: --algorithms 'grkoa,grkoa-nope'" in proc.stderr
    assert "'grkoa-nope'" in proc.stderr.split(';')[0]
    assert not out.exists()


def test_missing_config_exits_nonzero_naming_it(tmp_path, capsys):
    out = tmp_path / 'out'
    assert (
        main(
            [
                '--config',
                'simple_forest.yaml',
                '--config',
                'no_such_forest.yaml',
                '--trials',
                '1',
                '--out',
                str(out),
            ]
        )
        != 0
    )
    assert 'no_such_forest.yaml' in capsys.readouterr().err
    missing = str(tmp_path / 'nowhere' / 'forest.yaml')
    assert main(['--config', missing, '--trials', '1', '--out', str(out)]) != 0
    assert missing in capsys.readouterr().err
    assert not out.exists()


# ---- --set, --variant, --pairs and the paired tests ---------------------------------------
def test_holm_matches_hand_values():
    from grkoa_planner.apps.experiment.report import holm

    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm([0.5, 0.9]) == pytest.approx([1.0, 1.0])
    assert holm([]) == []


def test_paired_tests_pair_by_seed_and_match_scipy():
    from types import SimpleNamespace

    from grkoa_planner.apps.experiment.report import paired_tests
    import numpy as np
    from scipy.stats import wilcoxon

    rng = np.random.default_rng(0)
    a, b = 150 + rng.random(12), 150.3 + rng.random(12)
    trials = [
        SimpleNamespace(forest='f', algorithm='a', seed=s, length=a[s], cost=a[s] + 1)
        for s in range(12)
    ] + [
        SimpleNamespace(forest='f', algorithm='b', seed=s, length=b[s], cost=b[s])
        for s in reversed(range(12))
    ]  # order must not matter
    rows = paired_tests(trials, ['f'], [('a', 'b')])
    assert [(r['metric'], r['pairs']) for r in rows] == [('length', 12), ('cost', 12)]
    assert rows[0]['p'] == pytest.approx(wilcoxon(a, b).pvalue)
    assert rows[1]['p'] == pytest.approx(wilcoxon(a + 1, b).pvalue)
    assert rows[0]['mean_diff'] == pytest.approx(float(np.mean(a - b)))
    lo, hi = sorted(r['p'] for r in rows)
    assert sorted(r['p_holm'] for r in rows) == pytest.approx([2 * lo, max(2 * lo, hi)])
    assert rows[0]['a_better'] + rows[0]['b_better'] == 12
    same = paired_tests(trials, ['f'], [('a', 'a')])
    assert same[0]['p'] == 1.0


def test_variant_and_set_give_the_same_runs_and_write_the_tests(tmp_path):
    base = ['--config', 'simple_forest.yaml', '--iterations', '3', '--trials', '3', '--jobs', '1']
    one, two = str(tmp_path / 'one'), str(tmp_path / 'two')
    assert (
        main(
            base
            + [
                '--algorithms',
                'koa',
                '--variant',
                'koa-seq=koa:update_order=sequential',
                '--out',
                one,
            ]
        )
        == 0
    )
    assert (
        main(
            base
            + ['--algorithms', 'koa', '--set', 'planner.koa.update_order=sequential', '--out', two]
        )
        == 0
    )
    rows1 = _read_csv(os.path.join(one, 'simple_forest', 'trials.csv'))
    rows2 = _read_csv(os.path.join(two, 'simple_forest', 'trials.csv'))
    seq = [r for r in rows1 if r['algorithm'] == 'koa-seq']
    snap = [r for r in rows1 if r['algorithm'] == 'koa']
    assert len(seq) == len(snap) == len(rows2) == 3
    for r1, r2 in zip(seq, rows2):
        assert (r1['length'], r1['cost'], r1['waypoints']) == (
            r2['length'],
            r2['cost'],
            r2['waypoints'],
        )
    assert [r['length'] for r in seq] != [r['length'] for r in snap]
    s = _summary(os.path.join(one, 'simple_forest'))
    assert s['hyper_parameters']['koa-seq']['update_order'] == 'sequential'
    assert s['settings']['columns']['koa-seq'] == {
        'algorithm': 'koa',
        'hyper': {'update_order': 'sequential'},
    }
    with open(os.path.join(one, 'tests.json'), encoding='utf-8') as fh:
        tests = json.load(fh)
    assert [(t['a'], t['b'], t['metric']) for t in tests] == [
        ('koa', 'koa-seq', 'length'),
        ('koa', 'koa-seq', 'cost'),
    ]
    assert os.path.getsize(os.path.join(one, 'tests.md')) > 0
    assert 'koa-seq' in open(os.path.join(one, 'compact.md'), encoding='utf-8').read()


def test_set_changes_the_scenario_of_every_forest(tmp_path):
    out = str(tmp_path / 'hills')
    assert (
        main(
            [
                '--config',
                'simple_forest.yaml',
                '--iterations',
                '3',
                '--trials',
                '2',
                '--jobs',
                '1',
                '--algorithms',
                'pso',
                '--set',
                'threats.from_hills=true',
                '--set',
                'threats.hill_radius_scale=0.5',
                '--set',
                'threats.x=[50.0]',
                '--set',
                'threats.y=[50.0]',
                '--set',
                'threats.radius=[3.0]',
                '--out',
                out,
            ]
        )
        == 0
    )
    s = _summary(os.path.join(out, 'simple_forest'))
    assert s['settings']['set'] == {
        'threats.from_hills': True,
        'threats.hill_radius_scale': 0.5,
        'threats.x': [50.0],
        'threats.y': [50.0],
        'threats.radius': [3.0],
    }
    rows = _read_csv(os.path.join(out, 'simple_forest', 'trials.csv'))
    assert all(float(r['min_threat_distance']) < 1e300 for r in rows)  # threats exist


@pytest.mark.parametrize(
    'args, words',
    [
        (['--set', 'planner.grkoa.nope=1'], 'planner.grkoa.nope'),
        (['--set', 'threats.hill_radius_scale'], 'KEY=VALUE'),
        (['--set', 'threats.hill_radius_scale=-1'], 'threats.hill_radius_scale'),
        (['--set', 'planner.koa.update_order=random'], 'update_order'),
        (['--variant', 'x=nope:levy=true'], '--variant'),
        (['--variant', 'koa=grkoa:levy=false'], 'already taken'),
        (['--pairs', 'grkoa:nope'], '--pairs'),
    ],
)
def test_bad_options_exit_nonzero_naming_them(tmp_path, capsys, args, words):
    out = tmp_path / 'out'
    assert main(['--config', 'simple_forest.yaml', '--trials', '1', '--out', str(out)] + args) == 2
    assert words in capsys.readouterr().err
    assert not out.exists()


def test_pool_drops_shared_tests_and_corrects_once(small_run, capsys):
    from grkoa_planner.apps.experiment.pool import main as pool_main, pooled

    rows = pooled([small_run, small_run])  # the same run twice: shared tests
    with open(os.path.join(small_run, 'tests.json'), encoding='utf-8') as fh:
        own = json.load(fh)
    assert len(rows) == len(own) == 3 * 2 * 2  # 3 pairs, 2 metrics, 2 forests
    assert [r['p_pooled'] for r in rows] == pytest.approx([r['p_holm'] for r in own])
    assert pool_main([small_run]) == 0
    assert '12 distinct tests in 1 runs' in capsys.readouterr().out
