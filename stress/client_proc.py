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
A client of the planner in a process of its own; the stress scripts start and kill it.

Run from the repository root as ``python -m stress.client_proc COMMAND``, COMMAND one of::

    flood --goals-file F --rate HZ [--pause S]   goals in bursts, paced
    goal X Y Z [--timeout S]                     one goal, wait for its path
    get_plan SX SY SZ GX GY GZ [--timeout S]     one ~/get_plan call
    hold [--goal X Y Z] [--get-plan]             join, maybe ask, then wait

It takes the domain from ROS_DOMAIN_ID and reports on stdout as JSON lines, one per event
(``ready``, ``sent``, ``burst``, ``path``, ``answer``, ``done``), times from time.time().
"""

import argparse
import json
import os
import sys
import time

from geometry_msgs.msg import PoseStamped
from grkoa_msgs_py.convert import msg_to_path
from grkoa_planner.ros.client import PlannerClient, pose
from nav_msgs.srv import GetPlan
import numpy as np


def emit(event: str, **values) -> None:
    sys.stdout.write(json.dumps({'event': event, 't': time.time(), **values}) + '\n')
    sys.stdout.flush()


def _ends_at(goal):
    return lambda m: len(m.poses) > 0 and np.allclose(msg_to_path(m)[-1], goal, atol=1e-9)


def flood(client: PlannerClient, goals_file: str, rate: float, pause: float) -> int:
    """Publish the bursts of goals in the file at ``rate`` Hz, ``pause`` s between bursts."""
    with open(goals_file, 'r', encoding='utf-8') as fh:
        bursts = json.load(fh)
    sent, late = 0, 0.0
    first = None
    for b, goals in enumerate(bursts):
        t0 = time.perf_counter()
        for i, goal in enumerate(goals):
            due = t0 + i / rate
            delay = due - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            late = max(late, -delay)
            client.publish_goal(goal)
            sent += 1
            first = first if first is not None else time.time()
        emit(
            'burst',
            burst=b,
            goals=len(goals),
            last_goal=list(goals[-1]),
            seconds=time.perf_counter() - t0,
        )
        time.sleep(pause)
    emit('done', sent=sent, max_lateness=late)
    return 0


def one_goal(client: PlannerClient, goal, timeout: float) -> int:
    since = client.mark()
    client.publish_goal(goal)
    emit('sent', goal=list(goal))
    msg = client.wait_path(_ends_at(goal), since, timeout)
    if msg is None:
        emit('done', ok=False)
        return 1
    emit('path', points=msg_to_path(msg).tolist())
    emit('done', ok=True)
    return 0


def get_plan(client: PlannerClient, start, goal, timeout: float) -> int:
    emit('sent', start=list(start), goal=list(goal))
    plan = client.get_plan(pose(start), pose(goal), timeout=timeout)
    emit('answer', points=msg_to_path(plan).tolist(), frame_id=plan.header.frame_id)
    emit('done', ok=len(plan.poses) > 0)
    return 0 if plan.poses else 1


def hold(client: PlannerClient, goal, ask: bool) -> int:
    """Stay on the graph (subscribed to the path, maybe waiting on a service) until killed."""
    if goal is not None:
        if ask:
            client.get_plan_client.call_async(
                GetPlan.Request(goal=pose(goal), start=PoseStamped())
            )
        else:
            client.publish_goal(goal)
        emit('sent', goal=list(goal), get_plan=ask)
    while True:
        time.sleep(1.0)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--namespace', default='')
    parser.add_argument('--timeout', type=float, default=30.0)
    sub = parser.add_subparsers(dest='command', required=True)
    f = sub.add_parser('flood')
    f.add_argument('--goals-file', required=True)
    f.add_argument('--rate', type=float, default=200.0)
    f.add_argument('--pause', type=float, default=1.0)
    g = sub.add_parser('goal')
    g.add_argument('xyz', type=float, nargs=3)
    p = sub.add_parser('get_plan')
    p.add_argument('xyz', type=float, nargs=6)
    h = sub.add_parser('hold')
    h.add_argument('--goal', type=float, nargs=3)
    h.add_argument('--get-plan', action='store_true')
    args = parser.parse_args(argv)
    client = PlannerClient(
        namespace=args.namespace, name=f'grkoa_stress_{args.command}_{os.getpid()}'
    )
    try:
        ready = client.wait_for_planner(args.timeout)
        emit('ready', ok=ready, pid=os.getpid())
        if not ready:
            return 2
        if args.command == 'flood':
            return flood(client, args.goals_file, args.rate, args.pause)
        if args.command == 'goal':
            return one_goal(client, args.xyz, args.timeout)
        if args.command == 'get_plan':
            return get_plan(client, args.xyz[:3], args.xyz[3:], args.timeout)
        return hold(client, args.goal, args.get_plan)
    except (KeyboardInterrupt, TimeoutError) as exc:
        emit('done', ok=False, error=repr(exc))
        return 1
    finally:
        client.close()


if __name__ == '__main__':
    sys.exit(main())
