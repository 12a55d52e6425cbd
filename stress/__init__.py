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
Stress and fault scenarios for the planner node; figures in docs/RELIABILITY.md.

Each scenario is one command, run from the repository root::

    .venv/bin/python -m stress.goal_flood      # 2,000 goals at ~200 Hz
    .venv/bin/python -m stress.random_soak     # 500 random start/goal pairs
    .venv/bin/python -m stress.bad_input       # bad poses and parameters, interleaved
    .venv/bin/python -m stress.client_faults   # kill -9 of clients mid-plan
    .venv/bin/python -m stress.signals         # SIGINT / SIGTERM mid-plan, 20 each
    .venv/bin/python -m stress.world_changes    # threats changed at 10 Hz, goals at 50 Hz
    .venv/bin/python -m stress.shutdown_answers # 136 get_plan callers pending at SIGINT
    .venv/bin/python -m stress.startup_signals  # stop signals at set moments of the start-up
    .venv/bin/python -m stress.frame_flood      # goals with a 1 MB frame_id at 20 Hz

Each prints its figures and a PASS/FAIL line per criterion, and exits non-zero on a FAIL.
``test/test_stress_fast.py`` runs a small subset of each in the regular test suite. The
scripts start the node with ``grkoa_planner.ros.launching`` and talk to it through
``grkoa_planner.ros.client``, as any user of the planner would.
"""
