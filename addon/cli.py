"""``lightcuts-render SCENE.blend -o OUTDIR [--frames 1-10] [--error 0.02] [--max-cut N]``

Renders frames of a .blend with the Lightcuts engine through the bpy module:
a multilayer EXR (Combined and every Lightcuts pass) and a PNG (the scene's
colour management applied) per frame, and one summary line per frame. It
never falls back to another engine: if 'LIGHTCUTS' cannot be selected it
stops with an error.

Files are never half-written under their final names: Blender writes each
frame's EXR (and the PNG) to a temporary name beside it, the file is read
back in full, then renamed into place. A file that cannot be written (disk
full, folder gone) stops the batch with one message and exit code 1; the
previous file of that name is intact. The output folder is checked before
anything renders (it is created if needed and must be writable).

Ctrl-C (SIGINT) or SIGTERM stops the whole batch: the frame being rendered
is cancelled (its worker processes stopped within about a second), nothing is
written under its name, one line says so and the exit code is 130 (SIGINT)
or 143 (SIGTERM). A second signal exits at once.

Exit codes: 0 every frame rendered and written; 1 a frame failed; 2 bad
arguments or an unreadable file; 130 / 143 interrupted.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time

from .passes import EXTRA_PASSES

ENGINE = "LIGHTCUTS"


# Blender's frame range (MINAFRAME, MAXAFRAME): scene.frame_set clamps beyond it.
MIN_FRAME, MAX_FRAME = -1048574, 1048574


def parse_frames(text: str) -> list[int]:
    """'1-10', '3', '1,3,5-7' -> sorted unique frame numbers, each within
    Blender's range [MIN_FRAME, MAX_FRAME] (ValueError otherwise)."""
    frames: set[int] = set()
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        try:
            if "-" in part[1:]:
                i = part.index("-", 1)
                a, b = int(part[:i]), int(part[i + 1:])
            else:
                a = b = int(part)
        except ValueError:
            raise ValueError(f"{part!r} is not a frame number or a range like 1-10") from None
        if b < a:
            raise ValueError(f"frame range {part!r} ends before it starts")
        if a < MIN_FRAME or b > MAX_FRAME:
            raise ValueError(f"{part!r} is outside Blender's frames [{MIN_FRAME}, {MAX_FRAME}]")
        frames.update(range(a, b + 1))
    if not frames:
        raise ValueError("no frames given")
    return sorted(frames)


def build_parser() -> argparse.ArgumentParser:
    from lightcuts_core.settings import RenderSettings as S  # (the defaults of new files)
    from lightcuts_core.settings import argument_type, number_type  # (the settings' ranges)
    p = argparse.ArgumentParser(
        prog="lightcuts-render",
        description="Render a .blend with the Lightcuts engine (multilayer EXR + PNG per frame).")
    p.add_argument("blend", help="the .blend file")
    p.add_argument("-o", "--output", required=True, help="output directory")
    p.add_argument("--frames", help="frames to render, e.g. 1-10 or 1,5,7-9 (default: the current frame)")
    p.add_argument("--error", type=argument_type("error"), help=f"error threshold (default: the file's, {S.default('error')})")
    p.add_argument("--max-cut", type=argument_type("max_cut"), help=f"maximum cut size (default: the file's, {S.default('max_cut')})")
    p.add_argument("--error-floor", type=argument_type("error_floor"),
                   help="the threshold's floor as a fraction of the frame's white (default: the file's, "
                        f"{S.default('error_floor')}; 0: off)")
    p.add_argument("--spp", type=argument_type("spp"), help="samples per pixel")
    p.add_argument("--threads", type=argument_type("threads"), help="render threads (0 = all cores)")
    p.add_argument("--processes", choices=("on", "off"),
                   help="tiles in worker processes, one per thread (default: the file's, on)")
    p.add_argument("--resolution-percentage", type=number_type(int, 1, 32767), help="override the resolution percentage")
    p.add_argument("--phases", action="store_true", help="also print the time of every phase")
    p.add_argument("--block-cuts", choices=("on", "off"),
                   help="coherent block cuts (De Bodt & Dutre 2008, sec. 3.2; default: the file's, on in "
                        "new files)")
    p.add_argument("--lower-bounds", choices=("on", "off"),
                   help="shaft-culling lower bounds (De Bodt & Dutre 2008, sec. 3.1; default: the file's, "
                        "off); they work with per-pixel cuts: block cuts are then off")
    p.add_argument("--visibility-grid", choices=("on", "off"),
                   help="cached visibility-grid preprocess (De Bodt & Dutre 2008, sec. 3.1; default: the "
                        "file's, on)")
    p.add_argument("--adaptive-grid", choices=("on", "off"),
                   help="visibility-grid cells only where this frame needs them and they pay "
                        "(default: the file's, on); off: the whole grid")
    p.add_argument("--indirect", choices=("on", "off"),
                   help="indirect light by VPLs (default: the file's, off)")
    p.add_argument("--vpl-budget", type=argument_type("vpl_count"), help="VPLs to deposit (0 = 8 x the direct lights, at least 4096)")
    p.add_argument("--bounces", type=argument_type("indirect_bounces"), help=f"diffuse bounces of the indirect light (default: the file's, "
                        f"{S.default('indirect_bounces')})")
    p.add_argument("--scheduler",
                   help="render on a Dask cluster: tcp://HOST:8786 (a running scheduler) or local:N (N worker "
                        "processes here); one frame: its tiles are tasks; several frames: each frame is a task "
                        "(exported here, rendered on a worker). Needs the cluster extra (make cluster)")
    return p


