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
One BLAS thread for the planner's processes, unless the user chose otherwise.

The planner's linear algebra is small (L-BFGS-B's products on matrices of a few hundred
rows): a multi-threaded BLAS spends more time waking and parking its threads than it saves,
and on a busy machine its spinning threads compete with the planner for the cores. On the
2-core test machine, the default pipeline on the complex forest took a median 1124 ms with
OpenBLAS's 2 threads against 202 ms with 1 (``OPENBLAS_NUM_THREADS=2 python -m
benchmarks.plan_speed --pipeline --core -1``, docs/RESULTS.md "Speed, second pass").

The programs call ``prefer_one_thread()`` before numpy is imported: the ``planner`` node
in ``ros/lifetime.main``, and ``grkoa-plan``, ``grkoa-experiment`` and the demo when the
``apps`` package is imported. The BLAS libraries read these variables once, when they
load, so a later call does nothing; a variable the user has set is kept
(``OPENBLAS_NUM_THREADS=4 ros2 run grkoa_planner planner`` gives 4). The library itself
(``import grkoa_planner``, ``plan()``) leaves the environment alone.
"""

import os
import sys
from typing import MutableMapping, Optional

# OpenBLAS (numpy's and scipy's wheels; Debian's and Ubuntu's libopenblas), its OpenMP
# build, and MKL.
VARIABLES = ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS')


def prefer_one_thread(environ: Optional[MutableMapping[str, str]] = None) -> bool:
    """
    Set every unset BLAS thread count in ``environ`` (os.environ) to 1.

    Return whether it can still take effect: False once numpy is imported in this process,
    when nothing is changed.
    """
    if 'numpy' in sys.modules:
        return False
    env = os.environ if environ is None else environ
    for name in VARIABLES:
        env.setdefault(name, '1')
    return True
