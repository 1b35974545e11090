"""Light sets: which shading points a light lights, what blocks its shadow
rays and which light-group pass it adds to (Blender's light linking, shadow
linking, Ray Visibility and light groups, as Cycles renders them).

Every light belongs to one *light set*; the lights of a set share these
rules. A Scene describes them with optional fields (absent = every light in
one plain set that lights every point, casts shadows blocked by every
object and adds to no light group):

| field | shape | meaning |
|---|---|---|
| ``light_set_omni``, ``light_set_directional`` | (No,), (Nd,) int32 | the set of each light |
| ``light_set_oriented`` | (Nr - n_vpl,) int32 | the set of each oriented light before the VPLs (VPLs: the plain set) |
| ``light_set_flags`` | (S,) int32 | ``SET_SHADOW``: its lights cast shadows (a light's Cast Shadow); ``SET_NO_DIFFUSE`` / ``SET_NO_GLOSSY`` / ``SET_NO_TRANSMISSION``: they light no diffuse lobe / no glossy (Phong, GGX reflection) lobe / no rough glass's transmission lobe (dielectric.py) (a light's Ray Visibility > Diffuse / Glossy / Transmission off) |
| ``light_set_group`` | (S,) int32 | its light group, an index into ``light_group_names``; -1: none |
| ``light_set_receivers`` | (S,O) bool | the objects its lights light (light linking) |
| ``light_set_blockers`` | (S,O) bool | the objects that block its shadow rays (shadow linking) |
| ``object_visibility`` | (O,) int32 | ``OBJECT_CAMERA``: camera rays see it; ``OBJECT_SHADOW``: it blocks shadow rays; ``OBJECT_HOLDOUT``: a holdout; ``OBJECT_CATCHER``: a shadow catcher (shadow_catcher.py); ``OBJECT_NO_GLOSSY`` / ``OBJECT_NO_TRANSMISSION``: glossy (mirror) / transmission (refracted) rays do not see it (set = hidden, so files without the bits see it) |
| ``object_emission_set`` | (O,) int32 | the set of each object's emission (its emissive triangles' oriented lights), -1: none; light linking hides an emitter from the rays leaving the objects its set does not light (specular.py, as Cycles) |
| ``light_group_names`` | tuple of G str | the light groups (their passes: ``RenderResult.light_groups``) |
| ``world_light_group`` | int | the group whose pass holds the world background the camera sees (-1: none) |
| ``vpl_light_group`` | (n_vpl,) int32 | the light group of each VPL's light (``vpl_groups``; -1 none), None without groups |
| ``vpl_level`` | (n_vpl,) int32 | the clamp compensation's level whose points each VPL lights (0: the camera points; l: a copy of a VPL of depth <= k - l, ``_with_vpl_levels``), None: every point sees every VPL |

O is the number of objects (``Scene.object_names``; 1 without objects).

The rules, applied in the places every renderer shares, so that the exact
reference (reference.py) and both cut refinements follow them alike and
``error = 0`` still equals the reference to float precision:

- **Trees split by set** (lightforest.py): the forest builds one tree per
  (light kind, set), so a node never mixes two sets; ``LightForest.node_set``
  (K,) is the key of its tree.
- **Receivers** (a per-point mask): a shading point of object o receives the
  lights of set s iff ``receivers[s, o]``. Elsewhere M*G = 0 and no shadow
  ray is traced (shadow.shadowed_mg), and a node's error bound is 0
  (cuts.error_bounds; a block's bound is 0 when none of its points receives
  it), so a cut never refines a tree its point does not receive.
- **Shadows**: a pair's shadow ray is traced against the triangles of the
  objects that block its set (``blockers[s] & OBJECT_SHADOW``), each distinct
  blocker set its own Embree scene built on first use (``tracer_for``); a
  set whose lights cast no shadows traces none (V = 1).
- **Lobes**: a set with ``SET_NO_DIFFUSE`` (``SET_NO_GLOSSY``,
  ``SET_NO_TRANSMISSION``) is shaded with the points' rho_d (rho_s of the
  reflection lobes, of the transmission lobes) at 0 (shadow.shadowed_mg, on
  a copy of the points: ``lobe_points``); the upper bounds keep both lobes (still upper
  bounds) and the lower bounds of its nodes are 0 (fullvisibility.py).
- **Camera**: camera rays, and their straight continuations through alpha,
  pass through objects without ``OBJECT_CAMERA`` (specular.py); reflected
  and refracted rays still see them, and they still cast shadows.
- **Glossy / Transmission** (an object's Ray Visibility): glossy rays
  (mirror and dielectric reflections, the glossy bounce) pass through
  objects with ``OBJECT_NO_GLOSSY``, refracted rays through those with
  ``OBJECT_NO_TRANSMISSION``, and so do their straight continuations
  (``glossy_mask``, ``transmission_mask``; specular._retrace_by_kind).
- **Holdout** (Cycles' object holdout): a camera ray (or its straight
  continuation through alpha) that meets a holdout object ends there and
  leaves the pixel transparent: radiance 0 and alpha 0 for its share (the
  data passes see a miss there, as Cycles'); any other ray meeting it ends
  black; it still casts shadows.
- **Shadow catcher** (Cycles' Object > Visibility > Shadow Catcher): a
  camera ray (or its straight continuation) that meets a catcher object
  marks its shading point (``CameraPaths.catcher``); the point is shaded
  as usual (the Combined of Cycles' kernel) and once more with shadow rays
  blocked by catcher objects only (``catcher_mask``); shadow_catcher.py
  turns the two into Cycles' film values.
- **Light groups**: a point's radiance is split by the group of each cut
  node (``LightForest.node_group``; ``CutResult.light_groups``,
  ``RenderResult.light_groups`` (H,W,G,3)): the passes add up to the
  radiance to float precision, as the same cut serves every group. The
  error criterion is the shared one, Walter's on the point's total
  estimate: it bounds the error the viewer sees in the image (Weber's law
  on the pixel), and one cut for all groups costs no more than the image
  without groups. A group's pass then has an error of at most ``error``
  times the *total*, so a group much dimmer than the rest at a pixel is
  relatively less exact there (a criterion per group would refine every
  dim group to its own 2%, at the cost of more nodes and shadow rays).
  The VPLs (indirect light) are in the group of the light their particle
  left (``vpl_light_group``): as in Cycles, where a path's light goes to
  the group of the light sampled at its end. They stay in plain sets,
  one per group (lighting every point, shadows blocked by every object).

The visibility grid (its sampled shadow rays see every opaque surface,
visgrid.grid_occluders) culls only the nodes of sets whose shadow rays
every triangle blocks
(``LightForest.node_uncullable``, visgrid._deepest_tested), and is off when
there are none (``grid_limit``: e.g. an object that casts no shadow).
"""

