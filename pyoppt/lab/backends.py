"""Where a sweep's combinations run: the part of a sweep that differs between backends.

A backend calls one function on many argument tuples, at most ``workers`` at a time, and
reports as it goes: ``on_running(n)`` before it waits (n calls in flight) and
``on_finished(result)`` for each call that returned. Everything else of a sweep — which
combinations, resuming, failures, ``results.csv`` — is the same for every backend
(:mod:`pyoppt.lab.sweep`). A worker that dies raises :class:`WorkerLost`.

- ``local``: a pool of spawned processes on this machine.
- ``ray``: Ray tasks, on a local Ray started for the sweep or on an existing cluster
  (``address``). Ray is an optional extra: ``pip install 'pyoppt[ray]'``.
"""

from __future__ import annotations

import logging
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from multiprocessing import get_context
from typing import Any

BACKENDS = ("local", "ray")

Call = Callable[..., Any]
Jobs = Sequence[tuple]


class WorkerLost(Exception):
    """A worker died while running a call; its call and the unfinished ones did not return."""


class BackendUnavailable(Exception):
    """The backend cannot be used here (its package is not installed)."""


class Backend:
    name = ""

    def run(
        self,
        fn: Call,
        jobs: Jobs,
        on_running: Callable[[int], None],
        on_finished: Callable[[Any], None],
    ) -> None:
        raise NotImplementedError


class LocalBackend(Backend):
    """A process pool; each worker is a fresh interpreter, so it has its own pybullet client."""

    name = "local"

    def __init__(self, workers: int | None = None) -> None:
        self.workers = max(1, workers or 1)

    def run(self, fn, jobs, on_running, on_finished) -> None:
        if not jobs:
            return
        ctx = get_context("spawn")
        pool = ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=ctx,
            initializer=_worker_start,
            initargs=(os.getpid(),),
        )
        try:
            # The workers start while the jobs are submitted. A Ctrl-C from the terminal
            # reaches every process of the group, so a worker that has not yet run its
            # initializer would die of it with a traceback. The signal mask is inherited through
            # fork and exec: workers start with SIGINT blocked and keep it so (the parent stops
            # them), and the parent's own Ctrl-C is delivered as soon as it unblocks here.
            with _sigint_blocked():
                running = {pool.submit(fn, *args) for args in jobs}
            while running:
                on_running(min(len(running), self.workers))
                finished, running = wait(running, return_when=FIRST_COMPLETED)
                for f in finished:
                    on_finished(f.result())
        except BrokenProcessPool:
            _stop(pool)
            raise WorkerLost("a worker process died") from None
        except BaseException:
            # Ctrl-C, SIGTERM (the CLI turns it into KeyboardInterrupt), or a failing
            # callback: the pool would otherwise run every queued combination before it let
            # go. The workers' unfinished combinations stay "running" and a resume redoes them.
            _stop(pool)
            raise
        pool.shutdown(wait=True)


