"""Progressive rendering for interactive views (Blender's viewport).

A ``ProgressiveSession`` renders one scene through one camera in a
background thread as a sequence of passes of increasing resolution
(DEFAULT_STRIDES: 1/16, 1/4, then full): every ``stride``-th pixel of the
view first (an image of ceil(W/s) x ceil(H/s)
pixels through the same camera, so the whole view appears at once), then
finer strides, the last pass at full resolution (stride 1). Each finished
pass replaces ``latest``; ``on_pass(pass_)`` is called from the session's
thread when one is ready (the add-on asks Blender to redraw there).

Any change restarts it from the coarsest pass: ``set_camera`` (the view
moved, the region was resized), ``update_scene`` (new materials or lights:
the BVH is kept, ``Renderer.update_scene``), ``update_scene(...,
geometry=True)`` (the triangles changed: a new BVH), ``set_settings``. When
only lights moved, the coarse passes refine the last light forest refitted
to them (``LightForest.refit``: the same clusters with new boxes and cones,
milliseconds instead of a build) and the full-resolution pass a forest
built for them.

The first pass of a (re)start is made cheap: its stride is doubled until it
has at most FIRST_PASS_PIXELS pixels (``pass_strides``) and it refines with
an error of at least FIRST_PASS_ERROR and at most FIRST_PASS_MAX_CUT nodes,
a cut per pixel, without indirect light (``first_pass_settings``); the
later passes use the given settings.

A pass renders in bands of whole tiles (about BAND_PIXELS each, one
``Renderer.render`` call with ``pixels``), through a tracer whose every ray
batch checks for a change or ``stop()`` (``_CancellableTracer``): the tiles
running in the threads stop at their next batch of camera or shadow rays
(one refinement round), queued tiles are dropped. A stop or a change waits
for that batch, a band's material evaluation at its camera hits, or a light
forest build; the times are in docs/PERFORMANCE.md (bench_viewport.py).

What the passes render with: the given ``RenderSettings`` for the last,
full-resolution pass (its tiles are those of one whole render, so with one
sample per pixel it equals ``render.render`` of the same scene and settings
pixel for pixel; with several the samples are jittered per band), the same settings in threads for the coarse passes (worker
processes would receive the whole scene for each small image). The
visibility grid (a view-independent preprocess of seconds) is never built
here: a session renders without it so that no preprocess delays the first
image.

``stats`` (a SessionStats) counts ``bvh_builds``, ``forest_builds``,
``forest_refits``, ``passes`` and ``restarts`` (the tests check that moving
a light rebuilds no BVH).
"""

from __future__ import annotations

import dataclasses
import math
import sys
import threading
import time
import traceback
from typing import Callable

import numpy as np

from .cancel import Cancelled
from .lightforest import LightForest
from .render import RenderSettings, Renderer
from .scene import Scene, with_camera

# Coarse to fine (the first stride is raised by pass_strides for large
# views). Session 7, before the first pass had its own settings:
# tools/bench/bench_viewport.py, the conference room at 960x540 after a
# light move (a loaded machine): first image 10.1 s with
# strides (8, 4, 2, 1), 4.3 s with (16, 4, 1), 3.2 s with (32, 8, 2, 1)
# (there the light forest's rebuild and each render's fixed costs dominate);
# (16, 4, 1) renders 1.07 x the full image's pixels in all, (8, 4, 2, 1) 1.33 x.
DEFAULT_STRIDES = (16, 4, 1)
# Pixels rendered per call of Renderer.render (a band of whole tiles): a
# change waits for one band's camera rays (their materials and specular
# paths). 16,384: 16 tiles of 32 px.
BAND_PIXELS = 1 << 14
# The first pass of a (re)start: its stride is doubled until it has at most
# FIRST_PASS_PIXELS pixels (a 960x540 view: stride 32, 30 x 17 pixels;
# 480x270: 16), and it refines with at least FIRST_PASS_ERROR and at most
# FIRST_PASS_MAX_CUT nodes, without indirect light (no VPLs to trace before
# it), with a cut per pixel. tools/bench/bench_viewport.py, the conference
# room at 960x540 after a light move: see docs/PERFORMANCE.md. Against the
# same view at the viewport's settings (error 0.05, block cuts) its
# luminance differs by 4.6% on average.
FIRST_PASS_PIXELS = 1024
FIRST_PASS_ERROR = 0.2
FIRST_PASS_MAX_CUT = 64
# Light fields of a Scene (a change of one of them changes the light forest).
_LIGHT_PREFIXES = ("omni_", "oriented_", "directional_", "light_set_")


