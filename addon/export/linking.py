"""Blender's per-light and per-object rules -> the light sets of
``lightcuts_core.lightsets`` (the Scene's ``light_set_*`` and
``object_visibility`` fields), as Cycles 5.0 renders them:

- a light's **Cast Shadow** (``light.use_shadow``) off: its shadow rays
  are skipped. (Its object's Ray Visibility > Shadow, ``visible_shadow``,
  changes nothing in Cycles 5.0.1, measured on the matched scene: with it
  off the image equals the plain one to 0.02%; so here too.)
- a light's **Ray Visibility > Diffuse** (**Glossy**) off: it lights no
  diffuse (glossy) lobe;
- an object's **Ray Visibility > Camera** off: camera rays (and their
  straight continuations through alpha) pass through it, it still casts
  shadows and is seen in mirrors; **Shadow** off: it blocks no shadow ray;
  **Glossy** / **Transmission** off: reflected / refracted rays pass
  through it;
- **light linking** (``light_linking.receiver_collection``) and **shadow
  linking** (``blocker_collection``): the objects a light lights / that
  block its shadow rays. Each object or child collection of the collection
  is Included or Excluded (its link state); with any Included, only those
  (less the Excluded ones) take part, else every object but the Excluded;
- a collection's **Indirect Only** (the view layer's toggle): its objects
  are not seen by camera rays (Cycles clears their camera visibility);
- an object's **Holdout** (Object > Visibility) or its collection's (the
  view layer's Holdout toggle): it leaves its pixels transparent (alpha 0,
  black), as Cycles;
- an object's **Shadow Catcher** (Object > Visibility): it shows only the
  shadows cast on it (lightcuts_core.shadow_catcher, Cycles' film values);
- **light groups** (``object.lightgroup``, ``world.lightgroup``, listed in
  the view layer's Light Groups): a light adds to its group's pass,
  Combined_<group>. A group not listed in the view layer writes no pass.

A light's rules are a ``LightKey``; lights with the same key share a set
(``resolve``). Rules Lightcuts does not honour stay warnings
(``unsupported.py``).
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class Members:
    """A linking collection's objects: included and excluded names."""

    included: frozenset
    excluded: frozenset

    def mask(self, object_names) -> np.ndarray:
        """(O,) bool: the objects ``object_names`` that take part."""
        names = list(object_names)
        if self.included:
            return np.array([n in self.included and n not in self.excluded for n in names], bool)
        return np.array([n not in self.excluded for n in names], bool)


@dataclasses.dataclass(frozen=True)
class LightKey:
    """The rules of one light: casts shadows, its light group ('' none),
    its receivers and blockers (Members, None: every object), lights the
    diffuse and the glossy lobes, the rough glasses' transmission lobes."""

    shadow: bool = True
    group: str = ""
    receivers: Members | None = None
    blockers: Members | None = None
    diffuse: bool = True
    glossy: bool = True
    transmission: bool = True


PLAIN = LightKey()


def collection_members(collection) -> Members:
    """The included / excluded object names of a linking collection (its
    objects and, recursively, the objects of its child collections, each
    with the link state of the item that brings it in)."""
    included, excluded = set(), set()

    def add(names, state):
        (excluded if state == 'EXCLUDE' else included).update(names)

    def objects_of(coll):
        return {ob.name for ob in coll.all_objects}

    for ob, item in zip(collection.objects, collection.collection_objects):
        add({ob.name}, item.light_linking.link_state)
    for child, item in zip(collection.children, collection.collection_children):
        add(objects_of(child), item.light_linking.link_state)
    return Members(frozenset(included), frozenset(excluded))


def linking_members(ob) -> tuple[Members | None, Members | None]:
    """An emitter's Light Linking (receivers) and Shadow Linking (blockers)
    collections as Members; None where none is set (every object)."""
    linking = getattr(ob, "light_linking", None)
    if linking is None:
        return None, None
    receivers = blockers = None
    if linking.receiver_collection is not None:
        receivers = collection_members(linking.receiver_collection)
    if linking.blocker_collection is not None:
        blockers = collection_members(linking.blocker_collection)
    return receivers, blockers


def light_key(ob) -> LightKey:
    """The LightKey of a light object (its original: the evaluated copy
    drops the light group)."""
    ob = getattr(ob, "original", None) or ob
    light = ob.data
    shadow = bool(getattr(light, "use_shadow", True))
    receivers, blockers = linking_members(ob)
    return LightKey(shadow, str(getattr(ob, "lightgroup", "") or ""), receivers, blockers,
                    bool(getattr(ob, "visible_diffuse", True)), bool(getattr(ob, "visible_glossy", True)),
                    bool(getattr(ob, "visible_transmission", True)))


