"""The Blender version matrix: the add-on's smoke test on each bpy module
the manifest promises (``make test-matrix``; not part of ``make test``).

    python3 tools/test_matrix.py [--versions 4.2,4.5,5.0,5.x] [--timeout 900]
                                 [--exit-timeout 60] [--no-install]

For each version: a virtual environment of its own (``.venv-bpy-4.2/`` ...,
ignored by git) with that bpy module, the numpy it pins (1.26.4 with CPython
3.11 for 4.2-5.0, numpy 2.x with CPython 3.13 for 5.1+), embreex and
OpenImageIO as pyproject.toml pins them and this tree installed editable
(``pip install`` runs only when the requirements changed). Then
tools/matrix_smoke.py registers the add-on, builds a plane, a point light
and a camera, renders through the engine (``bpy.ops.render.render``), and
``lightcuts-render smoke.blend -o DIR`` renders the saved file. Checks, one
line per version with the seconds each took::

    4.2 (bpy 4.2.23, Python 3.11): register ok, engine-render ok, ...

- register, engine-render, engine-passes: in the smoke script;
- engine-exit: the smoke process exits with status 0 within --exit-timeout
  seconds of its last line (bpy 4.2 / 4.5 crash or hang at exit while a
  RenderEngine is registered; the script unregisters first, as the CLI does);
- cli-render, cli-passes: lightcuts-render's status and its EXR's passes;
- cli-exit: lightcuts-render exits within --exit-timeout of its last frame.

Exit status 0 only if every check of every version passed.
"""

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SMOKE = os.path.join(ROOT, "tools", "matrix_smoke.py")
DEPS = ["embreex==4.4.0.post1", "openimageio==3.0.21.0"]  # as pyproject.toml pins them

# label -> (CPython, requirements)
VERSIONS = {
    "4.2": ("3.11", ["bpy==4.2.23", "numpy==1.26.4"] + DEPS),
    "4.5": ("3.11", ["bpy==4.5.18", "numpy==1.26.4"] + DEPS),
    "5.0": ("3.11", ["bpy==5.0.1", "numpy==1.26.4"] + DEPS),
    "5.x": ("3.13", ["bpy==5.3.1"] + DEPS),  # the newest 5.x (2026-12); numpy as bpy allows (>=2.2,<3)
}


def find_python(version: str) -> str:
    exe = shutil.which(f"python{version}")
    if exe:
        try:
            subprocess.run([exe, "--version"], check=True, capture_output=True)
            return exe
        except (OSError, subprocess.CalledProcessError):
            pass  # (a pyenv shim for a version not selected)
    try:
        out = subprocess.run(["pyenv", "which", f"python{version}"], capture_output=True, text=True,
                             env=dict(os.environ, PYENV_VERSION=_pyenv_version(version)))
        if out.returncode == 0 and out.stdout.strip():
            return out.stdout.strip()
    except OSError:
        pass
    raise SystemExit(f"test-matrix: python{version} not found")


def _pyenv_version(version: str) -> str:
    try:
        out = subprocess.run(["pyenv", "versions", "--bare"], capture_output=True, text=True).stdout
    except OSError:
        return version
    found = [v for v in out.split() if v.startswith(version + ".")]
    return found[-1] if found else version


def ensure_venv(label: str, install: bool) -> str:
    python, reqs = VERSIONS[label]
    venv = os.path.join(ROOT, f".venv-bpy-{label}")
    py = os.path.join(venv, "bin", "python")
    stamp = os.path.join(venv, ".matrix-stamp")
    want = " ".join(reqs)
    if not install:
        return py
    if os.path.exists(stamp) and open(stamp).read() == want:
        return py
    if not os.path.exists(py):
        subprocess.run([find_python(python), "-m", "venv", venv], check=True)
    subprocess.run([py, "-m", "pip", "install", "--quiet", *reqs, "-e", ROOT], check=True)
    with open(stamp, "w") as f:
        f.write(want)
    return py


