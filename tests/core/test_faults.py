"""Fault injection on the core: a disk that fills up during the write, an
unwritable or wrong output path, damaged cache entries, a failing render in
the worker pool, damaged scene files. Each test asserts the outcome: a clear
message (no traceback), the exit code, no partial file under a final name,
the previous output intact."""

from __future__ import annotations

import os
import resource
import subprocess
import sys

import numpy as np
import pytest

from lightcuts_core import testscenes
from lightcuts_core.scene import save_scene

pytest.importorskip("OpenImageIO")


def core_cli(*args, fsize: int | None = None, env=None, timeout=300):
    """python -m lightcuts_core ARGS in a subprocess; fsize: the largest
    file it may write (RLIMIT_FSIZE, as `ulimit -f`: a disk that fills up)."""
    def limit():
        if fsize is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))
    return subprocess.run([sys.executable, "-m", "lightcuts_core", *args], capture_output=True, text=True,
                          timeout=timeout, preexec_fn=limit, env=env)


@pytest.fixture()
def scene_file(tmp_path):
    path = tmp_path / "tiny.npz"
    save_scene(str(path), testscenes.tiny_scene(24, 18))
    return str(path)


def _leftovers(folder):
    return sorted(n for n in os.listdir(folder) if ".tmp-" in n or n.startswith(".lightcuts-probe"))


def _render_args(scene_file, out, *extra):
    return ["render", scene_file, "-o", str(out), "--quiet", "--no-visibility-grid", "--no-processes",
            "--threads", "1", *extra]


# -- outputs -----------------------------------------------------------------

def test_disk_full_during_write_keeps_the_previous_files(scene_file, tmp_path):
    out = tmp_path / "img.exr"
    png = tmp_path / "img.png"
    first = core_cli(*_render_args(scene_file, out))
    assert first.returncode == 0, first.stderr
    before = out.read_bytes(), png.read_bytes()
    # A bigger image than the file size limit allows (the previous one is small).
    proc = core_cli(*_render_args(scene_file, out, "--width", "160", "--height", "120"), fsize=8000)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr
    assert "cannot write" in proc.stderr and str(out) in proc.stderr
    assert (out.read_bytes(), png.read_bytes()) == before  # the previous output intact
    assert _leftovers(tmp_path) == []


def test_write_verified_then_renamed(scene_file, tmp_path):
    from lightcuts_core.output import read_exr
    out = tmp_path / "sub" / "img.exr"
    proc = core_cli(*_render_args(scene_file, out))
    assert proc.returncode == 0, proc.stderr
    channels = read_exr(out)
    assert channels["R"].shape == (18, 24) and "ErrorBound" in channels
    assert oct(out.stat().st_mode & 0o777) != oct(0o600)  # not mkstemp's private mode
    assert _leftovers(out.parent) == []


@pytest.mark.parametrize("case", ["folder", "extension", "readonly", "unwritable", "parent_is_file"])
def test_output_path_errors_before_rendering(scene_file, tmp_path, case):
    if case == "folder":
        out = tmp_path / "adir.exr"
        out.mkdir()
        expect = "is a folder"
    elif case == "extension":
        out = tmp_path / "img.jpeg"
        expect = "unknown output extension"
    elif case == "readonly":
        if os.geteuid() == 0:
            pytest.skip("root writes into read-only folders")
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
        out = ro / "img.exr"
        expect = "cannot write in this folder"
    elif case == "unwritable":  # (even for root)
        if not os.path.isdir("/proc/self"):
            pytest.skip("needs /proc")
        out = "/proc/self/img.exr"
        expect = "cannot write in this folder"
    else:
        (tmp_path / "file").write_text("x")
        out = tmp_path / "file" / "img.exr"
        expect = "not a folder"
    # A scene too big to render quickly: the error must come before rendering.
    proc = core_cli(*_render_args(scene_file, out, "--width", "4000", "--height", "3000"), timeout=60)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert expect in proc.stderr and "Traceback" not in proc.stderr
    assert proc.stderr.count("\n") == 1  # one line