@dataclasses.dataclass
class Pass:
    """A finished pass. image (h, w, 4) float32 RGBA, linear scene-referred
    radiance, row 0 at the top; (h, w) = ceil(view size / stride)."""

    image: np.ndarray
    stride: int
    index: int          # 0 = the first pass after a (re)start
    generation: int     # changes (restarts) before this pass
    final: bool         # stride 1: the full-resolution image
    seconds: float      # from the (re)start to this pass


def pass_strides(strides: tuple, width: int, height: int, first_pass_pixels: int | None) -> tuple:
    """``strides`` for a width x height view: the first stride doubled
    until its pass has at most first_pass_pixels pixels (None: as given),
    the finer strides kept."""
    first = strides[0]
    if first_pass_pixels and len(strides) > 1:
        while first < max(width, height) and (
                math.ceil(width / first) * math.ceil(height / first) > first_pass_pixels):
            first *= 2
    return (first,) + tuple(s for s in strides[1:] if s < first)


def first_pass_settings(settings: RenderSettings, error: float, max_cut: int) -> RenderSettings:
    """The cheaper settings of a restart's first pass: error at least
    ``error``, max cut at most ``max_cut``, one sample, no indirect light,
    no glossy rays (the glossy bounce: its secondary points would cost the
    first image 2-4x in a Principled scene, docs/PERFORMANCE.md),
    a cut per pixel (its pixels are a stride apart: blocks of them are not
    coherent; measured 0.26-0.29 s against 0.32-0.38 s with block cuts for
    the conference room's 30x17 first pass, 12 runs each, load 9)."""
    return dataclasses.replace(settings, error=max(float(settings.error), float(error)),
                               max_cut=min(int(settings.max_cut), int(max_cut)), spp=1, indirect=False,
                               glossy_samples=0, block_cuts=False)


def lights_changed(a: Scene, b: Scene) -> bool:
    """True when the light arrays of two scenes differ (the light forest
    must change)."""
    names = [f.name for f in dataclasses.fields(Scene) if f.name.startswith(_LIGHT_PREFIXES)]
    return any(not np.array_equal(getattr(a, n), getattr(b, n)) for n in names + ["n_vpl", "vpl_clamp"])


class _CancellableTracer:
    """A Tracer whose queries raise cancel.Cancelled once ``cancel()`` is
    True: every ray batch of a render (camera rays, each refinement round's
    shadow rays) checks it, so a tile running in a thread stops at its next
    batch instead of finishing (a stop or a change waits for one batch)."""

    def __init__(self, tracer, cancel):
        self._tracer, self._cancel = tracer, cancel

    def intersect(self, *args, **kwargs):
        if self._cancel():
            raise Cancelled()
        return self._tracer.intersect(*args, **kwargs)

    def occluded(self, *args, **kwargs):
        if self._cancel():
            raise Cancelled()
        return self._tracer.occluded(*args, **kwargs)

    def __getattr__(self, name):
        return getattr(self._tracer, name)


def pass_camera(scene: Scene, stride: int) -> Scene:
    """``scene`` seen through its own camera at 1/stride of its resolution
    (at least 1 x 1 pixel)."""
    w = max(1, math.ceil(scene.width / stride))
    h = max(1, math.ceil(scene.height / stride))
    return dataclasses.replace(scene, width=w, height=h)


@dataclasses.dataclass
class SessionStats:
    """What a ProgressiveSession did since it started (counts): BVHs built,
    light forests built and refitted (LightForest.refit), passes finished,
    restarts (a change of view, scene or settings)."""

    bvh_builds: int = 0
    forest_builds: int = 0
    forest_refits: int = 0
    passes: int = 0
    restarts: int = 0


