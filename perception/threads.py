"""How many threads the numerical libraries may use while a frame is perceived.

Perception does many small linear-algebra steps (fits of a few thousand points, 3×3 solves, SVDs
of small matrices) and small image operations (crops, SIFT on a detection). OpenBLAS and OpenCV
start a thread per core for each by default; on work this small the threads mostly wait for
each other, and on a machine whose cores are shared with other jobs the waiting costs the others
too. On 10 recorded two-tripod scenes of ten objects wearing photographs, one BLAS thread cut
the CPU time of perception per frame from 231 to 182 ms (median; built-in prints 250 to 175),
with the same answers (docs/results.md). `perception.threads` 0 leaves the libraries to choose.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

import cv2

T = TypeVar("T")


@contextmanager
def limited_threads(threads: int) -> Iterator[None]:
    """Within the block, BLAS (numpy's and scipy's OpenBLAS) and OpenCV use at most `threads`
    threads (0: no limit); both as they were afterwards. torch's own count is the detector's
    (`detector.threads`)."""
    if threads <= 0:
        yield
        return
    from threadpoolctl import threadpool_limits

    before = cv2.getNumThreads()
    cv2.setNumThreads(threads)
    try:
        with threadpool_limits(limits=threads, user_api="blas"):
            yield
    finally:
        cv2.setNumThreads(before)


def perception_threads(perceive: Callable[..., T]) -> Callable[..., T]:
    """`perceive(frame or frames, config, ...)` run within `limited_threads(config.perception.threads)`."""

    @functools.wraps(perceive)
    def limited(*args: Any, **kwargs: Any) -> T:
        config = kwargs["config"] if "config" in kwargs else args[1]
        with limited_threads(config.perception.threads):
            return perceive(*args, **kwargs)

    return limited
