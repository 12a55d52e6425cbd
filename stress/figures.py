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
Counting and reporting: ~/status tallies, log counts, figures, PASS/FAIL, the command.

- ``tally``: counts of ~/status messages by state, and refusals by reason and by code.
- ``log_counts``: the same from the node's own log, as a second source.
- ``Report``: figures and PASS/FAIL criteria, printed and optionally saved as JSON.
- ``script_main``: runs a scenario as a command, bounded by a watchdog.
"""

import json
import os
import re
import signal
import sys
import threading
import time
import traceback
from typing import Callable, Dict, Iterable, List, Optional, Sequence

from grkoa_planner.ros.client import PROBE_FRAME
import numpy as np
from stress.common import kill_all, REPO, Session
from stress.feasibility import World

RSS_GROWTH_LIMIT_MB = 20.0


# ---- counting -----------------------------------------------------------------------------
def normalise_reason(reason: str, width: int = 88) -> str:
    """Replace the numbers of a refusal reason by '#', so that alike reasons group."""
    text = re.sub(r'-?\d+(\.\d+)?(e[-+]?\d+)?', '#', reason)
    text = re.sub(r'\[[#, .]*\]', '[#]', text)
    return text if len(text) <= width else text[: width - 3] + '...'


def tally(statuses: Iterable[dict], source: Optional[str] = None) -> dict:
    """
    Count ~/status messages: by state, refusals by reason and by code, requests seen.

    ``source`` limits the counts to one source ('goal_pose', 'get_plan', 'parameters' ...).
    Clients' readiness probes (goals in grkoa_planner.ros.client.PROBE_FRAME) are left out.
    'goals received' = distinct request ids from that source plus its refusals: every
    accepted request gets exactly one terminal state, every refused pose one 'rejected'.
    """
    states: Dict[str, int] = {}
    reasons: Dict[str, int] = {}
    codes: Dict[str, int] = {}
    requests = set()
    terminal: Dict[int, List[str]] = {}
    preempt_kinds: Dict[str, int] = {}
    for s in statuses:
        if source is not None and s.get('source') != source:
            continue
        if s.get('frame_id') == PROBE_FRAME:  # a client's readiness probe, not input
            continue
        state = s.get('state', '?')
        states[state] = states.get(state, 0) + 1
        rid = s.get('request_id', -1)
        if state == 'rejected':
            key = normalise_reason(s.get('reason', ''))
            origin = str(s.get('source', '?'))
            if not key.startswith(origin):
                key = f'{origin}: {key}'
            reasons[key] = reasons.get(key, 0) + 1
            code = str(s.get('code') or '(none)')
            codes[code] = codes.get(code, 0) + 1
        elif isinstance(rid, int) and rid >= 0:
            requests.add(rid)
            if state != 'planning':
                terminal.setdefault(rid, []).append(state)
            if state == 'preempted':
                kind = (
                    'before it started'
                    if 'before it started' in s.get('reason', '')
                    else 'while planning'
                )
                preempt_kinds[kind] = preempt_kinds.get(kind, 0) + 1
    reasons = dict(sorted(reasons.items(), key=lambda kv: (-kv[1], kv[0])))
    codes = dict(sorted(codes.items(), key=lambda kv: (-kv[1], kv[0])))
    return {
        'states': states,
        'refusals': reasons,
        'refusal_codes': codes,
        'requests': len(requests),
        'received': len(requests) + states.get('rejected', 0),
        'without_terminal': sorted(r for r in requests if r not in terminal),
        'multiple_terminal': sorted(r for r, v in terminal.items() if len(v) > 1),
        'preempted': preempt_kinds,
    }


def log_counts(log: str) -> dict:
    """Count the node's own log lines, a second count next to ~/status (which may drop some)."""
    pattern = r'\]: request (\d+) \((?:goal_pose|get_plan)\):'
    accepted = {int(i) for i in re.findall(pattern, log)}
    ended: Dict[int, int] = {}
    # 'abandoned' ends a request at shutdown (e.g. an endless ~/get_plan of a killed caller:
    # a query is not pre-empted by goals).
    for i in re.findall(r'\]: request (\d+) (?:succeeded|preempted|failed|abandoned)', log):
        ended[int(i)] = ended.get(int(i), 0) + 1
    return {
        'accepted': len(accepted),
        'goal_accepted': len(re.findall(r'\]: request \d+ \(goal_pose\):', log)),
        'get_plan_accepted': len(re.findall(r'\]: request \d+ \(get_plan\):', log)),
        'unfinished': sorted(accepted - set(ended)),
        'finished_twice': sorted(i for i, n in ended.items() if n > 1),
        'goal_refused': len(
            [
                line
                for line in re.findall(r'\]: goal_pose refused: .*', log)
                if PROBE_FRAME not in line
            ]
        ),
        'succeeded': len(re.findall(r'\]: request \d+ succeeded', log)),
        'preempted': len(re.findall(r'\]: request \d+ preempted', log)),
        'failed': len(re.findall(r'\]: request \d+ failed', log)),
        # Goals DDS dropped before the node took them (ros/dropped.py), as it reports them.
        'dropped': sum(int(n) for n in re.findall(r'\]: (\d+) goals dropped unplanned', log)),
        'tracebacks': log.count('Traceback'),
        'errors': len(re.findall(r'\[(ERROR|FATAL)\]', log)),
    }


