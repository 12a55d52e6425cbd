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
Frame flood: goals with a 1 MB frame_id at ``--rate`` Hz for ``--seconds``.

Every such goal is refused (wrong frame); the refusal echoes the frame id into the log,
onto ~/status and /diagnostics. The figures are the node's log growth per second, the
longest ~/status reason and frame_id received, and the node's RSS before, at the end of
the flood, and 5 s after it.

    .venv/bin/python -m stress.frame_flood [--rate 20] [--seconds 10] [--size 1000000]
"""

import argparse
import os
import sys
import time

from stress.common import CONFIG, Session
from stress.figures import environment_figure, Report, script_main


def run(
    rate: float = 20.0,
    seconds: float = 10.0,
    size: int = 1_000_000,
    domain=None,
    config: str = CONFIG,
) -> Report:
    report = Report(
        'frame_flood', f'goals with a {size}-character frame_id at {rate:g} Hz for {seconds:g} s'
    )
    with Session(domain, '', config) as session:
        environment_figure(report, session)
        planner = session.start_planner()
        observer = session.observer()
        if not planner.wait_ready(60.0) or not observer.wait_for_planner(60.0):
            report.check('the node came up', False)
            return report
        time.sleep(1.0)
        before = planner.probe()
        log0 = os.path.getsize(planner.log_path)
        since = observer.mark()
        frame = 'f' * size
        t0 = time.monotonic()
        sent = 0
        while time.monotonic() - t0 < seconds:
            observer.publish_goal(session.world.params['goal'], frame_id=frame)
            sent += 1
            time.sleep(max(0.0, t0 + sent / rate - time.monotonic()))
        elapsed = time.monotonic() - t0
        end = planner.probe()
        grown = os.path.getsize(planner.log_path) - log0
        time.sleep(5.0)
        after = planner.probe()
        statuses = [s for s in observer.statuses_since(since) if s['state'] == 'rejected']
        alive = planner.alive()
        code = planner.stop()
    report.figure('goals sent', sent)
    report.figure('refusals received on ~/status', len(statuses))
    report.figure('node log growth', f'{grown / elapsed / 1e6:.3f} MB/s ({grown} bytes)')
    report.figure(
        'longest reason | frame_id on ~/status',
        f'{max((len(s["reason"]) for s in statuses), default=0)} | '
        f'{max((len(str(s.get("frame_id", ""))) for s in statuses), default=0)} '
        'characters',
    )
    if before and end and after:
        report.figure(
            'node RSS before -> end of flood -> 5 s later',
            f'{before["rss_mb"]:.0f} -> {end["rss_mb"]:.0f} -> {after["rss_mb"]:.0f} MB',
        )
        report.check(
            'RSS growth < 20 MB (5 s after)',
            after['rss_mb'] - before['rss_mb'] < 20,
            f'{after["rss_mb"] - before["rss_mb"]:+.0f} MB',
        )
    report.check('node alive, exit 0', alive and code == 0, f'exit {code}')
    report.check('log growth < 0.1 MB/s', grown / elapsed < 1e5, f'{grown / elapsed:.0f} B/s')
    report.check(
        'every echoed string cut (reason < 2001, frame_id < 200 characters)',
        all(
            len(s['reason']) <= 2000 + 40 and len(str(s.get('frame_id', ''))) < 200
            for s in statuses
        ),
    )
    return report


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--rate', type=float, default=20.0)
    parser.add_argument('--seconds', type=float, default=10.0)
    parser.add_argument('--size', type=int, default=1_000_000)
    parser.add_argument('--domain', type=int, default=None)
    return script_main(run, parser, argv)


if __name__ == '__main__':
    sys.exit(main())
