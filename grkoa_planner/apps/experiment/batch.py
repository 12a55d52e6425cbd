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
Run a batch of independent tasks here, in local processes or on a Dask cluster.

One function for every sweep (the paper's experiment, the quality benchmark, any other)::

    from grkoa_planner.apps.experiment.batch import run_batch

    def plan_one(task: dict) -> dict:          # top level of a module: workers import it
        ...                                    # every input comes from the task
        return {'length': ..., 'seconds': ...}

    tasks = [{'id': f'simple/grkoa/{s}', 'scenario': params, 'seed': s} for s in range(100)]
    records = run_batch(plan_one, tasks)                      # here, one after the other
    records = run_batch(plan_one, tasks, jobs=2)              # a local process pool
    records = run_batch(plan_one, tasks, scheduler='local')   # a Dask LocalCluster
    records = run_batch(plan_one, tasks, scheduler='tcp://10.0.0.5:8786',
                        journal='out/plans.jsonl', resume=True)

**Tasks** are plain JSON data (dicts of numbers, strings, booleans, lists, dicts), each with
a unique string ``'id'``, and carry every input of their plan (the scenario's parameters,
the settings, the seed): nothing is read from the caller's process, so a task gives the
same record wherever it runs. **The function** is ``function(task) -> dict`` at the top
level of an importable module (a process pool and Dask pickle it by name), and its record
is plain JSON data too (``float('inf')`` and NaN are allowed).

**Results** are collected as they finish (``iter_batch`` yields ``(task, record)`` in that
order; ``run_batch`` returns the records in the order of ``tasks``), with a progress bar
on stderr (tqdm's when it is installed). With ``journal=PATH`` every finished record is
appended at once to a JSON-lines file, ``{"id", "key", "record"}`` per line, where
``key`` is a digest of the task: an interrupted batch keeps what finished, and
``resume=True`` reuses the record of every task whose id *and* inputs are unchanged and
runs only the rest (a truncated last line, from a kill mid-write, is dropped).

**Backends**: ``jobs=1`` runs in this process; ``jobs=N`` a ``ProcessPoolExecutor`` of N
processes that ignore Ctrl-C (the parent cancels the queued tasks and lets the running ones
finish, a plan each); ``scheduler='local'`` starts a ``dask.distributed.LocalCluster`` of
``jobs`` single-threaded worker processes, and ``scheduler=ADDRESS`` connects a
``dask.distributed.Client`` to a running scheduler (``dask scheduler``; workers started
with ``dask worker ADDRESS`` on any machine with this package installed). On Dask a worker
that dies loses only the tasks it was running: the scheduler runs them again elsewhere (a
task that takes down three workers is given up, Dask's ``allowed-failures``), and a task
that raises is tried ``retries`` more times. A task that fails for good stops the batch with
a ``TaskError`` naming it; the records already journalled stay.

**On a command line** (as ``grkoa-experiment`` does)::

    add_arguments(parser)                        # --jobs, --scheduler ADDRESS|local, --resume
    args = parser.parse_args()
    problem = check_arguments(args)              # before any work: no Dask, --jobs 0 ...
    out = OutputFolder(args.out, owns=...)       # output.py: checked, then written whole
    out.prepare(resume=args.resume)
    records = run_batch(plan_one, tasks, progress=True, **options(args, out.journal))
    ...write the outputs into out.result...; out.commit()

Dask (``pip install 'dask[distributed]'``, the package's ``sweep`` extra, or Ubuntu's
``python3-distributed``) is needed only for ``scheduler``.
"""

from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
import hashlib
import json
import logging
import os
import signal
import sys
from typing import Callable, Dict, Iterable, Iterator, List, Optional, Tuple

from .progress import make_progress
from ...errors import PlanInputError

DASK_MISSING = (
    "--scheduler needs Dask's distributed scheduler, which is not installed: "
    "pip install 'dask[distributed]' (this package's 'sweep' extra: "
    "pip install 'grkoa_planner[sweep]'), or on Ubuntu: "
    'sudo apt install python3-distributed'
)
RETRIES = 2  # extra tries of a task that raises, on Dask
IN_FLIGHT_PER_WORKER = 4  # tasks handed out ahead of the results, per worker
DASK_WAVE = 256  # at least this many tasks sent to Dask at once


class TaskError(RuntimeError):
    """A task raised (on Dask: after its retries); ``.task_id`` names it."""

    def __init__(self, task_id: str, exc: BaseException):
        super().__init__(f'task {task_id!r} failed: {type(exc).__name__}: {exc}')
        self.task_id = task_id


def task_key(task: dict) -> str:
    """Return the digest of a task's inputs that ``resume`` compares (sha256 of its JSON)."""
    try:
        text = json.dumps(task, sort_keys=True, allow_nan=True)
    except (TypeError, ValueError) as exc:
        raise PlanInputError(
            f'task {task.get("id")!r} is not plain JSON data: {exc}', 'task'
        ) from None
    return hashlib.sha256(text.encode('utf-8')).hexdigest()


def _check_tasks(tasks: List[dict]) -> Dict[str, str]:
    """Return {id: key}; refuse a task without a string id, or an id used twice."""
    keys = {}
    for i, task in enumerate(tasks):
        tid = task.get('id') if isinstance(task, dict) else None
        if not isinstance(tid, str):
            raise PlanInputError(f'task #{i} needs a string "id", not {tid!r}', 'task')
        if tid in keys:
            raise PlanInputError(f'task id {tid!r} is used twice', 'task')
        keys[tid] = task_key(task)
    return keys


class Journal:
    """A JSON-lines file of finished records, flushed line by line."""

    def __init__(self, path: str, resume: bool = False):
        """Open ``path``: read and keep its records if ``resume``, else start it empty."""
        self.path = path
        self.records: Dict[str, Tuple[str, dict]] = {}  # id -> (key, record)
        if resume and os.path.exists(path):
            self.records = read_journal(path)
        # Rewritten with the good lines only, so a torn last line is not appended to.
        tmp = path + '.tmp'
        with open(tmp, 'w', encoding='utf-8') as fh:
            for tid, (key, record) in self.records.items():
                fh.write(_line(tid, key, record))
        os.replace(tmp, path)
        self._fh = open(path, 'a', encoding='utf-8')

    def add(self, tid: str, key: str, record: dict):
        """Append one record and flush it to the OS."""
        self.records[tid] = (key, record)
        self._fh.write(_line(tid, key, record))
        self._fh.flush()

    def close(self):
        """Close the file."""
        self._fh.close()


def _line(tid: str, key: str, record: dict) -> str:
    return json.dumps({'id': tid, 'key': key, 'record': record}, allow_nan=True) + '\n'


def read_journal(path: str) -> Dict[str, Tuple[str, dict]]:
    """Return {id: (key, record)} of a journal; lines that do not parse are dropped."""
    out = {}
    with open(path, encoding='utf-8') as fh:
        for line in fh:
            try:
                item = json.loads(line)
                out[item['id']] = (item['key'], item['record'])
            except (ValueError, KeyError, TypeError):
                continue  # a line torn by a kill mid-write
    return out


def iter_batch(
    function: Callable[[dict], dict],
    tasks: Iterable[dict],
    *,
    jobs: int = 1,
    scheduler: Optional[str] = None,
    journal: Optional[str] = None,
    resume: bool = False,
    progress=None,
    retries: int = RETRIES,
) -> Iterator[Tuple[dict, dict]]:
    """
    Yield ``(task, record)`` for every task, as they finish (resumed ones first).

    ``jobs``: processes of the local pool, or workers of ``scheduler='local'``;
    ``scheduler``: None (this machine), ``'local'``, a Dask scheduler's address, or a
    ``distributed.Client`` (left open);
    ``journal``/``resume``: see the module docstring; ``progress``: None, True (a bar on
    stderr) or ``callable(done, total)``; ``retries``: Dask's retries of a raising task.
    """
    tasks = list(tasks)
    keys = _check_tasks(tasks)
    if jobs < 1:
        raise PlanInputError(f'jobs={jobs} must be >= 1', 'jobs')
    book = Journal(journal, resume) if journal else None
    bar = make_progress() if progress is True else progress
    try:
        todo, done = [], 0
        for task in tasks:
            old = book.records.get(task['id']) if book else None
            if old is not None and old[0] == keys[task['id']]:
                done += 1
                yield task, old[1]
            else:
                todo.append(task)
        if bar and done:
            bar(done, len(tasks))
        if scheduler is not None:
            runs = _dask(function, todo, scheduler, jobs, retries)
        elif jobs == 1 or len(todo) <= 1:
            runs = _here(function, todo)
        else:
            runs = _pool(function, todo, min(jobs, len(todo)))
        for task, record in runs:
            if book:
                book.add(task['id'], keys[task['id']], record)
            done += 1
            if bar:
                bar(done, len(tasks))
            yield task, record
    finally:
        if book:
            book.close()


def run_batch(function: Callable[[dict], dict], tasks: Iterable[dict], **options) -> List[dict]:
    """Run every task (options of ``iter_batch``); return the records in the task order."""
    tasks = list(tasks)
    got = {task['id']: record for task, record in iter_batch(function, tasks, **options)}
    return [got[task['id']] for task in tasks]


def _here(function, tasks: List[dict]) -> Iterator[Tuple[dict, dict]]:
    """Run ``tasks`` one after the other in this process."""
    for task in tasks:
        try:
            record = function(task)
        except Exception as exc:
            raise TaskError(task['id'], exc) from exc
        yield task, record


def _ignore_sigint():
    """Let the parent alone handle Ctrl-C: it cancels the queue, the workers finish a plan."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _pool(function, tasks: List[dict], jobs: int) -> Iterator[Tuple[dict, dict]]:
    """Run ``tasks`` on a local process pool, a bounded number handed out at a time."""
    queue = iter(tasks)
    pending = {}
    with ProcessPoolExecutor(max_workers=jobs, initializer=_ignore_sigint) as pool:
        try:
            while True:
                while len(pending) < IN_FLIGHT_PER_WORKER * jobs:
                    task = next(queue, None)
                    if task is None:
                        break
                    pending[pool.submit(function, task)] = task
                if not pending:
                    return
                finished, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in finished:
                    task = pending.pop(fut)
                    try:
                        record = fut.result()
                    except Exception as exc:
                        raise TaskError(task['id'], exc) from exc
                    yield task, record
        except BaseException:  # Ctrl-C, a failed task, or the caller stopped early
            for fut in pending:
                fut.cancel()
            pool.shutdown(wait=True, cancel_futures=True)
            raise


def _distributed():
    try:
        import distributed
    except ImportError:
        raise PlanInputError(DASK_MISSING, 'scheduler') from None
    return distributed


def connect(scheduler: str, workers: int):
    """
    Return ``(client, cluster)`` for ``scheduler``; ``cluster`` is None for an address.

    ``scheduler`` may also be a ``distributed.Client`` of the caller's, to run several
    batches on one cluster; it is returned as it is and left open.

    ``'local'`` starts a LocalCluster of ``workers`` single-threaded processes without a
    dashboard; an address that does not answer is refused (PlanInputError, 'scheduler').
    """
    distributed = _distributed()
    if isinstance(scheduler, distributed.Client):
        return scheduler, None
    if scheduler == 'local':
        # No dashboard, and the scheduler's small HTTP server (health, metrics) on a free
        # port rather than 8787, which another cluster may hold.
        cluster = distributed.LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            scheduler_kwargs={'dashboard_address': ':0'},
            silence_logs=logging.ERROR,
        )
        return distributed.Client(cluster), cluster
    try:
        return distributed.Client(scheduler, timeout='10s'), None
    except (OSError, TimeoutError, ValueError) as exc:
        raise PlanInputError(
            f'--scheduler {scheduler!r}: cannot reach a Dask scheduler there ({exc})', 'scheduler'
        ) from None


def _dask(
    function, tasks: List[dict], scheduler: str, workers: int, retries: int
) -> Iterator[Tuple[dict, dict]]:
    """
    Run ``tasks`` on a Dask cluster, in waves, collecting the results as they finish.

    A wave is ``client.map`` of many tasks at once, and the results are gathered in the
    background (``as_completed(with_results=True)``): one round trip per task costs far
    more than a plan of 10 ms. The next wave goes out while the current one still runs.
    """
    distributed = _distributed()
    if not tasks:
        return
    client, cluster = connect(scheduler, workers)
    pending = {}  # future key -> (future, task)
    try:
        threads = sum(client.nthreads().values())
        if not threads:
            print(f'waiting for a Dask worker to join {scheduler}', file=sys.stderr)
            client.wait_for_workers(1)
            threads = sum(client.nthreads().values())
        wave = max(DASK_WAVE, IN_FLIGHT_PER_WORKER * threads)
        queue = iter(tasks)
        finished = distributed.as_completed(with_results=True, raise_errors=False)

        def send_wave():
            batch = [t for _, t in zip(range(wave), queue)]
            if batch:
                futures = client.map(function, batch, pure=False, retries=retries)
                pending.update((f.key, (f, t)) for f, t in zip(futures, batch))
                finished.update(futures)

        send_wave()
        send_wave()
        for fut, result in finished:
            _, task = pending.pop(fut.key)
            if fut.status == 'error':
                raise TaskError(task['id'], fut.exception())
            yield task, result
            if len(pending) < wave:
                send_wave()
    finally:
        try:
            if pending:
                client.cancel([f for f, _ in pending.values()])
        except Exception:  # the cluster may be gone already (Ctrl-C reached it too)
            pass
        if client is not scheduler:
            client.close()
        if cluster is not None:
            cluster.close()


def add_arguments(parser, what: str = 'tasks'):
    """Add ``--jobs``, ``--scheduler`` and ``--resume`` to an argparse parser."""
    parser.add_argument(
        '--jobs',
        type=int,
        default=None,
        help='worker processes, here or of --scheduler local (default, and '
        'at most: the cores this process may use)',
    )
    parser.add_argument(
        '--scheduler',
        default=None,
        metavar='ADDRESS|local',
        help=f'run the {what} on a Dask cluster: the address of its scheduler '
        "(tcp://host:8786, started with 'dask scheduler'), or 'local' "
        'for a LocalCluster of --jobs workers on this machine; needs '
        "'dask[distributed]'",
    )
    parser.add_argument(
        '--resume',
        action='store_true',
        help=f'keep the {what} an interrupted run of the same command '
        'finished, and run only the others',
    )


def cores() -> int:
    """Count the cores this process may run on (its affinity mask where the OS has one)."""
    if hasattr(os, 'sched_getaffinity'):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def check_arguments(args) -> str:
    """Return '' if the flags of ``add_arguments`` can work, else the sentence why not."""
    if args.jobs is not None and args.jobs < 1:
        return f'--jobs={args.jobs} must be >= 1'
    if args.scheduler is None:
        return ''
    if args.scheduler != 'local' and args.jobs is not None:
        return (
            f'--jobs {args.jobs} does not apply to --scheduler {args.scheduler!r}: the '
            "cluster's workers run the tasks (--jobs sizes --scheduler local)"
        )
    try:
        _distributed()
    except PlanInputError as exc:
        return str(exc)
    return ''


def options(args, journal: Optional[str] = None, prog: str = '') -> dict:
    """
    Return the ``run_batch`` keywords of the flags of ``add_arguments``.

    ``jobs`` defaults to, and is capped at, the cores this process may use (the cap is
    said on stderr, after ``prog``); it is 0 for a scheduler address, where the cluster
    decides. ``journal`` is where finished records go (``resume`` needs one).
    """
    jobs = 0
    if args.scheduler in (None, 'local'):
        n = cores()
        jobs = args.jobs or n
        if jobs > n:
            print(
                f'{prog}: --jobs {jobs} capped at {n}, the cores this process may use',
                file=sys.stderr,
            )
            jobs = n
    return {
        'jobs': max(1, jobs),
        'scheduler': args.scheduler,
        'journal': journal,
        'resume': bool(args.resume),
    }