def test_error_bound_pass_is_capped_and_finite(tmp_path):
    from lightcuts_core.output import ERROR_BOUND_CAP, read_exr, write_exr
    from lightcuts_core.render import RenderResult, RenderStats
    h, w = 4, 5
    err = np.zeros((h, w), np.float32)
    err[0, 0], err[1, 1], err[2, 2] = np.inf, np.nan, 3.0
    z = np.zeros((h, w), np.float32)
    result = RenderResult(np.zeros((h, w, 3), np.float32), z, z, z, err, RenderStats())
    write_exr(tmp_path / "e.exr", result)
    got = read_exr(tmp_path / "e.exr")["ErrorBound"]
    assert np.all(np.isfinite(got))
    assert got[0, 0] == ERROR_BOUND_CAP and got[1, 1] == ERROR_BOUND_CAP and got[2, 2] == 3.0


# -- visibility-grid cache ---------------------------------------------------

CACHE_SMALL = dict(max_depth=3, points_per_cell=8, lights_per_node=4, max_cells=16)


@pytest.fixture(scope="module")
def small_room():
    from lightcuts_core.lightcuts import LightForest
    from lightcuts_core.raytrace import Tracer
    scene = testscenes.partition_room(200, width=16, height=12)
    forest = LightForest.build(scene)
    tracer = Tracer(scene.tri_vertices)
    yield scene, forest, tracer
    tracer.close()


def _same_grid(a, b):
    return (np.array_equal(a.marks, b.marks) and np.array_equal(a.cell_flat, b.cell_flat)
            and np.array_equal(a.tested_nodes, b.tested_nodes) and np.array_equal(a.node_tested, b.node_tested))


def _resave(path, **changes):
    """Rewrite an entry with some arrays changed, its checksum recomputed
    (a consistent but wrong entry: only the checks of its content catch it)."""
    from lightcuts_core import cache
    data = cache.load_entry(path)
    data.update(changes)
    for name in [k for k, v in changes.items() if v is None]:
        del data[name]
    cache.save_npz(path, **data)


def _flip_in_payload(path):
    """Flip bits in the middle of the zip's compressed marks (zlib fails or
    the checksum does not match)."""
    raw = bytearray(open(path, "rb").read())
    start = raw.find(b"marks_packed.npy")
    for k in range(start + 200, min(start + 260, len(raw) - 100)):
        raw[k] ^= 0x5A
    open(path, "wb").write(bytes(raw))


