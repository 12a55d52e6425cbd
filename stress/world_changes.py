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
World changes: threats added and removed at 10 Hz while goals arrive at 50 Hz, for 60 s.

The script's observer changes ``threats.*`` atomically through the parameter service at
``--change-rate`` Hz (the bundled threats plus 0-3 random extra ones, never on the start),
while a client process publishes random valid goals at ``--goal-rate`` Hz. Every path that
reaches ``planned_path`` is judged by the independent checker (feasibility.py) against the
world that was current when it was published: the node numbers its worlds (one per
accepted change, in order) and puts that number on the success's ``~/status`` (``world``),
and the script knows which threats each number stands for. A path in the window between
two changes is also checked against both neighbours. Empty paths are withdrawals of a
latched path that a change made infeasible.

    .venv/bin/python -m stress.world_changes [--seconds 60] [--goal-rate 50]
        [--change-rate 10] [--pipeline] [--harmless]

The node plans 10 iterations in the paper's mode (``planner.refine: false``,
``planner.seeding: random``): such a plan takes a few milliseconds, so most plans finish
between two goals and many paths are published, each of them to be judged. The default
pipeline takes ~80 ms a plan here, longer than the 20 ms between goals at 50 Hz: nearly
every plan would be pre-empted and almost nothing judged. ``--pipeline`` runs it anyway
(with ``--goal-rate 8`` its plans finish, and more of them span a world change).

