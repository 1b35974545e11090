"""lightcuts-render: renders frames of a .blend into EXR + PNG with a summary
line per frame, and refuses to fall back to another engine."""

import os
import subprocess
import sys

import bpy
import pytest

from blender_scenes import basic_scene

pytest.importorskip("lightcuts_core.render")


def cli_command():
    exe = os.path.join(os.path.dirname(sys.executable), "lightcuts-render")
    if os.path.exists(exe):
        return [exe]
    return [sys.executable, "-c", "import sys; from lightcuts_addon.cli import main; sys.exit(main())"]


@pytest.fixture
def blend_file(empty_scene, tmp_path):
    scene = empty_scene
    scene.render.engine = 'BLENDER_EEVEE'  # the tool must switch it
    _, box = basic_scene(scene)
    box.keyframe_insert("location", frame=1)
    box.location.x = 1.5
    box.keyframe_insert("location", frame=2)
    path = tmp_path / "anim.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    return path


def test_renders_frames_to_exr_and_png(blend_file, tmp_path):
    out = tmp_path / "out"
    proc = subprocess.run(cli_command() + [str(blend_file), "-o", str(out), "--frames", "1-2",
                                           "--error", "0.05", "--max-cut", "50"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = [l for l in proc.stdout.splitlines() if l.startswith("frame ")]
    assert len(lines) == 2, proc.stdout
    for frame, line in zip((1, 2), lines):
        assert line.startswith(f"frame {frame}: 1 lights | avg cut")
        exr, png = out / f"anim_{frame:04d}.exr", out / f"anim_{frame:04d}.png"
        assert str(exr) in line and str(png) in line
        assert exr.stat().st_size > 0 and png.stat().st_size > 0
    oiio = pytest.importorskip("OpenImageIO")
    inp = oiio.ImageInput.open(str(out / "anim_0001.exr"))
    names = []
    sub = 0
    while inp.seek_subimage(sub, 0):
        names += list(inp.spec().channelnames)
        sub += 1
    inp.close()
    for chan in ("Combined.R", "Cut Size.X", "Shadow Rays.X", "Error Bound.X", "Direct.G"):
        assert any(n.endswith(chan) for n in names), names
    png = oiio.ImageInput.open(str(out / "anim_0002.png"))
    assert (png.spec().width, png.spec().height) == (48, 36)
    png.close()


def test_indirect_flags(blend_file, tmp_path):
    out = tmp_path / "gi"
    proc = subprocess.run(cli_command() + [str(blend_file), "-o", str(out), "--indirect", "on",
                                           "--vpl-budget", "300", "--bounces", "1", "--error", "0.05"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    line = next(l for l in proc.stdout.splitlines() if l.startswith("frame "))
    assert line.startswith("frame 1: 1 lights + ") and "VPLs (clamp" in line, line


def test_frame_parsing():
    from lightcuts_addon.cli import parse_frames
    assert parse_frames("1-3") == [1, 2, 3]
    assert parse_frames("5") == [5]
    assert parse_frames("1,4-5,4") == [1, 4, 5]
    assert parse_frames("-2--1") == [-2, -1]
    with pytest.raises(ValueError):
        parse_frames("3-1")


def test_refuses_without_the_engine(addon, empty_scene):
    from lightcuts_addon.cli import CliError, _select_engine
    scene = empty_scene
    scene.render.engine = 'BLENDER_EEVEE'
    addon.unregister()
    try:
        with pytest.raises(CliError, match="not available"):
            _select_engine(scene)
        assert scene.render.engine != 'LIGHTCUTS'
    finally:
        addon.register()
    _select_engine(scene)
    assert scene.render.engine == 'LIGHTCUTS'


def test_missing_file_is_an_error(tmp_path):
    proc = subprocess.run(cli_command() + [str(tmp_path / "nope.blend"), "-o", str(tmp_path)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "no such file" in proc.stderr


def test_adaptive_grid_flag_parses():
    from lightcuts_addon.cli import build_parser
    parser = build_parser()
    assert parser.parse_args(["x.blend", "-o", "out"]).adaptive_grid is None        # the file's setting
    assert parser.parse_args(["x.blend", "-o", "out", "--adaptive-grid", "off"]).adaptive_grid == "off"
    with pytest.raises(SystemExit):
        parser.parse_args(["x.blend", "-o", "out", "--adaptive-grid", "maybe"])
    assert parser.parse_args(["x.blend", "-o", "out", "--error-floor", "0.05"]).error_floor == 0.05
    assert parser.parse_args(["x.blend", "-o", "out"]).error_floor is None


# (setting, the core CLI's option, lightcuts-render's option): both read the
# setting's range from RenderSettings (settings.argument_type)
SHARED_OPTIONS = [("error", "--error", "--error"), ("max_cut", "--max-cut", "--max-cut"),
                  ("spp", "--spp", "--spp"), ("threads", "--threads", "--threads"),
                  ("error_floor", "--error-floor", "--error-floor"), ("vpl_count", "--vpls", "--vpl-budget"),
                  ("indirect_bounces", "--bounces", "--bounces")]


def _out_of_range(setting):
    """Values of `setting` outside its RenderSettings range (and not numbers)."""
    from lightcuts_core.settings import RenderSettings
    lo, hi = RenderSettings.limits(setting)
    bad = ["x"]
    if lo is not None:
        bad.append(str(lo - 1))
    if hi is not None:
        bad.append(str(hi + 1))
    if isinstance(RenderSettings.default(setting), float):
        bad += ["nan", "inf"]
    return bad


def _refusal(parse, option, value, capsys):
    with pytest.raises(SystemExit) as exc:
        parse(option, value)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    line = [ln for ln in err.splitlines() if "error:" in ln]
    assert line and "Traceback" not in err, err
    return line[-1].split(f"argument {option}: ", 1)[1]


@pytest.mark.parametrize("setting, core_option, addon_option", SHARED_OPTIONS)
def test_both_command_lines_refuse_a_setting_out_of_its_range_alike(setting, core_option, addon_option, capsys):
    from lightcuts_addon.cli import build_parser
    from lightcuts_core import cli as core_cli
    from lightcuts_core.settings import RenderSettings, parse_setting

    def core(option, value):
        core_cli.main(["render", "scene.npz", "-o", "out.exr", f"{option}={value}"])

    def addon(option, value):
        build_parser().parse_args(["x.blend", "-o", "out", f"{option}={value}"])

    lo, hi = RenderSettings.limits(setting)
    for value in _out_of_range(setting):
        with pytest.raises(ValueError) as expected:
            parse_setting(setting, value)
        core_says = _refusal(core, core_option, value, capsys)
        assert core_says == _refusal(addon, addon_option, value, capsys) == str(expected.value), value
        if value not in ("x", "nan", "inf") and lo is not None and hi is not None:
            assert f"[{lo:g}, {hi:g}]" in core_says if isinstance(lo, float) else f"[{lo}, {hi}]" in core_says
    # a value inside the range is taken by both, as the same number
    inside = lo if lo is not None else RenderSettings.default(setting)
    got = build_parser().parse_args(["x.blend", "-o", "out", f"{addon_option}={inside}"])
    assert getattr(got, addon_option[2:].replace("-", "_")) == parse_setting(setting, str(inside))