from __future__ import annotations

import dataclasses
import threading

import numpy as np

SET_SHADOW = 1
SET_NO_DIFFUSE, SET_NO_GLOSSY, SET_NO_TRANSMISSION = 2, 4, 8
SET_LOBES = SET_NO_DIFFUSE | SET_NO_GLOSSY | SET_NO_TRANSMISSION
OBJECT_CAMERA, OBJECT_SHADOW, OBJECT_HOLDOUT, OBJECT_CATCHER = 1, 2, 4, 8
OBJECT_NO_GLOSSY, OBJECT_NO_TRANSMISSION = 16, 32

# The clamp compensation's levels (clamp_compensation.LEVELS): a level-l
# point receives the copies of the VPLs of depth <= k - l (Scene.vpl_level,
# LightSets._with_vpl_levels)
COMPENSATION_LEVELS = 2


def compensation_objects(scene, obj, level: int, n: int) -> np.ndarray:
    """(n,) int32 the receiver column of n level-``level`` compensation
    points of objects obj ((n,) int32, -1 unknown, or None):
    level (O + 1) + o, o = O for no known object (_with_vpl_levels)."""
    n_objects = max(len(scene.object_names), 1) if scene.tri_object is not None else 1
    o = np.full(n, -1, np.int64) if obj is None else np.asarray(obj, np.int64)
    o = np.where(o < 0, n_objects, o)
    return (int(level) * (n_objects + 1) + o).astype(np.int32)