def object_flags(ob, holdout_names=frozenset(), indirect_only_names=frozenset()) -> int:
    """lightsets.OBJECT_* bits of a geometry object's Ray Visibility and
    Holdout (its own, or its name in ``holdout_names``: holdout_objects).
    In a collection set to Indirect Only (its name in
    ``indirect_only_names``) camera rays do not see it: Cycles 5.0.1 clears
    its camera visibility (blender/object.cpp), measured: the matched scene
    with BoxA Indirect Only equals BoxA with Camera off, pixel for pixel.
    A holdout (its own or its collection's) is not made Indirect Only: the
    camera still sees it, as a hole (Cycles: use_indirect_only =
    !use_holdout && BASE_INDIRECT_ONLY). The viewport exports through here
    too, as Cycles' viewport syncs objects through the same code as F12."""
    from lightcuts_core.lightsets import (OBJECT_CAMERA, OBJECT_CATCHER, OBJECT_HOLDOUT, OBJECT_NO_GLOSSY,
                                          OBJECT_NO_TRANSMISSION, OBJECT_SHADOW)
    ob = getattr(ob, "original", None) or ob
    holdout = bool(getattr(ob, "is_holdout", False)) or ob.name in holdout_names
    camera = getattr(ob, "visible_camera", True) and (holdout or ob.name not in indirect_only_names)
    return ((OBJECT_CAMERA if camera else 0)
            | (OBJECT_SHADOW if getattr(ob, "visible_shadow", True) else 0)
            | (OBJECT_HOLDOUT if holdout else 0)
            | (OBJECT_CATCHER if getattr(ob, "is_shadow_catcher", False) else 0)
            | (0 if getattr(ob, "visible_glossy", True) else OBJECT_NO_GLOSSY)
            | (0 if getattr(ob, "visible_transmission", True) else OBJECT_NO_TRANSMISSION))


def holdout_objects(view_layer, flag: str = "holdout") -> frozenset:
    """Names of the objects in the view layer's collections set to Holdout
    (not excluded), or to ``flag`` ("indirect_only": Indirect Only)."""
    names = set()

    def walk(layer_collection, held):
        for child in layer_collection.children:
            if child.exclude:
                continue
            h = held or getattr(child, flag, False)
            if h:
                names.update(ob.name for ob in child.collection.objects)
            walk(child, h)

    walk(view_layer.layer_collection, False)
    return frozenset(names)


def resolve(key_list, key_index: dict, object_names, object_flags_by_name: dict, group_names) -> dict:
    """The Scene's light-set fields: key_list the LightKeys, key_index kind
    -> (N,) int32 the key of each light of that kind (an index into
    key_list), object_names the exported objects (O), object_flags_by_name
    name -> OBJECT_* bits, group_names the view layer's light groups. {}
    when every rule is the plain one."""
    from lightcuts_core.lightsets import (OBJECT_CAMERA, OBJECT_SHADOW, SET_NO_DIFFUSE, SET_NO_GLOSSY,
                                          SET_NO_TRANSMISSION, SET_SHADOW)
    names = tuple(object_names)
    groups = tuple(group_names)
    vis = np.array([object_flags_by_name.get(n, OBJECT_CAMERA | OBJECT_SHADOW) for n in names], np.int32)
    # (a group with no pass is no group); equal keys share a set
    used = [dataclasses.replace(k, group=k.group if k.group in groups else "") for k in key_list]
    distinct = list(dict.fromkeys(used)) or [PLAIN]
    if distinct == [PLAIN] and np.all(vis == OBJECT_CAMERA | OBJECT_SHADOW):
        return {}
    to_set = np.array([distinct.index(k) for k in used] or [0], np.int32)
    n_obj = max(len(names), 1)
    out = {f"light_set_{kind}": to_set[np.asarray(idx, np.int64)].astype(np.int32) if len(idx)
           else np.zeros(0, np.int32) for kind, idx in key_index.items()}
    out["light_set_flags"] = np.array([(SET_SHADOW if k.shadow else 0) | (0 if k.diffuse else SET_NO_DIFFUSE)
                                       | (0 if k.glossy else SET_NO_GLOSSY)
                                       | (0 if k.transmission else SET_NO_TRANSMISSION) for k in distinct], np.int32)
    out["light_set_group"] = np.array([groups.index(k.group) if k.group else -1 for k in distinct], np.int32)
    if any(k.receivers is not None for k in distinct):
        out["light_set_receivers"] = np.stack([np.ones(n_obj, bool) if k.receivers is None
                                               else k.receivers.mask(names) for k in distinct])
    if any(k.blockers is not None for k in distinct):
        out["light_set_blockers"] = np.stack([np.ones(n_obj, bool) if k.blockers is None
                                              else k.blockers.mask(names) for k in distinct])
    if len(names):
        out["object_visibility"] = vis
    out["light_group_names"] = groups
    return out


