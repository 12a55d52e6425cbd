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
Start-up signals: SIGINT, SIGTERM and SIGHUP at set moments of the node's start-up.

For each signal and each moment (seconds after the process was started), a fresh node
(``python -m grkoa_planner.node``) gets the signal then; its exit code and whether its
output holds a traceback are recorded, with whether the node's own handlers were in
place (a SIGTERM handler in ``/proc/<pid>/status`` SigCgt) when the signal was sent.
Moments before the interpreter has run the package's first line cannot be guarded by
any Python code; they are shown apart and left out of the criterion. 'ready' sends the
signal after the node has logged 'ready:', and then one more each 10 ms until it exits.

    .venv/bin/python -m stress.startup_signals [--moments 0.05,0.1,0.2,0.4,0.8,1.5]
"""

import argparse
import signal
import sys
import time

from grkoa_planner.ros.launching import NodeProcess, use_private_domain, wait_until
from stress.figures import Report, script_main

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def _caught(pid: int) -> set:
    try:
        with open(f'/proc/{pid}/status', encoding='ascii') as fh:
            for line in fh:
                if line.startswith('SigCgt:'):
                    mask = int(line.split()[1], 16)
                    return {s for s in SIGNALS if mask >> (int(s) - 1) & 1}
    except OSError:
        pass
    return set()


def _one(sig: int, moment) -> dict:
    row = {'signal': signal.Signals(sig).name, 'moment': moment}
    with NodeProcess(['-r', '__ns:=/startup_signals'], fork=False) as proc:
        t0 = time.monotonic()
        if moment == 'ready':
            wait_until(lambda: 'ready:' in proc.log() or not proc.alive(), 60.0)
        else:
            wait_until(lambda: time.monotonic() - t0 >= moment, moment + 1.0, period=0.001)
        # SIGTERM has a handler only once the node's code has installed one (Python's own
        # start-up installs one for SIGINT alone).
        row['held'] = signal.SIGTERM in _caught(proc.pid)
        proc.signal(sig)
        if moment == 'ready':
            sent = 1
            while proc.alive() and sent < 1000:
                time.sleep(0.01)
                proc.signal(sig)
                sent += 1
            row['again'] = sent - 1
        row['code'] = proc.wait(60.0)
        log = proc.log()
    row['traceback'] = 'Traceback' in log or 'KeyboardInterrupt' in log
    return row


def run(moments=(0.05, 0.1, 0.2, 0.4, 0.8, 1.5, 'ready'), repeats: int = 1, domain=None) -> Report:
    report = Report('startup_signals', 'SIGINT, SIGTERM, SIGHUP at set moments of the start-up')
    use_private_domain(domain)
    rows = [_one(int(sig), m) for _ in range(repeats) for m in moments for sig in SIGNALS]
    table = {}
    for r in rows:
        key = f'{r["signal"]} at {r["moment"]}' + (
            '' if r['moment'] != 'ready' else f' (+{r["again"]} more)'
        )
        table[key] = (
            f'exit {r["code"]}{", traceback" if r["traceback"] else ""}'
            f'{"" if r["held"] else ", before the node held its signals"}'
        )
    report.figure('outcomes', table)
    guarded = [r for r in rows if r['held']]
    early = [r for r in rows if not r['held']]
    report.figure('signals sent after the node held them', len(guarded))
    report.figure(
        'signals sent before (interpreter start-up)',
        f'{len(early)}: {sum(r["code"] == 0 for r in early)} exit 0',
    )
    report.check(
        'exit 0 and no traceback for every signal the node held',
        all(r['code'] == 0 and not r['traceback'] for r in guarded),
        '; '.join(
            f'{r["signal"]} at {r["moment"]}: {r["code"]}'
            for r in guarded
            if r['code'] != 0 or r['traceback']
        ),
    )
    late = [r['moment'] for r in early if r['moment'] != 'ready']
    report.figure('latest moment without the handlers', f'{max(late):g} s' if late else 'none')
    return report


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument(
        '--moments',
        default=(0.05, 0.1, 0.2, 0.4, 0.8, 1.5, 'ready'),
        type=lambda t: tuple(v if v == 'ready' else float(v) for v in t.split(',')),
        help="seconds after the start, or 'ready'",
    )
    parser.add_argument('--repeats', type=int, default=1)
    parser.add_argument('--domain', type=int, default=None)
    return script_main(run, parser, argv)


if __name__ == '__main__':
    sys.exit(main())
