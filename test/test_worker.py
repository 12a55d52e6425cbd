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

"""The workers: the latest request wins, pre-emption, cancel, stop (no ROS)."""

import threading
import time

from grkoa_planner.ros.worker import LatestRequestWorker, QueueWorker


class Recorder:
    """Jobs that run until told to stop (or for ``steps`` polls), recording what happened."""

    def __init__(self, steps=None):
        self.steps = steps
        self.started, self.finished, self.stopped, self.superseded = [], [], [], []
        self.worker = LatestRequestWorker(self.run, self.on_superseded)

    def run(self, job):
        self.started.append(job)
        n = 0
        while not self.worker.should_stop():
            n += 1
            if self.steps is not None and n >= self.steps:
                self.finished.append(job)
                return
            time.sleep(0.001)
        self.stopped.append(job)

    def on_superseded(self, old, new):
        self.superseded.append((old, new))


def wait(predicate, timeout=5.0):
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, 'timed out'
        time.sleep(0.001)


def test_a_job_runs_to_its_end():
    r = Recorder(steps=3)
    assert r.worker.submit('a')
    wait(lambda: r.finished == ['a'])
    assert r.stopped == [] and r.superseded == []
    assert r.worker.stop(2.0) == [] and not r.worker.is_alive()


def test_a_new_job_preempts_the_running_one():
    r = Recorder()
    r.worker.submit('a')
    wait(lambda: r.started == ['a'])
    r.worker.submit('b')
    wait(lambda: r.started == ['a', 'b'])
    assert r.stopped == ['a']
    assert r.worker.stop(2.0) == ['b']  # stopped mid-run, left unfinished
    assert r.stopped == ['a', 'b'] and not r.worker.is_alive()


def test_jobs_replaced_before_they_start_are_reported_and_the_latest_wins():
    r = Recorder()
    r.worker.submit('a')
    wait(lambda: r.started == ['a'])
    for job in 'bcd':  # the worker is busy stopping 'a' or starting the next
        r.worker.submit(job)
    wait(lambda: r.started[-1:] == ['d'])
    # Every job either started or was reported as replaced by a newer one.
    replaced = [old for old, _ in r.superseded]
    assert sorted(replaced + r.started) == ['a', 'b', 'c', 'd']
    assert all(new > old for old, new in r.superseded)
    r.worker.stop(2.0)


def test_superseded_tells_a_finishing_job_that_a_newer_one_came():
    seen = []
    gate = threading.Event()

    def run(job):
        gate.wait(5.0)
        seen.append((job, worker.superseded()))

    worker = LatestRequestWorker(run, lambda old, new: None)
    worker.submit('a')
    wait(lambda: worker._current == 'a')
    worker.submit('b')
    gate.set()
    wait(lambda: len(seen) == 2)
    assert seen == [('a', True), ('b', False)]
    worker.stop(2.0)


def test_no_job_is_taken_after_stop():
    r = Recorder()
    r.worker.stop(2.0)
    assert not r.worker.submit('a') and r.worker.stopping
    time.sleep(0.05)
    assert r.started == []


def test_a_failing_job_does_not_kill_the_thread():
    done = []

    def run(job):
        if job == 'bad':
            raise RuntimeError('boom')
        done.append(job)

    worker = LatestRequestWorker(run, lambda old, new: None)
    worker.submit('bad')
    time.sleep(0.05)
    worker.submit('good')
    wait(lambda: done == ['good'])
    worker.stop(2.0)


def test_signal_watch_calls_back_on_its_own_thread_and_restores_the_wakeup_fd():
    import os
    import signal

    from grkoa_planner.ros.signal_watch import SignalWatch

    seen, handled = [], []
    previous = signal.signal(signal.SIGUSR1, lambda *_: handled.append(1))
    before = signal.set_wakeup_fd(-1)
    signal.set_wakeup_fd(before)
    watch = SignalWatch(
        [signal.SIGUSR1],
        lambda s: seen.append((s, threading.current_thread().name)),
        name='watch_test',
    )
    try:
        os.kill(os.getpid(), signal.SIGUSR1)
        deadline = time.monotonic() + 5.0
        while not seen and time.monotonic() < deadline:
            time.sleep(0.005)
        assert seen == [(signal.SIGUSR1, 'watch_test')]
        assert handled == [1]  # the Python handler still ran
    finally:
        watch.close()
        signal.signal(signal.SIGUSR1, previous)
    assert signal.set_wakeup_fd(before) == before  # close() put the old fd back
    assert not watch._thread.is_alive()


def test_interrupt_stops_the_job_and_leaves_the_pending_one_for_request_stop():
    gate, started, stops = threading.Event(), [], []

    def run(job):
        started.append(job)
        gate.wait(5.0)  # 'a' runs until the test opens the gate
        stops.append(worker.should_stop())

    worker = LatestRequestWorker(run, lambda old, new: None)
    worker.submit('a')
    deadline = time.monotonic() + 5.0
    while not started and time.monotonic() < deadline:
        time.sleep(0.001)
    worker.submit('b')  # pending behind 'a'
    worker.interrupt()
    assert worker.should_stop() and worker.stopping
    gate.set()
    worker.join(5.0)
    assert not worker.is_alive()
    assert started == ['a'] and stops == [True]
    assert worker.request_stop() == ['b']  # left for shutdown to answer


def test_cancel_stops_the_job_hands_back_the_waiting_one_and_keeps_serving():
    gate, started, stops = threading.Event(), [], []

    def run(job):
        started.append(job)
        if job == 'a':
            gate.wait(5.0)  # 'a' runs until the test opens the gate
            stops.append(worker.should_stop())

    worker = LatestRequestWorker(run, lambda old, new: None)
    worker.submit('a')
    wait(lambda: started == ['a'])
    worker.submit('b')  # pending behind 'a'
    assert worker.cancel() == ['b'] and worker.should_stop() and not worker.stopping
    assert not worker.idle()  # 'a' is still running
    gate.set()
    wait(lambda: stops == [True])
    wait(worker.idle)
    assert worker.cancel() == []  # nothing runs, nothing waits
    assert worker.submit('c')  # still serving, and 'c' is not told to stop
    wait(lambda: started == ['a', 'c'])
    assert not worker.should_stop()
    worker.stop(2.0)


def test_a_query_queue_cancel_stops_the_current_hands_back_the_queue_and_keeps_serving():
    gate, started, stops = threading.Event(), [], []

    def run(job):
        started.append(job)
        if job == 'a':
            gate.wait(5.0)
        stops.append((job, worker.should_stop()))

    worker = QueueWorker(run, 4)
    worker.submit('a')
    wait(lambda: started == ['a'])
    worker.submit('b')
    worker.submit('c')
    assert worker.cancel() == ['b', 'c'] and worker.waiting() == 0
    gate.set()
    wait(lambda: stops == [('a', True)])
    worker.submit('d')
    wait(lambda: stops == [('a', True), ('d', False)])  # the next job is not cancelled
    assert started == ['a', 'd']
    worker.stop(2.0)
