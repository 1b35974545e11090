"""Best-of timers for the micro-benchmarks.

The machines are shared and noisy, so a micro-benchmark reports the
smallest of several runs, and an A/B comparison runs its variants
interleaved (one call of each per round), so that a change of load
touches both alike. `clock` is the timer: `time.thread_time` (CPU of
this thread: single-threaded numpy work, the default) or
`time.perf_counter` (wall time, when the work may use other threads).
"""

from __future__ import annotations

import math
import time
from typing import Callable, Sequence


def interleaved_times(fns: Sequence[Callable[[], object]], repeat: int,
                      clock: Callable[[], float] = time.thread_time,
                      alternate: bool = False) -> list[list[float]]:
    """Every time (s) of each of `fns`: times[i][r] of fns[i] in round r,
    one call of each per round (alternate: the order reversed every other
    round, so that no variant always runs first after another's caches)."""
    times: list[list[float]] = [[] for _ in fns]
    order = list(range(len(fns)))
    for r in range(repeat):
        for i in (order[::-1] if alternate and r % 2 else order):
            t0 = clock()
            fns[i]()
            times[i].append(clock() - t0)
    return times


def best_interleaved(fns: Sequence[Callable[[], object]], repeat: int,
                     clock: Callable[[], float] = time.thread_time) -> list[float]:
    """The smallest time (s) of each of `fns` over `repeat` rounds, one call of each per round."""
    return [min(t, default=math.inf) for t in interleaved_times(fns, repeat, clock)]


def best_of(fn: Callable[[], object], repeat: int,
            clock: Callable[[], float] = time.thread_time) -> float:
    """The smallest time (s) of `repeat` calls of fn()."""
    return best_interleaved([fn], repeat, clock)[0]
