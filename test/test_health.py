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

"""Health: the persisting conditions /diagnostics reports, as a table of transitions."""

from grkoa_planner.ros.health import ERROR, Health, OK, WARN


def test_ready_is_ok_and_events_do_not_stick():
    h = Health(scenario_given=True)
    assert h.report() == (OK, 'ready')
    for source, state in (
        ('goal_pose', 'rejected'),
        ('goal_pose', 'preempted'),
        ('get_plan', 'failed'),
        ('world', 'withdrawn'),
    ):
        h.finished(source, state, 'whatever')
        assert h.report() == (OK, 'ready'), (source, state)


def test_a_failed_goal_is_an_error_until_a_goal_succeeds():
    h = Health(scenario_given=True)
    h.finished('goal_pose', 'failed', 'no feasible path')
    assert h.report() == (ERROR, 'the last goal failed: no feasible path')
    h.finished('goal_pose', 'preempted', '')
    h.finished('get_plan', 'succeeded', '')  # a query is not a goal
    assert h.report()[0] == ERROR
    h.finished('replan', 'succeeded', '')
    assert h.report() == (OK, 'ready')


def test_a_stale_live_start_and_a_missing_scenario_warn():
    age = [None]
    h = Health(scenario_given=False, start_age=lambda: (age[0], 1.0))
    assert h.report() == (WARN, 'no scenario given: planning on the built-in complex forest')
    age[0] = 0.5
    assert h.report()[0] == WARN and 'odom' not in h.report()[1]
    age[0] = 3.0
    level, message = h.report()
    assert level == WARN and 'from ~/odom is 3.0 s old' in message
    h.finished('goal_pose', 'failed', 'x')
    assert h.report()[0] == ERROR  # the most severe first


def test_a_node_that_is_not_active_warns_and_a_new_world_starts_afresh():
    why = ['the node is inactive: activate it to plan (~/change_state)']
    h = Health(scenario_given=False, not_active=lambda: why[0])
    assert h.report() == (WARN, why[0])  # before the missing scenario
    h.finished('goal_pose', 'failed', 'no feasible path')
    assert h.report()[0] == ERROR
    h.configured(scenario_given=True)  # a configure: a new world
    assert h.report() == (WARN, why[0])
    why[0] = None  # active
    assert h.report() == (OK, 'ready')
