"""Reliability probes (issue 14): damaged inputs and a hostile environment,
each run as a user would (the core's CLI, ``lightcuts-render``, the API in a
subprocess), each outcome classified:

- clear:      refused or handled with a message, the right exit code, no traceback
- traceback:  a Python traceback reached the user
- crash:      the process died from a signal (segfault, abort)
- hang:       no answer within the probe's timeout
- data loss:  a previous output damaged, a partial file under a final name, or
              success reported (exit 0) for a failed write
- silent:     a wrong or incomplete result without a word (cache poisoning, a
              silently black image, a batch that goes on after Ctrl-C)

    python tools/reliability_probes.py [--skip-heavy]

prints one line per probe and the counts. Run against another tree with
PYTHONPATH pointing at a folder holding ``lightcuts_core`` and
``lightcuts_addon`` (the add-on's folder), e.g. an old commit's checkout.
--skip-heavy leaves out the probes that, without the fixes, allocate tens
of GiB (16384^2) or need 30+ s.
"""

from __future__ import annotations

import argparse
import io
import os
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import zipfile

import numpy as np

PY = sys.executable
BIN = os.path.dirname(PY)
RENDER = [os.path.join(BIN, "lightcuts-render")] if os.path.exists(os.path.join(BIN, "lightcuts-render")) \
    else [PY, "-c", "import sys; from lightcuts_addon.cli import main; sys.exit(main())"]

BLEND_SCRIPT = """
import bpy, sys
bpy.ops.wm.read_factory_settings(use_empty=True)
sc = bpy.context.scene
sc.render.resolution_x, sc.render.resolution_y, sc.render.resolution_percentage = 48, 36, 100
bpy.ops.mesh.primitive_plane_add(size=10)
bpy.ops.mesh.primitive_cube_add(location=(0, 0, 1))
cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
sc.collection.objects.link(cam); sc.camera = cam
cam.location = (0, -8, 4); cam.rotation_euler = (1.1, 0, 0)
l = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "POINT"))
l.data.energy = 1000; l.location = (1, -2, 4); sc.collection.objects.link(l)
if len(sys.argv) > 2 and sys.argv[2] == "nan":
    b = bpy.data.objects.new("BrokenLamp", bpy.data.lights.new("BrokenLamp", "AREA"))
    b.location = (float("nan"), 0, 3); sc.collection.objects.link(b)
bpy.ops.wm.save_as_mainfile(filepath=sys.argv[1])
"""


def run(cmd, timeout=300, fsize=None, vmem=None, env=None, **kw):
    def limits():
        if fsize is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))
        if vmem is not None:
            resource.setrlimit(resource.RLIMIT_AS, (vmem, vmem))
    try:
        return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, preexec_fn=limits,
                              env=env, **kw)
    except subprocess.TimeoutExpired:
        return None


def classify(proc, ok_code=None, want=None, expect_fail=True):
    """The category of a finished command: hang / crash / traceback, else
    clear when it failed with a message (or did what ok_code says)."""
    if proc is None:
        return "hang", "timeout"
    if proc.returncode < 0:
        return "crash", f"signal {-proc.returncode}"
    text = proc.stdout + proc.stderr
    if "Traceback" in text:
        last = [l for l in proc.stderr.splitlines() if l.strip()][-1:] or [""]
        return "traceback", last[0][:120]
    if expect_fail and proc.returncode == 0:
        return "silent", "exit 0"
    if want is not None and want not in text:
        return "silent", f"exit {proc.returncode}, no message {want!r}"
    msg = [l for l in proc.stderr.splitlines() if l.strip()][-1:] or [""]
    return "clear", f"exit {proc.returncode}: {msg[0][:110]}"


