"""Command line: ``python -m lightcuts_core render SCENE.npz -o OUT.exr``."""

from __future__ import annotations

import argparse
import os
import sys

from .render import Renderer, RenderSettings
from .settings import argument_type, number_type
from .scene import SceneError, load_scene


def _progress_bar(stream):
    def progress(fraction, tile):
        width = 30
        filled = int(round(fraction * width))
        stream.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {100 * fraction:5.1f}%")
        stream.flush()
        if fraction >= 1:
            stream.write("\n")
    return progress


def render_command(args) -> int:
    from .output import OutputError, check_output_path, write_exr, write_png
    try:
        out = check_output_path(args.output)  # before the render: a bad -o fails at once
        png = os.path.splitext(out)[0] + ".png"
        check_output_path(png, (".png",))
    except OutputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        scene = load_scene(args.scene)
    except SceneError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.width is not None or args.height is not None:
        scene.width = args.width if args.width is not None else scene.width
        scene.height = args.height if args.height is not None else scene.height
        try:
            scene.validate()
        except SceneError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    settings = RenderSettings(error=args.error, max_cut=args.max_cut, spp=args.spp, error_floor=args.error_floor,
                              glossy_samples=args.glossy_samples, blur_glossy=args.blur_glossy,
                              threads=args.threads, processes=args.processes, seed=args.seed,
                              reference=args.reference,
                              block_cuts=args.block_cuts,
                              block_size=args.block_size,
                              visibility_grid=args.visibility_grid,
                              visibility_grid_adaptive=args.adaptive_grid, lower_bounds=args.lower_bounds,
                              indirect=args.indirect, vpl_count=args.vpls, indirect_bounces=args.bounces,
                              vpl_clamp=args.vpl_clamp, vpl_compensation=args.vpl_compensation,
                              scheduler=args.scheduler)
    try:
        settings.validate()
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if settings.scheduler:
        from .cluster import ClusterError, connect
        try:
            connect(settings.scheduler)   # (a clear error now, not a fallback to threads later)
        except ClusterError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    from .memory import NotEnoughMemory
    try:
        # (the scene held once: in the Renderer's shared blocks when the
        # tiles may go to worker processes, scene_block.py; the loaded
        # arrays are dropped here so they are not a second copy)
        renderer = Renderer(scene, threads=settings.threads, seed=settings.seed, processes=settings.processes)
        del scene
        try:
            progress = None if args.quiet else _progress_bar(sys.stderr)
            result = renderer.render(settings, progress=progress)
        finally:
            renderer.close()
    except KeyboardInterrupt:  # (on a cluster: every future cancelled first, cluster.py)
        print("\ninterrupted: nothing written", file=sys.stderr)
        return 130
    except (NotEnoughMemory, MemoryError) as exc:
        print(f"\nerror: not enough memory: {exc or 'an allocation failed'}", file=sys.stderr)
        return 1
    except Exception as exc:  # one line, never a traceback (LIGHTCUTS_DEBUG=1 prints it)
        if os.environ.get("LIGHTCUTS_DEBUG"):
            raise
        print(f"\nerror: the render failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    for message in result.warnings:
        print(f"warning: {message}", file=sys.stderr)
    try:
        write_exr(out, result)
        write_png(png, result)
    except OutputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    mode = "reference" if args.reference else f"lightcuts error {args.error:g}"
    print(f"{os.path.basename(args.scene)} | {mode} | {result.summary()} | {out} {png}")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m lightcuts_core",
                                     description="Lightcuts many-light renderer (core).")
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render a scene .npz to a multi-channel EXR and a PNG")
    r.add_argument("scene", help="scene file (.npz written by lightcuts_core.scene.save_scene)")
    r.add_argument("-o", "--output", required=True, help="output EXR path (a PNG is written beside it)")
    S = RenderSettings  # the defaults and ranges (settings.py; argument_type checks the ranges)
    r.add_argument("--error", type=argument_type("error"), default=S.default("error"),
                   help="relative error threshold (default %(default)s)")
    r.add_argument("--max-cut", type=argument_type("max_cut"), default=S.default("max_cut"),
                   help="largest cut per shading point (default %(default)s)")
    r.add_argument("--spp", type=argument_type("spp"), default=S.default("spp"),
                   help="camera samples per pixel (default %(default)s: pixel centre)")
    r.add_argument("--glossy-samples", type=argument_type("glossy_samples"), default=S.default("glossy_samples"),
                   help="reflection rays per rough glossy lobe at a path's first glossy bounce "
                        "(default %(default)s; 0: the lobes are lit by the lights alone)")
    r.add_argument("--blur-glossy", type=argument_type("blur_glossy"), default=S.default("blur_glossy"),
                   help="Cycles' Filter Glossy: blurs the glossy lobes the glossy bounce reaches "
                        "(default %(default)s, Cycles'; 0: off)")
    r.add_argument("--reference", action="store_true", help="exact render: every light, every shadow ray")
    r.add_argument("--block-cuts", action=argparse.BooleanOptionalAction, default=S.default("block_cuts"),
                   help="coherent block cuts (De Bodt & Dutre 2008, sec. 3.2) instead of a cut per shading "
                        "point (on by default; --no-block-cuts turns them off)")
    r.add_argument("--block-size", type=argument_type("block_size"), default=S.default("block_size"),
                   help="block side in pixels for block cuts (default %(default)s)")
    r.add_argument("--visibility-grid", action=argparse.BooleanOptionalAction,
                   default=S.default("visibility_grid"),
                   help="invisible clusters from a cached, view-independent visibility grid (De Bodt & "
                        "Dutre 2008, sec. 3.1; on by default, --no-visibility-grid turns it off)")
    r.add_argument("--adaptive-grid", action=argparse.BooleanOptionalAction,
                   default=S.default("visibility_grid_adaptive"),
                   help="the visibility grid's cells only where this frame's shading points are and a pilot "
                        "measures that they pay for themselves (default); --no-adaptive-grid: the whole grid")
    r.add_argument("--error-floor", type=argument_type("error_floor"), default=S.default("error_floor"),
                   help="floor of the threshold as a fraction of the frame's white: black pixels stop "
                        "refining (default %(default)s; 0: off)")
    r.add_argument("--lower-bounds", action="store_true",
                   help="lower bounds for nodes proven fully visible by shaft culling (De Bodt & Dutre "
                        "2008, sec. 3.1); they work with per-pixel cuts: block cuts are then off")
    r.add_argument("--indirect", action="store_true",
                   help="indirect light: VPLs by instant radiosity, cut like the other lights")
    r.add_argument("--vpls", type=argument_type("vpl_count"), default=S.default("vpl_count"),
                   help="VPL budget (default %(default)s: 8 x the lights, at least 4096)")
    r.add_argument("--bounces", type=argument_type("indirect_bounces"), default=S.default("indirect_bounces"),
                   help="diffuse bounces of the indirect light (default %(default)s)")
    r.add_argument("--vpl-clamp", type=argument_type("vpl_clamp"), default=S.default("vpl_clamp"),
                   help="VPL clamp distance in metres (default %(default)s: 2%% of the scene diagonal)")
    r.add_argument("--vpl-compensation", type=argument_type("vpl_compensation"),
                   default=S.default("vpl_compensation"),
                   help="rays per point that gather back the light the VPL clamp removes "
                        "(default %(default)s; 0: none)")
    r.add_argument("--threads", type=argument_type("threads"), default=S.default("threads"),
                   help="worker threads (default or 0: all cores)")
    r.add_argument("--processes", action=argparse.BooleanOptionalAction, default=S.default("processes"),
                   help="tiles in one worker process per thread (default); --no-processes: threads")
    r.add_argument("--scheduler", default=None,
                   help="tiles on a Dask cluster: tcp://HOST:8786 (a running scheduler) or local:N (a local "
                        "cluster of N worker processes); needs the cluster extra (make cluster)")
    r.add_argument("--seed", type=argument_type("seed"), default=S.default("seed"))
    r.add_argument("--width", type=number_type(int, 1, 65536), default=None)
    r.add_argument("--height", type=number_type(int, 1, 65536), default=None)
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    if args.command == "render":
        return render_command(args)
    return 2  # pragma: no cover


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
