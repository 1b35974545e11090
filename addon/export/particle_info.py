"""Particle Info per instance: the values Cycles gives an object instanced
by a particle system (Render As Object / Collection), read from the
evaluated depsgraph as Cycles' BlenderSync::sync_dupli_particle does
(intern/cycles/blender/particles.cpp):

- the particle is psys.particles[persistent_id[0]] of the instance's
  particle system (DepsgraphObjectInstance.particle_system); an index past
  the particles (a child particle: "don't handle child particles yet") or
  an instance not made by particles reads Cycles' dummy particle 0
  (lightcuts_core.node_programs.attributes.dummy_particle_row);
- index = persistent_id[0], age = scene.frame_current_final - birth_time,
  lifetime, location, size, velocity, angular_velocity of that particle;
- random = hash_uint2_to_float(index, 0) = hash_uint2(index, 0) / (2^32 - 1)
  (svm_node_particle_info).

Each particle system's arrays are read once (foreach_get); an instance
costs one row lookup. The rows are the attribute
lightcuts_core.node_programs.attributes.PARTICLE_INFO (layout PARTICLE_INFO_LAYOUT).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from lightcuts_core import hash as _hash
from lightcuts_core.node_programs.attributes import PARTICLE_INFO_CHANNELS, PARTICLE_INFO_LAYOUT, dummy_particle_row

DUMMY = dummy_particle_row()


@dataclasses.dataclass
class ParticleRows:
    """The Particle Info rows of one particle system's particles: (N, 14)
    float32 in PARTICLE_INFO_LAYOUT's order."""
    rows: np.ndarray


def read_particles(psys, frame: float) -> ParticleRows:
    """(N, PARTICLE_INFO_CHANNELS) rows of every particle of ``psys`` (an
    evaluated ParticleSystem) at scene frame ``frame`` (frame_current_final)."""
    particles = psys.particles
    n = len(particles)
    rows = np.zeros((n, PARTICLE_INFO_CHANNELS), np.float32)
    if n == 0:
        return ParticleRows(rows)

    def get(prop, width):
        buf = np.empty(n * width, np.float32)
        particles.foreach_get(prop, buf)
        return buf.reshape(n, width) if width > 1 else buf

    def put(name, value):
        first, width = PARTICLE_INFO_LAYOUT[name]
        rows[:, first:first + width] = value.reshape(n, width)

    index = np.arange(n, dtype=np.uint32)
    put("index", index.astype(np.float32))
    # random = hash_uint2_to_float(index, 0) = hash_uint2(index, 0) / (2^32 - 1)
    put("random", (_hash.hash_uint(index, np.zeros(n, np.uint32)).astype(np.float64) / 0xFFFFFFFF).astype(np.float32))
    put("age", np.float32(frame) - get("birth_time", 1))            # age = frame - birth_time
    put("lifetime", get("lifetime", 1))
    put("location", get("location", 3))
    put("size", get("size", 1))
    put("velocity", get("velocity", 3))
    put("angular_velocity", get("angular_velocity", 3))
    return ParticleRows(rows)


class ParticleInfoReader:
    """The Particle Info row of each depsgraph instance, each particle
    system read once (keyed by its pointer). ``depsgraph``'s scene (its
    frame_current_final, for the age) is read with the first particle system
    (the viewport's partial exports pass only objects, never instances)."""

    def __init__(self, depsgraph):
        self._depsgraph = depsgraph
        self._systems: dict = {}

    def row(self, inst) -> list:
        """The PARTICLE_INFO_CHANNELS floats of DepsgraphObjectInstance
        ``inst``: its particle's, or the dummy particle's."""
        psys = getattr(inst, "particle_system", None) if getattr(inst, "is_instance", False) else None
        if psys is None:
            return DUMMY.tolist()
        key = psys.as_pointer()
        table = self._systems.get(key)
        if table is None:
            table = self._systems[key] = read_particles(psys, self._depsgraph.scene.frame_current_final)
        index = int(inst.persistent_id[0])
        if not 0 <= index < table.rows.shape[0]:     # (Cycles: child particles read the dummy)
            return DUMMY.tolist()
        return table.rows[index].tolist()
