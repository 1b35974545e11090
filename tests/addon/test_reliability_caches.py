"""The caches kept in the .blend (docs/RELIABILITY.md, "Every cache"): a
damaged entry is baked again with a warning naming it, never used for a
wrong image and never a traceback.

- surface bakes, ``LC bake <key>`` packed images (addon/bake.py);
- the world's bake, ``LC world <key>`` (addon/bake_world.py);
- the averages of sockets that cannot be baked over UVs, the material's
  ``lightcuts_average:NODE:OUTPUT`` ID properties (addon/bake_average.py).

Damage: the packed bytes replaced by garbage (the image cannot be read),
the image scaled to another size, NaN pixels; an average of 2 numbers, a
NaN, a string, a plain float in place of the record. The bakes are Cycles'
own (1 sample: the rebake equals the first bake, bit for bit)."""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import env_scenes  # noqa: E402
import texture_scenes  # noqa: E402


def _pixels(image):
    px = np.empty(image.size[0] * image.size[1] * image.channels, np.float32)
    image.pixels.foreach_get(px)
    return px


def _damage_image(image, damage):
    if damage == "garbage_packed":
        data = np.random.default_rng(0).integers(0, 256, 4000, dtype=np.uint8).tobytes()
        image.unpack(method='REMOVE') if image.packed_file else None
        image.pack(data=data, data_len=len(data))
        image.reload()
    elif damage == "other_size":
        image.scale(16, 16)
    else:                                              # NaN pixels
        px = _pixels(image)
        px[::7] = np.nan
        image.pixels.foreach_set(px)


IMAGE_DAMAGE = ["garbage_packed", "other_size", "nan"]


@pytest.mark.parametrize("damage", IMAGE_DAMAGE)
def test_a_damaged_surface_bake_is_baked_again_with_a_warning(addon, damage):
    from lightcuts_addon.bake import BAKE_RESOLUTION, baked_image, bake_procedurals, image_damage
    scene = texture_scenes.build_scene("sky")
    assert bake_procedurals(scene)[0] == 1
    (image,) = [im for im in bpy.data.images if im.name.startswith("LC bake ") and im.get("lightcuts_valid")]
    name, first = image.name, _pixels(image).copy()
    material, node_name, socket = (bpy.data.materials[image["lightcuts_material"]], image["lightcuts_node"],
                                   image["lightcuts_socket"])
    node = material.node_tree.nodes[node_name]
    out = next(o for o in node.outputs if o.identifier == socket)
    _damage_image(image, damage)
    assert image_damage(image, BAKE_RESOLUTION, BAKE_RESOLUTION) is not None
    assert baked_image(material, node, out) is None      # the render does not read it
    baked, warnings = bake_procedurals(scene)
    assert baked == 1
    assert len(warnings) == 1 and "damaged" in warnings[0] and name in warnings[0] and node_name in warnings[0], warnings
    again = bpy.data.images[name]
    assert again.get("lightcuts_valid") and baked_image(material, node, out) == again
    np.testing.assert_array_equal(_pixels(again), first)
    assert bake_procedurals(scene) == (0, [])             # the new bake is kept


@pytest.mark.parametrize("damage", IMAGE_DAMAGE)
def test_a_damaged_world_bake_is_baked_again_with_a_warning(addon, damage):
    from lightcuts_addon import bake_world
    scene = env_scenes.build_env_scene("sky_preetham")
    image, now, warning = bake_world.bake_world(scene, 64)
    assert image is not None and now and warning is None, warning
    name, first = image.name, _pixels(image).copy()
    _damage_image(image, damage)
    assert bake_world.baked_world_image(scene.world, 64) is None    # the render does not read it
    image, now, warning = bake_world.bake_world(scene, 64)
    try:
        assert image is not None and now and image.name == name
        assert warning is not None and "damaged" in warning and name in warning, warning
        np.testing.assert_array_equal(_pixels(image), first)
        assert bake_world.bake_world(scene, 64)[1:] == (False, None)
        assert bake_world.baked_world_image(scene.world, 64) == image
    finally:
        bpy.data.images.remove(image)


AVERAGE_DAMAGE = {
    "two_numbers": lambda rec: dict(rec, value=[0.5, 0.5]),
    "nan": lambda rec: dict(rec, value=[0.5, float("nan"), 0.5]),
    "string": lambda rec: dict(rec, value="abc"),
    "plain_float": lambda rec: 0.25,
}


@pytest.mark.parametrize("damage", sorted(AVERAGE_DAMAGE))
def test_a_damaged_average_is_averaged_again_with_a_warning(addon, damage):
    from lightcuts_addon.bake import bake_procedurals
    from lightcuts_addon.bake_average import PROPERTY, stored_average
    scene = texture_scenes.build_scene("sky")
    plane = bpy.data.objects["Plane"]
    plane.data.uv_layers.remove(plane.data.uv_layers[0])     # no UV map: averaged
    assert bake_procedurals(scene)[0] == 1
    material = plane.material_slots[0].material
    (name,) = [k for k in material.keys() if k.startswith(PROPERTY)]
    record = material[name].to_dict()
    node_name, socket = name[len(PROPERTY):].rsplit(":", 1)
    node = material.node_tree.nodes[node_name]
    out = next(o for o in node.outputs if o.identifier == socket)
    first = stored_average(material, node, out)
    material[name] = AVERAGE_DAMAGE[damage](record)
    assert stored_average(material, node, out) is None      # the render does not read it
    baked, warnings = bake_procedurals(scene)
    assert baked == 1
    damaged = [w for w in warnings if "damaged" in w]
    assert len(damaged) == 1 and name in damaged[0] and node_name in damaged[0], warnings
    assert stored_average(material, node, out) == first
    assert bake_procedurals(scene)[0] == 0 and not any("damaged" in w for w in bake_procedurals(scene)[1])


@pytest.mark.parametrize("damage", ["patch_nan", "patch_removed", "frame_garbage"])
def test_a_damaged_sun_patch_bakes_the_world_again(addon, damage):
    """A sky whose sun disc is split off into ``LC world sun <key>``
    (bake_world.py): a damaged patch makes the whole world's bake stale (the
    map alone lacks the disc): not read, baked again with a warning."""
    from lightcuts_addon import bake_world
    scene = env_scenes.build_env_scene("sky_multiple_sun")
    image, now, warning = bake_world.bake_world(scene, 64)
    assert image is not None and now and warning is None and image.get("lightcuts_sun_split"), warning
    key = image.name[len(bake_world.PREFIX):]
    patch = bpy.data.images[bake_world.SUN_PREFIX + key]
    first_map, first_patch = _pixels(image).copy(), _pixels(patch).copy()
    if damage == "patch_nan":
        _damage_image(patch, "nan")
    elif damage == "patch_removed":
        bpy.data.images.remove(patch)
    else:
        patch["lightcuts_sun_frame"] = [1.0, 2.0]
    assert bake_world.baked_world_image(scene.world, 64) is None
    assert bake_world.baked_sun_patch(scene.world, 64) is None
    image, now, warning = bake_world.bake_world(scene, 64)
    try:
        assert now and warning is not None and "damaged" in warning and "sun patch" in warning, warning
        np.testing.assert_array_equal(_pixels(image), first_map)
        np.testing.assert_array_equal(_pixels(bpy.data.images[bake_world.SUN_PREFIX + key]), first_patch)
        assert bake_world.bake_world(scene, 64)[1:] == (False, None)
    finally:
        for name in (image.name, bake_world.SUN_PREFIX + key):
            if name in bpy.data.images:
                bpy.data.images.remove(bpy.data.images[name])
