"""Where evaluation episodes run: a local process pool (default) or Ray tasks.

Both call the same episode function with the same arguments, and every random choice inside
comes from the episode's own seed, so the two give identical results; each hands results to a
callback as they finish, in whatever order, and the journal records them by key. Interrupted
(Ctrl-C), both stop at once: nothing more starts, what finished is still handed over.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import signal
import threading
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor, as_completed

from shelfpick.errors import InputError

Fn = Callable[[tuple], dict]
OnResult = Callable[[dict], None]


@contextlib.contextmanager
def _sigint_held():
    """Ctrl-C held back until the block is done, then delivered.

    Why: the pool starts its first worker, and its manager thread, inside `submit`. A Ctrl-C
    landing while a worker is being spawned leaves that process unregistered, so nothing can
    terminate it, and it prints a traceback once this process is gone. The manager thread is
    created here, so it inherits the mask and no Ctrl-C ever lands on it while it spawns the
    later workers."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


# s: how long an interrupted pool's manager thread is waited for (it takes milliseconds)
MANAGER_JOIN_S = 5.0


def run_local(fn: Fn, jobs: list[tuple], workers: int, on_result: OnResult) -> None:
    """Run the jobs in a process pool, calling `on_result` (in this process) as each finishes.

    On any exception here, Ctrl-C included, nothing more is started: the pending jobs are
    cancelled, the running episodes' processes are terminated (an episode holds nothing worth
    keeping until it returns), the results that came back meanwhile are still passed to
    `on_result`, and the exception goes on up without waiting for the pool.
    """
    # one process per episode: nothing an episode leaves in PyBullet or OMPL (both process-wide)
    # can reach the next; the episode's randomness comes from its own seed either way
    futures: list[Future] = []
    reported: set[Future] = set()
    with _sigint_held():
        pool = ProcessPoolExecutor(max_workers=workers, max_tasks_per_child=1)
    try:
        with _sigint_held():
            futures = [pool.submit(fn, job) for job in jobs]
        for fut in as_completed(futures):
            reported.add(fut)
            on_result(fut.result())
    except BaseException:
        # the pool has no public way to stop a running call, and at exit Python joins its manager
        # thread, which waits for them: so its processes are terminated (taken before shutdown,
        # which forgets them)
        running = list((getattr(pool, "_processes", None) or {}).values())
        manager = getattr(pool, "_executor_manager_thread", None)
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in running:
            proc.terminate()
        # a worker that had just finished its one episode is replaced by the manager thread; the
        # replacement is handed its start-up data only while that thread runs, and one left without
        # it prints a traceback when this process is gone: so the thread is let finish (it does once
        # the terminated workers are reaped), bounded, as a stuck join must not hold up Ctrl-C
        if manager is not None and manager.is_alive():  # Ctrl-C can come before it ever started
            manager.join(timeout=MANAGER_JOIN_S)
        for proc in multiprocessing.active_children():  # a replacement spawned meanwhile, too
            proc.terminate()
        for fut in futures:
            if fut not in reported and fut.done() and not fut.cancelled() and fut.exception() is None:
                on_result(fut.result())
        raise
    pool.shutdown()


def run_ray(fn: Fn, jobs: list[tuple], workers: int, address: str | None, on_result: OnResult) -> None:
    try:
        import ray
    except ImportError:
        raise InputError("--executor ray needs Ray: pip install 'shelfpick[ray]'") from None
    started_here = not ray.is_initialized()
    if started_here:
        ray.init(address=address, num_cpus=None if address else workers, include_dashboard=False, log_to_driver=False)
    pending: list = []
    try:
        # max_calls=1: a fresh worker process per episode, for the same reason as the local pool
        task = ray.remote(num_cpus=1, max_calls=1)(fn)
        pending = [task.remote(job) for job in jobs]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            on_result(ray.get(done[0]))
    except BaseException:
        # as the local pool: start nothing more, keep what has come back, do not wait
        ready, pending = ray.wait(pending, num_returns=len(pending), timeout=0) if pending else ([], [])
        for ref in pending:
            ray.cancel(ref, force=True)
        for ref in ready:
            try:
                row = ray.get(ref, timeout=0)
            except Exception:  # an episode that failed is simply not recorded
                continue
            on_result(row)
        raise
    finally:
        if started_here:
            ray.shutdown()


def _local(fn: Fn, jobs: list[tuple], workers: int, address: str | None, on_result: OnResult) -> None:
    run_local(fn, jobs, workers, on_result)


# The one list of executors: `eval --executor` offers these names.
EXECUTORS: dict[str, Callable[[Fn, list[tuple], int, str | None, OnResult], None]] = {
    "local": _local,
    "ray": run_ray,
}


def run_jobs(
    fn: Fn, jobs: list[tuple], executor: str, workers: int, on_result: OnResult, address: str | None = None
) -> None:
    """Run every job, calling `on_result` with each result as it finishes (in any order)."""
    if executor not in EXECUTORS:
        raise InputError(f"unknown executor {executor!r} ({', '.join(EXECUTORS)})")
    EXECUTORS[executor](fn, jobs, workers, address, on_result)
