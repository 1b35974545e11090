"""Wall time per render phase: `PhaseTimes` (a typed record, one field per
phase) and `PhaseTimer`, which adds the elapsed time of a `with` block to
one of its fields (a misspelt phase raises AttributeError, never a silent
new key)."""

from __future__ import annotations

import dataclasses
import time
from contextlib import contextmanager


@dataclasses.dataclass(slots=True)
class PhaseTimes:
    """Wall seconds spent in each phase of a render (summed over the threads
    that ran it: the tiles' phases may exceed the wall time).

    bvh_build: Embree's BVH of the triangles; tree_build: the light trees;
    vpl_generation: tracing the VPLs and measuring their clamp;
    preprocess: the visibility grid and the lower bounds' shaft BVH;
    error_floor: its pre-pass; camera_rays: camera rays, specular paths,
    data passes; cut_selection: the refinements' bookkeeping and bounds;
    shaft_culling: the lower bounds' shafts; shadow_rays: Embree's
    occlusion queries; shading: M*G and the final sums."""

    bvh_build: float = 0.0
    tree_build: float = 0.0
    vpl_generation: float = 0.0
    preprocess: float = 0.0
    error_floor: float = 0.0
    camera_rays: float = 0.0
    cut_selection: float = 0.0
    shaft_culling: float = 0.0
    shadow_rays: float = 0.0
    shading: float = 0.0

    def __add__(self, other: "PhaseTimes") -> "PhaseTimes":
        return PhaseTimes(*(a + b for a, b in zip(self.values(), other.values())))

    def add(self, other: "PhaseTimes") -> None:
        """Add other's seconds to these, in place."""
        for name in PHASES:
            setattr(self, name, getattr(self, name) + getattr(other, name))

    def as_dict(self) -> dict:
        """{phase: seconds} of every phase."""
        return {name: getattr(self, name) for name in PHASES}

    def values(self) -> tuple:
        return tuple(getattr(self, name) for name in PHASES)

    def total(self) -> float:
        """Seconds summed over every phase."""
        return float(sum(self.values()))

    def copy(self) -> "PhaseTimes":
        return dataclasses.replace(self)


PHASES = tuple(f.name for f in dataclasses.fields(PhaseTimes))


class PhaseTimer:
    """``with timer("shadow_rays"): ...`` adds the elapsed seconds to
    ``timer.times.shadow_rays`` (a PhaseTimes)."""

    def __init__(self, times: PhaseTimes | None = None):
        self.times = PhaseTimes() if times is None else times

    @contextmanager
    def __call__(self, phase: str):
        t0 = time.perf_counter()
        try:
            yield
        finally:
            setattr(self.times, phase, getattr(self.times, phase) + time.perf_counter() - t0)
