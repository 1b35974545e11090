"""The frames Blender's own writer saves for the Lightcuts engine
(``render(write_still=True)``, ``blender -b file.blend -E LIGHTCUTS -f 1``
or ``-a``), read back after it says "Saved".

Blender's writer (the same for Cycles: it is Blender's, not the engine's)
writes the file in place, with no temporary name, and on a full disk
prints ``Saved: '...'``, returns normally (exit code 0) and leaves a
truncated file where the previous one was (docs/RELIABILITY.md). An
add-on cannot make it write elsewhere or keep the previous file, but the
``render_write`` handler runs right after the file is written: it reads
the file back in full (lightcuts_core.output.verify_image) and, when that
fails, prints an error naming the file on stderr. ``blender`` in
background mode then exits with code 1 when it is done (the remaining
frames of ``-a`` are still rendered and checked): no Python API sets
Blender's exit code, so an atexit hook ends the process with
``os._exit(1)`` once Blender has shut Python down. Inside the bpy module
(a Python program of the user's) the process is not ended: the failures
are in ``STATE.failed`` and on stderr. ``lightcuts-render`` writes its
frames through a temporary name, reads them back and renames them, so a
failed write there keeps the previous file (the safe route on a farm).

Which file: the still's path (``render.filepath`` with the format's
extension) or the animation frame's (``render.frame_path``), whichever was
modified since the render started. Not checked (nothing to read back
per frame): movie formats; multi-view files (their view suffixes); formats
the pinned OpenImageIO has no reader for (JPEG 2000), and every file when
OpenImageIO cannot be imported (lightcuts_core.output.can_read_back).
"""

from __future__ import annotations

import atexit
import os
import sys
import time
from dataclasses import dataclass, field

import bpy
from bpy.app.handlers import persistent


@dataclass
class WriteChecks:
    """started_ns: time.time_ns() at the render's start (render_pre);
    failed: the messages of the files that did not read back (or of the
    frames that failed); render_failed: the engine's error for the frame
    in progress ('' when none; set by engine.py, cleared at render_pre)."""
    started_ns: int = 0
    failed: list = field(default_factory=list)
    render_failed: str = ""


STATE = WriteChecks()


def blender_background() -> bool:
    """In Blender's own program in background mode (``blender -b``), not
    in the bpy module."""
    return bool(bpy.app.background) and not getattr(bpy.app, "module", False)


def _exit_failed() -> None:
    """At exit (atexit): code 1 if a written frame did not read back, in
    Blender's own background process only."""
    if STATE.failed and blender_background():
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(1)


def written_files(scene) -> list[str]:
    """The files Blender's writer may have written for this frame: the
    still's and the animation frame's path (absolute), without duplicates."""
    r = scene.render
    still = bpy.path.abspath(r.filepath)
    if r.use_file_extension and not still.lower().endswith(r.file_extension.lower()):
        still += r.file_extension
    frame = bpy.path.abspath(r.frame_path(frame=scene.frame_current))
    return list(dict.fromkeys([still, frame]))


def _checked(scene) -> bool:
    r = scene.render
    return (r.engine == 'LIGHTCUTS' and not r.is_movie_format
            and not (r.use_multiview and r.image_settings.views_format == 'INDIVIDUAL'))


@persistent
def render_pre(scene, depsgraph=None):
    STATE.started_ns = time.time_ns()
    STATE.render_failed = ""


@persistent
def render_write(scene, depsgraph=None):
    """Blender has written the frame: read it back in full."""
    if not _checked(scene):
        return
    if STATE.render_failed:
        _remove_failed_frame(scene)
        return
    from lightcuts_core.output import OutputError, can_read_back, verify_image
    for path in written_files(scene):
        if not can_read_back(path):                       # (no reader for its format: not checked)
            continue
        try:
            if os.stat(path).st_mtime_ns < STATE.started_ns - 2_000_000_000:  # (older: not this frame's)
                continue
        except OSError:
            continue
        try:
            verify_image(path, None, None)
        except OutputError as exc:
            message = (f"Lightcuts: {exc}: Blender's writer said 'Saved' but the file is broken and the "
                       f"previous file of that name is lost; use lightcuts-render on a farm (it writes "
                       f"through a temporary name and keeps the previous file)")
            STATE.failed.append(message)
            print(f"Error: {message}", file=sys.stderr, flush=True)


def _remove_failed_frame(scene) -> None:
    """The engine failed (its error report in STATE.render_failed) and
    Blender wrote the frame anyway: the report did not reach the render's
    report list, which Blender's bake operator leaves empty (RE_SetReports(re,
    nullptr) at the end of bake_exec, object_bake_api.cc) when the
    pre-render bake (bake.py, render_init) ran in the same render. The
    blank image is removed, so that no empty frame passes for a rendered
    one, and the failure is an error on stderr (blender -b exits 1)."""
    for path in written_files(scene):
        try:
            if os.stat(path).st_mtime_ns < STATE.started_ns - 2_000_000_000:  # (older: not this frame's)
                continue
            os.remove(path)
        except OSError:
            continue
        message = (f"Lightcuts: frame {scene.frame_current} was not rendered ({STATE.render_failed}); "
                   f"the empty image Blender wrote to {path} was removed")
        STATE.failed.append(message)
        print(f"Error: {message}", file=sys.stderr, flush=True)


def register():
    if render_pre not in bpy.app.handlers.render_pre:
        bpy.app.handlers.render_pre.append(render_pre)
    if render_write not in bpy.app.handlers.render_write:
        bpy.app.handlers.render_write.append(render_write)
    atexit.unregister(_exit_failed)
    atexit.register(_exit_failed)


def unregister():
    if render_write in bpy.app.handlers.render_write:
        bpy.app.handlers.render_write.remove(render_write)
    if render_pre in bpy.app.handlers.render_pre:
        bpy.app.handlers.render_pre.remove(render_pre)
    atexit.unregister(_exit_failed)
