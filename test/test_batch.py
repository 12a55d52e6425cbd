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

"""experiment/batch.py and output.py: backends, journal, resume, killed workers, --out."""

import csv
import json
import os
import signal
import subprocess
import sys
import threading
import time

from grkoa_planner.apps.experiment import main, run as run_module
from grkoa_planner.apps.experiment.batch import (
    DASK_MISSING,
    iter_batch,
    read_journal,
    run_batch,
    TaskError,
)
from grkoa_planner.errors import PlanInputError
import pytest

pytestmark = pytest.mark.apps  # left out of bash run.sh test-fast

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SMALL = [
    '--config',
    'simple_forest.yaml',
    '--config',
    'complex_forest.yaml',
    '--algorithms',
    'grkoa,pso',
    '--trials',
    '3',
    '--iterations',
    '4',
]


def _square(task):
    """Top-level task function: the record of a task is its x squared."""
    if task.get('fail'):
        raise ValueError(f'x={task["x"]} refused')
    return {'y': task['x'] ** 2}


ATTEMPTS = []


def _counted_square(task):
    """_square, noting each try (for a cluster of threads in this process)."""
    ATTEMPTS.append(task['id'])
    return _square(task)


def _slow_square(task):
    """Square after a pause; the task 'victim' hangs on its first try, to be killed."""
    if task['id'] == 'victim' and not os.path.exists(task['marker']):
        tmp = task['marker'] + '.tmp'
        with open(tmp, 'w', encoding='utf-8') as fh:
            fh.write(str(os.getpid()))
        os.replace(tmp, task['marker'])
        time.sleep(120)  # SIGKILLed here by the test
    time.sleep(task.get('sleep', 0.0))
    return {'y': task['x'] ** 2, 'pid': os.getpid()}


def _rows(folder, forest):
    with open(os.path.join(folder, forest, 'trials.csv'), newline='', encoding='utf-8') as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        r.pop('seconds')
    return rows


def _summary(folder, forest):
    with open(os.path.join(folder, forest, 'summary.json'), encoding='utf-8') as fh:
        s = json.load(fh)
    return s.pop('run'), s


# ---- the runner ------------------------------------------------------------------------
def test_records_come_back_in_task_order_from_every_local_backend():
    tasks = [{'id': f't{i}', 'x': i} for i in range(7)]
    want = [{'y': i * i} for i in range(7)]
    assert run_batch(_square, tasks) == want
    assert run_batch(_square, tasks, jobs=2) == want
    seen = sorted(t['id'] for t, _ in iter_batch(_square, tasks, jobs=2))
    assert seen == sorted(t['id'] for t in tasks)


def test_bad_tasks_are_refused_and_a_failing_task_is_named(tmp_path):
    with pytest.raises(PlanInputError, match="task id 'a' is used twice"):
        run_batch(_square, [{'id': 'a', 'x': 1}, {'id': 'a', 'x': 2}])
    with pytest.raises(PlanInputError, match='needs a string "id"'):
        run_batch(_square, [{'x': 1}])
    with pytest.raises(PlanInputError, match="task 'a' is not plain JSON data"):
        run_batch(_square, [{'id': 'a', 'x': object()}])
    tasks = [{'id': f't{i}', 'x': i, 'fail': i == 3} for i in range(5)]
    journal = str(tmp_path / 'j.jsonl')
    for jobs in (1, 2):
        with pytest.raises(TaskError, match=r"task 't3' failed: ValueError: x=3 refused"):
            run_batch(_square, tasks, jobs=jobs, journal=journal)
    assert 't3' not in read_journal(journal)


