"""One pool of worker processes, with one start method, one initializer and one signal rule.

Every local pool of mjbench is this one: ``compare`` without an output folder
(:func:`mjbench.runner.run_many`), the logged comparison (:func:`mjbench.io.logged.compare_logged`),
the local sweep / suite executor (:mod:`mjbench.sweep.executors`) and the tuning and training
pools (:mod:`mjbench.tune.pool`). Tasks are submitted with a key; their results come back as
they finish (:meth:`WorkerPool.wait`, :meth:`WorkerPool.results`), in submission order where
the caller asks for it.

**Start method** (:func:`start_method`): ``fork`` when this process runs no thread but the
main one (the command line, a plain script: the fastest start, and a script needs no
``if __name__ == "__main__":`` guard, a law defined in it reaches the workers), else
``forkserver``: a server process, started once per main process, imports the ``preload`` modules
(the runner: MuJoCo, numpy, scipy) and forks each worker from itself, so a worker does not
inherit this process' threads (a tqdm monitor, ``mujoco.batch`` threads, a Ray client, an Optuna
storage connection, a notebook's), which ``fork`` would copy in whatever state they are. Under
forkserver a script that starts workers needs the ``__main__`` guard (each worker imports it).
``MJBENCH_START_METHOD`` (``fork``, ``forkserver``, ``spawn``) overrides the rule. docs/sweeps.md
has the start-up times measured for the three methods.

**The worker initializer** (:func:`worker_init`) gives the worker this process' environment as
it is when the pool starts (``OPENBLAS_NUM_THREADS``, ``MJBENCH_PLUGINS``: a fork server keeps
the environment it started with), ignores SIGINT and leaves SIGTERM at its default.

**The signal rule**, the same for every pool: Ctrl-C (SIGINT) or SIGTERM to the main process
raises ``KeyboardInterrupt`` there (while a pool is open, a SIGTERM left at its default is turned
into one); the pool, used as a context manager, then stops its workers at once (SIGKILL: a run
in flight is not waited for), cancels every task not finished, and the ``KeyboardInterrupt``
goes on up (the command line exits 130 with one line). Workers ignore SIGINT (a terminal sends
it to the whole process group; the main process decides) and die on SIGTERM (during a run the
runner holds it to the end of the current chunk of steps, then the worker exits). A worker that
dies (killed, out of memory) makes every task it was running, and those queued beside it,
``lost`` (:attr:`Finished.lost`); the next :meth:`WorkerPool.submit` starts fresh workers.

With ``jobs`` = 1 the tasks run in this process, one per :meth:`WorkerPool.wait`, and a Ctrl-C
reaches them directly.
"""

from __future__ import annotations

import collections
import multiprocessing
import os
import signal
import threading
from dataclasses import dataclass
from typing import Callable, Iterator

START_METHODS = ("fork", "forkserver", "spawn")


def start_method() -> str:
    """How the next pool's workers start: ``MJBENCH_START_METHOD`` if set, else ``fork`` when only
    the main thread runs (and the platform has fork), else ``forkserver`` (module docstring)."""
    chosen = os.environ.get("MJBENCH_START_METHOD", "").strip()
    if chosen:
        if chosen not in START_METHODS:
            from mjbench.errors import MjbenchInputError

            raise MjbenchInputError(f"MJBENCH_START_METHOD={chosen!r}: choose one of {', '.join(START_METHODS)}")
        return chosen
    available = multiprocessing.get_all_start_methods()
    if "fork" in available and threading.active_count() == 1:
        return "fork"
    return "forkserver" if "forkserver" in available else "spawn"

STOP_JOIN_S = 10.0
"""How long :meth:`WorkerPool.stop` waits for killed workers to be reaped (s)."""


class WorkerLost(RuntimeError):
    """A task's worker process died before the task finished (killed, out of memory)."""


@dataclass(frozen=True)
class Finished:
    """A task that finished.

    Attributes:
        key: the key it was submitted with.
        value: what the task returned (None when it raised or was lost).
        error: the exception it raised, or why it was lost.
        lost: True when its worker died (``error`` says how).
        number: its place in the order of submission (1, 2, ...).
    """

    key: object
    value: object = None
    error: BaseException | None = None
    lost: bool = False
    number: int = 0

    def result(self):
        """The value, or the task's exception raised here (:class:`WorkerLost` for a lost task)."""
        if self.lost:
            raise WorkerLost(f"the worker process of {self.key!r} died: {self.error}") from self.error
        if self.error is not None:
            raise self.error
        return self.value


def interrupted_line(error: KeyboardInterrupt) -> str:
    """The command line's one line for an interruption (exit 130): ``interrupted``, and the
    ``KeyboardInterrupt``'s message where the code that stopped says what it kept."""
    return "interrupted" + (f"; {error}" if str(error) else "")


def worker_init(environ: dict[str, str]) -> None:
    """Every worker's initializer: the main process' environment; SIGINT ignored, SIGTERM default."""
    os.environ.clear()
    os.environ.update(environ)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _call(function: Callable, args: tuple):
    """Run one task in a worker. A KeyboardInterrupt there can only come from a SIGTERM that the
    runner held back to the end of a chunk of steps (SIGINT is ignored): the worker dies of it."""
    try:
        return function(*args)
    except KeyboardInterrupt:
        os._exit(128 + signal.SIGTERM)


class _TermAsInterrupt:
    """While active (main thread only), a SIGTERM left at its default raises KeyboardInterrupt."""

    def __init__(self):
        self._previous = None

    def __enter__(self):
        if threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
            self._previous = signal.signal(signal.SIGTERM, _raise_interrupt)
        return self

    def __exit__(self, *exc):
        if self._previous is not None:
            signal.signal(signal.SIGTERM, self._previous)
            self._previous = None


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