class CliError(Exception):
    pass


class _FrameFailed(Exception):
    """The engine reported an error for the frame (nothing was written)."""


class _Interrupted(BaseException):
    """Ctrl-C / SIGTERM: the batch stops (raised after the render returned)."""


_SIGNAL = {"number": None}   # the first SIGINT / SIGTERM received
_TEMP_FILES: set = set()     # temporary outputs being written (removed on a hard exit)
_STATE: dict = {}            # "where": the frame in progress (for the interrupt message)


def _on_signal(signum, frame):
    if _SIGNAL["number"] is not None:  # the second one: exit now
        for path in list(_TEMP_FILES):
            _remove(path)
        os._exit(128 + signum)
    _SIGNAL["number"] = signum
    try:
        from lightcuts_addon import engine
        engine.INTERRUPT.set()  # the render in progress stops (as Esc)
    except ImportError:  # (bpy not imported yet: checked before the first frame)
        pass


def _install_signal_handlers() -> None:
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            signal.signal(sig, _on_signal)
        except (ValueError, OSError):  # not the main thread
            pass


def _check_interrupt() -> None:
    if _SIGNAL["number"] is not None:
        raise _Interrupted()


def _fail(message: str, code: int = 2) -> int:
    print(f"lightcuts-render: error: {message}", file=sys.stderr, flush=True)
    return code


def _select_engine(scene) -> None:
    try:
        scene.render.engine = ENGINE
    except TypeError:
        pass
    if scene.render.engine != ENGINE:
        raise CliError(f"the {ENGINE} render engine is not available (scene engine is "
                       f"{scene.render.engine!r}); refusing to render with another engine")


def _set_exr(scene) -> None:
    s = scene.render.image_settings
    if hasattr(s, "media_type"):  # before the file format (Blender 5.0; 4.2-4.5 have none)
        s.media_type = 'MULTI_LAYER_IMAGE'
    s.file_format = 'OPEN_EXR_MULTILAYER'
    s.color_depth = '32'
    s.exr_codec = 'ZIP'


def _written(path: str, tmp: str, write) -> None:
    """Run write(tmp), read tmp back in full and rename it to path; the
    temporary file is removed if anything fails (OutputError) or a signal
    arrived meanwhile (_Interrupted)."""
    from lightcuts_core.cache import current_umask
    from lightcuts_core.output import OutputError, verify_image
    _TEMP_FILES.add(tmp)
    try:
        write(tmp)
        _check_interrupt()
        if not os.path.isfile(tmp) or os.path.getsize(tmp) == 0:
            raise OutputError(f"cannot write {path}: Blender wrote nothing (disk full or folder not writable?)")
        verify_image(tmp, None, None, target=path)
        os.chmod(tmp, 0o666 & ~current_umask())
        os.replace(tmp, path)
    except OutputError:
        _remove(tmp)
        raise
    except (OSError, RuntimeError) as exc:
        _remove(tmp)
        raise OutputError(f"cannot write {path}: {str(exc).strip()}") from None
    except BaseException:
        _remove(tmp)
        raise
    finally:
        _TEMP_FILES.discard(tmp)


def _remove(path: str) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