def test_progress_is_tqdm_when_installed_else_a_plain_bar(monkeypatch, capsys):
    import types

    from grkoa_planner.apps.experiment.progress import make_progress, Progress

    bars = []

    class FakeTqdm:
        def __init__(self, total, desc, file):
            self.n, self.total, self.closed = 0, total, False
            bars.append(self)

        def update(self, k):
            self.n += k

        def close(self):
            self.closed = True

    monkeypatch.setitem(sys.modules, 'tqdm', types.SimpleNamespace(tqdm=FakeTqdm))
    tasks = [{'id': f't{i}', 'x': i} for i in range(5)]
    run_batch(_square, tasks, progress=True)
    assert [(b.n, b.total, b.closed) for b in bars] == [(5, 5, True)]
    monkeypatch.setitem(sys.modules, 'tqdm', None)
    assert isinstance(make_progress(), Progress)
    run_batch(_square, tasks, progress=True)
    err = capsys.readouterr().err
    assert err.startswith('\rtrials [') and ' 5/5 ' in err and err.endswith(' s\n'), err


def test_resume_runs_only_the_unfinished_tasks_and_those_whose_inputs_changed(tmp_path):
    journal = str(tmp_path / 'j.jsonl')
    tasks = [{'id': f't{i}', 'x': i, 'fail': i == 4} for i in range(6)]
    with pytest.raises(TaskError):
        run_batch(_square, tasks, journal=journal)  # in order: t0..t3 finish
    assert sorted(read_journal(journal)) == ['t0', 't1', 't2', 't3']
    with open(journal, 'a', encoding='utf-8') as fh:
        fh.write('{"id": "t5", "key": "tor')  # a line torn by a kill
    tasks = [{'id': f't{i}', 'x': i, 'fail': False} for i in range(6)]
    tasks[1]['x'] = 10  # new inputs: not the same task
    ran = [t['id'] for t, _ in iter_batch(_square, tasks, journal=journal, resume=True)]
    assert ran == ['t0', 't2', 't3', 't1', 't4', 't5']  # the resumed ones come first
    book = read_journal(journal)
    assert {k: r['y'] for k, (_, r) in book.items()} == {
        't0': 0,
        't1': 100,
        't2': 4,
        't3': 9,
        't4': 16,
        't5': 25,
    }
    calls = []
    got = run_batch(
        _square,
        tasks,
        journal=journal,
        resume=True,
        progress=lambda done, total: calls.append((done, total)),
    )
    assert [r['y'] for r in got] == [0, 100, 4, 9, 16, 25]
    assert calls == [(6, 6)]  # nothing left to run
    run_batch(_square, tasks[:2], journal=journal)  # no resume: the journal restarts
    assert sorted(read_journal(journal)) == ['t0', 't1']


