"""Settings saved before a default changed (addon/version_update.py): a
setting the user never touched gets the new default, one the user set keeps
its value, and a saved file records the settings' version."""

import bpy
import pytest


@pytest.fixture
def version_update(addon):
    import importlib
    return importlib.import_module(addon.__name__ + ".version_update")


def _old_file_scene(props):
    """As in a file saved before data_version existed: nothing set."""
    for name in ("use_block_cuts", "use_visibility_grid", "data_version"):
        props.property_unset(name)
    assert props.data_version == 0


def test_untouched_settings_get_the_new_defaults(empty_scene, version_update):
    props = empty_scene.lightcuts
    _old_file_scene(props)
    changed = version_update.upgrade_scene(empty_scene)
    assert sorted(changed) == ["use_block_cuts", "use_visibility_grid"]
    assert props.use_block_cuts and props.use_visibility_grid
    # written into the file: a later change of the defaults leaves them
    assert props.is_property_set("use_block_cuts") and props.is_property_set("use_visibility_grid")
    assert props.data_version == version_update.SETTINGS_VERSION
    assert version_update.upgrade_scene(empty_scene) == []  # (once)


def test_settings_the_user_chose_are_kept(empty_scene, version_update):
    props = empty_scene.lightcuts
    _old_file_scene(props)
    props.use_block_cuts = False  # set in the old file
    changed = version_update.upgrade_scene(empty_scene)
    assert changed == ["use_visibility_grid"]
    assert not props.use_block_cuts and props.use_visibility_grid


def test_only_the_steps_a_file_predates(empty_scene, version_update):
    props = empty_scene.lightcuts
    _old_file_scene(props)
    props.data_version = 1  # saved after the grid's change, before the block cuts'
    assert version_update.upgrade_scene(empty_scene) == ["use_block_cuts"]
    assert not props.is_property_set("use_visibility_grid")


def test_load_and_save_run_the_handlers(empty_scene, version_update, tmp_path):
    props = empty_scene.lightcuts
    _old_file_scene(props)
    props.use_visibility_grid = False
    path = str(tmp_path / "saved.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)     # save_pre stamps the version
    assert empty_scene.lightcuts.data_version == version_update.SETTINGS_VERSION
    bpy.ops.wm.open_mainfile(filepath=path)
    props = bpy.context.scene.lightcuts
    assert props.data_version == version_update.SETTINGS_VERSION
    assert props.use_block_cuts and not props.use_visibility_grid
    # a file from before: data_version 0 in the file, the load upgrades it
    props.property_unset("use_block_cuts")
    bpy.app.handlers.save_pre.remove(version_update.stamp_version)
    try:
        props.data_version = 0
        bpy.ops.wm.save_as_mainfile(filepath=path)
    finally:
        bpy.app.handlers.save_pre.append(version_update.stamp_version)
    bpy.ops.wm.open_mainfile(filepath=path)
    props = bpy.context.scene.lightcuts
    assert props.data_version == version_update.SETTINGS_VERSION
    assert props.use_block_cuts and props.is_property_set("use_block_cuts")
    assert not props.use_visibility_grid