def _temp_name(path: str) -> str:
    """A fresh name beside ``path`` with its extension (Blender adds none)."""
    folder, name = os.path.split(path)
    stem, ext = os.path.splitext(name)
    return os.path.join(folder, f".{stem}.tmp-{os.getpid()}{ext}")


def _save_png(scene, result, path: str) -> None:
    """The core's Combined pass -> PNG with the scene's view transform."""
    import bpy

    from .passes import enabled_passes, pass_pixels

    h, w = result.radiance.shape[:2]
    # Opaque unless the film is transparent (as Blender's own PNG output),
    # but for holdouts (transparent either way, as Cycles); shadow catchers
    # as the engine's Combined (lightcuts_core.shadow_catcher)
    pixels = pass_pixels(result, "Combined", passes=enabled_passes(bpy.context.view_layer),
                         opaque=not scene.render.film_transparent)
    image = bpy.data.images.new("Lightcuts PNG", w, h, alpha=True, float_buffer=True)
    try:
        image.pixels.foreach_set(pixels)
        s = scene.render.image_settings
        if hasattr(s, "media_type"):  # (Blender 5.0+)
            s.media_type = 'IMAGE'
        s.file_format = 'PNG'
        s.color_mode = 'RGBA'
        s.color_depth = '8'
        image.save_render(path, scene=scene)
    finally:
        bpy.data.images.remove(image)
        _set_exr(scene)


def render_frames(args) -> int:
    import bpy

    import lightcuts_addon
    from lightcuts_addon import engine

    blend = os.path.abspath(args.blend)
    if os.path.isdir(blend):
        return _fail(f"{args.blend}: is a folder, expected a .blend file")
    if not os.path.isfile(blend):
        return _fail(f"{args.blend}: no such file")
    out_dir = os.path.abspath(args.output)
    from lightcuts_core.output import OutputError, check_folder_writable
    try:
        check_folder_writable(out_dir)  # before rendering: -o a file, a read-only folder
    except OutputError as exc:
        return _fail(f"-o: {exc}")

    lightcuts_addon.register()
    try:
        bpy.ops.wm.open_mainfile(filepath=blend)
    except RuntimeError as exc:
        return _fail(f"cannot open {args.blend}: {exc}")
    scene = bpy.context.scene
    try:
        _select_engine(scene)
    except CliError as exc:
        return _fail(str(exc))

    props = scene.lightcuts
    if args.error is not None:
        props.error = args.error
    if args.max_cut is not None:
        props.max_cut = args.max_cut
    if args.error_floor is not None:
        props.error_floor = args.error_floor
    if args.spp is not None:
        props.spp = args.spp
    if args.threads is not None:
        props.threads = args.threads
    if args.processes is not None:
        props.use_processes = args.processes == "on"
    if args.block_cuts is not None:
        props.use_block_cuts = args.block_cuts == "on"
    if args.lower_bounds is not None:
        props.use_lower_bounds = args.lower_bounds == "on"
    if args.visibility_grid is not None:
        props.use_visibility_grid = args.visibility_grid == "on"
    if args.adaptive_grid is not None:
        props.use_adaptive_grid = args.adaptive_grid == "on"
    if args.indirect is not None:
        props.use_indirect = args.indirect == "on"
    if args.vpl_budget is not None:
        props.vpl_budget = args.vpl_budget
    if args.bounces is not None:
        props.indirect_bounces = args.bounces
    if args.resolution_percentage is not None:
        scene.render.resolution_percentage = args.resolution_percentage
    for view_layer in scene.view_layers:  # all Lightcuts passes into the EXR
        for pdef in EXTRA_PASSES:  # (Blender's data passes as the file sets them)
            if not pdef.blender_toggle:
                setattr(view_layer.lightcuts, pdef.prop, True)
    _set_exr(scene)

    try:
        frames = parse_frames(args.frames) if args.frames is not None else [scene.frame_current]
    except ValueError as exc:
        return _fail(f"--frames: {exc}")
    stem = os.path.splitext(os.path.basename(blend))[0]
    if args.scheduler:
        from lightcuts_core import cluster
        try:
            cluster.parse_scheduler(args.scheduler)
            cluster.connect(args.scheduler)
        except (ValueError, cluster.ClusterError) as exc:
            return _fail(str(exc))
        engine.SCHEDULER = args.scheduler
        from lightcuts_addon.export.motion import motion_blur_enabled
        if len(frames) > 1 and motion_blur_enabled(scene, bpy.context.view_layer):
            # (a frame task holds one scene: with motion blur each frame is
            # exported here at its shutter times and its tiles go to the cluster)
            print("Motion blur: the frames render one after another, their tiles on the cluster", flush=True)
        elif len(frames) > 1:
            return _render_frames_on_cluster(args, scene, frames, out_dir, stem)
    failures = 0
    for frame in frames:
        _check_interrupt()
        _STATE["where"] = f" at frame {frame}"
        scene.frame_set(frame)
        _select_engine(scene)  # drivers/handlers must not have switched it
        try:
            failures += not _render_and_write(args, scene, frame, out_dir, stem)
        except OutputError as exc:  # (disk full: the next frames would fail too)
            return _fail(f"frame {frame}: {exc}; stopped (the previous file, if any, is intact)", 1)
    return 1 if failures else 0