DAMAGE = {
    "bit_flip": _flip_in_payload,
    "truncated": lambda p: open(p, "r+b").truncate(os.path.getsize(p) // 2),
    "empty": lambda p: open(p, "wb").close(),
    "garbage": lambda p: open(p, "wb").write(b"not a zip"),
    "few_mark_rows": lambda p: _resave(p, marks_packed=np.load(p)["marks_packed"][:3]),
    "node_out_of_range": lambda p: _resave(p, tested_nodes=np.load(p)["tested_nodes"] + 10 ** 6),
    "cell_out_of_range": lambda p: _resave(p, cell_flat=np.load(p)["cell_flat"] * 10 ** 6),
    "float_marks": lambda p: _resave(p, marks_packed=np.load(p)["marks_packed"].astype(np.float32)),
    "missing_field": lambda p: _resave(p, n_tested=None),
    "bad_geometry": lambda p: _resave(p, cell_size=np.full(3, np.nan)),
    "altered_marks": lambda p: _alter_keep_checksum(p),
}


def _alter_keep_checksum(path):
    """All marks set, the stored checksum kept (np.savez, not cache.save_npz):
    before checksums this gave a silently wrong image."""
    with np.load(path) as npz:
        data = {k: npz[k] for k in npz.files}
    data["marks_packed"] = np.full_like(data["marks_packed"], 0xFF)
    np.savez_compressed(path, **data)


@pytest.mark.parametrize("damage", sorted(DAMAGE))
def test_damaged_cache_entry_rebuilt_with_a_warning_and_replaced(small_room, tmp_path, damage):
    from lightcuts_core.visgrid import VisibilityGrid
    scene, forest, tracer = small_room
    good = VisibilityGrid.load_or_build(scene, forest, tracer, cache_dir=str(tmp_path), **CACHE_SMALL)
    assert not good.warnings
    DAMAGE[damage](good.path)
    again = VisibilityGrid.load_or_build(scene, forest, tracer, cache_dir=str(tmp_path), **CACHE_SMALL)
    assert not again.from_cache and _same_grid(good, again)
    assert len(again.warnings) == 1 and "damaged" in again.warnings[0] and good.path in again.warnings[0]
    third = VisibilityGrid.load_or_build(scene, forest, tracer, cache_dir=str(tmp_path), **CACHE_SMALL)
    assert third.from_cache and not third.warnings and _same_grid(good, third)  # the entry was replaced


def test_render_with_a_damaged_entry_gives_the_right_image(tmp_path, monkeypatch):
    from lightcuts_core import visgrid_frame
    from lightcuts_core.render import RenderSettings, render
    # (a 16x12 frame has fewer cut blocks inside the pilot's cells than the
    # gate asks: without it the entry holds no cells, hence no marks)
    monkeypatch.setattr(visgrid_frame, "PILOT_MIN_INTERIOR_BLOCKS", 0)
    # (nor the pilot's build budget, 0.5% of a 192-point frame's work: every cell past it)
    monkeypatch.setattr(visgrid_frame, "PILOT_BUDGET", float("inf"))
    scene = testscenes.partition_room(200, width=16, height=12)
    settings = RenderSettings(threads=1, processes=False, visibility_cache_dir=str(tmp_path))
    first = render(scene, settings)
    assert not first.warnings and not first.stats.visibility_from_cache
    (entry,) = [tmp_path / n for n in os.listdir(tmp_path) if n.endswith(".npz")]
    _alter_keep_checksum(str(entry))
    second = render(scene, settings)
    assert len(second.warnings) == 1 and "damaged" in second.warnings[0]
    np.testing.assert_array_equal(second.radiance, first.radiance)


def test_unwritable_cache_folder_is_one_warning_per_render(tmp_path):
    from lightcuts_core.render import Renderer, RenderSettings
    if not os.path.isdir("/proc/self"):
        pytest.skip("needs /proc")
    scene = testscenes.partition_room(200, width=16, height=12)
    settings = RenderSettings(threads=1, processes=False, visibility_cache_dir="/proc/self/lc-cache")
    renderer = Renderer(scene, threads=1)
    try:
        for _ in range(2):  # (the second render reuses the renderer's grid and says it again)
            result = renderer.render(settings)
            assert len(result.warnings) == 1, result.warnings
            assert "cannot save" in result.warnings[0] and "/proc/self/lc-cache" in result.warnings[0]
    finally:
        renderer.close()


def test_cache_size_bounded_least_recently_used_first(tmp_path):
    from lightcuts_core import cache
    paths = []
    for i in range(5):
        p = str(tmp_path / f"visgrid-{i}.npz")
        cache.save_npz(p, data=np.random.default_rng(i).random(25_000))  # ~200 kB each
        os.utime(p, (1000 + i, 1000 + i))
        paths.append(p)
    assert cache.load_entry(paths[0]) is not None  # used now: the most recent
    size = os.path.getsize(paths[0])
    removed = cache.evict(str(tmp_path), max_bytes=int(2.5 * size), prefix="visgrid-", keep=paths[4])
    assert sorted(removed) == sorted(paths[1:4])
    assert os.path.exists(paths[0]) and os.path.exists(paths[4])


def test_cache_bound_setting(monkeypatch):
    from lightcuts_core import cache
    monkeypatch.setenv("LIGHTCUTS_CACHE_MAX_MB", "10")
    assert cache.max_cache_bytes() == 10 << 20
    monkeypatch.setenv("LIGHTCUTS_CACHE_MAX_MB", "0")
    assert cache.max_cache_bytes() == 0
    monkeypatch.setenv("LIGHTCUTS_CACHE_MAX_MB", "lots")
    assert cache.max_cache_bytes() == cache.DEFAULT_MAX_MB << 20
    monkeypatch.delenv("LIGHTCUTS_CACHE_MAX_MB")
    assert cache.max_cache_bytes() == cache.DEFAULT_MAX_MB << 20


def test_two_renders_at_once_on_one_cache(scene_file, tmp_path):
    env = dict(os.environ, LIGHTCUTS_CACHE_DIR=str(tmp_path / "cache"))
    args = ["render", scene_file, "--quiet", "--no-processes", "--threads", "1"]
    procs = [subprocess.Popen([sys.executable, "-m", "lightcuts_core", *args, "-o", str(tmp_path / f"r{i}.exr")],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
             for i in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    for p, (out, err) in zip(procs, outs):
        assert p.returncode == 0 and "warning" not in err, err
    from lightcuts_core import cache
    entries = [n for n in os.listdir(tmp_path / "cache") if n.endswith(".npz")]
    assert len(entries) == 1 and cache.load_entry(str(tmp_path / "cache" / entries[0])) is not None
    assert _leftovers(tmp_path / "cache") == []


# -- the worker pool after a failure -----------------------------------------

@pytest.mark.parametrize("error", [ValueError, KeyboardInterrupt])
def test_pool_clean_after_any_exception(error):
    """An exception that is not a WorkerError (here raised by the progress
    callback after the first tile, while the workers still hold tiles) must
    not leave their replies for the next render of the same process (before:
    'ValueError: shape mismatch' in the next render)."""
    from lightcuts_core import workers
    from lightcuts_core.render import Renderer, RenderSettings
    scene = testscenes.room_with_point_lights(400, 48, 36)
    small = testscenes.room_with_point_lights(400, 24, 18)   # another image size: stale tiles would not fit
    settings = RenderSettings(threads=2, processes=True, tile_size=8, visibility_grid=False)

    def fail(fraction, tile):
        raise error("from the progress callback")

    renderer = Renderer(scene, threads=2)
    with pytest.raises(error):
        renderer.render(settings, progress=fail)
    assert workers._POOL is None  # stopped, not left with tiles in flight
    got = Renderer(small, threads=2).render(settings)
    expected = Renderer(small, threads=1).render(RenderSettings(threads=1, tile_size=8, visibility_grid=False))
    assert got.stats.workers == "2 processes" and not got.warnings
    np.testing.assert_array_equal(got.radiance, expected.radiance)


# -- damaged and hostile scene files -------------------------------------------

def _members(path):
    import zipfile
    with zipfile.ZipFile(path) as zf:
        return {i.filename: zf.read(i) for i in zf.infolist()}


def _write_members(path, members):
    import zipfile
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in members.items():
            zf.writestr(name, data)


def _huge_header(path):
    """tri_vertices' header claims (2e8, 3, 3) float32 = 1.8e9 floats (6.7
    GiB) in a few bytes of data."""
    import io
    members = _members(path)
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": "<f4", "fortran_order": False,
                                               "shape": (200_000_000, 3, 3)})
    members["tri_vertices.npy"] = buf.getvalue() + b"\0" * 4096
    _write_members(path, members)


def _replace(path, name, array):
    import io
    members = _members(path)
    buf = io.BytesIO()
    np.lib.format.write_array(buf, np.asarray(array), allow_pickle=True)
    members[f"{name}.npy"] = buf.getvalue()
    _write_members(path, members)


def _flip(path):
    """16 bytes flipped in the middle of the stored data of the largest
    member (the triangles): a fixed offset in the file fell on a member's
    local zip header once the scene gained fields (which zipfile does not
    read: the scene loaded intact, rightly)."""
    import zipfile
    with zipfile.ZipFile(path) as z:
        info = max(z.infolist(), key=lambda i: i.compress_size)
    raw = bytearray(open(path, "rb").read())
    name_len = int.from_bytes(raw[info.header_offset + 26:info.header_offset + 28], "little")
    extra_len = int.from_bytes(raw[info.header_offset + 28:info.header_offset + 30], "little")
    start = info.header_offset + 30 + name_len + extra_len + info.compress_size // 2 - 8
    for k in range(start, start + 16):
        raw[k] ^= 0xFF
    open(path, "wb").write(bytes(raw))


def _scene_with(**changes):
    import dataclasses
    return dataclasses.replace(testscenes.tiny_scene(24, 18), **changes)


BAD_FILES = {
    "huge_header": (_huge_header, "header claims"),
    "truncated": (lambda p: open(p, "r+b").truncate(os.path.getsize(p) // 2), "scene file"),
    "empty": (lambda p: open(p, "wb").close(), "not a scene file"),
    "bit_flip": (_flip, "scene file"),
    "object_array": (lambda p: _replace(p, "tri_material", np.array([0, 1, 2, 0, 1, 2], object)), "dtype object"),
    "array_width": (lambda p: _replace(p, "width", np.array([24, 24])), "width: expected a single value"),
    "array_version": (lambda p: _replace(p, "version", np.array([1, 1])), "version: expected a single value"),
    "text_vertices": (lambda p: _replace(p, "tri_vertices", np.full((6, 3, 3), "x")), "tri_vertices"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_damaged_scene_file_is_a_scene_error(scene_file, case):
    from lightcuts_core.scene import SceneError, load_scene
    damage, expect = BAD_FILES[case]
    damage(scene_file)
    with pytest.raises(SceneError, match=expect):
        load_scene(scene_file)


def test_huge_header_allocates_nothing(scene_file, tmp_path):
    """Under a 1.5 GiB address-space limit (the 6.7 GiB the header claims
    cannot be allocated): a clear error, exit 2."""
    _huge_header(scene_file)

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (3 << 29, 3 << 29))
    proc = subprocess.run([sys.executable, "-m", "lightcuts_core", *_render_args(scene_file, tmp_path / "o.exr")],
                          capture_output=True, text=True, timeout=120, preexec_fn=limit)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert "header claims" in proc.stderr and proc.stderr.count("\n") == 1


BAD_SCENES = {
    "vertex_3e38": (lambda: _scene_with(tri_vertices=np.where(
        np.arange(6)[:, None, None] == 0, np.float32(3e38), testscenes.tiny_scene().tri_vertices)),
        "tri_vertices: coordinate 3e\\+38"),
    "all_degenerate": (lambda: _scene_with(tri_vertices=np.zeros((6, 3, 3), np.float32)),
                       "all 6 triangles are degenerate"),
    "clip_start_beyond_end": (lambda: _scene_with(clip_start=10.0, clip_end=1.0), "clip_start < clip_end"),
    "light_at_1e30": (lambda: _scene_with(omni_position=np.float32([[1e30, 0, 0]])), "omni_position: coordinate 1e\\+30"),
    "intensity_3e38": (lambda: _scene_with(omni_intensity=np.float32([[3e38, 0, 0]])), "omni_intensity"),
}


@pytest.mark.parametrize("case", sorted(BAD_SCENES))
def test_scene_that_would_render_silently_wrong_is_refused(case):
    from lightcuts_core.scene import SceneError
    make, expect = BAD_SCENES[case]
    with pytest.raises(SceneError, match=expect):
        make().validate()


@pytest.mark.parametrize("flag, value, expect", [
    ("--width", "-5", "--width: must lie in"), ("--width", "0", "--width: must lie in"),
    ("--height", "", "expected an integer"), ("--threads", "-2", "--threads: must lie in"),
    ("--spp", "0", "--spp: must lie in"), ("--error", "nan", "--error: must be a finite number")])
def test_core_cli_arguments_are_clear_errors(scene_file, tmp_path, flag, value, expect):
    proc = core_cli(*_render_args(scene_file, tmp_path / "o.exr")[:-2], flag, value, timeout=60)
    assert proc.returncode == 2 and expect in proc.stderr and "Traceback" not in proc.stderr, proc.stderr


def test_resolution_beyond_memory_is_refused_before_rendering(scene_file, tmp_path):
    proc = core_cli(*_render_args(scene_file, tmp_path / "o.exr", "--width", "16384", "--height", "16384"),
                    timeout=60)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert "not enough memory" in proc.stderr and "16384x16384" in proc.stderr
    assert not (tmp_path / "o.exr").exists()


def test_address_space_limit_is_a_clear_error_not_a_crash(tmp_path):
    """Under `ulimit -v` Embree would die in its scene build (a segfault):
    the BVH estimate refuses first, with a message."""
    from lightcuts_core import memory
    from lightcuts_core.raytrace import Tracer  # noqa: F401  (the imports' memory counted)
    code = ("import resource, sys\n"
            "from lightcuts_core import testscenes, memory\n"
            "from lightcuts_core.render import Renderer\n"
            "scene = testscenes.tiny_scene(8, 6)\n"
            "resource.setrlimit(resource.RLIMIT_AS, (memory._vm_size() + (200 << 20),) * 2)\n"
            "try:\n"
            "    Renderer(scene, threads=2)\n"
            "except memory.NotEnoughMemory as exc:\n"
            "    print('refused:', exc); sys.exit(3)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 3, (proc.returncode, proc.stdout, proc.stderr)
    assert "address space" in proc.stdout and "ulimit -v" in proc.stdout


def test_failed_scene_save_keeps_the_previous_file(scene_file, monkeypatch):
    """save_scene writes a temporary file and renames it into place: a write
    that fails half-way leaves the previous scene file loadable and no
    temporary file behind (it wrote in place before)."""
    from lightcuts_core.scene import load_scene, save_scene
    before = open(scene_file, "rb").read()

    def half_written(f, **arrays):
        f.write(b"PK\x03\x04 partial")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(np, "savez_compressed", half_written)
    with pytest.raises(OSError):
        save_scene(scene_file, testscenes.tiny_scene(32, 24))
    monkeypatch.undo()
    assert open(scene_file, "rb").read() == before
    assert load_scene(scene_file).width == 24
    assert _leftovers(os.path.dirname(scene_file)) == []


def test_read_exr_reads_every_part_of_a_multi_part_file(tmp_path):
    """Blender's multilayer EXR is one part per pass: each part's channels
    hold that part's pixels (they all read the first part's before)."""
    import OpenImageIO as oiio
    from lightcuts_core.output import read_exr
    path = str(tmp_path / "parts.exr")
    planes = {"ViewLayer.Combined": 1.0, "ViewLayer.Combined_warm": 2.0, "ViewLayer.Combined_cool": 3.0}
    specs = []
    for name in planes:
        spec = oiio.ImageSpec(5, 4, 3, oiio.FLOAT)
        spec.channelnames = tuple(f"{name}.{c}" for c in "RGB")
        spec.attribute("name", name)
        specs.append(spec)
    out = oiio.ImageOutput.create(path)
    assert out.open(path, specs), oiio.geterror()
    for i, value in enumerate(planes.values()):
        if i:
            assert out.open(path, specs[i], "AppendSubimage"), out.geterror()
        out.write_image(np.full((4, 5, 3), value, np.float32))
    out.close()
    channels = read_exr(path)
    for name, value in planes.items():
        for c in "RGB":
            np.testing.assert_array_equal(channels[f"{name}.{c}"], value, err_msg=f"{name}.{c}")
