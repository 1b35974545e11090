"""Geometry of the evaluated depsgraph -> world-space triangle arrays.

Every visible instance of ``depsgraph.object_instances`` whose object has
surface geometry is exported: meshes (modifiers applied by the evaluated
depsgraph), and curves, surfaces, text and metaballs through
``to_mesh()``/``to_mesh_clear()``. Each unique mesh is read once with the
memcpy-fast attribute buffers (``position``, ``.corner_vert``,
``material_index``, ``corner_normals``) and triangulated in numpy (triangles
and quads split exactly as Blender's own tessellation does; meshes with
n-gons use ``loop_triangles``); its instances are then transformed together
with numpy: positions by the matrix, shading normals by its inverse
transpose (so negative scale keeps correct normals; the winding flips but the
core faces normals towards the viewer anyway).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

GEOMETRY_TYPES = {'MESH', 'CURVE', 'SURFACE', 'FONT', 'META'}
# Objects with nothing to draw: no warning.
SILENT_TYPES = {'EMPTY', 'LIGHT', 'CAMERA', 'ARMATURE', 'LATTICE', 'SPEAKER', 'LIGHT_PROBE'}

_CHUNK_ROWS = 1 << 22  # corners transformed per numpy call (memory bound)


@dataclasses.dataclass
class LocalMesh:
    """One unique mesh in its object space. T triangles."""

    vertices: np.ndarray  # (T,3,3) float32
    normals: np.ndarray  # (T,3,3) float32 corner (shading) normals
    slot: np.ndarray  # (T,) int32 material slot index
    degenerate: int = 0  # zero-area triangles dropped from this mesh

    @property
    def n_triangles(self) -> int:
        return int(self.vertices.shape[0])


@dataclasses.dataclass
class MeshExport:
    tri_vertices: np.ndarray  # (T,3,3) float32 world space
    tri_normals: np.ndarray  # (T,3,3) float32 unit
    tri_material: np.ndarray  # (T,) int32 into the MaterialTable
    warnings: list
    stats: dict


def _tessellate(loop_start: np.ndarray, loop_total: np.ndarray, positions: np.ndarray,
                corner_vert: np.ndarray):
    """Corner (loop) indices (T,3) and polygon of each triangle (T,) for a
    mesh of triangles and quads, identical to Blender's tessellation: a quad
    (0,1,2,3) is split into (0,1,2),(0,2,3), or into (0,1,3),(1,2,3) when the
    first split is folded (``is_quad_flip_v3_first_third_fast``)."""
    n_tris = loop_total - 2
    first = np.cumsum(n_tris) - n_tris  # first triangle of each polygon
    total = int(n_tris.sum())
    loops = np.empty((total, 3), np.int32)
    tri_poly = np.repeat(np.arange(loop_start.shape[0], dtype=np.int32), n_tris)

    tri = np.flatnonzero(loop_total == 3)
    if tri.size:
        loops[first[tri]] = loop_start[tri, None] + np.arange(3, dtype=np.int32)
    quad = np.flatnonzero(loop_total == 4)
    if quad.size:
        lq = loop_start[quad, None] + np.arange(4, dtype=np.int32)
        v = positions[corner_vert[lq]]  # (Q,4,3)
        d13 = v[:, 2] - v[:, 0]
        cross_a = _cross(v[:, 1] - v[:, 0], d13)
        cross_b = _cross(v[:, 3] - v[:, 0], d13)
        flip = np.einsum("ij,ij->i", cross_a, cross_b) > 0
        a = np.where(flip[:, None], lq[:, [0, 1, 3]], lq[:, [0, 1, 2]])
        b = np.where(flip[:, None], lq[:, [1, 2, 3]], lq[:, [0, 2, 3]])
        loops[first[quad]] = a
        loops[first[quad] + 1] = b
    return loops, tri_poly


def read_mesh(mesh) -> LocalMesh | None:
    """A Blender mesh -> LocalMesh (None without faces). No per-element
    Python loop: attribute buffers + numpy."""
    n_poly = len(mesh.polygons)
    n_vert = len(mesh.vertices)
    n_loop = len(mesh.loops)
    if n_poly == 0 or n_vert == 0:
        return None
    attrs = mesh.attributes
    positions = np.empty(n_vert * 3, np.float32)
    attrs["position"].data.foreach_get("vector", positions)
    positions = positions.reshape(-1, 3)
    corner_vert = np.empty(n_loop, np.int32)
    attrs[".corner_vert"].data.foreach_get("value", corner_vert)

    loop_total = np.empty(n_poly, np.int32)
    mesh.polygons.foreach_get("loop_total", loop_total)
    if loop_total.max() <= 4 and loop_total.min() >= 3:
        loop_start = np.empty(n_poly, np.int32)
        mesh.polygons.foreach_get("loop_start", loop_start)
        tri_loops, tri_poly = _tessellate(loop_start, loop_total, positions, corner_vert)
    else:  # n-gons: Blender's own (ear-clipping) tessellation
        n_tri = len(mesh.loop_triangles)
        tri_loops = np.empty(n_tri * 3, np.int32)
        mesh.loop_triangles.foreach_get("loops", tri_loops)
        tri_loops = tri_loops.reshape(-1, 3)
        tri_poly = np.empty(n_tri, np.int32)
        mesh.loop_triangle_polygons.foreach_get("value", tri_poly)
    if tri_loops.shape[0] == 0:
        return None

    corner_normals = np.empty(n_loop * 3, np.float32)
    mesh.corner_normals.foreach_get("vector", corner_normals)
    corner_normals = corner_normals.reshape(-1, 3)

    mat_attr = attrs.get("material_index")
    if mat_attr is not None and mat_attr.domain == 'FACE':
        face_mat = np.empty(n_poly, np.int32)
        mat_attr.data.foreach_get("value", face_mat)
        slot = face_mat[tri_poly]
    else:
        slot = np.zeros(tri_loops.shape[0], np.int32)

    vertices = positions[corner_vert[tri_loops]]
    normals = corner_normals[tri_loops]
    # Zero-area triangles, found once per unique mesh in its own space (a
    # non-singular transform keeps them degenerate and the others not); the
    # threshold is the core's (Scene.drop_degenerate_triangles).
    lo = np.array([positions[:, i].min() for i in range(3)])
    hi = np.array([positions[:, i].max() for i in range(3)])
    diag2 = max(float(np.sum((hi - lo) ** 2)), 1e-24)
    cross = _cross(vertices[:, 1] - vertices[:, 0], vertices[:, 2] - vertices[:, 0])
    area2 = np.einsum("ij,ij->i", cross, cross)  # (2 area)^2
    keep = area2 > (1e-12 * diag2) ** 2
    degenerate = int(keep.size - np.count_nonzero(keep))
    if degenerate:
        vertices, normals, slot = vertices[keep], normals[keep], slot[keep]
        if vertices.shape[0] == 0:
            return None
    return LocalMesh(np.ascontiguousarray(vertices), np.ascontiguousarray(normals),
                     np.ascontiguousarray(slot, dtype=np.int32), degenerate)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (N,3) arrays (np.cross is slow on small ones)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), np.result_type(a, b))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def _inv3(m: np.ndarray) -> np.ndarray:
    """Inverses of (K,3,3) matrices by cofactors (np.linalg.inv costs more
    per call than the whole transform of a small mesh)."""
    r0, r1, r2 = m[:, 0], m[:, 1], m[:, 2]
    c0 = _cross(r1, r2)
    c1 = _cross(r2, r0)
    c2 = _cross(r0, r1)
    det = np.einsum("ij,ij->i", r0, c0)
    return np.stack([c0, c1, c2], axis=2) / det[:, None, None]


def _transform_group(local: LocalMesh, matrices: np.ndarray, out_v: np.ndarray,
                     out_n: np.ndarray) -> None:
    """Write K instances of ``local`` (matrices (K,4,4)) into out_v/out_n of
    shape (K*T,3,3)."""
    t = local.n_triangles
    k_total = matrices.shape[0]
    rows = 3 * t
    per_chunk = max(1, _CHUNK_ROWS // max(rows, 1))
    lv = local.vertices.reshape(1, rows, 3)
    ln = local.normals.reshape(1, rows, 3)
    for k0 in range(0, k_total, per_chunk):
        k1 = min(k_total, k0 + per_chunk)
        m = matrices[k0:k1].astype(np.float32)
        rot = m[:, :3, :3]
        wv = np.matmul(lv, rot.transpose(0, 2, 1))
        wv += m[:, None, :3, 3]
        # n' = R^-T n, i.e. row vectors n @ R^-1.
        inv = _inv3(rot.astype(np.float64)).astype(np.float32)
        wn = np.matmul(ln, inv)
        out_v[k0 * t:k1 * t] = wv.reshape(-1, 3, 3)
        out_n[k0 * t:k1 * t] = wn.reshape(-1, 3, 3)
        _normalise_normals(out_v[k0 * t:k1 * t], out_n[k0 * t:k1 * t])


def _normalise_normals(tri_vertices: np.ndarray, tri_normals: np.ndarray) -> None:
    """Unit shading normals in place; zero-length ones become the face normal."""
    flat = tri_normals.reshape(-1, 3)
    sq = np.einsum("ij,ij->i", flat, flat)
    good = sq > 1e-30
    with np.errstate(divide="ignore"):
        scale = 1.0 / np.sqrt(sq)
    if good.all():
        flat *= scale[:, None]
        return
    scale[~good] = 0.0
    flat *= scale[:, None]
    bad_rows = np.flatnonzero(~good)
    bad_tri = np.unique(bad_rows // 3)
    v = tri_vertices[bad_tri]
    fn = _cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    fl = np.linalg.norm(fn, axis=1, keepdims=True)
    fn = np.where(fl > 1e-30, fn / np.maximum(fl, 1e-30), np.array([0, 0, 1], np.float32))
    flat[bad_rows] = fn[np.searchsorted(bad_tri, bad_rows // 3)]


def export_meshes(depsgraph, material_table) -> MeshExport:
    """All visible surface geometry of ``depsgraph`` in world space."""
    warnings: list[str] = []
    warned: set = set()
    cache: dict = {}  # geometry key -> LocalMesh or None
    groups: dict = {}  # geometry key -> [matrices], [slot maps]
    slot_maps: dict = {}
    stats = {"instances": 0, "skipped_non_finite": 0, "skipped_singular": 0,
             "types": {}}

    for inst in depsgraph.object_instances:
        ob = inst.object
        ob_type = ob.type
        stats["types"][ob_type] = stats["types"].get(ob_type, 0) + 1
        if ob_type not in GEOMETRY_TYPES:
            if ob_type not in SILENT_TYPES and ob.name not in warned:
                warned.add(ob.name)
                warnings.append(f"Object '{ob.name}': type {ob_type} is not supported; skipped")
            continue
        if not inst.show_self:
            continue
        mw = inst.matrix_world.copy()  # copied inside the loop
        name = ob.name
        det = mw.to_3x3().determinant()
        if not (math.isfinite(det) and math.isfinite(sum(mw.translation))):
            stats["skipped_non_finite"] += 1
            if ("nan", name) not in warned:
                warned.add(("nan", name))
                warnings.append(f"Object '{name}': its transform contains NaN or infinite values; skipped")
            continue
        if abs(det) < 1e-30:
            stats["skipped_singular"] += 1
            continue
        matrix = np.array(mw, np.float32)

        if ob_type == 'MESH':
            data = ob.data
            key = ("mesh", data.as_pointer())
            if key not in cache:
                cache[key] = read_mesh(data)
        else:
            key = ("to_mesh", ob.as_pointer(), ob.data.as_pointer() if ob.data else 0)
            if key not in cache:
                try:
                    mesh = ob.to_mesh()
                except RuntimeError:
                    mesh = None
                try:
                    cache[key] = read_mesh(mesh) if mesh is not None else None
                finally:
                    ob.to_mesh_clear()
        local = cache[key]
        if local is None:
            continue

        map_key = (ob.as_pointer(), key)
        slot_map = slot_maps.get(map_key)
        if slot_map is None:
            mats = [material_table.index(s.material) for s in ob.material_slots]
            slot_map = np.array(mats or [0], np.int32)
            slot_maps[map_key] = slot_map
        group = groups.setdefault(key, ([], []))
        group[0].append(matrix)
        group[1].append(slot_map)
        stats["instances"] += 1

    total = sum(cache[key].n_triangles * len(g[0]) for key, g in groups.items())
    tri_vertices = np.empty((total, 3, 3), np.float32)
    tri_normals = np.empty((total, 3, 3), np.float32)
    tri_material = np.empty(total, np.int32)
    offset = 0
    for key, (matrices, maps) in groups.items():
        local = cache[key]
        t = local.n_triangles
        k = len(matrices)
        _transform_group(local, np.stack(matrices), tri_vertices[offset:offset + k * t],
                         tri_normals[offset:offset + k * t])
        # Blender clamps out-of-range material indices to the last slot.
        out_m = tri_material[offset:offset + k * t].reshape(k, t)
        if all(m is maps[0] for m in maps):
            out_m[:] = maps[0][np.clip(local.slot, 0, maps[0].shape[0] - 1)]
        else:
            for i, slot_map in enumerate(maps):
                out_m[i] = slot_map[np.clip(local.slot, 0, slot_map.shape[0] - 1)]
        offset += k * t
    stats["triangles"] = total
    stats["degenerate"] = sum(cache[key].degenerate * len(g[0]) for key, g in groups.items())
    stats["unique_meshes"] = sum(1 for v in cache.values() if v is not None)
    return MeshExport(tri_vertices, tri_normals, tri_material, warnings, stats)