class ProgressiveSession:
    """Renders ``scene`` progressively in a background thread (module
    docstring). ``strides``: coarse to fine, ending with 1."""

    def __init__(self, scene: Scene, settings: RenderSettings | None = None,
                 strides: tuple = DEFAULT_STRIDES, on_pass: Callable[[Pass], None] | None = None,
                 renderer_factory: Callable[..., Renderer] = Renderer,
                 first_pass_pixels: int | None = FIRST_PASS_PIXELS,
                 first_pass_error: float = FIRST_PASS_ERROR, first_pass_max_cut: int = FIRST_PASS_MAX_CUT):
        strides = tuple(int(s) for s in strides)
        if not strides or strides[-1] != 1 or any(s < 1 for s in strides):
            raise ValueError(f"strides must be >= 1 and end with 1 (full resolution), got {strides}")
        self.strides = strides
        self.first_pass_pixels = first_pass_pixels
        self.first_pass_error = first_pass_error
        self.first_pass_max_cut = first_pass_max_cut
        self.on_pass = on_pass
        self._renderer_factory = renderer_factory
        self._cv = threading.Condition()
        # What the thread renders next (guarded by _cv).
        self._scene = scene.validate()
        self._settings = (settings or RenderSettings()).validate()
        self._geometry_dirty = True
        self._scene_dirty = False
        self._generation = 0
        self._rendered = -1       # generation whose passes are all done
        self._stopping = False
        self._latest: Pass | None = None
        self.error: BaseException | None = None
        self.stats = SessionStats()
        self._thread = threading.Thread(target=self._run, name="lightcuts-progressive", daemon=True)

    # -- control (any thread) --------------------------------------------------
    def start(self) -> "ProgressiveSession":
        self._thread.start()
        return self

    def set_camera(self, camera: "Scene | dict") -> None:
        """A new view: ``camera``'s camera fields and resolution
        (scene.CAMERA_FIELDS of a Scene, or a dict of some of them).
        Restarts."""
        with self._cv:
            if isinstance(camera, dict):
                scene = dataclasses.replace(self._scene, **camera).validate()
            else:
                scene = with_camera(self._scene, camera)
            self._scene = scene
            self._restart()

    def update_scene(self, scene: Scene, geometry: bool = False) -> None:
        """New scene data (its camera included). geometry: the triangles
        changed (a new BVH); otherwise only materials, lights or the camera
        (the BVH is kept). Restarts."""
        scene = scene.validate()
        with self._cv:
            self._scene = scene
            self._geometry_dirty |= bool(geometry)
            self._scene_dirty = True
            self._restart()

    def set_settings(self, settings: RenderSettings) -> None:
        with self._cv:
            self._settings = settings.validate()
            self._restart()

    def stop(self, timeout: float = 0.5) -> bool:
        """Ask the thread to end and wait up to ``timeout`` s; True when it
        ended."""
        with self._cv:
            self._stopping = True
            self._cv.notify_all()
        if self._thread.is_alive():
            self._thread.join(timeout)
        return not self._thread.is_alive()

    @property
    def latest(self) -> Pass | None:
        """The newest finished pass (of the current or an earlier view)."""
        return self._latest

    @property
    def generation(self) -> int:
        return self._generation

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    def wait(self, predicate: Callable[[Pass], bool] | None = None, timeout: float = 30.0) -> Pass | None:
        """Block until the latest pass satisfies ``predicate`` (default: the
        final pass of the current generation); None on timeout or error."""
        if predicate is None:
            predicate = lambda p: p.final and p.generation == self._generation  # noqa: E731
        end = time.monotonic() + timeout
        with self._cv:
            while True:
                p = self._latest
                if p is not None and predicate(p):
                    return p
                if self.error is not None or not self._thread.is_alive():
                    return None
                left = end - time.monotonic()
                if left <= 0:
                    return None
                self._cv.wait(min(left, 0.05))

    def _restart(self) -> None:
        self._generation += 1
        self.stats.restarts += 1
        self._cv.notify_all()

    def _changed(self, generation: int) -> bool:
        return self._stopping or self._generation != generation

    # -- the thread ------------------------------------------------------------
    def _run(self) -> None:
        renderer = None
        try:
            while True:
                with self._cv:
                    while not self._stopping and self._rendered == self._generation:
                        self._cv.wait()
                    if self._stopping:
                        return
                    generation = self._generation
                    scene, settings = self._scene, self._settings
                    geometry, changed = self._geometry_dirty, self._scene_dirty
                    self._geometry_dirty = self._scene_dirty = False
                t0 = time.perf_counter()
                refitted = False
                if renderer is None or geometry:
                    if renderer is not None:
                        renderer.close()
                        renderer = None
                    renderer = self._renderer_factory(scene, threads=settings.threads, seed=settings.seed)
                    self.stats.bvh_builds += 1
                    self.stats.forest_builds += 1
                elif changed:
                    # Lights moved: the coarse passes refine the last forest
                    # refitted to them (LightForest.refit, milliseconds);
                    # the forest is built anew for the full-resolution pass
                    # (_render_passes).
                    forest = renderer.forest.refit(scene) if lights_changed(renderer.scene, scene) else None
                    if forest is not None:
                        renderer.update_scene(scene, forest=forest)
                        self.stats.forest_refits += 1
                        refitted = True
                    elif renderer.update_scene(scene):
                        self.stats.forest_builds += 1
                self._render_passes(renderer, scene, settings, generation, t0, refitted)
                with self._cv:
                    if self._generation == generation:
                        self._rendered = generation
        except BaseException as exc:  # reported through .error; the viewport shows it
            self.error = exc
            # (the session's thread: its traceback to the console, as the
            # viewport's status bar has room for one line)
            print(f"Lightcuts viewport: the render failed: {type(exc).__name__}: {exc}", file=sys.stderr)
            traceback.print_exc()
        finally:
            if renderer is not None:
                renderer.close()
            with self._cv:
                self._cv.notify_all()

    def _render_passes(self, renderer, scene, settings, generation, t0, refitted=False) -> None:
        cancel = lambda: self._changed(generation)  # noqa: E731
        strides = pass_strides(self.strides, scene.width, scene.height, self.first_pass_pixels)
        for index, stride in enumerate(strides):
            if cancel():
                return
            final = stride == 1
            if refitted and final:
                # The full-resolution pass: the forest build() gives these
                # lights (it equals a render of the scene); the coarser
                # passes refine the refitted one (a change during them
                # waits for no build).
                renderer.update_scene(scene, forest=LightForest.build(scene, seed=renderer.seed))
                self.stats.forest_builds += 1
                refitted = False
                if cancel():
                    return
            view = pass_camera(scene, stride)
            renderer.set_view(view)
            pass_settings = dataclasses.replace(
                settings, visibility_grid=False, processes=settings.processes and final)
            if index == 0 and not final:
                pass_settings = first_pass_settings(pass_settings, self.first_pass_error,
                                                    self.first_pass_max_cut)
            image = self._render_bands(renderer, view, pass_settings, cancel)
            if image is None or cancel():
                return
            done = Pass(image, stride, index, generation, final, time.perf_counter() - t0)
            with self._cv:
                if self._generation != generation:
                    return
                self._latest = done
                self.stats.passes += 1
                self._cv.notify_all()
            if self.on_pass is not None:
                self.on_pass(done)

    def _render_bands(self, renderer, view, settings, cancel) -> np.ndarray | None:
        """The view's image, rendered as bands of whole tiles (runs of
        about BAND_PIXELS pixels in the render's tile order) so that a change
        or a stop waits for at most one band's camera rays and one ray batch
        per thread; None when cancelled. The tiles are those of one whole
        render, so the image equals it pixel for pixel."""
        w, h, ts = view.width, view.height, settings.tile_size
        tiles_x = -(-w // ts)
        n_tiles = tiles_x * -(-h // ts)
        per_band = max(1, BAND_PIXELS // (ts * ts))
        image = np.zeros((h, w, 4), np.float32)
        tracer = renderer.tracer
        renderer.tracer = _CancellableTracer(tracer, cancel)
        try:
            for k0 in range(0, n_tiles, per_band):
                # the pixels of tiles k0 .. k0 + per_band - 1 (row-major tiles)
                tile = np.arange(k0, min(n_tiles, k0 + per_band))
                ty, tx = np.divmod(tile, tiles_x)
                dy, dx = np.divmod(np.arange(ts * ts), ts)
                xs = (tx[:, None] * ts + dx[None]).reshape(-1)
                ys = (ty[:, None] * ts + dy[None]).reshape(-1)
                inside = (xs < w) & (ys < h)
                xs, ys = xs[inside], ys[inside]
                result = renderer.render(settings, cancel=cancel, pixels=np.stack([xs, ys], axis=1))
                if result.cancelled or cancel():
                    return None
                image[ys, xs, :3] = result.radiance[ys, xs]
                image[ys, xs, 3] = result.alpha[ys, xs]
        except Cancelled:
            return None
        finally:
            renderer.tracer = tracer
        return image
