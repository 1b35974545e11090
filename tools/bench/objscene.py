"""The LBL conference room (Anat Grynberg & Greg Ward, 1991) as a ``Scene``.

Credit: conference room model by Anat Grynberg and Greg Ward, Lawrence
Berkeley Laboratory; any file built from it must carry that credit.

``load_conference`` reads the triangulated OBJ (gzipped or not) + MTL from
``blend_scenes/conference`` of this repository (parsing is vectorised: the whole file is read,
split into lines, and the 'v' and 'f' lines are converted with numpy) and
turns the 24 fluorescent troffers of ``fixtures.json`` into oriented lights
with ``conversions.area_light_to_oriented``.

Axes: the OBJ is Y up; Blender is Z up; (x, y, z)_blender = (x, -z, y)_obj
(Blender's OBJ importer's default axis conversion). fixtures.json is already
in Blender axes.

Materials: the MTL carries the original Radiance definition of every material
as a comment (``# radiance: plastic r g b spec rough``), which is used when
present:
- plastic: diffuse rho_d = colour * (1 - spec) (Radiance's split). The
  plastics' specularity is 0 .. 0.05: the glossy part is kept only when it is
  clearly present (spec >= GLOSSY_MIN, i.e. never for these plastics), since a
  2-5 % highlight of exponent 200-1000 under discrete lights would only add
  speckle;
- metal: rho_d = colour * (1 - spec), rho_s = colour * spec, exponent = Ns
  (the MTL's Ns is 2/roughness^2 - 2, clamped to 1000 for roughness 0);
- glass (window panes, a transparent plastic): the model has no transmission,
  so a dark surface (rho_d 0) with the glass's weak reflection as glossy;
- glow / light: black (rho_d 0). The troffers' own polygons (lum_bright) are
  removed from the geometry by default: they are represented by the lights,
  which lie on them (4 mm below the ceiling).
Without a Radiance comment Kd is the diffuse albedo and (Ks, Ns) the glossy
part when max(Ks) >= GLOSSY_MIN, scaled so that rho_d + rho_s <= 1.
"""

from __future__ import annotations

import gzip
import json
import math
import os
import re

import numpy as np

from lightcuts_core import conversions
from lightcuts_core.camera import look_at
from lightcuts_core.scene import Scene, SceneError, face_normals

GLOSSY_MIN = 0.1            # minimum specular albedo kept as a glossy lobe
FIXTURE_MATERIAL = "lum_bright"
CREDIT = "Conference room: Anat Grynberg and Greg Ward, Lawrence Berkeley Laboratory, 1991"


# --------------------------------------------------------------------------
# OBJ / MTL parsing
# --------------------------------------------------------------------------
def _obj_to_blender(v):
    """(x, y, z)_blender = (x, -z, y)_obj for points (n,3)."""
    return np.stack([v[:, 0], -v[:, 2], v[:, 1]], axis=1)