@dataclasses.dataclass
class SetInputs:
    """What the light sets read from a depsgraph besides the lights (which
    carry their LightKeys): the world's key, each geometry object's OBJECT_*
    bits and, for emissive objects, LightKey (their light and shadow
    linking, light group; by name, plain ones left out), the view layer's
    light groups."""

    world_key: LightKey
    object_flags: dict
    groups: tuple
    object_keys: dict = dataclasses.field(default_factory=dict)


def geometry_key(ob) -> LightKey:
    """The LightKey of the emission of a geometry object (its original)."""
    ob = getattr(ob, "original", None) or ob
    receivers, blockers = linking_members(ob)
    return LightKey(True, str(getattr(ob, "lightgroup", "") or ""), receivers, blockers)


def set_inputs(depsgraph) -> SetInputs:
    from .mesh import GEOMETRY_TYPES
    scene = depsgraph.scene
    world = scene.world
    # the world's Ray Visibility > Diffuse / Glossy off: its lights light no
    # diffuse / glossy lobe (Cycles 5.0.1, measured: Diffuse off leaves the
    # floor of the matched world scene black; Shadow off changes nothing)
    vis = getattr(world, "cycles_visibility", None)
    world_key = (LightKey(group=str(getattr(world, "lightgroup", "") or ""),
                          diffuse=bool(getattr(vis, "diffuse", True)), glossy=bool(getattr(vis, "glossy", True)))
                 if world is not None else PLAIN)
    held = holdout_objects(depsgraph.view_layer)
    indirect_only = holdout_objects(depsgraph.view_layer, "indirect_only")
    geometry = [ob for ob in depsgraph.objects if ob.type in GEOMETRY_TYPES]
    flags = {ob.name: object_flags(ob, held, indirect_only) for ob in geometry}
    keys = {ob.name: geometry_key(ob) for ob in geometry}
    groups = tuple(g.name for g in getattr(depsgraph.view_layer, "lightgroups", ()))
    return SetInputs(world_key, flags, groups, {n: k for n, k in keys.items() if k != PLAIN})


def scene_fields(inputs: SetInputs, light_arrays: dict, emitters: dict, n_world: int, object_names,
                 tri_object) -> dict:
    """The Scene's light-set fields (resolve) of the exported lights
    (export_lights' arrays: their keys), the emission lights after them
    (emitters: export_emission's arrays, each light the key of its
    triangle's object) and the n_world lights of the world after the suns'."""
    key_list = list(light_arrays.get("light_keys", []))
    names = tuple(object_names)
    object_keys = [inputs.object_keys.get(n, PLAIN) for n in names] or [PLAIN]
    for k in [PLAIN, inputs.world_key] + object_keys:
        if k not in key_list:
            key_list.append(k)
    none = np.zeros(0, np.int32)
    emitter_tri = np.asarray(emitters.get("emitter_tri", np.zeros(0, np.int64)), np.int64)
    object_key_index = np.array([key_list.index(k) for k in object_keys], np.int32)
    emitter_object = (np.zeros(emitter_tri.size, np.int64) if tri_object is None or not len(names)
                      else np.asarray(tri_object, np.int64)[emitter_tri])
    key_index = {
        "omni": light_arrays.get("keys_omni", none),
        "oriented": np.concatenate([light_arrays.get("keys_oriented", none), object_key_index[emitter_object]]),
        "directional": np.concatenate([light_arrays.get("keys_directional", none),
                                       np.full(n_world, key_list.index(inputs.world_key), np.int32)])}
    out = resolve(key_list, key_index, object_names, inputs.object_flags, inputs.groups)
    if out and out.get("light_set_oriented") is not None and emitter_tri.size and len(names):
        # the set of each object's emission (lightcuts_core.lightsets: linking of the emitters seen)
        emission_set = np.full(len(names), -1, np.int32)
        lamps = len(key_index["oriented"]) - emitter_tri.size
        emission_set[emitter_object] = np.asarray(out["light_set_oriented"])[lamps:]
        out["object_emission_set"] = emission_set
    if out and inputs.world_key.group in inputs.groups:   # (the background seen: its group's pass)
        out["world_light_group"] = inputs.groups.index(inputs.world_key.group)
    return out
