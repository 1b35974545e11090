"""Where the textured room's extra time goes: bench_textures' room
rendered as "plain nodes" and as "textured" (or another of its variants)
under cProfile, the tiles refined in this thread (one thread, no worker
processes), each render --repeat times interleaved; prints the phases
(RenderStats' PhaseTimes) and the functions whose own time (tottime,
best of the rounds) differs most between the two, and their sum by module.

    .venv/bin/python tools/bench/profile_textures.py [--glossy-samples 0] [--repeat 2] [--variant textured] [--top 25]
        [--cumulative] [--counts] [--scales]

--interior WxH: blend_scenes/interior.blend instead of the room, exported
through the engine and made plain by tools/bench/bench_interior_materials
("plain colours" against "textured", or with --interior-variant "maps
unlinked": the textured scene with its closures' Normal inputs unlinked;
its settings: one thread, Glossy Samples 0, visibility grid off).

--op-times: where the per-hit evaluation's time goes, one render of each
scene per round (--op-rounds, interleaved, no profiler): thread CPU of
the render, of surface.evaluate_surface (every caller: camera and
specular hits, shadow-ray blockers), and of the node operations inside it
by kind (texture lookups tex_*, normal and bump maps, closures, the other
nodes), each timed in a wrapper of its OPS entry; the rest of the render's
difference is the refinement's (the cuts' extra work: --counts).

--repeat 0: no profile (--scales, --counts and --op-times only). --error: the
renders' RenderSettings.error (--counts at a raised error: what a
threshold raised by that factor everywhere saves, an upper bound on
--scales' gains).

--scales asks what a per-point split of the
block criterion would gain over BlockCuts.thresholds' material scale s_p
(blockcuts._material_scale), on the final estimates of the lit 16-point
blocks: (a) for diffuse-only blocks, s_p as the luminance ratio
lum(rho_d(p)) / lum(max rho_d) (exact for white lights) instead of the
largest channel ratio; (b) for blocks with a GGX point (s_p = 1 there),
the diffuse part of the bound scaled by the point's diffuse ratio a_p
(max_p a_p / L_p against max_p s_p / L_p: the most the diffuse part's
threshold could rise; the GGX part keeps max_p 1 / L_p).

The profiler's clock is this thread's CPU time (time.thread_time: other
processes' load does not enter it). cProfile's own overhead (~1 us per
call) is in every figure, so the
function counts matter as much as the seconds: read the seconds as
shares, not as render times (bench_textures.py measures those).
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from bench_textures import VARIANTS, textured  # noqa: E402

from lightcuts_core import testscenes  # noqa: E402
from lightcuts_core.render import Renderer, RenderSettings  # noqa: E402


def _serial(self, tiles, shade, tile_done, should_stop):
    """Renderer._run_in_threads in this thread (cProfile sees one thread)."""
    for i in tiles:
        tile_done(*shade(i))
        if should_stop():
            break


def profile_render(scene, settings):
    """(pstats.Stats, RenderResult) of one render in this thread."""
    renderer = Renderer(scene, threads=1)
    old = Renderer._run_in_threads
    Renderer._run_in_threads = _serial
    try:
        prof = cProfile.Profile(time.thread_time)  # (CPU of this thread: the machine is shared)
        prof.enable()
        result = renderer.render(settings)
        prof.disable()
    finally:
        Renderer._run_in_threads = old
        renderer.close()
    return pstats.Stats(prof), result


def own_times(stats, cumulative=False):
    """{(file, line, function): (tottime s, calls)} (cumulative: cumtime)."""
    return {key: (value[3] if cumulative else value[2], value[1]) for key, value in stats.stats.items()}


class _WorkCounts:
    """Exact work of one render, counted in wrappers while entered (no
    profiler): refinement rounds (BlockCuts.refine calls), (point, node)
    pairs whose M*G is evaluated (cuts.gather_mgv), block-bound pairs
    (blockcuts.group_upper_bound_mg rows), single-point bound pairs
    (cuts.error_bounds), block bounds of blocks of one point against
    blocks of several (blockcuts._group_errors), and the splits. The
    block cuts' work only (the camera points): the glossy bounce's
    secondary points are cut per point (lightcuts.PointCuts), not counted."""

    FIELDS = ("rounds", "mg_pairs", "block_bound_pairs", "point_bound_pairs", "block_entries_bounded",
              "one_point_entries_bounded", "splits")

    def __enter__(self):
        from lightcuts_core import blockcuts, cuts
        self.counts = dict.fromkeys(self.FIELDS, 0)
        c = self.counts
        self._saved = [(blockcuts.BlockCuts, "refine", blockcuts.BlockCuts.refine),
                       (blockcuts.BlockCuts, "_split", blockcuts.BlockCuts._split),
                       (blockcuts, "gather_mgv", blockcuts.gather_mgv),
                       (blockcuts, "group_upper_bound_mg", blockcuts.group_upper_bound_mg),
                       (blockcuts, "error_bounds", blockcuts.error_bounds),
                       (blockcuts, "_group_errors", blockcuts._group_errors)]
        refine, split, gather, group_ub, point_eb, group_err = (f for _, _, f in self._saved)

        def refine_w(self_, want):
            c["rounds"] += 1
            return refine(self_, want)

        def split_w(self_, s):
            c["splits"] += int(np.count_nonzero(s))
            return split(self_, s)

        def gather_w(forest, scene, points, pt, *a, **k):
            c["mg_pairs"] += int(pt.size)
            return gather(forest, scene, points, pt, *a, **k)

        def group_ub_w(kind, rows, *a, **k):
            c["block_bound_pairs"] += int(rows.shape[0])
            return group_ub(kind, rows, *a, **k)

        def point_eb_w(forest, points, pt, *a, **k):
            c["point_bound_pairs"] += int(np.size(pt))
            return point_eb(forest, points, pt, *a, **k)

        def group_err_w(forest, groups, g, nodes, *a, **k):
            one = int(np.count_nonzero((groups.end - groups.start)[g] == 1))
            c["one_point_entries_bounded"] += one
            c["block_entries_bounded"] += int(g.size) - one
            return group_err(forest, groups, g, nodes, *a, **k)
        blockcuts.BlockCuts.refine, blockcuts.BlockCuts._split = refine_w, split_w
        blockcuts.gather_mgv, blockcuts.group_upper_bound_mg = gather_w, group_ub_w
        blockcuts.error_bounds, blockcuts._group_errors = point_eb_w, group_err_w
        return self.counts

    def __exit__(self, *exc):
        for owner, name, f in self._saved:
            setattr(owner, name, f)
        return False


class _CaughtCuts:
    """The BlockCuts of one render, caught at their finish (while entered)."""

    def __enter__(self):
        from lightcuts_core import blockcuts
        self.cuts, self._finish = [], blockcuts.BlockCuts.finish
        finish, cuts = self._finish, self.cuts

        def finish_w(self_):
            cuts.append(self_)
            return finish(self_)
        blockcuts.BlockCuts.finish = finish_w
        return self

    def __exit__(self, *exc):
        from lightcuts_core import blockcuts
        blockcuts.BlockCuts.finish = self._finish


def scale_gains(cuts, size=16):
    """(luminance-ratio gains (B1,), diffuse-part gains (B2,), GGX points,
    points) over the lit blocks of `size` points of the BlockCuts `cuts`:
    the ratio of the current max_p s_p / L_p to the alternative's (see the
    module doc, --scales); 1 = no gain."""
    from lightcuts_core.blockcuts import _G_DIFFUSE, floored
    from lightcuts_core.shading import luminance
    lum_gain, diffuse_gain, n_ggx, n_points = [], [], 0, 0
    for bc in cuts:
        g = bc.groups
        p = g.points
        act = np.flatnonzero(g.active)
        act = act[(g.end[act] - g.start[act]) == size]
        if act.size == 0:
            continue
        rep = np.repeat(act, size)
        idx = g.start[rep] + np.tile(np.arange(size), act.size)
        lum = floored(bc.lum, bc.floor)[idx]
        s = g.scale[idx]
        top = g.table[rep][:, _G_DIFFUSE]
        diffuse = p.diffuse[idx]
        a = np.max(np.divide(diffuse, top, out=np.zeros_like(diffuse), where=top > 0), axis=1)
        ggx = p.ggx_lobe[idx] if p.ggx_lobe is not None else np.zeros(idx.size, bool)
        phong = p.phong[idx]
        n_ggx += int(ggx.sum())
        n_points += idx.size
        lit = (lum > 0).reshape(-1, size).all(1)
        with np.errstate(divide="ignore", invalid="ignore"):
            current = (s / lum).reshape(-1, size).max(1)
            s_lum = luminance(diffuse) / np.maximum(luminance(top), np.float32(1e-30))
            by_lum = (s_lum / lum).reshape(-1, size).max(1)
            by_diffuse = (a / lum).reshape(-1, size).max(1)
        has_ggx = ggx.reshape(-1, size).any(1)
        plain = lit & ~has_ggx & ~phong.reshape(-1, size).any(1)
        lum_gain.append(current[plain] / by_lum[plain])
        diffuse_gain.append(current[lit & has_ggx] / by_diffuse[lit & has_ggx])
    return np.concatenate(lum_gain), np.concatenate(diffuse_gain), n_ggx, n_points


NORMAL_MAP_OPS = frozenset({"normal_map", "bump", "tangent", "normal_map_space"})


def op_category(kind):
    """The --op-times category of a node operation kind."""
    from lightcuts_core.surface import BATCH_OPS
    if kind.startswith("tex_"):
        return "texture lookups"
    if kind in NORMAL_MAP_OPS:
        return "normal / bump maps"
    return "closures" if kind in BATCH_OPS else "other nodes"


class _OpTimes:
    """Thread CPU (s) of one render's surface evaluation while entered:
    "evaluate_surface" (every module's reference to it wrapped) and each
    op_category (the OPS entries wrapped); calls counted alongside."""

    def __enter__(self):
        import sys as _sys
        from lightcuts_core import node_programs, surface
        self.times, self.calls = {}, {}
        self._saved_ops = dict(node_programs.OPS)
        times, calls = self.times, self.calls

        def timed(name, fn):
            def wrapper(*a, **k):
                t0 = time.thread_time()
                try:
                    return fn(*a, **k)
                finally:
                    times[name] = times.get(name, 0.0) + time.thread_time() - t0
                    calls[name] = calls.get(name, 0) + 1
            return wrapper
        for kind, opdef in self._saved_ops.items():
            node_programs.OPS[kind] = node_programs.OpDef(timed(op_category(kind), opdef.fn), opdef.n_out)
        original = surface.evaluate_surface
        self._saved_fns = [(m, original) for m in list(_sys.modules.values())
                           if getattr(m, "__name__", "").startswith("lightcuts_core")
                           and getattr(m, "evaluate_surface", None) is original]
        wrapped = timed("evaluate_surface", original)
        for m, _ in self._saved_fns:
            m.evaluate_surface = wrapped
        return self

    def __exit__(self, *exc):
        from lightcuts_core import node_programs
        node_programs.OPS.clear()
        node_programs.OPS.update(self._saved_ops)
        for m, original in self._saved_fns:
            m.evaluate_surface = original
        return False


def print_op_times(scenes, names, settings, rounds):
    """--op-times: the render's and the surface evaluation's thread CPU,
    median over ``rounds`` interleaved rounds, for each of ``names``."""
    import statistics
    rows = {name: [] for name in names}
    renderers = {name: Renderer(scenes[name], threads=1) for name in names}
    old = Renderer._run_in_threads
    Renderer._run_in_threads = _serial
    try:
        for r in range(rounds):
            for name in (names if r % 2 == 0 else names[::-1]):
                with _OpTimes() as op:
                    t0 = time.thread_time()
                    renderers[name].render(settings)
                    total = time.thread_time() - t0
                rows[name].append(dict(op.times, render=total))
    finally:
        Renderer._run_in_threads = old
        for r in renderers.values():
            r.close()
    keys = ["render", "evaluate_surface", "texture lookups", "normal / bump maps", "closures", "other nodes"]
    med = {name: {k: statistics.median(row.get(k, 0.0) for row in rows[name]) for k in keys} for name in names}
    base = med[names[0]]["render"]
    for name in names:
        m = med[name]
        print(f"op times, {name} (thread CPU, median of {rounds}, tiles in this thread): render {m['render']:.3f} s; "
              + ", ".join(f"{k} {m[k]:.3f} s" for k in keys[1:]), flush=True)
    a, b = med[names[0]], med[names[1]]
    diff = {k: b[k] - a[k] for k in keys}
    rest = diff["render"] - diff["evaluate_surface"]
    print(f"op times, {names[1]} - {names[0]}, as a share of {names[0]}'s render: render "
          f"{100 * diff['render'] / base:+.1f}%; evaluate_surface {100 * diff['evaluate_surface'] / base:+.1f}% "
          f"(texture lookups {100 * diff['texture lookups'] / base:+.1f}%, normal / bump maps "
          f"{100 * diff['normal / bump maps'] / base:+.1f}%, closures {100 * diff['closures'] / base:+.1f}%, "
          f"other nodes {100 * diff['other nodes'] / base:+.1f}%, evaluate_surface's own rest "
          f"{100 * (diff['evaluate_surface'] - sum(diff[k] for k in keys[2:])) / base:+.1f}%); "
          f"the rest of the render (the cuts' refinement, shadow rays) {100 * rest / base:+.1f}%", flush=True)


def _label(key):
    path, line, name = key
    return f"{os.path.basename(path)}:{line}({name})"


def print_counts(scenes, names, settings):
    """Prints each render's exact work (_WorkCounts), one render each."""
    work = {}
    for name in names:
        renderer = Renderer(scenes[name], threads=1)
        try:
            with _WorkCounts() as count:
                renderer.render(settings)
        finally:
            renderer.close()
        work[name] = count
    print(f"exact work per render at error {settings.error:g} (" + " / ".join(names) + "): " + ", ".join(
        f"{f} {work[names[0]][f]:,} / {work[names[1]][f]:,} "
        f"({100 * (work[names[1]][f] / max(work[names[0]][f], 1) - 1):+.1f}%)" for f in _WorkCounts.FIELDS))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--lights", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--glossy-samples", type=int, default=None)
    ap.add_argument("--variant", default="textured", choices=[v for v in VARIANTS if VARIANTS[v]])
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--cumulative", action="store_true",
                    help="also the functions by cumulative-time difference")
    ap.add_argument("--counts", action="store_true",
                    help="also each render's exact work (_WorkCounts; one render each, not profiled)")
    ap.add_argument("--error", type=float, default=None, help="RenderSettings.error (default: the engine's)")
    ap.add_argument("--scales", action="store_true",
                    help="also what a per-point split of the block criterion would gain (module doc)")
    ap.add_argument("--interior", default=None, metavar="WxH",
                    help="blend_scenes/interior.blend at WxH, plain colours against textured (module doc)")
    ap.add_argument("--interior-variant", default="textured", choices=["textured", "maps unlinked"],
                    help="with --interior: the textured scene, or it with the normal / bump maps unlinked")
    ap.add_argument("--op-times", action="store_true", help="the surface evaluation's time by node kind")
    ap.add_argument("--op-rounds", type=int, default=3)
    args = ap.parse_args(argv)
    extra = {} if args.glossy_samples is None else {"glossy_samples": args.glossy_samples}
    if args.error is not None:
        extra["error"] = args.error
    if args.interior:
        import dataclasses
        sys.path.insert(0, os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..")))
        from tools.bench import bench_glossy, bench_interior_materials as bim
        import lightcuts_addon
        try:
            lightcuts_addon.register()
        except ValueError:
            pass
        args.width, args.height = (int(v) for v in args.interior.split("x"))
        scene, engine_settings = bench_glossy.export(args.width, args.height)
        settings = dataclasses.replace(engine_settings, processes=False, threads=1, glossy_samples=0,
                                       visibility_grid=False, **extra)
        plain, n_changed, _ = bim.plain_colours(scene, settings)
        names = ["plain colours", args.interior_variant]
        scenes = {"plain colours": plain, "textured": scene, "maps unlinked": bim.without_maps(scene)}
        args.lights = "the interior's"
    else:
        settings = RenderSettings(visibility_grid=False, processes=False, threads=1, **extra)
        names = ["plain nodes", args.variant]
        scenes = {name: textured(testscenes.room_with_point_lights(args.lights, args.width, args.height),
                                 *VARIANTS[name]) for name in names}
    if args.op_times:
        print_op_times(scenes, names, settings, args.op_rounds)
    if args.scales:
        for name in names:
            renderer = Renderer(scenes[name], threads=1)
            try:
                with _CaughtCuts() as caught:
                    renderer.render(settings)
            finally:
                renderer.close()
            by_lum, by_diffuse, n_ggx, n_points = scale_gains(caught.cuts)

            def summary(x):
                return (f"{x.size} blocks, median {np.median(x):.4f}, p90 {np.percentile(x, 90):.4f}, "
                        f"mean {x.mean():.4f}") if x.size else "no blocks"
            print(f"{name}: points in lit and unlit 16-point blocks {n_points:,} (GGX {n_ggx:,}); "
                  f"threshold gains (current max_p s_p/L_p over the alternative's): (a) luminance ratio, "
                  f"diffuse-only blocks: {summary(by_lum)}; (b) diffuse ratio a_p on the diffuse part, "
                  f"blocks with a GGX point: {summary(by_diffuse)}")
    if args.repeat == 0:
        if args.counts:
            print_counts(scenes, names, settings)
        return
    best = {}
    for round_ in range(args.repeat):
        for name in (names if round_ % 2 == 0 else names[::-1]):
            stats, result = profile_render(scenes[name], settings)
            times = own_times(stats)
            total = sum(t for t, _ in times.values())
            if name not in best or total < best[name][0]:
                best[name] = (total, times, result, own_times(stats, cumulative=True))
    base_total, base, base_result, base_cum = best[names[0]]
    total, times, result, cum = best[names[1]]
    print(f"{args.width}x{args.height}, {args.lights} lights, glossy samples "
          f"{settings.glossy_samples}, best of {args.repeat} under cProfile (one thread): "
          f"{names[0]} {base_total:.2f} s, {names[1]} {total:.2f} s ({100 * (total / base_total - 1):+.1f}%); "
          f"shadow rays/px {base_result.stats.shadow_rays_per_pixel:.1f} / "
          f"{result.stats.shadow_rays_per_pixel:.1f}, cut {base_result.stats.cut_mean:.1f} / "
          f"{result.stats.cut_mean:.1f}")
    pb, pt = base_result.stats.times.as_dict(), result.stats.times.as_dict()
    print("phases (s): " + ", ".join(f"{k} {pb[k]:.2f} -> {pt[k]:.2f}" for k in pb if pb[k] + pt[k] > 0.005))
    keys = set(base) | set(times)
    diff = sorted(keys, key=lambda k: -(times.get(k, (0, 0))[0] - base.get(k, (0, 0))[0]))
    print(f"functions by own-time difference ({names[1]} - {names[0]}), s (calls):")
    for key in diff[:args.top]:
        t1, c1 = times.get(key, (0.0, 0))
        t0, c0 = base.get(key, (0.0, 0))
        print(f"  {t1 - t0:+.3f}  {t0:.3f} ({c0}) -> {t1:.3f} ({c1})  {_label(key)}")
    if args.cumulative:
        diff = sorted(set(base_cum) | set(cum), key=lambda k: -(cum.get(k, (0, 0))[0] - base_cum.get(k, (0, 0))[0]))
        print(f"functions by cumulative-time difference ({names[1]} - {names[0]}), s (calls):")
        for key in diff[:args.top]:
            t1, c1 = cum.get(key, (0.0, 0))
            t0, c0 = base_cum.get(key, (0.0, 0))
            print(f"  {t1 - t0:+.3f}  {t0:.3f} ({c0}) -> {t1:.3f} ({c1})  {_label(key)}")
    if args.counts:
        print_counts(scenes, names, settings)
    by_module = {}
    for key in keys:
        module = os.path.basename(key[0]) if key[0] != "~" else key[2].split(" ")[0]
        t0 = base.get(key, (0.0, 0))[0]
        t1 = times.get(key, (0.0, 0))[0]
        a, b = by_module.get(module, (0.0, 0.0))
        by_module[module] = (a + t0, b + t1)
    print("by module (own time, s): " + ", ".join(
        f"{m} {a:.2f} -> {b:.2f} ({b - a:+.2f})"
        for m, (a, b) in sorted(by_module.items(), key=lambda kv: -abs(kv[1][1] - kv[1][0]))[:14]))


if __name__ == "__main__":
    main()