``--harmless`` is the obstacle feed of a sensor that sees nothing new: at ``--change-rate``
Hz one far threat (in the corner away from the start, no goal within 25 units of it)
changes its radius by 1 cm, while goals arrive at 1.5 Hz (``--goal-rate``), planned by the
default pipeline. A running plan is never restarted by a world change, so every goal must
get its path: none pre-empted or dropped, none infeasible in its world.
"""

import argparse
import json
import os
import sys
import tempfile
import threading
import time
from typing import Callable, Optional, Union

from grkoa_msgs_py.convert import msg_to_path
from grkoa_planner import PAPER_MODE
from grkoa_planner.path.trajectory import polyline_length
import numpy as np
from rclpy.parameter import Parameter
from stress.common import CONFIG, path_problems, Session, warm_up
from stress.feasibility import World
from stress.figures import (
    add_budget_figure,
    environment_figure,
    percentiles,
    Report,
    script_main,
    stop_and_count,
    tally,
)

ARR = Parameter.Type.DOUBLE_ARRAY
MIN_JUDGED = 10  # fewer published paths than this judge nothing worth a verdict


def _threats(world: World, rng: np.random.Generator, extra_max: int = 3):
    """Return the bundled threats plus 0..extra_max random ones clear of the start."""
    base = list(world.threats)
    extra = []
    for _ in range(int(rng.integers(0, extra_max + 1))):
        for _ in range(50):
            x = rng.uniform(world.lo[0], world.hi[0])
            y = rng.uniform(world.lo[1], world.hi[1])
            r = rng.uniform(2.0, 8.0)
            if np.hypot(x - world.start[0], y - world.start[1]) > r + world.diameter + 3.0:
                extra.append((float(x), float(y), float(r)))
                break
    return base + extra


HARMLESS_RADIUS = 1.0  # the far threat of --harmless, and its 1 cm wobble
HARMLESS_WOBBLE = 0.01
HARMLESS_CLEAR = 25.0  # no goal within this distance of it


def _far_corner(world: World):
    """Return the box corner farthest from the start, 3 units in (the --harmless threat)."""
    corners = [
        (x, y)
        for x in (world.lo[0] + 3.0, world.hi[0] - 3.0)
        for y in (world.lo[1] + 3.0, world.hi[1] - 3.0)
    ]
    return max(corners, key=lambda c: np.hypot(c[0] - world.start[0], c[1] - world.start[1]))


def _harmless(world: World, k: int):
    """Return the bundled threats and the far one, its radius wobbling by 1 cm with ``k``."""
    x, y = _far_corner(world)
    return list(world.threats) + [
        (float(x), float(y), HARMLESS_RADIUS + HARMLESS_WOBBLE * (k % 2))
    ]


def _world_with(world: World, threats) -> World:
    params = dict(world.params)
    params['threats.x'] = [t[0] for t in threats]
    params['threats.y'] = [t[1] for t in threats]
    params['threats.radius'] = [t[2] for t in threats]
    return World(params)


class Changer:
    """Set random threats through the parameter service at a fixed rate, in a thread."""

    def __init__(self, observer, world: World, rate: float, seed: int, harmless: bool = False):
        self.observer, self.world, self.rate = observer, world, rate
        self.harmless = harmless
        self.rng = np.random.default_rng(seed)
        self.worlds = [world]  # world number -> World (0: as started)
        self.times = [time.time()]  # when each was accepted (service answer)
        self.refused = 0
        self.latencies = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def start(self):
        self._thread.start()

    def stop(self):
        self._stop.set()
        self._thread.join(10.0)

    def _loop(self):
        period = 1.0 / self.rate
        next_t = time.monotonic()
        k = 0
        while not self._stop.is_set():
            k += 1
            threats = _harmless(self.world, k) if self.harmless else _threats(self.world, self.rng)
            params = [
                Parameter('threats.x', ARR, [t[0] for t in threats]),
                Parameter('threats.y', ARR, [t[1] for t in threats]),
                Parameter('threats.radius', ARR, [t[2] for t in threats]),
            ]
            t0 = time.monotonic()
            try:
                result = self.observer.set_parameters(*params, atomic=True)
            except TimeoutError:
                self.refused += 1
                continue
            self.latencies.append(time.monotonic() - t0)
            if result.successful:
                self.worlds.append(_world_with(self.world, threats))
                self.times.append(time.time())
            else:
                self.refused += 1
            next_t += period
            self._stop.wait(max(0.0, next_t - time.monotonic()))


def _judge(changer: Changer, observer, since, world: World, window: float = 1.0):
    """
    Check every non-empty path against the world it was published in.

    A path is matched to the succeeded status (of a goal or of a re-plan) for its goal and of
    its length (the status gives the path's) that was received nearest to it: the node
    publishes the path, then the status. The nearest,
    not the first: /planned_path keeps one message, so under load a path can be replaced
    before it is delivered (a goal's path, by the withdrawal and the re-plan's path for the
    same goal), and its status must not then claim the next path. A path whose status
    gives no world number is judged against every world current in the ``window`` seconds
    before it was received (the time a message may take here).
    """
    statuses = [
        s
        for s in observer.statuses_since(since)
        if s['state'] == 'succeeded' and s['source'] in ('goal_pose', 'replan')
    ]
    used = set()
    bad, unmatched, withdrawals, judged = [], 0, 0, 0
    for received, msg in observer.paths_since(since):
        if not msg.poses:
            withdrawals += 1
            problems = [] if msg.header.frame_id == world.frame_id else ['frame of withdrawal']
            if problems:
                bad.append(problems)
            continue
        P = msg_to_path(msg)
        same_goal = [
            i
            for i, s in enumerate(statuses)
            if i not in used and np.allclose(s['goal'], P[-1], atol=1e-9)
        ]
        # A status gives its path's length: of the same goal's, those of this path's
        # length, if any (a path delivered late can be nearer to the next plan's status).
        length = float(polyline_length(P))
        same_length = [
            i
            for i in same_goal
            if np.isclose(statuses[i].get('length', np.nan), length, rtol=1e-9, atol=1e-9)
        ]
        same_goal = same_length or same_goal
        match = min(
            same_goal,
            key=lambda i: abs(statuses[i].get('received', received) - received),
            default=None,
        )
        if match is None or not 0 <= statuses[match].get('world', -1) < len(changer.worlds):
            unmatched += 1
            # No number: judge against every world current in the window before receipt.
            k = max(0, int(np.searchsorted(changer.times, received - window)) - 1)
            last = int(np.searchsorted(changer.times, received)) + 1
            candidates = changer.worlds[k:last]
            which = f'no world number: worlds {k}-{last - 1} of the {window:g} s before receipt'
        else:
            used.add(match)
            candidates = [changer.worlds[statuses[match]['world']]]
            which = f'world {statuses[match]["world"]}'
        judged += 1
        verdicts = [path_problems(w, msg) for w in candidates]
        if all(verdicts):
            bad.append([which, *verdicts[0]])
    return bad, unmatched, withdrawals, judged


def _waits(statuses):
    """(wall time from 'planning' to the outcome / plan time, plan time) per goal plan."""
    started = {
        s['request_id']: s['received']
        for s in statuses
        if s['state'] == 'planning' and s['source'] == 'goal_pose'
    }
    out = []
    for s in statuses:
        if (
            s['source'] == 'goal_pose'
            and s['state'] == 'succeeded'
            and s['request_id'] in started
            and s.get('seconds', 0) > 0
        ):
            out.append(((s['received'] - started[s['request_id']]) / s['seconds'], s['seconds']))
    return out


def run(
    seconds: float = 60.0,
    goal_rate: Optional[float] = None,
    change_rate: float = 10.0,
    seed: int = 0,
    domain=None,
    namespace: str = '',
    config: str = CONFIG,
    overrides=None,
    pipeline: bool = False,
    harmless: bool = False,
    latency_bound: Union[float, Callable[[], float]] = 1.0,
) -> Report:
    goal_rate = (1.5 if harmless else 50.0) if goal_rate is None else goal_rate
    base = {} if harmless else {'planner.iterations': 10}
    if not pipeline and not harmless:
        base.update({f'planner.{k}': v for k, v in PAPER_MODE.items()})
    overrides = dict(base, **(overrides or {}))
    what = 'one far threat wobbling by 1 cm' if harmless else 'threats changed'
    report = Report(
        'world_changes' + ('_harmless' if harmless else ''),
        f'{what} at {change_rate:g} Hz while goals arrive at {goal_rate:g} Hz, for {seconds:g} s',
    )
    with Session(domain, namespace, config) as session:
        environment_figure(report, session)
        add_budget_figure(report, overrides, session.world)
        world = session.world
        rng = np.random.default_rng(seed)
        goals = []
        corner = _far_corner(world)
        while len(goals) < int(seconds * goal_rate):
            g = world.random_point(rng)
            if not harmless or np.hypot(g[0] - corner[0], g[1] - corner[1]) > HARMLESS_CLEAR:
                goals.append(g.tolist())
        planner = session.start_planner(overrides)
        observer = session.observer()
        warm_up(session, planner, observer)
        # One world change and back, too: its first run loads code and buffers of its own.
        warm_worlds = []
        for threats in (_threats(world, np.random.default_rng(seed + 2), 3), world.threats):
            result = observer.set_parameters(
                Parameter('threats.x', ARR, [t[0] for t in threats]),
                Parameter('threats.y', ARR, [t[1] for t in threats]),
                Parameter('threats.radius', ARR, [t[2] for t in threats]),
                atomic=True,
            )
            if result.successful:  # the node numbers these worlds too
                warm_worlds.append(_world_with(world, threats))
        time.sleep(0.5)
        planner.mark()
        ready = planner.probe()
        report.figure(
            'node at start (after a warm-up plan and world change)',
            f'RSS {ready["rss_mb"]:.1f} MB, {ready["threads"]} threads',
        )
        since = observer.mark()
        changer = Changer(observer, world, change_rate, seed + 1, harmless)
        changer.worlds += warm_worlds
        changer.times += [time.time()] * len(warm_worlds)
        with tempfile.NamedTemporaryFile('w', suffix='.json', delete=False) as fh:
            json.dump([goals], fh)
        try:
            changer.start()
            flooder = session.client(
                'flood', '--goals-file', fh.name, '--rate', str(goal_rate), '--pause', '0'
            )
            done = flooder.event('done', seconds + 60.0)
            flooder_code = flooder.wait(10.0)
            changer.stop()
        finally:
            os.unlink(fh.name)
        time.sleep(2.0)  # let the last statuses and paths arrive
        end = planner.probe()
        peak = planner.peak()
        alive = planner.alive()
        # A function gives the bound as of now, after the run: the machine's load may have
        # grown while it ran (the load average lags it).
        if callable(latency_bound):
            latency_bound = float(latency_bound())
        bad, unmatched, withdrawals, judged = _judge(
            changer, observer, since, world, max(1.0, latency_bound)
        )
        # The latched path a late subscriber gets must be feasible in the final world.
        late = session.observer(name='grkoa_stress_late')
        last = late.wait_path(lambda m: True, late.mark(), 10.0)
        last_ok = last is not None and (
            not last.poses or not path_problems(changer.worlds[-1], last)
        )
        counts = tally(observer.statuses_since(since), source='goal_pose')
        statuses = observer.statuses_since(since)
        dropped = sum(
            1 for s in statuses if s['state'] == 'failed' and s.get('code') == 'WORLD_CHANGED'
        )
        waits = _waits(statuses)
        code, logged = stop_and_count(planner)

    report.figure('goals sent', (done or {}).get('sent', 0))
    report.figure(
        'world changes accepted | refused', f'{len(changer.worlds) - 1} | {changer.refused}'
    )
    report.figure('parameter change latency', percentiles(changer.latencies))
    report.figure('paths published (succeeded on ~/status)', counts['states'].get('succeeded', 0))
    report.figure(
        'non-empty paths judged | matched to their world by number',
        f'{judged} | {judged - unmatched}',
    )
    report.figure('plans dropped: world changed while planning (WORLD_CHANGED)', dropped)
    report.figure('latched paths withdrawn (empty Path)', withdrawals)
    report.figure('refusals by reason', counts['refusals'])
    report.figure('goal outcomes', counts['states'])
    if waits:
        report.figure(
            'goal plans: wall time from planning to outcome, in own plan times',
            percentiles([w for w, _ in waits]),
        )
        report.figure('goal plans: plan time (s)', percentiles([s for _, s in waits]))
    report.figure('paths infeasible in the world current at publication', len(bad))
    report.resources(ready, end, peak)
    report.attach('node log', logged['log'])
    report.figure(
        'exit codes',
        f'node {code} (SIGINT at the end, {planner.exit_seconds:.2f} s), flooder {flooder_code}',
    )
    report.check('paths infeasible in their world = 0', not bad, '; '.join(bad[0]) if bad else '')
    report.check('the latched path is feasible in the final world', last_ok)
    report.check(
        'at least 10 paths judged and some changes accepted',
        judged >= MIN_JUDGED and len(changer.worlds) > 1,
        f'{judged} judged, {len(changer.worlds) - 1} changes',
    )
    report.check(
        f'every parameter change answered within {latency_bound:g} s',
        max(changer.latencies, default=0.0) < latency_bound,
        f'max {max(changer.latencies, default=0.0):.3f} s',
    )
    if harmless:
        sent = (done or {}).get('sent', 0)
        got = counts['states'].get('succeeded', 0)
        newer = counts['states'].get('preempted', 0)  # by the next goal, not a change
        replans = sum(1 for s in statuses if s['source'] == 'replan')
        report.check(
            'every goal got its path unless the next goal came first; no change '
            'restarted or dropped a plan',
            sent > 0 and got + newer == sent and dropped == 0 and replans == 0 and got >= sent / 2,
            f'{got} of {sent} succeeded, {newer} pre-empted by the next goal, '
            f'{dropped} dropped, {replans} re-plans',
        )
    report.check('node alive throughout', alive)
    report.check(
        'no traceback or error in the node log',
        logged['tracebacks'] == 0 and logged['errors'] == 0,
        f'{logged["tracebacks"]} tracebacks, {logged["errors"]} errors',
    )
    report.check(
        'exit codes 0 (node, flooder)',
        code == 0 and flooder_code == 0,
        f'node {code}, flooder {flooder_code}',
    )
    return report


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--seconds', type=float, default=60.0)
    parser.add_argument(
        '--goal-rate', type=float, default=None, help='goals per second (50; 1.5 with --harmless)'
    )
    parser.add_argument('--change-rate', type=float, default=10.0)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument(
        '--pipeline',
        action='store_true',
        help="plan with the default pipeline instead of the paper's mode",
    )
    parser.add_argument(
        '--harmless',
        action='store_true',
        help='a far threat wobbles by 1 cm; goals at 1.5 Hz; pipeline',
    )
    return script_main(run, parser, argv)


if __name__ == '__main__':
    sys.exit(main())
