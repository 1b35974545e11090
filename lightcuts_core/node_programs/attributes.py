"""The per-corner attributes a program reads besides UV maps and colour
attributes, and their layouts: the export writes them (addon/export/mesh.py,
particle_info.py), the input ops read them (ops_input.py, ops_vector.py).

Follows Cycles' object and particle data (intern/cycles/kernel/geom/object.h:
object_location, object_color, object_pass_id, object_random_number;
KernelParticle, scene/particles.cpp).
"""

from __future__ import annotations

import numpy as np


OBJECT_MATRIX = "object_matrix"    # the per-corner attribute: rows of the object's 3 x 4 object-to-world


OBJECT_INFO = "object_info"        # the per-corner attribute: the object's colour (r, g, b, alpha), pass index, random


# the per-corner attribute of Particle Info: the instance's particle (Cycles'
# KernelParticle), PARTICLE_INFO_CHANNELS channels in this order
PARTICLE_INFO = "particle_info"


PARTICLE_INFO_LAYOUT = {"index": (0, 1), "random": (1, 1), "age": (2, 1), "lifetime": (3, 1), "location": (4, 3),
                        "size": (7, 1), "velocity": (8, 3), "angular_velocity": (11, 3)}   # name -> (first, width)


PARTICLE_INFO_CHANNELS = 14


def dummy_particle_row() -> np.ndarray:
    """(PARTICLE_INFO_CHANNELS,) float32: Cycles' dummy particle 0
    (scene/particles.cpp zeroes it), what an object not instanced by a
    particle system reads: 0 but Random = hash_uint2_to_float(0, 0)."""
    from .. import hash as _hash
    row = np.zeros(PARTICLE_INFO_CHANNELS, np.float32)
    zero = np.zeros(1, np.uint32)
    row[PARTICLE_INFO_LAYOUT["random"][0]] = float(_hash.hash_uint(zero, zero)[0]) / 0xFFFFFFFF
    return row
