"""The local executor: one fresh process per job, results handed over as they come, failures
raised here with the job named."""

from __future__ import annotations

import os
import signal
import socket
import threading

import pytest

from shelfpick.eval.executors import run_in_order, run_local, sigint_held


def square(job: tuple) -> dict:
    (k,) = job
    return {"key": k, "square": k * k, "pid": os.getpid()}


def refuse(job: tuple) -> dict:
    raise ValueError(f"job {job[0]} refused")


def die(job: tuple) -> dict:
    os._exit(3)


def test_every_job_runs_once_in_its_own_process():
    rows: list[dict] = []
    run_local(square, [(k,) for k in range(5)], 2, rows.append)
    assert sorted((r["key"], r["square"]) for r in rows) == [(k, k * k) for k in range(5)]
    assert len({r["pid"] for r in rows}) == 5  # nothing an episode leaves behind reaches the next
    assert os.getpid() not in {r["pid"] for r in rows}


def test_a_job_that_raises_raises_its_own_exception_here():
    with pytest.raises(ValueError, match="job 0 refused"):
        run_local(refuse, [(0,)], 1, lambda row: None)


def test_a_process_that_dies_without_a_result_is_an_error_naming_the_job():
    with pytest.raises(RuntimeError, match=r"job \(7,\) ended \(exit code 3\) without a result"):
        run_local(die, [(7,)], 1, lambda row: None)


def test_no_jobs_start_nothing():
    rows: list[dict] = []
    run_local(square, [], 2, rows.append)
    assert rows == []


def test_a_ctrl_c_inside_the_held_block_lands_after_it():
    # The Ctrl-C is sent to another thread, one that does not block it, as the kernel may choose:
    # Python still runs the handler in the main thread, which is what the held block must stop.
    # The wakeup fd says when the signal has been taken (its byte is written then), so the
    # check waits for that instead of for time.
    stop = threading.Event()
    other = threading.Thread(target=stop.wait)
    other.start()
    wake_r, wake_w = socket.socketpair()
    wake_w.setblocking(False)
    old_fd = signal.set_wakeup_fd(wake_w.fileno())
    # Python's own Ctrl-C handler, whatever the test runner set (xdist's workers ignore SIGINT)
    old_handler = signal.signal(signal.SIGINT, signal.default_int_handler)
    reached = []
    try:
        with pytest.raises(KeyboardInterrupt), sigint_held():
            assert other.ident is not None
            signal.pthread_kill(other.ident, signal.SIGINT)
            assert wake_r.recv(1) == bytes([signal.SIGINT])
            reached.append("the rest of the block")
        assert reached == ["the rest of the block"]
    finally:
        signal.signal(signal.SIGINT, old_handler)
        signal.set_wakeup_fd(old_fd)
        wake_r.close()
        wake_w.close()
        stop.set()
        other.join()


def test_in_order_hands_back_the_jobs_order_whatever_finishes_first():
    ticks: list[int] = []
    rows = run_in_order(square, [(k,) for k in (3, 1, 2, 0)], 2, lambda: ticks.append(1))
    assert [r["key"] for r in rows] == [3, 1, 2, 0]
    assert len(ticks) == 4