def stop_and_count(planner):
    """
    Stop the node (SIGINT); return (exit code, log counts since the mark).

    Tracebacks and error lines are counted over the whole log, shutdown included.
    """
    code = planner.stop()
    counts = log_counts(planner.log_since_mark())  # the shutdown's own lines included
    log = planner.log()
    whole = log_counts(log)
    counts['tracebacks'], counts['errors'] = whole['tracebacks'], whole['errors']
    counts['log'] = log
    return code, counts


def percentiles(values: Sequence[float]) -> str:
    if not len(values):
        return 'n/a'
    v = np.asarray(values, dtype=float) * 1e3
    return (
        f'median {np.median(v):.0f} ms, p95 {np.percentile(v, 95):.0f} ms, '
        f'max {v.max():.0f} ms (n={len(v)})'
    )


# ---- figures -------------------------------------------------------------------------------
class Report:
    """Figures and PASS/FAIL criteria of one scenario run."""

    def __init__(self, name: str, title: str):
        self.name = name
        self.title = title
        self.figures: List[tuple] = []  # (label, value)
        self.criteria: List[tuple] = []  # (name, passed, detail)
        self.evidence: List[str] = []  # shown when a criterion fails
        self.started = time.time()

    def figure(self, label: str, value) -> None:
        self.figures.append((label, value))

    def attach(self, title: str, text: str, lines: int = 60) -> None:
        """Keep the end of a log, to be printed if any criterion fails."""
        tail = '\n'.join(text.splitlines()[-lines:])
        self.evidence.append(f'--- {title} (last {lines} lines) ---\n{tail}')

    def check(self, name: str, passed: bool, detail: str = '') -> bool:
        self.criteria.append((name, bool(passed), detail))
        return bool(passed)

    def node_health(self, alive: bool, logged: dict, code, ended_once: bool = False) -> None:
        """
        Check what every scenario asks of the node itself.

        It stayed alive, its log has no traceback or error line, it exited 0; with
        ``ended_once``, also that every accepted request ended exactly once.
        """
        if ended_once:
            self.check(
                'every accepted request ended exactly once (node log)',
                not logged['unfinished'] and not logged['finished_twice'],
                f'unfinished {logged["unfinished"][:5]}, twice {logged["finished_twice"][:5]}',
            )
        self.check('node alive throughout', alive)
        self.check(
            'no traceback or error in the node log',
            logged['tracebacks'] == 0 and logged['errors'] == 0,
            f'{logged["tracebacks"]} tracebacks, {logged["errors"]} errors',
        )
        self.check('node exit code 0', code == 0, f'{code}')

    def resources(
        self, start: Optional[dict], end: Optional[dict], peak: dict, label: str = 'node'
    ) -> None:
        """Figures and criteria for RSS and threads: constant threads, RSS growth < 20 MB."""
        if start is None or end is None:
            self.check(f'{label} RSS and threads measured', False, 'the process was gone')
            return
        growth = end['rss_mb'] - start['rss_mb']
        self.figure(
            f'{label} RSS start -> end',
            f'{start["rss_mb"]:.1f} -> '
            f'{end["rss_mb"]:.1f} MB ({growth:+.1f} MB; peak {peak["rss_max"]:.1f})',
        )
        self.figure(
            f'{label} threads start -> end',
            f'{start["threads"]} -> '
            f'{end["threads"]} (sampled min {peak["threads_min"]}, '
            f'max {peak["threads_max"]})',
        )
        self.check(
            'threads constant',
            start['threads'] == end['threads'] and peak['threads_max'] <= start['threads'],
            f'{start["threads"]} -> {end["threads"]}, max {peak["threads_max"]}',
        )
        self.check(
            f'RSS growth < {RSS_GROWTH_LIMIT_MB:g} MB',
            growth < RSS_GROWTH_LIMIT_MB,
            f'{growth:+.1f} MB',
        )

    @property
    def ok(self) -> bool:
        return bool(self.criteria) and all(p for _, p, _ in self.criteria)

    def text(self) -> str:
        width = max([len(k) for k, _ in self.figures] + [10])
        lines = [f'== {self.name}: {self.title} ==']
        for label, value in self.figures:
            if isinstance(value, dict):
                lines.append(f'{label}:' + ('' if value else ' none'))
                lines += [
                    f'    {v:6d}  {k}' if isinstance(v, int) else f'    {k}: {v}'
                    for k, v in value.items()
                ]
            else:
                lines.append(f'{label:<{width}}  {value}')
        lines.append('criteria:')
        for name, passed, detail in self.criteria:
            lines.append(
                f'  {"PASS" if passed else "FAIL"}  {name}' + (f'  [{detail}]' if detail else '')
            )
        if not self.ok:
            lines += self.evidence
        lines.append(
            f'RESULT {self.name}: {"PASS" if self.ok else "FAIL"} '
            f'({time.time() - self.started:.1f} s)'
        )
        return '\n'.join(lines)

    def to_dict(self) -> dict:
        return {
            'name': self.name,
            'title': self.title,
            'ok': self.ok,
            'seconds': round(time.time() - self.started, 1),
            'figures': [[k, v] for k, v in self.figures],
            'criteria': [[n, p, d] for n, p, d in self.criteria],
        }


