"""Wall time per render phase, accumulated into a dict."""

from __future__ import annotations

import time
from contextlib import contextmanager


class PhaseTimer:
    """``with timer("shadow_rays"): ...`` adds the elapsed seconds to
    ``timings["shadow_rays"]``."""

    def __init__(self, timings: dict | None = None):
        self.timings = {} if timings is None else timings

    @contextmanager
    def __call__(self, phase: str):
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.timings[phase] = self.timings.get(phase, 0.0) + time.perf_counter() - t0


def merge_timings(total: dict, part: dict) -> None:
    for key, value in part.items():
        total[key] = total.get(key, 0.0) + value
