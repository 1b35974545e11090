"""`RenderStats`: a render's figures as a typed record (RenderResult.stats).

One field per figure, so that a misspelt name is an AttributeError rather
than a silent zero. `as_dict()` gives the flat JSON form that leaves the
program (the EXR's 'lightcuts:stats' attribute, output.py), with the phase
times as `time_<phase>` keys and `time_total`.
"""

from __future__ import annotations

import dataclasses

from .timing import PhaseTimes


@dataclasses.dataclass
class RenderStats:
    """A render's statistics. Counts are per render unless said otherwise;
    seconds are wall time unless said otherwise.

    Image: width, height (pixels of the frame), pixels (rendered: a region
    renders fewer), samples (camera samples, pixels x spp x lens samples).
    Lights: lights (all, VPLs included), lights_omni, lights_oriented,
    lights_directional, lights_direct (lights - VPLs).
    Cuts: cut_mean (nodes per sample that hit), cut_max, shadow_rays
    (total), shadow_rays_per_pixel, shading_points (camera hits and the
    points specular paths reach), secondary_points (the latter),
    specular_rays, block_size_mean (pixels, the block side per hit sample).
    Settings as used: reference, error (relative), max_cut, block_cuts,
    visibility_grid (a grid was used), lower_bounds.
    Extensions: shafts_tested, shafts_empty (lower bounds);
    visibility_from_cache; visibility_frame (the adaptive grid's FrameGridStats:
    cells needed, cached, built, the pilot's figures; None without it);
    error_floor_luminance (the threshold's absolute floor, luminance; 0:
    none) and frame_white (the frame's white it came from, 0 when not
    estimated).
    Work: tiles_done, tiles, workers (what refined the tiles, e.g.
    "2 processes"), worker_cpu_seconds (CPU seconds of the worker processes
    on this render, not in this process's time.process_time).
    Indirect light: indirect (VPLs on), vpls (count), vpl_clamp (metres),
    vpl_clamped_energy (fraction of the VPLs' light the clamp removes,
    before its compensation), vpl_compensation (the compensation's rays per
    shading point, clamp_compensation.py; 0: none), indirect_bounces.
    Motion blur: motion_steps (the shutter times rendered, motion.py; 0:
    a still; the counts above are then summed over the steps).
    Time: times (PhaseTimes, seconds per phase, the renderer's set-up phases
    included), time_total (seconds, the render and its set-ups)."""

    width: int = 0
    height: int = 0
    pixels: int = 0
    samples: int = 0
    lights: int = 0
    lights_omni: int = 0
    lights_oriented: int = 0
    lights_directional: int = 0
    lights_direct: int = 0
    cut_mean: float = 0.0
    cut_max: int = 0
    shadow_rays: int = 0
    shadow_rays_per_pixel: float = 0.0
    shading_points: int = 0
    secondary_points: int = 0
    specular_rays: int = 0
    block_size_mean: float = 0.0
    reference: bool = False
    error: float = 0.0
    max_cut: int = 0
    block_cuts: bool = False
    visibility_grid: bool = False
    lower_bounds: bool = False
    shafts_tested: int = 0
    shafts_empty: int = 0
    visibility_from_cache: bool = False
    visibility_frame: "FrameGridStats | None" = None
    error_floor_luminance: float = 0.0
    frame_white: float = 0.0
    tiles_done: int = 0
    tiles: int = 0
    workers: str = ""
    worker_cpu_seconds: float = 0.0
    indirect: bool = False
    vpls: int = 0
    vpl_clamp: float = 0.0
    vpl_clamped_energy: float = 0.0
    vpl_compensation: int = 0
    indirect_bounces: int = 0
    motion_steps: int = 0
    times: PhaseTimes = dataclasses.field(default_factory=PhaseTimes)
    time_total: float = 0.0

    def as_dict(self) -> dict:
        """The flat form written out (JSON): every field but `times`, whose
        phases are `time_<phase>` keys."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "times"}
        if self.visibility_frame is not None:      # (visgrid_frame.FrameGridStats)
            out["visibility_frame"] = dataclasses.asdict(self.visibility_frame)
        out.update({f"time_{phase}": float(seconds) for phase, seconds in self.times.as_dict().items()})
        return out
