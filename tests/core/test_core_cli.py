"""The core command line: python -m lightcuts_core render SCENE.npz -o OUT.exr."""

import os

import pytest

from lightcuts_core import testscenes
from lightcuts_core.cli import main
from lightcuts_core.scene import save_scene


@pytest.fixture()
def scene_file(tmp_path):
    path = tmp_path / "tiny.npz"
    save_scene(str(path), testscenes.tiny_scene(24, 18))
    return str(path)


def _render(scene_file, tmp_path, *flags):
    out = tmp_path / "out.exr"
    code = main(["render", scene_file, "-o", str(out), "--quiet", "--no-visibility-grid", *flags])
    return code, out


def test_defaults_block_cuts_on(scene_file, tmp_path, capsys):
    code, out = _render(scene_file, tmp_path)
    assert code == 0 and out.exists() and os.path.exists(str(out)[:-4] + ".png")
    assert "cut mean" in capsys.readouterr().out


def test_lower_bounds_alone_switch_to_per_pixel_cuts(scene_file, tmp_path):
    code, out = _render(scene_file, tmp_path, "--lower-bounds")
    assert code == 0 and out.exists()


def test_lower_bounds_with_block_cuts_render_per_pixel_cuts_and_say_so(scene_file, tmp_path, capsys):
    """The one rule (settings.RenderSettings.resolve), as in the core and the add-on."""
    code, out = _render(scene_file, tmp_path, "--lower-bounds", "--block-cuts")
    assert code == 0 and out.exists()
    assert "warning: Coherent block cuts are off" in capsys.readouterr().err


def test_defaults_are_the_render_settings(monkeypatch):
    """The command line's defaults are RenderSettings' (settings.py)."""
    import argparse

    from lightcuts_core.settings import RenderSettings

    seen = {}
    real = argparse.ArgumentParser.parse_args

    def spy(self, args=None, namespace=None):  # the parsed defaults, then no render
        seen.update(vars(real(self, args, namespace)))
        return argparse.Namespace(command="none")
    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", spy)
    main(["render", "x.npz", "-o", "y.exr"])
    names = {"error": "error", "max_cut": "max_cut", "spp": "spp", "block_cuts": "block_cuts",
             "block_size": "block_size", "visibility_grid": "visibility_grid", "vpls": "vpl_count",
             "bounces": "indirect_bounces", "vpl_clamp": "vpl_clamp", "threads": "threads",
             "vpl_compensation": "vpl_compensation",
             "processes": "processes", "seed": "seed", "lower_bounds": "lower_bounds",
             "indirect": "indirect", "reference": "reference", "error_floor": "error_floor",
             "adaptive_grid": "visibility_grid_adaptive"}
    for arg, field in names.items():
        assert seen[arg] == RenderSettings.default(field), arg


@pytest.mark.parametrize("flags, adaptive", [((), True), (("--no-adaptive-grid",), False),
                                             (("--adaptive-grid",), True)])
def test_adaptive_grid_flag(scene_file, tmp_path, monkeypatch, flags, adaptive):
    from lightcuts_core import cli
    seen = []
    real = cli.Renderer.render

    def spy(self, settings, **kw):
        seen.append(settings)
        return real(self, settings, **kw)

    monkeypatch.setattr(cli.Renderer, "render", spy)
    out = tmp_path / "out.exr"
    assert main(["render", scene_file, "-o", str(out), "--quiet", "--threads", "1", *flags]) == 0
    assert seen[0].visibility_grid and seen[0].visibility_grid_adaptive is adaptive


def test_error_floor_flag(scene_file, tmp_path, monkeypatch):
    from lightcuts_core import cli
    from lightcuts_core.settings import RenderSettings
    ERROR_FLOOR_DEFAULT = RenderSettings.default("error_floor")
    seen = []
    real = cli.Renderer.render
    monkeypatch.setattr(cli.Renderer, "render", lambda self, st, **kw: (seen.append(st), real(self, st, **kw))[1])
    assert main(["render", scene_file, "-o", str(tmp_path / "a.exr"), "--quiet", "--threads", "1"]) == 0
    assert main(["render", scene_file, "-o", str(tmp_path / "b.exr"), "--quiet", "--threads", "1",
                 "--error-floor", "0.05"]) == 0
    assert seen[0].error_floor == ERROR_FLOOR_DEFAULT and seen[1].error_floor == 0.05
    with pytest.raises(SystemExit) as refused:   # (a usage error: the setting's range, settings.py)
        main(["render", scene_file, "-o", str(tmp_path / "c.exr"), "--quiet", "--error-floor", "-1"])
    assert refused.value.code == 2


def test_the_scene_is_held_once_in_shared_blocks_only_for_worker_processes(scene_file, tmp_path, monkeypatch):
    """With worker processes (the default, 2 threads) the command line's
    Renderer holds the scene in its shared blocks (scene_block.py) and the
    loaded scene is freed before the render (one copy on the machine, not
    the loaded arrays beside the blocks); with --no-processes no block is
    made (it would be a second copy, for nothing)."""
    import gc
    import weakref

    from lightcuts_core import cli, shared_arrays
    monkeypatch.setattr(shared_arrays, "SHARED_MIN_BYTES", 1)   # (the tiny scene's arrays are small)
    seen = []
    loaded = {}
    real_load = cli.load_scene

    def load(path):
        scene = real_load(path)
        loaded["scene"] = weakref.ref(scene)
        return scene

    class Spy(cli.Renderer):
        def render(self, settings, **kwargs):
            gc.collect()
            seen.append((settings.processes, self._blocks.names(), loaded["scene"]() is None,
                         bool(self.scene.tri_vertices.flags.writeable)))
            return super().render(settings, **kwargs)

    monkeypatch.setattr(cli, "load_scene", load)
    monkeypatch.setattr(cli, "Renderer", Spy)
    assert _render(scene_file, tmp_path, "--threads", "2")[0] == 0
    assert _render(scene_file, tmp_path, "--threads", "2", "--no-processes")[0] == 0
    (processes, blocks, freed, writeable), (processes_off, blocks_off, _, writeable_off) = seen
    assert processes and len(blocks) == 2 and freed and not writeable   # the blocks' read-only views
    assert not processes_off and blocks_off == [] and writeable_off