class Run:
    """A child process whose stdout is read line by line: the time of the
    last line matching `done` marks the end of its work, so a hang at exit
    is told apart from a slow render."""

    def __init__(self, cmd, done, timeout, exit_timeout):
        self.lines = []
        self.done_at = None
        start = time.monotonic()
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                cwd=ROOT, start_new_session=True)

        def read():
            for line in proc.stdout:
                self.lines.append(line.rstrip("\n"))
                if done(line):
                    self.done_at = time.monotonic()
        reader = threading.Thread(target=read, daemon=True)
        reader.start()
        self.hung = False
        while proc.poll() is None:
            now = time.monotonic()
            limit = self.done_at + exit_timeout if self.done_at is not None else start + timeout
            if now > limit:
                self.hung = True
                os.killpg(proc.pid, 9)
                proc.wait()
                break
            time.sleep(0.2)
        reader.join(5)
        self.returncode = proc.returncode
        self.seconds = time.monotonic() - start
        self.exit_seconds = (time.monotonic() - self.done_at) if self.done_at is not None else None

    def step(self, name):
        for line in self.lines:
            if line.startswith(f"SMOKE {name} "):
                return line.split(" ", 2)[2]
        return None

    def exit_check(self, exit_timeout):
        if self.hung and self.done_at is not None:
            return f"failed (hung > {exit_timeout:.0f} s after its last line)"
        if self.hung:
            return "failed (timed out before finishing)"
        if self.returncode < 0:
            import signal
            return f"failed ({signal.Signals(-self.returncode).name})"
        if self.returncode != 0:
            return f"failed (status {self.returncode})"
        return f"ok ({self.exit_seconds:.1f} s)" if self.exit_seconds is not None else "ok"


def smoke(label, py, timeout, exit_timeout):
    checks = []
    tmp = tempfile.mkdtemp(prefix=f"lightcuts-matrix-{label}-")
    t0 = time.monotonic()
    run = Run([py, SMOKE, "render", tmp], lambda l: l.startswith("SMOKE-DONE"), timeout, exit_timeout)
    blender = run.step("blender") or "?"
    for name in ("register", "engine-render", "engine-passes"):
        checks.append((name, run.step(name) or "failed (not reached)"))
    checks.append(("engine-exit", run.exit_check(exit_timeout)))
    log = ["--- smoke script ---"] + run.lines
    blend = os.path.join(tmp, "smoke.blend")
    if os.path.isfile(blend):
        cli = os.path.join(os.path.dirname(py), "lightcuts-render")
        out = os.path.join(tmp, "cli")
        crun = Run([cli, blend, "-o", out, "--error", "0.05"], lambda l: l.startswith("frame "),
                   timeout, exit_timeout)
        log += ["--- lightcuts-render ---"] + crun.lines
        exr = os.path.join(out, "smoke_0001.exr")
        if crun.done_at is not None and os.path.isfile(exr):
            checks.append(("cli-render", "ok"))
            p = subprocess.run([py, SMOKE, "passes", exr], capture_output=True, text=True, timeout=timeout)
            checks.append(("cli-passes", "ok" if p.returncode == 0 else p.stdout.strip() or p.stderr[-200:]))
        else:
            checks.append(("cli-render", "failed: " + (crun.lines[-1] if crun.lines else "no output")))
            checks.append(("cli-passes", "failed (no EXR)"))
        checks.append(("cli-exit", crun.exit_check(exit_timeout)))
    else:
        checks += [(n, "failed (no .blend)") for n in ("cli-render", "cli-passes", "cli-exit")]
    ok = all(v.startswith("ok") for _, v in checks)
    if ok:
        shutil.rmtree(tmp, ignore_errors=True)
    else:
        print("\n".join(log[-40:]), flush=True)
    vers = subprocess.run([py, "-c", "import sys; print('%d.%d' % sys.version_info[:2])"],
                          capture_output=True, text=True).stdout.strip()
    line = (f"{label} (bpy {blender}, Python {vers}): " + ", ".join(f"{n} {v}" for n, v in checks)
            + f"; {time.monotonic() - t0:.0f} s" + ("" if ok else f"; files in {tmp}"))
    return ok, line


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--versions", default=",".join(VERSIONS), help="comma-separated: " + ", ".join(VERSIONS))
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds for each process to finish its work")
    ap.add_argument("--exit-timeout", type=float, default=60.0,
                    help="seconds a process may take to exit after its last line")
    ap.add_argument("--no-install", action="store_true", help="use the existing environments as they are")
    args = ap.parse_args(argv)
    labels = [v.strip() for v in args.versions.split(",") if v.strip()]
    for label in labels:
        if label not in VERSIONS:
            ap.error(f"unknown version {label!r} (known: {', '.join(VERSIONS)})")
    results = []
    for label in labels:
        t0 = time.monotonic()
        try:
            py = ensure_venv(label, not args.no_install)
        except (subprocess.CalledProcessError, SystemExit) as exc:
            results.append((False, f"{label}: install failed ({exc}); {time.monotonic() - t0:.0f} s"))
            print(results[-1][1], flush=True)
            continue
        install = time.monotonic() - t0
        ok, line = smoke(label, py, args.timeout, args.exit_timeout)
        line += f" (+ {install:.0f} s install)"
        results.append((ok, line))
        print(line, flush=True)
    print("=== Blender version matrix ===")
    for _, line in results:
        print(line)
    return 0 if all(ok for ok, _ in results) else 1


if __name__ == "__main__":
    sys.exit(main())