def read_obj(obj_path):
    """Parse a triangle/polygon OBJ (only 'v', 'f', 'usemtl', 'mtllib' used).

    A path ending in .gz is read through gzip. Faces may be polygons (fan-triangulated: (0, j, j+1), j = 1..k-2) and use
    positive or negative (relative) indices, with or without '/vt/vn' parts.

    Returns (vertices (V,3) float64 in OBJ axes, triangles (T,3) int64 indices,
    triangle material names (T,) object array, mtllib file name or None).
    """
    opener = gzip.open if os.fspath(obj_path).endswith(".gz") else open
    with opener(obj_path, "rt", encoding="utf-8", errors="replace") as f:
        text = f.read()
    lines = np.array(text.splitlines(), dtype=object)
    first = np.array([ln[:2] for ln in lines], dtype=object)
    is_v = first == "v "
    is_f = first == "f "
    is_mtl = np.array([ln.startswith("usemtl") for ln in lines])
    mtllib = next((ln.split(None, 1)[1].strip() for ln in lines[:200] if ln.startswith("mtllib")), None)

    # vertices: one float parse of all 'v' lines
    vtext = " ".join(lines[is_v]).replace("v ", " ")
    verts = np.array(vtext.split(), dtype=np.float64)
    if verts.size % 3:
        # 'v x y z w' or vertex colours: keep the first three numbers per line
        verts = np.array([ln.split()[1:4] for ln in lines[is_v]], dtype=np.float64).ravel()
    verts = verts.reshape(-1, 3)

    # faces: one token stream for all 'f' lines; 'f' markers separate faces
    face_lines = lines[is_f]
    ftext = " ".join(face_lines)
    if "/" in ftext:
        ftext = re.sub(r"/[^\s]*", "", ftext)
    tokens = np.array(ftext.split(), dtype=object)
    marker = tokens == "f"
    face_of_token = np.cumsum(marker) - 1                 # face index of each token
    idx = np.array(tokens[~marker], dtype=np.int64)
    face_of_idx = face_of_token[~marker]
    n_faces = int(marker.sum())
    counts = np.bincount(face_of_idx, minlength=n_faces)  # corners per face
    if np.any(counts < 3):
        raise SceneError(f"tri_vertices: {obj_path} has a face with fewer than 3 corners")

    # relative indices: -k is the k-th vertex defined before that face line
    line_no = np.flatnonzero(is_f)
    v_before = np.cumsum(is_v)[line_no]                   # vertices defined up to the line
    vb = v_before[face_of_idx]
    idx = np.where(idx < 0, vb + idx, idx - 1)
    if idx.size and (idx.min() < 0 or idx.max() >= verts.shape[0]):
        raise SceneError(f"tri_vertices: {obj_path} has a face index out of range")

    # fan triangulation: face with k corners starting at s -> (s, s+j, s+j+1)
    starts = np.concatenate(([0], np.cumsum(counts)[:-1]))
    n_tri = counts - 2
    tri_face = np.repeat(np.arange(n_faces), n_tri)
    tri_start = np.concatenate(([0], np.cumsum(n_tri)[:-1]))
    j = np.arange(tri_face.size) - tri_start[tri_face] + 1
    s = starts[tri_face]
    tris = np.stack([idx[s], idx[s + j], idx[s + j + 1]], axis=1)

    # material of each face: the last 'usemtl' line before it
    mtl_lines = np.flatnonzero(is_mtl)
    mtl_names = np.array([ln.split(None, 1)[1].strip() if len(ln.split()) > 1 else ""
                          for ln in lines[mtl_lines]] + [""], dtype=object)
    which = np.searchsorted(mtl_lines, line_no) - 1       # -1: no usemtl yet -> ""
    face_mat = mtl_names[np.where(which >= 0, which, len(mtl_lines))]
    return verts, tris, face_mat[tri_face], mtllib


def read_mtl(mtl_path):
    """Parse an MTL file. Returns a list of dicts (in file order) with keys
    name, Kd, Ks (3-tuples), Ns, Pm (float) and radiance (the
    '# radiance: type values...' comment split into words, or None)."""
    materials = []
    cur = None
    with open(mtl_path, "r", encoding="utf-8", errors="replace") as f:
        for line in f.read().splitlines():          # a few hundred lines
            words = line.split()
            if not words:
                continue
            if words[0] == "newmtl":
                cur = {"name": line.split(None, 1)[1].strip(), "Kd": (0.8, 0.8, 0.8),
                       "Ks": (0.0, 0.0, 0.0), "Ns": 0.0, "Pm": 0.0, "radiance": None}
                materials.append(cur)
            elif cur is None:
                continue
            elif words[0] in ("Kd", "Ks") and len(words) >= 4:
                cur[words[0]] = tuple(float(w) for w in words[1:4])
            elif words[0] in ("Ns", "Pm") and len(words) >= 2:
                cur[words[0]] = float(words[1])
            elif words[0] == "#" and len(words) > 2 and words[1] == "radiance:":
                cur["radiance"] = words[2:]
    return materials