def compensation_level(scene, obj) -> np.ndarray:
    """(n,) int32 the compensation level of points whose object column is
    obj ((n,) int32; compensation_objects'): 0 the camera points
    (object -1 included)."""
    n_objects = max(len(scene.object_names), 1) if scene.tri_object is not None else 1
    o = np.asarray(obj, np.int64)
    return np.where(o < 0, 0, o // (n_objects + 1)).astype(np.int32)


# Scene fields (name -> dtype) of the light sets, None when absent
SET_ARRAYS = {"light_set_omni": np.int32, "light_set_oriented": np.int32, "light_set_directional": np.int32,
              "light_set_flags": np.int32, "light_set_group": np.int32, "light_set_receivers": bool,
              "light_set_blockers": bool, "object_visibility": np.int32, "object_emission_set": np.int32}


class LightSetError(ValueError):
    """A light-set field of a Scene that does not fit the scene."""


def validate(scene) -> None:
    """Coerce and check the light-set fields of ``scene`` (LightSetError
    naming the field). Called by Scene.validate."""
    n_objects = max(len(scene.object_names), 1) if scene.tri_object is not None else 1
    per_set = [scene.light_set_flags, scene.light_set_group, scene.light_set_receivers,
               scene.light_set_blockers]
    sizes = {np.asarray(a).shape[0] for a in per_set if a is not None}
    if len(sizes) > 1:
        raise LightSetError("light_set_flags/group/receivers/blockers: one row per light set, "
                            f"got {sorted(sizes)} rows")
    n_sets = sizes.pop() if sizes else 1
    for name, dtype in SET_ARRAYS.items():
        value = getattr(scene, name)
        if value is None:
            continue
        try:
            arr = np.ascontiguousarray(np.asarray(value), dtype=dtype)
        except (TypeError, ValueError) as exc:
            raise LightSetError(f"{name}: cannot be read as {np.dtype(dtype).name}: {exc}") from None
        want = {"light_set_omni": (scene.n_omni,),
                "light_set_oriented": (scene.n_oriented - int(scene.n_vpl),),
                "light_set_directional": (scene.n_directional,),
                "light_set_flags": (n_sets,), "light_set_group": (n_sets,),
                "light_set_receivers": (n_sets, n_objects), "light_set_blockers": (n_sets, n_objects),
                "object_visibility": (n_objects,), "object_emission_set": (n_objects,)}[name]
        if arr.shape != want:
            raise LightSetError(f"{name}: expected shape {want}, got {arr.shape}")
        if name.startswith("light_set_") and name[10:] in ("omni", "oriented", "directional") and arr.size \
                and (arr.min() < 0 or arr.max() >= n_sets):
            raise LightSetError(f"{name}: set indices must lie in [0, {n_sets})")
        if name == "object_emission_set" and arr.size and (arr.min() < -1 or arr.max() >= n_sets):
            raise LightSetError(f"object_emission_set: set indices must lie in [-1, {n_sets})")
        if name == "light_set_group" and arr.size and (
                arr.min() < -1 or arr.max() >= len(scene.light_group_names)):
            raise LightSetError(f"light_set_group: group indices must lie in [-1, "
                                f"{len(scene.light_group_names)}) (light_group_names)")
        setattr(scene, name, arr)
    scene.light_group_names = tuple(str(n) for n in scene.light_group_names)
    if getattr(scene, "vpl_light_group", None) is not None:
        g = np.ascontiguousarray(np.asarray(scene.vpl_light_group), np.int32)
        if g.shape != (int(scene.n_vpl),):
            raise LightSetError(f"vpl_light_group: expected shape ({int(scene.n_vpl)},), got {g.shape}")
        if g.size and (g.min() < -1 or g.max() >= len(scene.light_group_names)):
            raise LightSetError(f"vpl_light_group: group indices must lie in [-1, "
                                f"{len(scene.light_group_names)}) (light_group_names)")
        scene.vpl_light_group = g
    if not -1 <= int(scene.world_light_group) < len(scene.light_group_names):
        raise LightSetError(f"world_light_group: must lie in [-1, {len(scene.light_group_names)}) "
                            "(light_group_names)")


@dataclasses.dataclass
class LightSets:
    """The rules of a scene's light sets, resolved (``of(scene)``). Set
    index S (the last) is the plain set of the VPLs.

    set_of       kind -> (N,) int32 the set of each light of that kind.
    receives     (S+1, O+1) bool, or None when every set lights every object
                 (column O, all True: points of no known object, -1).
    shadow_class (S+1,) int32: -1 no shadow rays (V = 1), 0 the scene's
                 tracer (every triangle blocks), c >= 1 the triangles
                 ``blocker_masks[c - 1]`` (T,) bool.
    group        (S+1,) int32 light group of each set, -1 none.
    lobes        (S+1,) int32 SET_NO_DIFFUSE | SET_NO_GLOSSY bits of each set,
                 or None when every set lights both lobes.
    camera_mask  (T,) bool triangles camera rays see, or None (all).
    holdout_mask (T,) bool triangles of holdout objects, or None (none).
    catcher_mask (T,) bool triangles of shadow-catcher objects, or None (none).
    glossy_mask, transmission_mask (T,) bool triangles glossy / refracted
                 rays see, or None (all).
    """

    set_of: dict
    receives: np.ndarray | None
    shadow_class: np.ndarray
    blocker_masks: list
    group: np.ndarray
    camera_mask: np.ndarray | None
    n_groups: int
    lobes: np.ndarray | None = None
    holdout_mask: np.ndarray | None = None
    catcher_mask: np.ndarray | None = None
    glossy_mask: np.ndarray | None = None
    transmission_mask: np.ndarray | None = None

    @property
    def n_sets(self) -> int:
        return int(self.shadow_class.shape[0])

    @property
    def plain_shadows(self) -> bool:
        """Every shadow ray of every set is blocked by every triangle."""
        return bool(np.all(self.shadow_class == 0))

    @classmethod
    def of(cls, scene) -> "LightSets | None":
        """The scene's rules (cached on it), or None when there are none
        (every light lights every point, casts shadows blocked by every
        object, no group, the camera sees every object)."""
        cached = getattr(scene, "_light_sets", None)
        if cached is not None:
            return cached[0]
        rules = cls._build(scene)
        try:
            scene._light_sets = (rules,)
        except AttributeError:   # (a stand-in without the field)
            pass
        return rules

    @classmethod
    def _build(cls, scene):
        rules = cls._build_sets(scene)
        level = getattr(scene, "vpl_level", None)
        if rules is None and level is not None and int(scene.n_vpl):
            # (one plain set, for the VPLs' level sets below)
            rules = cls._build_sets(dataclasses.replace(scene, light_set_flags=np.array([SET_SHADOW], np.int32)))
        rules = cls._with_vpl_groups(scene, rules)
        if rules is not None and level is not None and int(scene.n_vpl):
            rules = cls._with_vpl_levels(scene, rules, np.asarray(level))
        return rules

    @classmethod
    def _with_vpl_levels(cls, scene, rules, level):
        """The clamp compensation's points see the VPLs within the bounce
        limit (clamp_compensation.py): a level-l point receives the direct
        lights and the VPL lights of Scene.vpl_level l only (level 0: the
        camera points and the VPLs traced; l >= 1: instant_radiosity.
        with_vpls' copies of the VPLs of depth <= k - l). Each (set, level)
        pair of the VPL lights becomes a set of its own (a copy of the set
        but for the receivers), hence a tree of its own: the camera points'
        VPL tree is the one over every VPL traced, as without the levels.
        The receivers get one block of O + 1 columns per level: column
        l (O + 1) + o is object o's level-l points (compensation_objects;
        o = O: no known object), the last column the level-0 points of no
        known object (object -1); the direct lights' sets are received by
        every level, a VPL set by its level's block only."""
        n_sets = rules.n_sets
        receives = rules.receives
        if receives is None:
            n_objects = max(len(scene.object_names), 1) if scene.tri_object is not None else 1
            receives = np.ones((n_sets, n_objects + 1), bool)
        width = receives.shape[1]                       # O + 1
        levels = COMPENSATION_LEVELS
        lv = np.clip(level.astype(np.int64), 0, levels)  # (n_vpl,)
        vpl_start = scene.n_oriented - int(scene.n_vpl)
        vset = rules.set_of["oriented"][vpl_start:].astype(np.int64)
        pairs, inverse = np.unique(vset * (levels + 1) + lv, return_inverse=True)
        base, pair_level = pairs // (levels + 1), pairs % (levels + 1)
        new_set = rules.set_of["oriented"].copy()
        new_set[vpl_start:] = n_sets + inverse.reshape(-1)
        rules.set_of["oriented"] = new_set.astype(np.int32)
        rows = np.concatenate([np.arange(n_sets), base])              # each set's original row
        out = np.tile(receives[rows], (1, levels + 1))                 # (S', (L+1)(O+1))
        last = receives[rows][:, -1:].copy()                            # (S', 1) level 0, object -1
        for i, c in enumerate(pair_level):                              # (a loop over a handful of sets)
            c = int(c)
            block = out[n_sets + i, c * width:(c + 1) * width].copy()
            out[n_sets + i] = False                                     # only level c sees it
            out[n_sets + i, c * width:(c + 1) * width] = block
            last[n_sets + i] &= c == 0
        rules.receives = np.concatenate([out, last], axis=1)
        rules.shadow_class = rules.shadow_class[rows]
        rules.group = rules.group[rows]
        if rules.lobes is not None:
            rules.lobes = rules.lobes[rows]
        return rules

    @classmethod
    def _with_vpl_groups(cls, scene, rules):
        vpl_group = getattr(scene, "vpl_light_group", None)
        if rules is None or vpl_group is None or not np.any(vpl_group >= 0):
            return rules
        # VPLs of group g: the plain set n_sets + 1 + g (set n_sets: no group)
        n_groups = len(scene.light_group_names)
        base = rules.n_sets - 1
        vpl_start = scene.n_oriented - int(scene.n_vpl)
        rules.set_of["oriented"][vpl_start:] = np.where(vpl_group >= 0, base + 1 + vpl_group, base)
        rules.shadow_class = np.concatenate([rules.shadow_class, np.full(n_groups, rules.shadow_class[base])])
        rules.group = np.concatenate([rules.group, np.arange(n_groups, dtype=np.int32)])
        if rules.receives is not None:
            rules.receives = np.concatenate([rules.receives, np.ones((n_groups, rules.receives.shape[1]), bool)])
        if rules.lobes is not None:
            rules.lobes = np.concatenate([rules.lobes, np.zeros(n_groups, np.int32)])
        return rules

    @classmethod
    def _build_sets(cls, scene):
        if all(getattr(scene, name, None) is None for name in SET_ARRAYS):
            return None
        flags = scene.light_set_flags
        n_sets = next((np.asarray(a).shape[0] for a in (flags, scene.light_set_group, scene.light_set_receivers,
                                                         scene.light_set_blockers) if a is not None), 1)
        n_objects = max(len(scene.object_names), 1) if scene.tri_object is not None else 1
        plain = n_sets  # the VPLs' set
        vpl_start = scene.n_oriented - int(scene.n_vpl)
        set_of = {}
        for kind, n in (("omni", scene.n_omni), ("oriented", scene.n_oriented),
                        ("directional", scene.n_directional)):
            given = getattr(scene, f"light_set_{kind}")
            s = np.zeros(n, np.int32) if given is None else np.asarray(given, np.int32)
            if kind == "oriented":
                s = np.concatenate([s[:vpl_start], np.full(n - vpl_start, plain, np.int32)])
            set_of[kind] = s
        receives = None
        if scene.light_set_receivers is not None and not np.all(scene.light_set_receivers):
            # + the VPLs' set (every object), + a last column for points of
            # no known object (object -1: lit by every set)
            receives = np.ones((n_sets + 1, n_objects + 1), bool)
            receives[:n_sets, :n_objects] = scene.light_set_receivers
        flags = np.full(n_sets, SET_SHADOW, np.int32) if flags is None else np.asarray(flags)
        blockers = (np.ones((n_sets, n_objects), bool) if scene.light_set_blockers is None
                    else np.asarray(scene.light_set_blockers, bool))
        vis = (np.full(n_objects, OBJECT_CAMERA | OBJECT_SHADOW, np.int32) if scene.object_visibility is None
               else np.asarray(scene.object_visibility))
        casts = (vis & OBJECT_SHADOW) != 0
        tri_object = (np.zeros(scene.n_triangles, np.int64) if scene.tri_object is None
                      else np.asarray(scene.tri_object, np.int64))
        shadow_class = np.zeros(n_sets + 1, np.int32)
        masks: list = []
        keys: dict = {}
        for s in range(n_sets + 1):   # (a loop over light sets, a handful)
            if s < n_sets and not flags[s] & SET_SHADOW:
                shadow_class[s] = -1
                continue
            objects = casts & (blockers[s] if s < n_sets else True)
            if objects.all():
                continue
            tri_mask = objects[tri_object]
            if not tri_mask.any():
                shadow_class[s] = -1      # (nothing blocks it)
                continue
            key = np.packbits(tri_mask).tobytes()
            if key not in keys:
                masks.append(tri_mask)
                keys[key] = len(masks)
            shadow_class[s] = keys[key]
        group = np.full(n_sets + 1, -1, np.int32)
        if scene.light_set_group is not None:
            group[:n_sets] = scene.light_set_group
        camera = (vis & OBJECT_CAMERA) != 0
        camera_mask = None if camera.all() else camera[tri_object]
        lobes = np.zeros(n_sets + 1, np.int32)
        lobes[:n_sets] = flags & SET_LOBES
        holdout = (vis & OBJECT_HOLDOUT) != 0
        # (a holdout is no catcher: Cycles' kernel_shadow_catcher_is_path_split_bounce)
        catcher = ((vis & OBJECT_CATCHER) != 0) & ~holdout
        seen = {bit: (vis & bit) == 0 for bit in (OBJECT_NO_GLOSSY, OBJECT_NO_TRANSMISSION)}
        return cls(set_of, receives, shadow_class, masks, group, camera_mask, len(scene.light_group_names),
                   lobes if lobes.any() else None, holdout[tri_object] if holdout.any() else None,
                   catcher[tri_object] if catcher.any() else None,
                   *(None if v.all() else v[tri_object] for v in seen.values()))

    # -- the per-point mask ------------------------------------------------
    def receiving(self, points, pt, sets) -> np.ndarray | None:
        """(E,) bool: point pt (E,) receives set sets (E,); None: all do
        (no light linking, or points without objects)."""
        obj = getattr(points, "object", None)
        if self.receives is None or obj is None:
            return None
        return self.receives[sets, np.take(obj, pt)]

    # -- lobes ---------------------------------------------------------------
    @staticmethod
    def lobe_points(points, lobes: int):
        """``points`` with rho_d (SET_NO_DIFFUSE) and / or rho_s at 0,
        the same positions and normals (cached on ``points``, one copy per
        lobe combination): SET_NO_GLOSSY the reflection lobes' (Phong,
        GGX), SET_NO_TRANSMISSION the rough glasses' transmission lobes'
        (microfacet.DIST_GGX_TRANSMISSION rows, dielectric.py)."""
        if not lobes:
            return points
        cache = getattr(points, "_lobe_points", None)
        if cache is None:
            cache = points._lobe_points = {}
        if lobes not in cache:
            out = points.take(np.arange(len(points)))
            if lobes & SET_NO_DIFFUSE:
                out.diffuse = np.zeros_like(out.diffuse)
            if lobes & (SET_NO_GLOSSY | SET_NO_TRANSMISSION):
                from .microfacet import TRANSMISSION_DISTS, lobe_distribution
                transmission = (np.zeros(len(out), bool) if out.ggx is None
                                else (out.ggx[:, 0] > 0) & np.isin(lobe_distribution(out.ggx), TRANSMISSION_DISTS))
                drop = np.zeros(len(out), bool)
                if lobes & SET_NO_GLOSSY:
                    drop |= ~transmission
                if lobes & SET_NO_TRANSMISSION:
                    drop |= transmission
                out.specular = np.where(drop[:, None], np.float32(0), out.specular).astype(np.float32)
                if out.ggx is not None:
                    # (GGX lobes: their Fresnel coefficients, shading.ShadingPoints.ggx)
                    ggx = np.where(drop[:, None], np.float32(0), out.ggx).astype(np.float32)
                    out.ggx = ggx if (ggx[:, 0] > 0).any() else None
                out._glossy = None
            cache[lobes] = out
        return cache[lobes]

    # -- shadow rays -------------------------------------------------------
    def tracer_for(self, tracer, shadow_class: int):
        """The tracer of a shadow class (>= 0): ``tracer`` itself for 0, else
        an Embree scene of the class's blocking triangles, built on first
        use and kept on ``tracer`` (shared by the threads of a render)."""
        if shadow_class == 0:
            return tracer
        return subset_tracer(tracer, self.blocker_masks[shadow_class - 1])


def light_source_sets(scene) -> np.ndarray | None:
    """(L,) int32 the set of each light in the order VPLs.source counts them
    (omni, oriented before any VPL, directional), None without light sets."""
    rules = LightSets.of(scene)
    if rules is None:
        return None
    return np.concatenate([rules.set_of["omni"], rules.set_of["oriented"][:scene.n_oriented - int(scene.n_vpl)],
                           rules.set_of["directional"]]).astype(np.int32)


def particle_rules(scene):
    """What the VPLs' particles follow of the light sets, as Cycles' paths
    do (a VPL at a point x stands for paths whose light, sampled at x,
    reaches x's diffuse lobe): (sets (L,) int32 of light_source_sets,
    emits (L,) bool the lights whose light reaches diffuse lobes (Ray
    Visibility > Diffuse on), receives (S+1,O+1) bool or None: a VPL of a
    light of set s on object o only where receives[s, o] (light linking)).
    None without light sets."""
    sets = light_source_sets(scene)
    if sets is None:
        return None
    rules = LightSets.of(scene)
    emits = np.ones(sets.shape[0], bool)
    if rules.lobes is not None:
        emits = (rules.lobes[sets] & SET_NO_DIFFUSE) == 0
    return sets, emits, rules.receives


def vpl_groups(scene, source) -> np.ndarray | None:
    """(N,) int32 the light group of each VPL's light (VPLs.source: an index
    into the omni, oriented and directional lights of ``scene``, before its
    VPLs), -1 none; None when the lights have no groups or the sources are
    not known (instant_radiosity.with_vpls)."""
    if source is None or scene.light_set_group is None or not np.any(np.asarray(scene.light_set_group) >= 0):
        return None
    rules = LightSets.of(scene)
    return rules.group[light_source_sets(scene)[np.asarray(source, np.int64)]].astype(np.int32)


def of(scene) -> LightSets | None:
    """LightSets.of(scene)."""
    return LightSets.of(scene)


def grid_limit(scene) -> str | None:
    """Why the visibility grid cannot serve this scene, or None: no light's
    shadow rays are blocked by every object (its rays are traced against
    every opaque surface; partly transparent ones and glass it sees
    through, visgrid.grid_occluders)."""
    rules = LightSets.of(scene)
    if rules is not None and not np.any(rules.shadow_class[:-1] == 0):
        return ("no light's shadows are blocked by every object (lights without shadows, objects that "
                "cast none, shadow linking), and its shadow rays see every surface")
    return None


class SubsetTracer:
    """A Tracer over some triangles of a scene (mask (T,) bool): the same
    queries, hit triangles numbered as in the whole scene."""

    def __init__(self, tracer, mask: np.ndarray):
        from .raytrace import Tracer
        self.index = np.flatnonzero(mask).astype(np.int32)
        self._tracer = Tracer(tracer.tri_vertices[self.index], threads=tracer.threads)
        self._parent = tracer
        self.mask = mask
        self.threads = tracer.threads

    def intersect(self, origin, direction, threads=None):
        hits = self._tracer.intersect(origin, direction, threads=threads)
        hit = hits.tri >= 0
        hits.tri[hit] = self.index[hits.tri[hit]]
        self._parent.rays_traced += hits.tri.shape[0]
        return hits

    def occluded(self, origin, direction, tfar, threads=None):
        blocked = self._tracer.occluded(origin, direction, tfar, threads=threads)
        self._parent.rays_traced += blocked.shape[0]
        return blocked

    def close(self):
        self._tracer.close()


_SUBSET_LOCK = threading.Lock()


def subset_tracer(tracer, mask: np.ndarray) -> SubsetTracer:
    """The SubsetTracer of ``mask`` over ``tracer``'s triangles, built once
    per tracer and mask (cached on the tracer)."""
    if isinstance(tracer, SubsetTracer):   # (a subset of a subset: both masks, on the whole scene's tracer)
        mask, tracer = mask & tracer.mask, tracer._parent
    key = np.packbits(mask).tobytes()
    cache = getattr(tracer, "_subsets", None)
    if cache is not None and key in cache:
        return cache[key]
    with _SUBSET_LOCK:
        cache = getattr(tracer, "_subsets", None)
        if cache is None:
            cache = tracer._subsets = {}
        if key not in cache:
            cache[key] = SubsetTracer(tracer, mask)
        return cache[key]