def _render_and_write(args, scene, frame, out_dir, stem) -> bool:
    """Render the current frame through Blender's pipeline (the engine),
    write its EXR and PNG (temporary files renamed into place) and print its
    summary line; False if the frame failed, OutputError if a file could
    not be written."""
    import bpy

    from lightcuts_addon import engine

    exr = os.path.join(out_dir, f"{stem}_{frame:04d}.exr")
    png = os.path.join(out_dir, f"{stem}_{frame:04d}.png")
    t0 = time.perf_counter()
    engine.LAST_RENDER = {}
    tmp_exr = _temp_name(exr)

    def render_exr(tmp):
        scene.render.filepath = tmp
        try:
            bpy.ops.render.render(write_still=True)
        except RuntimeError as exc:  # (the render itself failed)
            raise _FrameFailed(str(exc).strip().removeprefix("Error: ")) from None
        _check_interrupt()
        record = engine.LAST_RENDER
        if record.get("error") or record.get("result") is None:
            raise _FrameFailed(record.get("error") or "no result")

    try:
        _written(exr, tmp_exr, render_exr)
        _written(png, _temp_name(png), lambda tmp: _save_png(scene, engine.LAST_RENDER["result"], tmp))
    except _FrameFailed as exc:
        print(f"frame {frame}: FAILED: {exc}", flush=True)
        return False
    finally:
        scene.render.filepath = exr
    record = engine.LAST_RENDER
    elapsed = time.perf_counter() - t0
    stats = record["stats"]
    lights = f"{stats.lights} lights"
    if stats.vpls:
        lights = (f"{stats.lights_direct} lights + {stats.vpls} VPLs (clamp "
                  f"{stats.vpl_clamp:.3g} m removes {100 * stats.vpl_clamped_energy:.1f}%"
                  f"{', compensated' if getattr(stats, 'vpl_compensation', 0) else ''})")
    print(f"frame {frame}: {lights} | avg cut {stats.cut_mean:.1f} "
          f"| max cut {stats.cut_max} | {elapsed:.2f} s | {exr} | {png}"
          + (" | CANCELLED" if record.get("cancelled") else ""), flush=True)
    if args.phases:
        times = record.get("times")
        phases = {"export": times.export if times is not None else 0.0}
        phases.update(stats.times.as_dict())
        phases["total"] = stats.time_total
        print("  phases: " + ", ".join(f"{k} {v:.2f} s" for k, v in phases.items()), flush=True)
    return True