def test_local_pool_stops_on_ctrl_c_and_keeps_the_finished_trials(tmp_path):
    # A sweep far too long to finish; SIGINT once some trials are in.
    out = tmp_path / 'out'
    code = (
        'import sys; from grkoa_planner.apps.cli import experiment_main; '
        'sys.exit(experiment_main(sys.argv[1:]))'
    )
    proc = subprocess.Popen(
        [
            sys.executable,
            '-c',
            code,
            '--config',
            'simple_forest.yaml',
            '--algorithms',
            'pso',
            '--trials',
            '20000',
            '--population',
            '10',
            '--iterations',
            '2',
            '--jobs',
            '2',
            '--out',
            str(out),
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    journal = str(out) + '.partial/trials.jsonl'
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if os.path.exists(journal) and len(read_journal(journal)) >= 20:
                break
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err
    assert 'Traceback' not in err, err
    kept = read_journal(journal)
    assert 20 <= len(kept) < 20000
    assert f'{len(kept)} of 20000 trials are kept' in err
    assert not out.exists()  # no half-written output


# ---- grkoa-experiment on every backend ---------------------------------------------------
@pytest.fixture(scope='module')
def reference(tmp_path_factory):
    """SMALL with one job: the rows every other way must give."""
    out = str(tmp_path_factory.mktemp('ref') / 'out')
    assert main(SMALL + ['--jobs', '1', '--out', out]) == 0
    return out


def test_rows_do_not_depend_on_where_the_trials_ran(reference, tmp_path):
    pytest.importorskip('distributed')
    for way in (['--jobs', '2'], ['--scheduler', 'local', '--jobs', '2']):
        out = str(tmp_path / way[1])
        assert main(SMALL + way + ['--out', out]) == 0
        for forest in ('simple_forest', 'complex_forest'):
            assert _rows(out, forest) == _rows(reference, forest)
            run, summary = _summary(out, forest)
            assert summary == _summary(reference, forest)[1]
            assert run.get('scheduler') == ('local' if 'local' in way else None)
        for name in ('tests.json', 'compact.md'):
            with (
                open(os.path.join(out, name), encoding='utf-8') as a,
                open(os.path.join(reference, name), encoding='utf-8') as b,
            ):
                assert a.read() == b.read(), name


def test_interrupted_run_keeps_its_trials_and_resume_ends_it(
    reference, tmp_path, monkeypatch, capsys
):
    out = str(tmp_path / 'out')
    assert (
        main(
            SMALL[:2] + ['--algorithms', 'pso', '--trials', '1', '--iterations', '2', '--out', out]
        )
        == 0
    )
    before = {f: open(os.path.join(out, f), 'rb').read() for f in ('summary.md', 'tests.json')}
    planned = []
    real = run_module.run_trial

    def interrupted(task):
        if len(planned) == 5:
            raise KeyboardInterrupt
        planned.append(task['id'])
        return real(task)

    monkeypatch.setattr(run_module, 'run_trial', interrupted)
    assert main(SMALL + ['--jobs', '1', '--out', out]) == 130
    assert '5 of 12 trials are kept' in capsys.readouterr().err
    assert sorted(read_journal(out + '.partial/trials.jsonl')) == sorted(planned)
    for name, data in before.items():  # the earlier run, untouched
        assert open(os.path.join(out, name), 'rb').read() == data
    assert not os.path.exists(os.path.join(out, 'complex_forest'))
    planned.clear()
    monkeypatch.setattr(run_module, 'run_trial', lambda t: planned.append(t['id']) or real(t))
    assert main(SMALL + ['--jobs', '1', '--resume', '--out', out]) == 0
    assert len(planned) == 12 - 5
    for forest in ('simple_forest', 'complex_forest'):
        assert _rows(out, forest) == _rows(reference, forest)
    assert not os.path.exists(out + '.partial')


def test_out_is_checked_before_the_work_and_replaced_as_a_whole(tmp_path, monkeypatch, capsys):
    def no_work(task):
        raise AssertionError('a trial ran before --out was checked')

    args = [
        '--config',
        'simple_forest.yaml',
        '--algorithms',
        'pso',
        '--trials',
        '1',
        '--iterations',
        '2',
        '--jobs',
        '1',
    ]
    real = run_module.run_trial
    monkeypatch.setattr(run_module, 'run_trial', no_work)
    bad = []
    if os.path.isdir('/proc/self'):
        bad.append('/proc/grkoa-out')  # passes os.access, refuses mkdir
    folder = tmp_path / 'ro'
    folder.mkdir()
    folder.chmod(0o500)
    if not os.access(str(folder), os.W_OK):  # root writes anyway
        bad.append(str(folder / 'out'))
    foreign = tmp_path / 'foreign'
    foreign.mkdir()
    (foreign / 'notes.txt').write_text('mine\n', encoding='utf-8')
    bad.append(str(foreign))
    for out in bad:
        assert main(args + ['--out', out]) == 2
        err = capsys.readouterr().err
        assert f"--out '{out}'" in err, err
    assert (foreign / 'notes.txt').read_text(encoding='utf-8') == 'mine\n'
    assert 'holds files of something else' in err
    monkeypatch.setattr(run_module, 'run_trial', real)
    out = str(tmp_path / 'out')  # an earlier run, two forests ...
    assert main(args + ['--config', 'complex_forest.yaml', '--out', out]) == 0
    assert main(args + ['--out', out]) == 0  # ... replaced by one of one forest
    assert sorted(os.listdir(out)) == [
        'compact.md',
        'simple_forest',
        'summary.md',
        'tests.json',
        'tests.md',
    ]


def test_nested_set_value_is_refused_naming_the_key_and_value(tmp_path, capsys):
    for text, value in (
        ('threats.x=[[1.0, 2.0]]', '[[1.0, 2.0]]'),
        ('planner.grkoa.vmax_frac={a: 1}', "{'a': 1}"),
    ):
        assert (
            main(
                [
                    '--config',
                    'simple_forest.yaml',
                    '--trials',
                    '1',
                    '--set',
                    text,
                    '--out',
                    str(tmp_path / 'o'),
                ]
            )
            == 2
        )
        err = capsys.readouterr().err
        assert f'--set {text!r}: {text.split("=")[0]} takes' in err and value in err, err
        assert 'Traceback' not in err
    assert not (tmp_path / 'o').exists()


def test_scheduler_without_dask_says_what_to_install(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, 'distributed', None)  # import distributed fails
    assert main(['--trials', '1', '--scheduler', 'local', '--out', str(tmp_path / 'o')]) == 2
    err = capsys.readouterr().err
    assert DASK_MISSING in err and "pip install 'dask[distributed]'" in err
    with pytest.raises(PlanInputError, match='python3-distributed'):
        run_batch(_square, [{'id': 'a', 'x': 1}], scheduler='local')
    assert run_batch(_square, [{'id': 'a', 'x': 2}], jobs=2) == [{'y': 4}]  # pool still works
    assert (
        main(
            [
                '--trials',
                '1',
                '--scheduler',
                'tcp://127.0.0.1:1',
                '--jobs',
                '2',
                '--out',
                str(tmp_path / 'o'),
            ]
        )
        == 2
    )
    assert '--jobs 2 does not apply' in capsys.readouterr().err


def test_a_scheduler_address_that_does_not_answer_is_refused_before_the_work(tmp_path, capsys):
    pytest.importorskip('distributed')
    out = str(tmp_path / 'o')
    assert (
        main(
            [
                '--config',
                'simple_forest.yaml',
                '--trials',
                '1',
                '--scheduler',
                'nowhere',
                '--out',
                out,
            ]
        )
        == 2
    )
    assert "--scheduler 'nowhere': cannot reach a Dask scheduler" in capsys.readouterr().err
    assert not os.path.exists(out) and not os.path.exists(out + '.partial')


# ---- Dask: a killed worker ---------------------------------------------------------------
def test_a_killed_dask_worker_loses_only_its_task_which_is_run_again(tmp_path):
    pytest.importorskip('distributed')
    marker = str(tmp_path / 'victim.pid')
    tasks = [{'id': 'victim', 'x': 7, 'marker': marker}] + [
        {'id': f't{i}', 'x': i, 'sleep': 0.05} for i in range(12)
    ]
    killed = []

    def kill_the_victim():
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not os.path.exists(marker):
            time.sleep(0.02)
        if os.path.exists(marker):
            with open(marker, encoding='utf-8') as fh:
                pid = int(fh.read())
            os.kill(pid, signal.SIGKILL)  # a worker process of this test
            killed.append(pid)

    killer = threading.Thread(target=kill_the_victim, daemon=True)
    killer.start()
    journal = str(tmp_path / 'j.jsonl')
    records = run_batch(_slow_square, tasks, scheduler='local', jobs=2, journal=journal)
    killer.join(timeout=5)
    assert len(killed) == 1
    assert [r['y'] for r in records] == [49] + [i * i for i in range(12)]
    assert records[0]['pid'] != killed[0]  # run again, by another process
    assert sorted(read_journal(journal)) == sorted(t['id'] for t in tasks)


def test_a_task_that_raises_on_dask_is_retried_then_named():
    distributed = pytest.importorskip('distributed')
    tasks = [{'id': f't{i}', 'x': i, 'fail': i == 2} for i in range(4)]
    with (
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        assert run_batch(_square, tasks[:2], scheduler=client) == [{'y': 0}, {'y': 1}]
        with pytest.raises(TaskError, match=r"task 't2' failed: ValueError: x=2 refused"):
            run_batch(_counted_square, tasks, scheduler=client, retries=1)
        assert ATTEMPTS.count('t2') == 2  # tried, then tried once more
        assert client.status == 'running'  # the caller's client stays open