def material_arrays(materials):
    """MTL dicts -> (diffuse (M,3), specular (M,3), exponent (M,)) float32,
    following the mapping in the module docstring."""
    m = len(materials)
    diffuse = np.zeros((m, 3))
    specular = np.zeros((m, 3))
    exponent = np.zeros(m)
    for i, mat in enumerate(materials):             # one entry per material
        kd = np.array(mat["Kd"], np.float64)
        ks = np.array(mat["Ks"], np.float64)
        ns = float(mat["Ns"])
        rad = mat["radiance"]
        kind = rad[0] if rad else None
        nums = []
        if rad:
            try:
                nums = [float(w) for w in rad[1:]]
            except ValueError:
                nums = []
        if kind in ("plastic", "metal") and len(nums) >= 5:
            colour, spec = np.array(nums[:3]), nums[3]
            diffuse[i] = colour * (1.0 - spec)                       # Radiance split
            rho_s = (colour * spec) if kind == "metal" else np.full(3, spec)
            if rho_s.max() >= GLOSSY_MIN and ns > 0:
                specular[i], exponent[i] = rho_s, ns
        elif kind == "glass":
            diffuse[i] = 0.0
            specular[i], exponent[i] = ks, (ns if ns > 0 else 1000.0)
        elif kind in ("light", "glow", "illum", "spotlight"):
            diffuse[i] = 0.0
        else:
            diffuse[i] = kd
            if ks.max() >= GLOSSY_MIN and ns > 0:
                specular[i], exponent[i] = ks, ns
            total = (diffuse[i] + specular[i]).max()
            if total > 1.0:
                diffuse[i] /= total
                specular[i] /= total
    diffuse = np.clip(diffuse, 0.0, 1.0)
    specular = np.clip(specular, 0.0, 1.0)
    exponent = np.clip(exponent, 0.0, 10000.0)
    return diffuse.astype(np.float32), specular.astype(np.float32), exponent.astype(np.float32)


# --------------------------------------------------------------------------
# scene
# --------------------------------------------------------------------------
# Camera placed like Walter et al. 2005, figure 1: inside the room at its east end
# (in front of the shaft at x > 8.8), at eye height, looking along the room's
# length (-x) over the table (x 2.9..6.6, y 3.0..4.3) and chairs towards the
# chalkboard wall. Blender axes, metres.
CAMERA_EYE = (8.55, 4.9, 1.7)
CAMERA_TARGET = (3.5, 3.4, 0.6)


def read_fixtures(fixtures_json_path):
    """fixtures.json -> (centre (F,3), normal (F,3), u_axis (F,3), size (F,2),
    radiance (F,)) in Blender axes; u_axis is the direction of size[:, 0]
    (taken from the corners)."""
    with open(fixtures_json_path, "r", encoding="utf-8") as f:
        data = json.load(f)
    fx = data["fixtures"]
    corners = np.array([d["corners_m"] for d in fx], np.float64)      # (F,4,3)
    centre = np.array([d["center_m"] for d in fx], np.float64)
    normal = np.array([d["normal"] for d in fx], np.float64)
    size = np.array([d["size_m"] for d in fx], np.float64)
    radiance = np.array([d["radiance_W_sr_m2"] for d in fx], np.float64)
    e01 = corners[:, 1] - corners[:, 0]
    e12 = corners[:, 2] - corners[:, 1]
    # the edge whose length matches size[:, 0] gives the u axis
    use01 = np.abs(np.linalg.norm(e01, axis=1) - size[:, 0]) <= np.abs(
        np.linalg.norm(e12, axis=1) - size[:, 0])
    u = np.where(use01[:, None], e01, e12)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return centre, normal, u, size, radiance


