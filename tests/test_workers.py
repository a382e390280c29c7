"""The one worker pool (mjbench/workers.py): results, errors, lost workers, the start method, the
initializer and the signal rule inside one process. (Real signals to whole commands:
tests/test_signals.py.) The tasks are standard-library functions, so that any worker can
import them."""

from __future__ import annotations

import os
import signal
import threading
import time

import psutil
import pytest

from mjbench.errors import MjbenchInputError
from mjbench.workers import WorkerLost, WorkerPool, start_method


def test_results_come_back_in_submission_order_when_asked_and_as_they_finish_otherwise():
    with WorkerPool(2) as pool:
        for k, pause in enumerate([0.6, 0.0, 0.3]):
            pool.submit(k, time.sleep, pause)
        assert [done.key for done in pool.results(ordered=True)] == [0, 1, 2]
        for k, pause in enumerate([0.6, 0.0]):
            pool.submit(k, time.sleep, pause)
        assert [done.key for done in pool.results()] == [1, 0]


def test_a_task_error_comes_back_and_a_dead_worker_is_lost_then_replaced():
    with WorkerPool(2) as pool:
        pool.submit("bad", int, "x")
        (done,) = pool.results()
        assert isinstance(done.error, ValueError) and not done.lost
        with pytest.raises(ValueError):
            done.result()
        pool.submit("dies", os.abort)  # SIGABRT: as a worker killed by the kernel
        (done,) = pool.results()
        assert done.lost and done.value is None
        with pytest.raises(WorkerLost, match="dies"):
            done.result()
        pool.submit("after", os.getpid)  # fresh workers
        (done,) = pool.results()
        assert done.error is None and psutil.pid_exists(done.value)


def test_the_start_method_is_fork_without_threads_else_the_fork_server_and_the_environment_can_choose(monkeypatch):
    import mjbench.workers

    monkeypatch.delenv("MJBENCH_START_METHOD", raising=False)
    threads = threading.active_count()  # pytest-xdist's worker runs threads of its own
    assert start_method() == ("fork" if threads == 1 else "forkserver")
    stop = threading.Event()
    thread = threading.Thread(target=stop.wait)
    thread.start()
    try:
        assert start_method() == "forkserver"
    finally:
        stop.set()
        thread.join()
    monkeypatch.setattr(mjbench.workers.threading, "active_count", lambda: 1)
    assert start_method() == "fork"
    monkeypatch.undo()
    monkeypatch.setenv("MJBENCH_START_METHOD", "spawn")
    assert start_method() == "spawn"
    monkeypatch.setenv("MJBENCH_START_METHOD", "threads")
    with pytest.raises(MjbenchInputError, match="MJBENCH_START_METHOD='threads': choose one of fork, forkserver, spawn"):
        start_method()


@pytest.mark.parametrize("method", ["fork", "forkserver"])
def test_workers_get_this_process_environment_and_ignore_ctrl_c(monkeypatch, method):
    monkeypatch.setenv("MJBENCH_START_METHOD", method)
    monkeypatch.setenv("MJBENCH_TEST_WORKER_ENV", "set after the fork server may have started")
    with WorkerPool(2) as pool:
        pool.submit("parent", os.getppid)
        pool.submit("env", os.getenv, "MJBENCH_TEST_WORKER_ENV")
        pool.submit("sigint", signal.getsignal, signal.SIGINT)
        pool.submit("sigterm", signal.getsignal, signal.SIGTERM)
        got = {done.key: done.result() for done in pool.results()}
    assert got["env"] == "set after the fork server may have started"
    assert got["sigint"] == signal.SIG_IGN and got["sigterm"] == signal.SIG_DFL
    # forked from this process, or by the fork server (not from this process and its threads)
    assert (got["parent"] == os.getpid()) == (method == "fork")


def test_with_one_job_the_tasks_run_in_this_process():
    with WorkerPool(1) as pool:
        pool.submit("pid", os.getpid)
        pool.submit("bad", int, "x")
        done = list(pool.results())
    assert done[0].value == os.getpid() and isinstance(done[1].error, ValueError)


def test_leaving_by_an_exception_kills_the_workers_at_once():
    pids = []
    started = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        with WorkerPool(2) as pool:
            pool.submit("pid", os.getpid)
            pids.append(next(iter(pool.results())).value)
            pool.submit("long", time.sleep, 60)
            pool.submit("long too", time.sleep, 60)
            time.sleep(0.3)
            raise KeyboardInterrupt
    assert time.perf_counter() - started < 20
    assert not any(_alive(pid) for pid in pids)


def test_sigterm_to_this_process_raises_keyboard_interrupt_while_a_pool_is_open():
    before = signal.signal(signal.SIGTERM, signal.SIG_DFL)  # a local Ray, started earlier, leaves its own
    try:
        with pytest.raises(KeyboardInterrupt):
            with WorkerPool(2) as pool:
                pool.submit("long", time.sleep, 60)
                time.sleep(0.3)
                os.kill(os.getpid(), signal.SIGTERM)
                list(pool.results())
        assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL  # as it was
    finally:
        signal.signal(signal.SIGTERM, before)


def _alive(pid: int) -> bool:
    try:
        return psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False