def _worker_start(parent: int) -> None:
    """In each pool worker: leave Ctrl-C to the parent, which stops the workers itself, and
    exit if the parent dies without doing so (SIGKILL), rather than run on as an orphan."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, name="pyoppt-parent-watch", daemon=True).start()


@contextmanager
def _sigint_blocked() -> Iterator[None]:
    if not hasattr(signal, "pthread_sigmask"):  # Windows: no signal masks
        yield
        return
    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, blocked)


def _stop(pool: ProcessPoolExecutor) -> None:
    """Cancel what has not started and end the workers now, mid-combination if need be. A
    second Ctrl-C or SIGTERM while this runs is held off until it is done: an interrupted stop
    would leave workers running, and the interpreter's exit would wait for their combinations.
    (A signal mask would not do: the kernel may hand the signal to the pool's own threads, and
    Python still runs its handler in the main thread.)"""
    stop_signals = (signal.SIGINT, signal.SIGTERM)
    in_main = threading.current_thread() is threading.main_thread()
    saved = {sig: signal.signal(sig, lambda *_: None) for sig in stop_signals} if in_main else {}
    try:
        processes = list((getattr(pool, "_processes", None) or {}).values())
        for proc in processes:
            if proc.is_alive():
                proc.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in processes:
            proc.join(timeout=5)
            if proc.is_alive():
                proc.kill()
                proc.join(timeout=5)
    finally:
        for sig, handler in saved.items():
            if handler is not None:  # None: installed outside Python, cannot be put back
                signal.signal(sig, handler)


class RayBackend(Backend):
    """Ray tasks. ``address`` joins an existing cluster (``"auto"``: the one on this machine);
    without it a local Ray with ``workers`` CPUs is started and shut down at the end. A Ray
    already initialised by the caller is used as it is and left running."""

    name = "ray"

    def __init__(self, workers: int | None = None, address: str | None = None) -> None:
        try:
            import ray  # noqa: F401
        except ImportError:
            raise BackendUnavailable(
                "the ray backend needs Ray, an optional extra: pip install 'pyoppt[ray]'"
            ) from None
        self.workers, self.address = workers, address

    def run(self, fn, jobs, on_running, on_finished) -> None:
        import ray
        from ray.exceptions import RayError, RayTaskError

        if not jobs:
            return
        started = not ray.is_initialized()
        # ray.init puts in a SIGTERM handler of its own (sys.exit); the caller's, such as the
        # CLI's (stop the sweep and say how far it got), comes back once Ray is up
        on_term = signal.getsignal(signal.SIGTERM)
        if started:
            quiet: dict[str, Any] = dict(logging_level=logging.ERROR, log_to_driver=False)
            if self.address:
                try:
                    ray.init(address=self.address, **quiet)
                except (ConnectionError, RuntimeError, ValueError) as err:
                    raise BackendUnavailable(
                        f"cannot join the Ray cluster at {self.address!r}: {err}"
                    ) from None
            else:
                ray.init(num_cpus=max(1, self.workers or 1), include_dashboard=False, **quiet)
            if on_term is not None and threading.current_thread() is threading.main_thread():
                signal.signal(signal.SIGTERM, on_term)
        # max_calls=1: every call gets a fresh worker process, as a single `pyoppt run` would.
        # A process keeps its pybullet client and the worlds it built (World.shared caches
        # them per process), and Ray reuses workers between tasks; without this, one
        # combination's scene and client state would carry into the next. Starting a worker
        # costs about a second, little beside a combination's episodes.
        # max_retries=0: a dead worker is reported (the sweep resumes on the next call)
        # rather than retried behind the user's back.
        task = ray.remote(max_calls=1, max_retries=0)(fn)
        limit = self.workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
        queue = list(jobs)
        in_flight: dict = {}
        try:
            while queue or in_flight:
                while queue and len(in_flight) < limit:
                    in_flight[task.remote(*queue.pop(0))] = True
                on_running(len(in_flight))
                ready, _ = ray.wait(list(in_flight), num_returns=1)
                for ref in ready:
                    del in_flight[ref]
                    try:
                        result = ray.get(ref)
                    except RayTaskError:
                        raise  # the call itself raised: as the local pool's f.result() does
                    except RayError as err:
                        raise WorkerLost(f"a Ray worker died ({type(err).__name__})") from None
                    on_finished(result)
        except BaseException:
            for ref in in_flight:
                try:
                    ray.cancel(ref, force=True)
                except Exception:  # noqa: BLE001 - Ray may already be gone; nothing to stop
                    pass
            raise
        finally:
            if started:
                ray.shutdown()


def make_backend(name: str, workers: int | None = None, address: str | None = None) -> Backend:
    """The backend called ``name``; raises BackendUnavailable when it cannot run here."""
    if name == "local":
        if address:
            raise BackendUnavailable("--address is for the ray backend (--backend ray)")
        return LocalBackend(workers)
    if name == "ray":
        return RayBackend(workers, address)
    raise BackendUnavailable(f"no sweep backend {name!r}; choose from {', '.join(BACKENDS)}")
