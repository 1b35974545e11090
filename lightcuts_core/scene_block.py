"""A Renderer's scene, light forest and Embree's corner indices held once
on the machine, in shared memory that the parent and its worker processes
map (docs/PERFORMANCE.md, "Memory and scale: the night city").

Without it the parent holds the scene's arrays privately and every render
copies them into a block of shared memory for the workers
(workers.pickle_setup): two copies of the set-up on the machine (~221 MiB
each for the night city). Here the Renderer, when it is made, copies them
once into blocks it keeps (shared_arrays.SharedArrays) and uses their
read-only views (numpy writeable False) in place of its own arrays; the
Embree tracer is built on the views (Embree reads the vertices in place,
raytrace._shared_mesh), and a render's set-up pickles references to them
instead of copying them again (only what is made per render, the VPLs'
scene and forest, the visibility grid, the shaft BVH, goes into the
render's own block).

Two blocks, by lifetime:
- the geometry: (T,3,3) float32 vertices and (T,3) uint32 corner indices,
  which the BVH reads for the Renderer's life;
- the content: the rest of the Scene and the LightForest, made again by
  Renderer.update_scene (new materials or lights between the viewport's or
  an animation's renders: the new arrays are copied into a new block and
  the old one is closed; nothing is written into a view, which raises).

The blocks live as long as the Renderer (Renderer.close, or a finalizer
when it is collected unclosed; the resource tracker of multiprocessing
removes a block left by a process that was killed). A block that cannot
be made (no shared memory here, a /dev/shm too small for the scene)
leaves the arrays private, as before, with a warning in every render's
result; never an error.
"""

from __future__ import annotations

import copy
import dataclasses
import pickle

import numpy as np

from . import shared_arrays

# The Renderer holds its scene in shared memory when it may render in
# worker processes (threads > 1, Renderer(processes=True), as render()
# passes RenderSettings.processes, and workers.SHARE_MEMORY). False: private
# arrays, each render copying them into its block (as before; benchmarks
# and tests compare the two).
SCENE_BLOCK = True


class SceneBlocks:
    """The blocks of one Renderer (none when disabled or they could not be
    made). warning: why the arrays are private (None: held, or disabled)."""

    def __init__(self, enabled: bool):
        self.enabled = bool(enabled)
        self.geometry: shared_arrays.SharedArrays | None = None
        self.content: shared_arrays.SharedArrays | None = None
        self.warning: str | None = None

    def _hold(self, obj, reference=()):
        """SharedArrays of obj, or None (disabled, failed: warning set)."""
        if not self.enabled:
            return None
        try:
            held = shared_arrays.SharedArrays(obj, reference=reference)
        except (pickle.PicklingError, TypeError, AttributeError):
            # (something in the scene that cannot be pickled: it cannot go
            # to the workers either; the render says so and uses threads)
            return None
        except Exception as exc:   # noqa: BLE001  (OSError: /dev/shm full; no shared memory here)
            self.warning = ("The scene is held in private memory, not shared with the worker processes "
                            f"(each render copies it for them): shared memory could not be had ({exc})")
            return None
        if held.name is None:   # (no array large enough: nothing to share)
            held.close()
            return None
        return held

    def hold_geometry(self, tri_vertices: np.ndarray, corners: np.ndarray) -> tuple:
        """(vertices (T,3,3) float32, corners (T,3) uint32): read-only views
        of the geometry block, or the arguments themselves (contiguous
        float32 vertices) without one."""
        tri_vertices = np.ascontiguousarray(tri_vertices, np.float32)
        held = self._hold((tri_vertices, corners))
        if held is None:
            return tri_vertices, corners
        self.geometry = held
        return held.obj

    def hold_content(self, scene, forest) -> tuple:
        """(scene, forest) whose large arrays are read-only views of a new
        content block (the scene's vertices those of the geometry block),
        or the arguments themselves without one. The previous content
        block, if any, is closed once the new one is made (its views die
        with the objects that still hold them)."""
        if self.geometry is not None:
            vertices = self.geometry.obj[0]
            if scene.tri_vertices is not vertices:   # (the same triangles: Renderer.update_scene checks)
                scene = copy.copy(scene)
                scene.tri_vertices = vertices
        reference = () if self.geometry is None else (self.geometry.name,)
        held = self._hold((scene, forest), reference)
        old, self.content = self.content, held
        if old is not None:
            old.close()
        return (scene, forest) if held is None else held.obj

    def give_up(self, scene) -> int:
        """The caller's copy of the held scene given up: every array of
        `scene` (the Scene the Renderer was made with; its fields, and the
        arrays of its dict fields such as corner_attributes) whose
        counterpart in the held scene is a view of a block is replaced, in
        place, by that view (the same values: the block is a copy of
        them), so the caller's private arrays are freed while the Renderer
        renders, when nothing else holds them (addon/engine.py: the
        exported scene; docs/PERFORMANCE.md, "Memory and scale: the night
        city"). The arrays become read-only; they stay valid after close()
        (a closed block's pages live while a view does). Returns the bytes
        of the arrays replaced; 0 without blocks."""
        if self.content is None:
            return 0
        held = self.content.obj[0]
        if held is scene:
            return 0

        def view_of(mine, theirs):
            return (isinstance(mine, np.ndarray) and mine is not theirs and shared_arrays.in_kept_block(theirs)
                    and theirs.shape == mine.shape and theirs.dtype == mine.dtype)

        given = 0
        for field in dataclasses.fields(scene):
            mine, theirs = getattr(scene, field.name), getattr(held, field.name, None)
            if view_of(mine, theirs):
                given += mine.nbytes
                setattr(scene, field.name, theirs)
            elif isinstance(mine, dict) and isinstance(theirs, dict):
                swap = {k: theirs[k] for k, v in mine.items() if view_of(v, theirs.get(k))}
                if swap:
                    given += sum(mine[k].nbytes for k in swap)
                    setattr(scene, field.name, {**mine, **swap})
        return given

    def names(self) -> list:
        """The names of the blocks held (on Linux, files in /dev/shm)."""
        return [b.name for b in (self.geometry, self.content) if b is not None and not b.closed]

    def nbytes(self) -> int:
        return sum(b.nbytes for b in (self.geometry, self.content) if b is not None and not b.closed)

    def close(self) -> None:
        """Close both blocks (idempotent)."""
        for name in ("content", "geometry"):
            block = getattr(self, name)
            setattr(self, name, None)
            if block is not None:
                block.close()
