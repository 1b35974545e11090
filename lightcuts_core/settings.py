"""Render settings: the one home of every setting's default, range and
compatibility rule. The add-on's properties (addon/properties.py) and both
command lines (cli.py, addon/cli.py) read their defaults and ranges here.

    settings = RenderSettings(error=0.02, lower_bounds=True)
    settings, warnings = settings.resolve()   # validated, rules applied

Each field's metadata holds its range: ``RenderSettings.default(name)``,
``RenderSettings.limits(name)`` -> (min, max), None where unbounded.
``parse_setting(name, text)`` reads a command-line value of a setting and
checks it against that range (``argument_type(name)`` for argparse): both
command lines refuse a value out of range with the same message.

Compatibility rule (one, everywhere): lower bounds (De Bodt & Dutre 2008,
sec. 3.1) work with per-pixel cuts. Asked for together with coherent block
cuts (sec. 3.2), the render uses per-pixel cuts with lower bounds and says
so (``resolve``'s warnings, which the render adds to RenderResult.warnings:
the add-on reports them, the command lines print them).
"""

from __future__ import annotations

import dataclasses
import math


def _setting(default, lo=None, hi=None):
    """A field with its range [lo, hi] (None: unbounded) in its metadata."""
    return dataclasses.field(default=default, metadata={"min": lo, "max": hi})


LOWER_BOUNDS_NEED_PER_PIXEL_CUTS = (
    "Coherent block cuts are off for this render: lower bounds work with per-pixel cuts "
    "(De Bodt & Dutre 2008, sec. 3.1)")