class WorkerPool:
    """At most ``jobs`` tasks at a time in worker processes (``jobs`` = 1: in this process).

    Use it as a context manager: leaving it by an exception (``KeyboardInterrupt`` included)
    stops the workers at once (:meth:`stop`); leaving it normally waits for them (:meth:`close`).

    Args:
        jobs: worker processes (>= 1).
        preload: modules the fork server imports before it forks workers (e.g. ``mjbench.runner``).
        method: the start method (default :func:`start_method`, decided when the workers start).
    """

    def __init__(self, jobs: int, *, preload: tuple[str, ...] = (), method: str | None = None):
        self.jobs = max(1, int(jobs))
        self.preload = tuple(preload)
        self.method = method  # None: start_method() when the workers start
        self._inline: collections.deque = collections.deque()
        self._futures: dict = {}  # future -> (submission number, key)
        self._count = 0
        self._executor = None
        self._signals = _TermAsInterrupt()

    # ------------------------------------------------------------------ context
    def __enter__(self) -> WorkerPool:
        self._signals.__enter__()
        return self

    def __exit__(self, kind, error, trace) -> None:
        try:
            if kind is None:
                self.close()
            else:
                self.stop()
        finally:
            self._signals.__exit__(kind, error, trace)

    # ------------------------------------------------------------------ tasks
    @property
    def pending(self) -> int:
        """Tasks submitted and not yet handed back."""
        return len(self._inline) + len(self._futures)

    @property
    def free(self) -> int:
        """How many more tasks may be submitted now to keep at most ``jobs`` running."""
        return self.jobs - self.pending

    def submit(self, key, function: Callable, *args) -> None:
        """Queue ``function(*args)`` (a module-level function; the arguments are pickled)."""
        self._count += 1
        if self.jobs == 1:
            self._inline.append((self._count, key, function, args))
            return
        from concurrent.futures.process import BrokenProcessPool

        try:
            future = self._pool().submit(_call, function, args)
        except BrokenProcessPool:  # a worker died since the last submit: start fresh ones
            self._discard_executor()
            future = self._pool().submit(_call, function, args)
        self._futures[future] = (self._count, key)

    def wait(self, timeout: float = 0.5) -> list[Finished]:
        """The tasks that finished, in submission order (waits up to ``timeout`` s for one;
        in this process: runs the next task)."""
        if self.jobs == 1:
            if not self._inline:
                return []
            number, key, function, args = self._inline.popleft()
            try:
                return [Finished(key, function(*args), number=number)]
            except Exception as error:  # noqa: BLE001 - handed to the caller as the task's error
                return [Finished(key, error=error, number=number)]
        if not self._futures:
            return []
        from concurrent.futures import FIRST_COMPLETED
        from concurrent.futures import wait as wait_futures
        from concurrent.futures.process import BrokenProcessPool

        done, _ = wait_futures(list(self._futures), timeout=timeout, return_when=FIRST_COMPLETED)
        out = []
        for future in sorted(done, key=lambda f: self._futures[f][0]):
            number, key = self._futures.pop(future)
            error = future.exception()
            if isinstance(error, BrokenProcessPool):  # the next submit starts fresh workers
                out.append(Finished(key, error=error, lost=True, number=number))
            else:
                out.append(Finished(key, None if error is not None else future.result(), error, number=number))
        return out

    def results(self, *, ordered: bool = False) -> Iterator[Finished]:
        """Every submitted task as it finishes (``ordered``: in submission order), until none is left."""
        held: dict[int, Finished] = {}
        while self.pending:
            for item in self.wait():
                if not ordered:
                    yield item
                    continue
                held[item.number] = item
            first_pending = min([n for n, _ in self._futures.values()] + [n for n, *_ in self._inline], default=None)
            for number in sorted(held):
                if first_pending is None or number < first_pending:
                    yield held.pop(number)

    # ------------------------------------------------------------------ ending
    def stop(self) -> None:
        """Kill the workers now (SIGKILL), cancel every task not finished, and reap the workers."""
        self._inline.clear()
        self._futures.clear()
        executor, self._executor = self._executor, None
        if executor is None:
            return
        processes = list((getattr(executor, "_processes", None) or {}).values())  # CPython's pool keeps them there
        for process in processes:
            try:
                process.kill()
            except (OSError, ValueError):  # already gone
                pass
        executor.shutdown(wait=True, cancel_futures=True)
        for process in processes:
            process.join(STOP_JOIN_S)

    def close(self) -> None:
        """Wait for the tasks submitted and end the workers."""
        executor, self._executor = self._executor, None
        if executor is not None:
            executor.shutdown(wait=True)

    # ------------------------------------------------------------------ internals
    def _pool(self):
        if self._executor is None:
            from concurrent.futures import ProcessPoolExecutor

            method = self.method or start_method()
            context = multiprocessing.get_context(method)
            if method == "forkserver" and self.preload:
                context.set_forkserver_preload(list(self.preload))  # read when the server starts
            self._executor = ProcessPoolExecutor(max_workers=self.jobs, mp_context=context,
                                                 initializer=worker_init, initargs=(dict(os.environ),))
        return self._executor

    def _discard_executor(self) -> None:
        executor, self._executor = self._executor, None
        if executor is not None:
            executor.shutdown(wait=False, cancel_futures=True)


__all__ = ["Finished", "START_METHODS", "WorkerLost", "WorkerPool", "interrupted_line", "start_method", "worker_init"]