def load_conference(obj_path, fixtures_json_path, n_lights=4000, width=640, height=480, seed=0,
                    keep_fixture_geometry=False, fov=math.radians(60.0)) -> Scene:
    """The conference room: 63,766 OBJ triangles (minus the 48 of the 24
    troffer polygons unless ``keep_fixture_geometry``), 37+ materials from
    the MTL (``mat_names``), per-triangle face normals as shading normals
    (orientation in the OBJ is inconsistent; the renderer faces them to the
    viewer), and ``n_lights`` oriented lights: the 24 down-facing 1.156 x
    0.546 m troffers of radiance 1.55 W/(sr m^2) per channel, each converted
    with ``area_light_to_oriented`` into n_lights/24 stratified samples (the
    first n_lights % 24 fixtures get one more; ~167 each for 4000). Camera:
    perspective, ``fov`` (60 deg), like Walter et al. 2005, figure 1 (CAMERA_EYE ->
    CAMERA_TARGET)."""
    for p in (obj_path, fixtures_json_path):
        if not os.path.isfile(p):
            raise SceneError(f"conference: file not found: {p}")
    verts, tris, tri_mat_names, mtllib = read_obj(obj_path)
    mtl_path = os.path.join(os.path.dirname(os.fspath(obj_path)), mtllib or "conference.mtl")
    materials = read_mtl(mtl_path) if os.path.isfile(mtl_path) else []
    names = [m["name"] for m in materials]
    # triangles using an unknown material get an extra grey diffuse entry
    unknown = sorted(set(tri_mat_names.tolist()) - set(names))
    for name in unknown:
        materials.append({"name": name or "default", "Kd": (0.6, 0.6, 0.6), "Ks": (0, 0, 0),
                          "Ns": 0.0, "Pm": 0.0, "radiance": None})
        names.append(name)
    lookup = {name: i for i, name in enumerate(names)}
    uniq, inv = np.unique(tri_mat_names.astype(str), return_inverse=True)
    tri_material = np.array([lookup[u] for u in uniq], np.int32)[inv]

    if not keep_fixture_geometry and FIXTURE_MATERIAL in lookup:
        keep = tri_material != lookup[FIXTURE_MATERIAL]
        tris, tri_material = tris[keep], tri_material[keep]

    vb = _obj_to_blender(verts)
    tri_vertices = np.ascontiguousarray(vb[tris], np.float32)           # (T,3,3)
    fn = face_normals(tri_vertices)
    diffuse, specular, exponent = material_arrays(materials)

    centre, normal, u_axis, size, radiance = read_fixtures(fixtures_json_path)
    n_fix = centre.shape[0]
    n_lights = int(n_lights)
    counts = np.full(n_fix, n_lights // n_fix)
    counts[: n_lights % n_fix] += 1
    parts = [conversions.area_light_to_oriented(
        centre[i], normal[i], u_axis[i], size[i, 0], size[i, 1], "RECTANGLE",
        np.full(3, radiance[i]), int(counts[i]), seed + 7919 * i)
        for i in range(n_fix)]                          # one call per fixture (24)

    scene = Scene(
        tri_vertices=tri_vertices,
        tri_normals=np.repeat(fn[:, None, :], 3, axis=1),
        tri_material=tri_material,
        mat_diffuse=diffuse, mat_specular=specular, mat_exponent=exponent,
        camera_to_world=look_at(CAMERA_EYE, CAMERA_TARGET), camera_type="PERSP",
        camera_fov=float(fov), width=int(width), height=int(height),
        clip_start=0.01, clip_end=100.0,
        oriented_position=np.concatenate([p[0] for p in parts]),
        oriented_normal=np.concatenate([p[1] for p in parts]),
        oriented_intensity=np.concatenate([p[2] for p in parts]),
        mat_names=tuple(names),
    )
    scene.drop_degenerate_triangles()
    return scene.validate()


def conference_dir() -> str:
    """<repo>/blend_scenes/conference (this file is <repo>/tools/bench/objscene.py)."""
    repo = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    return os.path.join(repo, "blend_scenes", "conference")


def conference_scene(n_lights=4000, width=640, height=480, seed=0, **kwargs) -> Scene:
    """``load_conference`` on the files in ``conference_dir()``; raises
    SceneError naming the expected folder when they are missing."""
    folder = conference_dir()
    obj = os.path.join(folder, "conference.obj.gz")
    fixtures = os.path.join(folder, "fixtures.json")
    if not (os.path.isfile(obj) and os.path.isfile(fixtures)):
        raise SceneError(
            f"conference: scene files not found: expected conference.obj.gz and fixtures.json in "
            f"{folder}")
    return load_conference(obj, fixtures, n_lights=n_lights, width=width, height=height,
                           seed=seed, **kwargs)