# ---- running a scenario as a command --------------------------------------------------------
def script_main(run: Callable[..., Report], parser, argv=None) -> int:
    """
    Parse arguments, run the scenario under a watchdog, print the report; exit code.

    0 when every criterion passes, 1 on a FAIL, 2 when the run itself broke, 3 when the
    watchdog's time limit (``--time-limit``) expired. Every started process is killed.
    """
    parser.add_argument(
        '--time-limit',
        type=float,
        default=300.0,
        help='kill everything and exit 3 after this many seconds',
    )
    parser.add_argument('--json', default='', help='also write the figures to this file')
    args = vars(parser.parse_args(argv))
    limit, out = args.pop('time_limit'), args.pop('json')

    def expire():
        sys.stdout.write(f'\nFAIL  time limit of {limit:g} s exceeded: killing everything\n')
        sys.stdout.flush()
        kill_all()
        os._exit(3)

    watchdog = threading.Timer(limit, expire)
    watchdog.daemon = True
    watchdog.start()
    signal.signal(signal.SIGTERM, lambda *_: (kill_all(), os._exit(2)))
    try:
        report = run(**args)
    except KeyboardInterrupt:
        print('RESULT: interrupted')
        return 130
    except Exception as exc:  # noqa: BLE001 - report, clean up, exit non-zero
        traceback.print_exc()
        print(f'RESULT: the run broke: {exc!r}')
        return 2
    finally:
        watchdog.cancel()
        kill_all()
    print(report.text())
    if out:
        with open(out, 'w', encoding='utf-8') as fh:
            json.dump(report.to_dict(), fh, indent=1, default=str)
    return 0 if report.ok else 1


def add_budget_figure(report: Report, overrides: dict, world: World) -> None:
    p = world.params
    used = {
        k: overrides.get(k, p.get(k))
        for k in ('planner.algorithm', 'planner.population', 'planner.iterations', 'planner.seed')
    }
    changed = ', '.join(f'{k}={v}' for k, v in overrides.items()) or 'none'
    report.figure(
        'planning budget',
        ', '.join(f'{k}={v}' for k, v in used.items()) + f' (overridden: {changed})',
    )


def environment_figure(report: Report, session: Session) -> None:
    report.figure(
        'domain',
        f'ROS_DOMAIN_ID={session.domain}, ROS_AUTOMATIC_DISCOVERY_RANGE='
        f'{os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE")}'
        + (f', namespace /{session.namespace}' if session.namespace else ''),
    )
    report.figure('scenario', os.path.relpath(session.config, REPO))
