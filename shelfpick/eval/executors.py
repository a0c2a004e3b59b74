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
import traceback
import typing
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from multiprocessing.connection import Connection, wait

from shelfpick.errors import InputError

Fn = Callable[[tuple], dict]
OnResult = Callable[[dict], None]


@contextlib.contextmanager
def sigint_held():
    """Ctrl-C held back until the block is done, then delivered.

    Why: a Ctrl-C landing between a worker's fork and the parent writing it its start-up data
    leaves a process that nothing knows of, which prints a traceback once this process is gone.
    Blocking the signal in this thread is not enough: the kernel hands it to any other thread
    (the libraries start some), and Python then runs its handler in this thread all the same;
    so the handler is swapped for one that only notes the Ctrl-C. The mask is still set for what
    it gives the workers started in the block: they inherit it, so a Ctrl-C at the terminal
    (sent to the whole process group) stops only this process, which then terminates them."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(frame))
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)  # a pending Ctrl-C is noted here
        signal.signal(signal.SIGINT, previous)
        if caught:
            if callable(previous):
                previous(signal.SIGINT, caught[-1])  # Python's own handler raises KeyboardInterrupt
            elif previous == signal.SIG_DFL:
                signal.raise_signal(signal.SIGINT)


def process_pool(workers: int) -> ProcessPoolExecutor:
    """A pool of `workers` processes started fresh (spawned), not forked.

    Why: a forked child inherits the parent's locks but not the threads that hold them. A
    process that has run torch, OpenMP or numba has such threads (a test run's worker has run
    them all), and a child that then takes one of those locks waits for ever: the suite hung
    in a bench's pool that way. A spawned worker imports what it needs and holds nothing."""
    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))


# s: how long a terminated episode process is waited for before it is killed (it takes milliseconds)
TERMINATE_JOIN_S = 5.0


def _episode_process(conn: Connection, fn: Fn, job: tuple) -> None:
    """Runs in the worker: one job, and its result or its failure sent back whole."""
    try:
        try:
            message: tuple = ("result", fn(job))
        except BaseException as exc:  # handed to the parent, which raises it
            message = ("error", exc, traceback.format_exc())
        try:
            conn.send(message)
        except Exception:  # a result or an exception that does not pickle: its text goes back
            conn.send(("error", None, traceback.format_exc()))
    finally:
        conn.close()


class _Episode:
    """One job in its own process, and the read end of the pipe its result comes back on."""

    def __init__(self, context, fn: Fn, job: tuple) -> None:
        self.job = job
        self.conn, child_end = context.Pipe(duplex=False)
        self.process = context.Process(target=_episode_process, args=(child_end, fn, job), daemon=True)
        self.process.start()
        child_end.close()  # only the child holds the write end: its exit reads as end of file

    def receive(self) -> dict:
        """The result, or the job's own exception raised here."""
        try:
            message = self.conn.recv()
        except EOFError:
            self.process.join()
            raise RuntimeError(
                f"the episode process for job {self.job!r} ended (exit code {self.process.exitcode}) without a result"
            ) from None
        finally:
            self.conn.close()
        self.process.join()
        if message[0] == "result":
            return message[1]
        if message[1] is not None:
            raise message[1]
        raise RuntimeError(f"the episode for job {self.job!r} failed:\n{message[2]}")

    def sent(self) -> dict | None:
        """The result if the job had finished and sent it, else None (the job is being stopped)."""
        if self.conn.closed or not self.conn.poll(0):
            return None
        try:
            return self.receive()
        except Exception:  # a job that failed is simply not recorded
            return None

    def stop(self) -> None:
        if self.process.is_alive():
            self.process.terminate()
            self.process.join(TERMINATE_JOIN_S)
        if self.process.is_alive():
            self.process.kill()
            self.process.join()
        self.conn.close()


def run_local(fn: Fn, jobs: list[tuple], workers: int, on_result: OnResult) -> None:
    """Run each job in a fresh process, at most `workers` at once, calling `on_result` (in this
    process) as each finishes.

    One process per job: nothing an episode leaves in PyBullet or OMPL (both process-wide) can
    reach the next; the episode's randomness comes from its own seed either way. Every process
    is started here, in this thread, with Ctrl-C held (the standard pool starts replacements from
    a thread of its own, which a Ctrl-C can leave half-started). On any exception, Ctrl-C
    included, nothing more is started, the running episodes are terminated (an episode holds
    nothing worth keeping until it returns), the results already sent back are still passed to
    `on_result`, and the exception goes on up.
    """
    context = multiprocessing.get_context("spawn")
    waiting = list(reversed(jobs))
    running: dict[Connection, _Episode] = {}
    try:
        while waiting or running:
            while waiting and len(running) < workers:
                with sigint_held():  # registered before a held Ctrl-C can land
                    episode = _Episode(context, fn, waiting.pop())
                    running[episode.conn] = episode
            for ready in wait(list(running)):
                conn = typing.cast(Connection, ready)  # wait() hands back the objects it was given
                row = running[conn].receive()
                del running[conn]
                on_result(row)
    except BaseException:
        for episode in running.values():
            finished = episode.sent()
            episode.stop()
            if finished is not None:
                on_result(finished)
        raise


def _numbered(job: tuple) -> tuple[int, object]:
    index, fn, inner = job
    return index, fn(inner)


def run_in_order(fn: Callable[[tuple], object], jobs: list[tuple], workers: int, on_each: Callable[[], object]) -> list:
    """`run_local` for callers that want the results in the jobs' order (the benchmarks' tables
    list scenes as generated), calling `on_each` as each finishes (a progress bar's tick)."""
    results: dict[int, object] = {}

    def keep(numbered) -> None:
        index, result = numbered
        results[index] = result
        on_each()

    run_local(_numbered, [(i, fn, job) for i, job in enumerate(jobs)], workers, keep)  # type: ignore[arg-type]
    return [results[i] for i in range(len(jobs))]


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