def _render_frames_on_cluster(args, scene, frames, out_dir, stem) -> int:
    """Frames as tasks (cluster.render_frames): each frame exported here
    (a few frames ahead, FRAMES_PER_THREAD per worker thread), its BVH,
    light trees and tiles on a worker, the visibility grid one task per
    scene state; each result is then written through Blender's pipeline as
    a local render's (the engine exports the frame again and takes the
    cluster's result instead of rendering)."""
    from lightcuts_addon import engine
    from lightcuts_addon.export import ExportError
    from lightcuts_addon.export.scene import export_scene
    from lightcuts_core import cluster
    from lightcuts_core.camera import region_pixels
    from lightcuts_core.output import OutputError

    import bpy

    props = scene.lightcuts
    settings = engine.make_settings(props)
    export_failures: dict = {}

    def exported():
        for frame in frames:
            scene.frame_set(frame)
            try:
                lc = export_scene(bpy.context.evaluated_depsgraph_get(), props).scene
            except ExportError as exc:
                export_failures[frame] = str(exc)
                continue
            border = engine._border_rect(scene, lc.width, lc.height)
            pixels = None if border == (0, 0, lc.width, lc.height) else region_pixels(*border)
            yield frame, lc, pixels

    failures = 0
    # (Ctrl-C / SIGTERM: every future cancelled, then _Interrupted as for local frames)
    results = cluster.render_frames(exported(), settings, cancel=lambda: _SIGNAL["number"] is not None)
    original = engine.core_render
    try:
        reported = set()

        def report_export_failures(before):
            nonlocal failures
            for frame in sorted(f for f in export_failures if f < before and f not in reported):
                reported.add(frame)
                failures += 1
                print(f"frame {frame}: FAILED: {export_failures[frame]}", flush=True)

        for frame, result in results:
            report_export_failures(frame)
            _check_interrupt()
            _STATE["where"] = f" at frame {frame}"
            # The engine writes the cluster's result (its own export gives
            # the passes, border and colour management of this frame).
            engine.core_render = lambda *a, _result=result, **k: _result
            scene.frame_set(frame)
            _select_engine(scene)
            try:
                failures += not _render_and_write(args, scene, frame, out_dir, stem)
            except OutputError as exc:
                return _fail(f"frame {frame}: {exc}; stopped (the previous file, if any, is intact)", 1)
        _check_interrupt()
        report_export_failures(float("inf"))
    except cluster.ClusterError as exc:
        return _fail(str(exc), 1)
    finally:
        engine.core_render = original
        results.close()   # (Ctrl-C: every future cancelled)
    return 1 if failures else 0


def main(argv=None) -> int:
    """The program (argv None: ``lightcuts-render``) ends the process
    through exit_process; called with a list it returns the status."""
    code = _main(argv)
    if argv is None:
        exit_process(code)
    return code


def exit_process(code: int) -> None:
    """End the process with status `code` without the interpreter's
    finalisation: with the bpy 4.2.23 module a process that registered a
    RenderEngine segfaults there even after unregistering (measured by
    tools/test_matrix.py). Called after every output is written, verified
    and renamed into place, and after _shut_down."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


# Said when the bpy module is missing (Blender 5.0's Python is 3.11: the bpy wheel's)
BPY_MISSING_MESSAGE = ("the bpy module is not installed: lightcuts-render renders through it; "
                       "install it with `pip install bpy==5.0.1` (Python 3.11)")


def _main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    import lightcuts_addon
    if lightcuts_addon.BPY_MISSING is not None:   # (after parse_args: --help needs no bpy)
        return _fail(BPY_MISSING_MESSAGE)
    if args.frames is not None:  # (before Blender loads the file)
        try:
            parse_frames(args.frames)
        except ValueError as exc:
            return _fail(f"--frames: {exc}")
    _install_signal_handlers()
    _SIGNAL["number"] = None
    _STATE.clear()
    try:
        _check_interrupt()
        return render_frames(args)
    except CliError as exc:
        return _fail(str(exc))
    except _Interrupted:
        signum = _SIGNAL["number"]
        name = signal.Signals(signum).name
        print(f"lightcuts-render: interrupted ({name}){_STATE.get('where', '')}; stopped, nothing written "
              "for the frame in progress", file=sys.stderr, flush=True)
        return 128 + signum
    finally:
        _shut_down()


def _shut_down() -> None:
    """Before the interpreter exits: the worker processes stopped and the
    add-on unregistered (bpy 4.2 / 4.5 modules crash or hang at exit while
    a RenderEngine is still registered)."""
    try:
        from lightcuts_addon import engine
        engine.INTERRUPT.clear()
    except ImportError:
        return
    try:
        from lightcuts_core.workers import close_shared_pool
        close_shared_pool()
    except Exception as exc:  # (the frames are written: said, not fatal)
        _shut_down_warning("stopping the worker processes", exc)
    try:
        import lightcuts_addon
        lightcuts_addon.unregister()   # (not registered, an early error: returns at once)
    except Exception as exc:
        _shut_down_warning("unregistering the add-on", exc)


def _shut_down_warning(what: str, exc: Exception) -> None:
    """One line on stderr for a failure after the frames: nothing is lost,
    the exit code stays the frames' (LIGHTCUTS_DEBUG=1: the traceback)."""
    print(f"lightcuts-render: warning: at exit, {what} failed: {type(exc).__name__}: {exc}",
          file=sys.stderr, flush=True)
    if os.environ.get("LIGHTCUTS_DEBUG"):
        import traceback
        traceback.print_exception(exc)


if __name__ == "__main__":
    sys.exit(main())