@dataclasses.dataclass
class RenderSettings:
    """error: relative error on luminance per shading point (Walter 2005: 2%).
    max_cut: the largest cut. spp: camera samples per pixel (1 = the pixel
    centre). filter: 'box' or 'gaussian' (width in pixels). reference: render
    exactly (every light, every shadow ray) instead of with Lightcuts."""

    error: float = _setting(0.02, 0.0, 1.0)
    max_cut: int = _setting(1000, 1, 1 << 30)
    spp: int = _setting(1, 1, 4096)
    filter: str = "box"
    filter_width: float = 1.0
    tile_size: int = _setting(64, 1)
    # None (or 0): one per core
    threads: int | None = _setting(None, 0, 1024)
    # Tiles refined in `threads` worker processes (workers.py: numpy work in
    # threads is serialised by Python's lock); False: in threads. One
    # thread always renders in this process.
    processes: bool = True
    # Tiles on a Dask cluster instead (cluster.py): "tcp://HOST:8786" or
    # "local:N" (a LocalCluster of N worker processes); None: this machine.
    scheduler: str | None = None
    seed: int = _setting(0, 0)
    reference: bool = False
    # Coherent block cuts (De Bodt & Dutre 2008, sec. 3.2): one cut per
    # block_size x block_size pixels, split in 4 when no longer coherent:
    # when, still refining, its darkest point's estimate is below
    # block_coherence x its mean, or its cut reached block_split_cut nodes.
    # On by default (docs/PERFORMANCE.md, "Extensions").
    block_cuts: bool = True
    block_size: int = _setting(4, 1, 4096)    # a power of two
    block_split_cut: int = _setting(1000, 1)
    block_coherence: float = _setting(0.8, 0.0, 1.0)
    # Invisible clusters (De Bodt & Dutre 2008, sec. 3.1): a
    # view-independent, cached visibility grid; nodes invisible from a
    # point's cell get bound 0. On by default (docs/PERFORMANCE.md).
    visibility_grid: bool = True
    visibility_cache_dir: str | None = None
    # Adaptive (visgrid_frame.py): only the cells of this frame's shading
    # points, and of those only the cells that a pilot measures to pay for
    # themselves in this frame (none where few shadow rays are blocked),
    # cached per cell. False: the whole grid, every surface cell (for
    # animations of a still scene, where it is paid once). docs/first_render.md.
    visibility_grid_adaptive: bool = True
    # Absolute floor under Walter's relative threshold (error_floor.py): a
    # point's (or block's) threshold is error x max(estimate, floor), so
    # that black pixels stop refining before max cut; floor = error_floor x
    # the frame's white (the luminance auto exposure shows as white, from a
    # 1,024-point pre-pass); 0: off (docs/error_floor.md: 0.03 measured).
    # error_floor_luminance: the floor itself, in luminance (no pre-pass;
    # the render sets it for its tiles).
    error_floor: float = _setting(0.0, 0.0, 1.0)
    error_floor_luminance: float | None = _setting(None, 0.0)
    # Secondary points (behind mirrors, glass, alpha; the glossy rays' hits)
    # refine against their share of their pixel's estimate, not only their
    # own (pixel_threshold.py: threshold = error x max(estimate, floor,
    # E_primary / n_secondary); a pixel's relative error <= 2 x error).
    # False: each against its own estimate (Walter 2005 per point; before
    # issue 13). Core and benchmarks only (docs/PERFORMANCE.md).
    pixel_threshold: bool = True
    # Lower bounds (De Bodt & Dutre 2008, sec. 3.1): a node whose shaft to
    # the point is empty is fully visible: its error is (upper - lower)
    # bound and its descendants need no shadow rays. Per-pixel cuts only
    # (the compatibility rule, resolve()).
    lower_bounds: bool = False
    # Indirect light by instant radiosity (Keller 1997; Walter 2005, sec. 6):
    # VPLs traced from every light join the lights as their own oriented
    # tree. vpl_count 0 = auto: 8 x the direct lights (the ratio of De Bodt
    # & Dutre 2008), at least render.MIN_AUTO_VPLS. vpl_clamp: distance
    # d_min of the clamped G = cos / max(d^2, d_min^2); 0 = auto (2% of the
    # scene diagonal).
    indirect: bool = False
    vpl_count: int = _setting(0, 0, 1 << 22)
    indirect_bounces: int = _setting(4, 1, 32)
    vpl_clamp: float = _setting(0.0, 0.0)
    # The clamp's bias compensation (clamp_compensation.py; Kollig & Keller
    # 2004): cosine rays per shading point that gather back, from surfaces
    # closer than the clamp distance, the light the clamp removes; 0: none.
    # Of each point's hits at most clamp_compensation.KEPT_POINTS (2) become
    # points (resampled). 16 by measurement (docs/ACCURACY.md, "Issue 16
    # item 3, session 16"; 4 rays, every hit kept, before).
    vpl_compensation: int = _setting(16, 0, 256)
    # Data passes from the primary hits (aovs.py: "depth", "mist", "normal",
    # ...), and the mist pass's settings (aovs.MistSettings; None = Blender's
    # defaults).
    aovs: tuple = ()
    mist: object = None
    # Depth of field (scene.camera_aperture_radius > 0): lens samples traced
    # for each of the spp pixel samples (camera.camera_samples).
    lens_samples: int = _setting(16, 1)
    # Motion blur (motion.py): the shutter times at which the scene is
    # exported and each pixel sample shaded (camera.shutter_times); read by
    # the add-on's export, a still has one.
    motion_steps: int = _setting(16, 1, 1024)
    # (k, K) when this render is shutter time k of K (set by
    # motion.render_motion): its pixel samples are its share of the spp
    # (camera.motion_pixel_samples); () for a still.
    motion_step: tuple = ()
    # Specular paths (specular.py): camera rays continue through mirrors,
    # glass and alpha up to Cycles' bounce limits (Light Paths; Cycles'
    # defaults; the add-on passes the scene's).
    max_bounces: int = _setting(12, 0)
    glossy_bounces: int = _setting(4, 0)
    transmission_bounces: int = _setting(12, 0)
    transparent_bounces: int = _setting(8, 0)
    # The glossy bounce (specular.py): reflection rays sampled from each GGX
    # lobe rougher than a mirror at a path's first glossy bounce (later
    # bounces: one), their hits shaded by Lightcuts; 0: none (the lobe is
    # lit by the lights alone). docs/MATERIALS.md, "Glossy bounce". Default
    # 4: on the interior at 320x240 (docs/PERFORMANCE.md, "The textured
    # interior against Cycles") error^2 x CPU time is 15.33%^2 x 27.6 s at
    # 4 against 14.48%^2 x 38.9 s at 8 (x0.80), as at 80x60 (x0.79): 4 gives
    # more image per second, 8 less noise.
    glossy_samples: int = _setting(4, 0, 1024)
    # Cycles' Filter Glossy (Light Paths > Caustics, blur_glossy; 0: off):
    # the glossy lobes the glossy bounce's rays hit are blurred as Cycles
    # blurs them (specular.py, microfacet.py "Filter Glossy").
    blur_glossy: float = _setting(1.0, 0.0)

    def path_limits(self):
        """specular.PathLimits of these settings."""
        from .specular import PathLimits
        return PathLimits(self.max_bounces, self.glossy_bounces, self.transmission_bounces,
                          self.transparent_bounces, glossy_samples=self.glossy_samples, seed=self.seed,
                          blur_glossy=self.blur_glossy)

    @classmethod
    def default(cls, name: str):
        """The default of setting ``name``."""
        return cls.__dataclass_fields__[name].default

    @classmethod
    def limits(cls, name: str) -> tuple:
        """(min, max) of setting ``name``; None where unbounded."""
        meta = cls.__dataclass_fields__[name].metadata
        return meta.get("min"), meta.get("max")

    def validate(self) -> "RenderSettings":
        """Raises ValueError naming the first setting out of its range."""
        from .aovs import check_names
        self.aovs = check_names(self.aovs)
        for f in dataclasses.fields(self):
            lo, hi = f.metadata.get("min"), f.metadata.get("max")
            value = getattr(self, f.name)
            if value is None or (lo is None and hi is None):
                continue
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f"{f.name} must be a finite number, got {value}")
            if (lo is not None and value < lo) or (hi is not None and value > hi):
                span = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
                note = " (0 = auto)" if f.name in ("vpl_count", "vpl_clamp") else ""
                raise ValueError(f"{f.name} must be {span}{note}, got {value}")
        if self.motion_step and not (len(self.motion_step) == 2 and 0 <= self.motion_step[0] < self.motion_step[1]):
            raise ValueError(f"motion_step must be (k, K) with 0 <= k < K, got {self.motion_step}")
        if self.block_size & (self.block_size - 1):
            raise ValueError(f"block_size must be a power of two >= 1, got {self.block_size}")
        from .camera import filter_weights
        import numpy as np
        filter_weights(np.zeros((1, 2)), self.filter, self.filter_width)  # checks the name
        if self.scheduler is not None:
            from .cluster import parse_scheduler
            parse_scheduler(self.scheduler)
        return self

    def resolve(self) -> tuple["RenderSettings", list]:
        """(the settings a render uses, what the user should be told):
        validated, with the compatibility rule applied (lower bounds with
        block cuts: per-pixel cuts)."""
        self.validate()
        if self.lower_bounds and self.block_cuts and not self.reference:
            return dataclasses.replace(self, block_cuts=False), [LOWER_BOUNDS_NEED_PER_PIXEL_CUTS]
        return self, []


