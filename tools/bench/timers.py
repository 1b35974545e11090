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


def best_interleaved(fns: Sequence[Callable[[], object]], repeat: int,
                     clock: Callable[[], float] = time.thread_time) -> list[float]:
    """The smallest time (s) of each of `fns` over `repeat` rounds, one call of each per round."""
    best = [math.inf] * len(fns)
    for _ in range(repeat):
        for i, fn in enumerate(fns):
            t0 = clock()
            fn()
            best[i] = min(best[i], clock() - t0)
    return best


def best_of(fn: Callable[[], object], repeat: int,
            clock: Callable[[], float] = time.thread_time) -> float:
    """The smallest time (s) of `repeat` calls of fn()."""
    return best_interleaved([fn], repeat, clock)[0]
