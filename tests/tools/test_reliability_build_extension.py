"""tools/build_extension.py keeps what the user had: the zips are built in a
temporary folder inside dist/, validated, then renamed into place, so a
failed build or validation leaves the previous zips byte-identical; a
damaged cached wheel is downloaded again, not shipped.

Blender's extension tool is stood in for (run_ext): the real build needs
the embreex wheels of four platforms (tests/addon/test_extension_install.py
runs it)."""

import importlib.util
import os
import zipfile

import pytest

ROOT = os.path.normpath(os.path.join(os.path.dirname(__file__), "..", ".."))


@pytest.fixture
def bx(monkeypatch, tmp_path):
    spec = importlib.util.spec_from_file_location("build_extension_under_test",
                                                  os.path.join(ROOT, "tools", "build_extension.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    monkeypatch.setattr(mod, "find_blender_ext", lambda: "blender_ext.py")
    monkeypatch.setattr(mod, "stage", lambda manifest, offline: str(tmp_path / "staging"))
    return mod


def _zip(path, text):
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("blender_manifest.toml", text)


def _fake_ext(fail_at):
    """run_ext that writes the four platforms' zips into --output-dir (the
    first half of the last one when fail_at == "build", then fails) and
    fails the validation of the windows zip when fail_at == "validate"."""
    def run_ext(_tool, cmd, *args):
        if cmd == "validate":
            if fail_at == "validate" and args[0].endswith("windows_x64.zip"):
                raise SystemExit("error: validate failed (1):\nbad zip")
            return "ok"
        out = args[args.index("--output-dir") + 1]
        for i, plat in enumerate(("linux_x64", "windows_x64", "macos_arm64", "macos_x64")):
            path = os.path.join(out, f"lightcuts-{VERSION}-{plat}.zip")
            _zip(path, f"new {plat}")
            if fail_at == "build" and i == 3:
                open(path, "r+b").truncate(os.path.getsize(path) // 2)
                raise SystemExit("error: build failed (1):\nNo space left on device")
        return "built"
    return run_ext


VERSION = None


@pytest.fixture
def dist(bx, tmp_path):
    global VERSION
    VERSION = bx.read_manifest()["version"]
    d = tmp_path / "dist"
    d.mkdir()
    for plat in ("linux_x64", "windows_x64", "macos_arm64", "macos_x64"):
        _zip(d / f"lightcuts-{VERSION}-{plat}.zip", f"old {plat}")
    return d


def _contents(folder):
    return {n: (folder / n).read_bytes() for n in sorted(os.listdir(folder))}


@pytest.mark.parametrize("fail_at", ["build", "validate"])
def test_a_failed_build_leaves_the_previous_zips(bx, dist, monkeypatch, fail_at):
    assert bx.read_manifest()["id"] == "lightcuts"
    before = _contents(dist)
    monkeypatch.setattr(bx, "run_ext", _fake_ext(fail_at))
    with pytest.raises(SystemExit):
        bx.build(out_dir=str(dist))
    assert _contents(dist) == before          # the same names and bytes: no temporary folder left


def test_a_build_replaces_the_zips_it_made_and_keeps_the_others(bx, dist, monkeypatch):
    monkeypatch.setattr(bx, "run_ext", _fake_ext(None))
    zips = bx.build(platforms=["linux-x64"], out_dir=str(dist))
    assert [os.path.basename(z) for z in zips] == [f"lightcuts-{VERSION}-linux_x64.zip"]
    assert sorted(os.listdir(dist)) == sorted(f"lightcuts-{VERSION}-{p}.zip" for p in
                                              ("linux_x64", "windows_x64", "macos_arm64", "macos_x64"))
    read = lambda p: zipfile.ZipFile(dist / f"lightcuts-{VERSION}-{p}.zip").read("blender_manifest.toml")
    assert read("linux_x64") == b"new linux_x64" and read("windows_x64") == b"old windows_x64"


@pytest.mark.parametrize("damage", ["truncated", "garbage", "crc"])
def test_a_damaged_cached_wheel_is_downloaded_again(bx, tmp_path, monkeypatch, capsys, damage):
    name = "embreex-4.4.0.post1-cp311-cp311-win_amd64.whl"
    cache = tmp_path / "wheels"
    cache.mkdir()
    path = cache / name
    _zip(path, "x" * 5000)
    if damage == "truncated":
        open(path, "r+b").truncate(os.path.getsize(path) // 2)
    elif damage == "garbage":
        path.write_bytes(os.urandom(3000))
    else:                                      # a byte of the stored member flipped: its CRC fails
        raw = bytearray(path.read_bytes())
        at = raw.find(b"xxxx")
        raw[at] ^= 0x01
        path.write_bytes(bytes(raw))
    monkeypatch.setattr(bx, "WHEEL_CACHE", str(cache))
    downloads = []

    def pip(cmd, check):
        downloads.append(cmd)
        _zip(cache / name, "a good wheel")
    monkeypatch.setattr(bx.subprocess, "run", pip)
    got = bx.fetch_wheel(name, offline=False)
    assert len(downloads) == 1 and bx.wheel_damage(got) is None
    assert zipfile.ZipFile(got).read("blender_manifest.toml") == b"a good wheel"
    out = capsys.readouterr().out
    assert "damaged" in out and str(path) in out


def test_a_good_cached_wheel_is_used_as_it_is(bx, tmp_path, monkeypatch):
    name = "embreex-4.4.0.post1-cp311-cp311-win_amd64.whl"
    cache = tmp_path / "wheels"
    cache.mkdir()
    _zip(cache / name, "cached")
    monkeypatch.setattr(bx, "WHEEL_CACHE", str(cache))
    monkeypatch.setattr(bx.subprocess, "run", lambda *a, **k: pytest.fail("downloaded a good cached wheel"))
    assert bx.fetch_wheel(name, offline=True) == str(cache / name)