def _in_range(value, lo, hi, text) -> None:
    """ValueError (the message both command lines print) when value is not
    a finite number in [lo, hi] (None: unbounded)."""
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"must be a finite number, got {text}")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        lo_, hi_ = (f"{v:g}" if isinstance(v, float) else str(v) for v in (lo, hi))
        span = f">= {lo_}" if hi is None else f"<= {hi_}" if lo is None else f"in [{lo_}, {hi_}]"
        raise ValueError(f"must lie {span}, got {text}" if lo is not None and hi is not None
                         else f"must be {span}, got {text}")


def parse_number(text: str, kind: type, lo=None, hi=None):
    """A command-line number (kind int or float) in [lo, hi] (None:
    unbounded); ValueError with the message shown to the user."""
    try:
        value = kind(text)
    except ValueError:
        raise ValueError(f"expected {'an integer' if kind is int else 'a number'}, got {text!r}") from None
    _in_range(value, lo, hi, text)
    return value


def parse_setting(name: str, text: str):
    """The value of RenderSettings field ``name`` written on a command line,
    checked against the field's range (RenderSettings.limits): an int or a
    float as the field is; ValueError with the message otherwise."""
    field = RenderSettings.__dataclass_fields__[name]
    kind = float if "float" in str(field.type) else int
    return parse_number(text, kind, *RenderSettings.limits(name))


def argument_type(name: str):
    """argparse ``type=`` for setting ``name`` (parse_setting): a value out
    of range is a usage error naming the option, never a traceback."""
    import argparse

    def parse(text: str):
        try:
            return parse_setting(name, text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    parse.__name__ = name
    return parse


def number_type(kind: type, lo=None, hi=None):
    """argparse ``type=`` for a number that is not a render setting (a
    resolution, a percentage), with the same messages as argument_type."""
    import argparse

    def parse(text: str):
        try:
            return parse_number(text, kind, lo, hi)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    return parse