class Probes:
    def __init__(self, tmp, skip_heavy):
        self.tmp = tmp
        self.skip_heavy = skip_heavy
        self.rows = []
        from lightcuts_core import testscenes
        from lightcuts_core.scene import save_scene
        self.scene = os.path.join(tmp, "tiny.npz")
        save_scene(self.scene, testscenes.tiny_scene(24, 18))
        self.env = dict(os.environ, LIGHTCUTS_CACHE_DIR=os.path.join(tmp, "cache"))
        self.blend = os.path.join(tmp, "probe.blend")
        self.blend_nan = os.path.join(tmp, "probe_nan.blend")
        for path, extra in ((self.blend, ""), (self.blend_nan, "nan")):
            r = run([PY, "-c", BLEND_SCRIPT, path, extra], timeout=300)
            assert r is not None and r.returncode == 0, r and r.stderr

    def add(self, name, category, detail):
        self.rows.append((name, category, detail))
        print(f"{category:10s} {name:44s} {detail}", flush=True)

    def core(self, *args, **kw):
        return run([PY, "-m", "lightcuts_core", "render", *args], env=self.env, **kw)

    def core_args(self, out, *extra):
        return [self.scene, "-o", out, "--quiet", "--no-visibility-grid", "--no-processes", "--threads", "1",
                *extra]

    def fresh(self, name):
        d = os.path.join(self.tmp, name)
        shutil.rmtree(d, ignore_errors=True)
        os.makedirs(d)
        return d

    # -- outputs -------------------------------------------------------------
    def outputs(self):
        d = self.fresh("disk")
        out = os.path.join(d, "img.exr")
        self.core(*self.core_args(out))
        before = open(out, "rb").read(), open(out[:-4] + ".png", "rb").read()
        p = self.core(*self.core_args(out, "--width", "160", "--height", "120"), fsize=8000)
        after = open(out, "rb").read() if os.path.exists(out) else b"", \
            open(out[:-4] + ".png", "rb").read() if os.path.exists(out[:-4] + ".png") else b""
        cat, detail = classify(p)
        if after != before or cat == "silent":
            cat, detail = "data loss", f"previous EXR/PNG changed ({detail})"
        self.add("core CLI: disk full during the write", cat, detail)
        for name, out, want in (
                ("core CLI: -o an existing folder", self._mkdir("isdir.exr"), "folder"),
                ("core CLI: -o unknown extension .jpeg", os.path.join(self.tmp, "x.jpeg"), "extension"),
                ("core CLI: -o in an unwritable folder", "/proc/self/x.exr", "cannot write"),
                ("core CLI: -o under a file", os.path.join(self._file("afile"), "x.exr"), "folder")):
            t0 = time.monotonic()
            p = self.core(*self.core_args(out, "--width", "1200", "--height", "900"), timeout=600)
            cat, detail = classify(p, want=want)
            if cat == "clear" and time.monotonic() - t0 > 20:
                detail += " (only after the render)"
            self.add(name, cat, detail)
        if not self.skip_heavy:
            d = self.fresh("cli_disk")
            first = run(RENDER + [self.blend, "-o", d, "--threads", "1", "--visibility-grid", "off"])
            exr = os.path.join(d, "probe_0001.exr")
            before = open(exr, "rb").read() if first and first.returncode == 0 else None
            p = run(RENDER + [self.blend, "-o", d, "--threads", "1", "--visibility-grid", "off",
                              "--resolution-percentage", "800"], fsize=60_000)
            cat, detail = classify(p, want="cannot write")
            if before is None or not os.path.exists(exr) or open(exr, "rb").read() != before or (p and p.returncode == 0):
                cat, detail = "data loss", f"exit {p and p.returncode}, previous EXR replaced or removed"
            self.add("lightcuts-render: disk full during the write", cat, detail)
        p = run(RENDER + [self.blend, "-o", self._file("outfile")], timeout=300)
        self.add("lightcuts-render: -o an existing file", *classify(p))

    def _mkdir(self, name):
        path = os.path.join(self.tmp, name)
        os.makedirs(path, exist_ok=True)
        return path

    def _file(self, name):
        path = os.path.join(self.tmp, name)
        open(path, "w").write("x")
        return path

    # -- caches --------------------------------------------------------------
    def caches(self):
        code = ("import os, sys, numpy as np\n"
                "from lightcuts_core import testscenes\n"
                "from lightcuts_core.render import render, RenderSettings\n"
                "scene = testscenes.partition_room(200, width=16, height=12)\n"
                "s = RenderSettings(threads=1, processes=False, visibility_cache_dir=sys.argv[1])\n"
                "r = render(scene, s)\n"
                "np.save(sys.argv[2], r.radiance)\n"
                "print('WARN' if r.warnings else 'OK', r.warnings)\n")
        damages = {
            "zlib bit flip": self._flip_marks,
            "too few mark rows (same key)": lambda p: self._resave(p, few=True),
            "marks altered (silently wrong)": lambda p: self._resave(p, few=False),
            "truncated entry": lambda p: open(p, "r+b").truncate(os.path.getsize(p) // 2),
        }
        for name, damage in damages.items():
            d = self.fresh("cache_" + name.split()[0])
            ref = os.path.join(d, "ref.npy")
            run([PY, "-c", code, d, ref])
            (entry,) = [os.path.join(d, n) for n in os.listdir(d) if n.startswith("visgrid-")]
            damage(entry)
            got = os.path.join(d, "got.npy")
            p = run([PY, "-c", code, d, got])
            cat, detail = classify(p, expect_fail=False)
            if cat == "clear":
                same = np.array_equal(np.load(ref), np.load(got))
                warned = p.stdout.startswith("WARN")
                cat = "clear" if same and warned else "silent"
                detail = f"image {'right' if same else 'WRONG'}, {'a warning' if warned else 'no warning'}"
            self.add(f"cache: {name}", cat, detail)
        p = run([PY, "-c", code, "/proc/self/lc-cache", os.path.join(self.tmp, "x.npy")])
        cat, detail = classify(p, expect_fail=False)
        if cat == "clear" and not p.stdout.startswith("WARN"):
            cat, detail = "silent", "nothing saved, no warning"
        self.add("cache: unwritable cache folder", cat, detail)

    def _flip_marks(self, path):
        raw = bytearray(open(path, "rb").read())
        start = raw.find(b"marks_packed.npy")
        for k in range(start + 200, min(start + 260, len(raw) - 100)):
            raw[k] ^= 0x5A
        open(path, "wb").write(bytes(raw))

    def _resave(self, path, few):
        with np.load(path) as npz:
            data = {k: npz[k] for k in npz.files}
        if few:
            data["marks_packed"] = data["marks_packed"][:3]
        else:
            data["marks_packed"] = np.full_like(data["marks_packed"], 0xFF)
        np.savez_compressed(path, **data)

    # -- interrupts and the pool ---------------------------------------------
    def interrupts(self):
        for sig, code in ((signal.SIGINT, 130), (signal.SIGTERM, 143)):
            d = self.fresh(f"sig{int(sig)}")
            proc = subprocess.Popen(RENDER + [self.blend, "-o", d, "--frames", "1-3", "--threads", "2",
                                              "--processes", "on", "--visibility-grid", "off",
                                              "--resolution-percentage", "800", "--spp", "8"],
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                    start_new_session=True)
            for line in proc.stdout:
                if line.startswith("frame "):
                    break
            time.sleep(1.0)
            if sig == signal.SIGINT:
                os.killpg(proc.pid, sig)  # a terminal's Ctrl-C reaches the group
            else:
                proc.send_signal(sig)
            try:
                out, err = proc.communicate(timeout=180)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                self.add(f"lightcuts-render: {sig.name} in a 3-frame batch", "hang", "")
                continue
            names = sorted(os.listdir(d))
            tracebacks = err.count("Traceback")
            went_on = any(l.startswith("frame 3") for l in out.splitlines())
            partial = [n for n in names if n.startswith("probe_0002") or n.startswith("probe_0003")]
            if proc.returncode < 0 and sig == signal.SIGTERM and not partial:
                cat = "clear" if not went_on else "silent"
            elif tracebacks:
                cat = "traceback"
            elif partial:
                cat = "data loss"
            elif went_on or proc.returncode != code:
                cat = "silent"
            else:
                cat = "clear"
            self.add(f"lightcuts-render: {sig.name} in a 3-frame batch", cat,
                     f"exit {proc.returncode}, {tracebacks} tracebacks, files {names}")
        code = ("import numpy as np\n"
                "from lightcuts_core import testscenes\n"
                "from lightcuts_core.render import Renderer, RenderSettings\n"
                "s = RenderSettings(threads=2, processes=True, tile_size=8, visibility_grid=False)\n"
                "def fail(f, t): raise ValueError('boom')\n"
                "try:\n"
                "    Renderer(testscenes.room_with_point_lights(400, 48, 36), threads=2).render(s, progress=fail)\n"
                "except ValueError:\n"
                "    pass\n"
                "small = testscenes.room_with_point_lights(400, 24, 18)\n"
                "a = Renderer(small, threads=2).render(s)\n"
                "b = Renderer(small, threads=1).render(RenderSettings(threads=1, tile_size=8, visibility_grid=False))\n"
                "assert np.array_equal(a.radiance, b.radiance), 'different image'\n"
                "print('next render fine')\n")
        p = run([PY, "-c", code])
        self.add("pool: next render after a non-WorkerError", *classify(p, expect_fail=False, want="next render fine"))

    # -- bad input -------------------------------------------------------------
    def bad_files(self):
        def member_header(shape):
            buf = io.BytesIO()
            np.lib.format.write_array_header_1_0(buf, {"descr": "<f4", "fortran_order": False, "shape": shape})
            return buf.getvalue() + b"\0" * 4096

        def npy(array):
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.asarray(array), allow_pickle=True)
            return buf.getvalue()

        def rewrite(path, name, data):
            with zipfile.ZipFile(path) as zf:
                members = {i.filename: zf.read(i) for i in zf.infolist()}
            members[name] = data
            with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
                for k, v in members.items():
                    zf.writestr(k, v)

        def flip(path):
            raw = bytearray(open(path, "rb").read())
            for k in range(len(raw) // 3, len(raw) // 3 + 16):
                raw[k] ^= 0xFF
            open(path, "wb").write(bytes(raw))

        cases = {
            "loader: header claims 1.8e9 floats": lambda p: rewrite(p, "tri_vertices.npy",
                                                                    member_header((200_000_000, 3, 3))),
            "loader: truncated file": lambda p: open(p, "r+b").truncate(os.path.getsize(p) // 2),
            "loader: empty file": lambda p: open(p, "wb").close(),
            "loader: bit-flipped file": flip,
            "loader: object array": lambda p: rewrite(p, "tri_material.npy", npy(np.array([0, 1, 2, 0, 1, 2], object))),
            "loader: array-valued width": lambda p: rewrite(p, "width.npy", npy(np.array([24, 24]))),
            "loader: array-valued version": lambda p: rewrite(p, "version.npy", npy(np.array([1, 1]))),
        }
        for name, damage in cases.items():
            path = os.path.join(self.tmp, "bad.npz")
            shutil.copy(self.scene, path)
            damage(path)
            out = os.path.join(self.tmp, "bad.exr")
            p = self.core(path, "-o", out, "--quiet", "--no-visibility-grid", vmem=3 << 30)
            self.add(name, *classify(p))
        from lightcuts_core import testscenes
        from lightcuts_core.scene import save_scene
        import dataclasses
        base = testscenes.tiny_scene(24, 18)
        v = base.tri_vertices.copy()
        v[0, 0, 0] = 3e38
        cases = {
            "scene: a vertex at 3e38": dict(tri_vertices=v),
            "scene: all triangles degenerate": dict(tri_vertices=np.zeros_like(v)),
            "scene: clip_start > clip_end": dict(clip_start=10.0, clip_end=1.0),
            "scene: a light at 1e30": dict(omni_position=np.float32([[1e30, 0, 0]])),
        }
        for name, change in cases.items():
            path = os.path.join(self.tmp, "odd.npz")
            scene = dataclasses.replace(base, **change)
            try:
                save_scene(path, scene)   # (validates: a refusal here is the clear error)
            except Exception as exc:
                self.add(name, "clear", f"refused when saved: {str(exc)[:100]}")
                continue
            p = self.core(*self.core_args(os.path.join(self.tmp, "odd.exr"))[0:0], path, "-o",
                          os.path.join(self.tmp, "odd.exr"), "--quiet", "--no-visibility-grid", "--threads", "1",
                          "--no-processes")
            self.add(name, *classify(p))
        if not self.skip_heavy:
            p = self.core(*self.core_args(os.path.join(self.tmp, "big.exr"), "--width", "16384", "--height",
                                          "16384"), timeout=120, vmem=8 << 30)
            self.add("scene: 16384x16384", *classify(p, want="memory"))
        for flags in (["--width", "-5"], ["--width", "0"], ["--threads", "-2"], ["--width", ""]):
            p = self.core(*self.core_args(os.path.join(self.tmp, "w.exr"))[:-2], *flags, timeout=120)
            self.add("core CLI: " + " ".join(flags or ["''"]), *classify(p))
        for flags in (["--frames", "2000000"], ["--frames", "1-100000000"], ["--frames", ""],
                      ["--threads", "-2"], ["--width", "-5"]):
            p = run(RENDER + [self.blend, "-o", os.path.join(self.tmp, "fr"), *flags], timeout=300, vmem=6 << 30)
            self.add("lightcuts-render: " + " ".join(repr(f) if not f else f for f in flags), *classify(p))
        p = run(RENDER + [self.blend_nan, "-o", os.path.join(self.tmp, "nan")], timeout=300)
        text = (p.stdout + p.stderr) if p else ""
        cat, detail = classify(p, expect_fail=False)
        if cat == "clear":
            named = "BrokenLamp" in text
            cat = "clear" if named else "silent"
            detail = "the message names BrokenLamp" if named else "not named: " + \
                next((l for l in text.splitlines() if "oriented_position" in l), "?")[:100]
        self.add("add-on: NaN light location", cat, detail)

    def low_memory(self):
        p = self.core(*self.core_args(os.path.join(self.tmp, "lowmem.exr"), "--width", "320", "--height", "240"),
                      vmem=700 << 20, timeout=300)
        self.add("core CLI: ulimit -v 700 MB", *classify(p, expect_fail=False))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--skip-heavy", action="store_true")
    args = ap.parse_args()
    import lightcuts_core
    print("lightcuts_core from", os.path.dirname(lightcuts_core.__file__))
    tmp = tempfile.mkdtemp(prefix="lightcuts-probes-")
    probes = Probes(tmp, args.skip_heavy)
    for part in (probes.outputs, probes.caches, probes.interrupts, probes.bad_files, probes.low_memory):
        try:
            part()
        except Exception as exc:  # a probe harness failure, reported, the rest goes on
            probes.add(part.__name__, "harness", f"{type(exc).__name__}: {exc}")
    counts = {}
    for _, cat, _ in probes.rows:
        counts[cat] = counts.get(cat, 0) + 1
    print(f"{len(probes.rows)} probes: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
