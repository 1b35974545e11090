"""The converters of Blender's Texture menu: Image (UDIM tiles, the footprint's
coordinates), Environment, Sky, IES, Checker, Gradient, Noise, Voronoi,
Wave, Magic, Brick, Gabor, White Noise, and a texture node's own TexMapping
-> the ops of lightcuts_core/node_programs/ops_texture_image.py and
ops_texture_procedural.py.

``TextureNodes``: a mixin of nodes.ProgramBuilder (the converters' convention is there).
"""

from __future__ import annotations

import math

from lightcuts_core import node_programs
from lightcuts_core.texture_mapping import TextureMapping

from .node_sources import _source


# a node's noise_dimensions / voronoi_dimensions -> the count (Cycles' dimensions)
DIMENSIONS = {"1D": 1, "2D": 2, "3D": 3, "4D": 4}


def _texture_mapping(node):
    """The lightcuts_core.texture_mapping.TextureMapping of a texture node's
    own TexMapping (node.texture_mapping: what Cycles reads of it), or None
    for a node without one."""
    tm = getattr(node, "texture_mapping", None)
    if tm is None:
        return None
    return TextureMapping(tuple(tm.translation), tuple(tm.rotation), tuple(tm.scale), tm.vector_type,
                          (tm.mapping_x, tm.mapping_y, tm.mapping_z))


class TextureNodes:
    """Texture nodes' converters (a ProgramBuilder mixin)."""

    def _interpolation(self, node):
        """An image node's interpolation as rendered: Linear or Closest;
        Cubic and Smart named and rendered as Linear."""
        interp = node.interpolation
        if interp not in ("Linear", "Closest"):
            self.problems.append(f"interpolation '{interp}' of {node.name} is rendered as Linear")
            return "Linear"
        return interp

    def _missing_texture(self, node, image, name):
        """Output ``name`` (Color or Alpha) of an image texture node whose
        image has no pixels (a missing, truncated, empty or unreadable file):
        Cycles' missing texture, node_programs.ops_texture_image.TEX_IMAGE_MISSING (magenta,
        alpha 1), as Cycles' image manager substitutes "a 1x1 pixels pink
        image" for an image that fails to load (scene/image.cpp), named in a
        warning with the node and the image's file."""
        problem = (f"{node.name}: image '{image.name}' has no pixels (missing or unreadable file "
                   f"'{image.filepath}'); rendered magenta, as Cycles' missing texture")
        if problem not in self.problems:  # (once for its Color and Alpha outputs)
            self.problems.append(problem)
        r, g, b, a = node_programs.ops_texture_image.TEX_IMAGE_MISSING
        return self.emit("const", [[r, g, b]]) if name == "Color" else self.emit("const", [[a]])

    def _n_ShaderNodeTexImage(self, node, sock, name, feeds):
        image = node.image
        if image is None:
            # Cycles: a texture without an image is magenta... but black in 5.0's SVM
            # (image_texture with no slot returns (0,0,0,1)); use black.
            self.problems.append(f"Image Texture '{node.name}' has no image; rendered black")
            return self.emit("const", [[0.0, 0.0, 0.0]]) if name == "Color" else self.emit("const", [[1.0]])
        tiles = None
        if image.source == 'TILED':
            tiles, why = self.textures.tiles(image)
            if tiles is None:
                self.problems.append(f"UDIM image '{image.name}' of {node.name}: only the first tile is "
                                     f"rendered ({why})")
            elif why:
                self.problems.append(f"UDIM image '{image.name}' of {node.name}: {why}")
        if node.projection != 'FLAT':
            self.problems.append(f"projection {node.projection} of {node.name} is not supported (flat)")
        idx = self.textures.index(image)
        if idx is None:
            return self._missing_texture(node, image, name)
        interp = self._interpolation(node)
        vec = self.vector_or(node, "Vector", "uv:")
        self.texture_ids.add(idx)
        fp_attr = self._coordinate_source(node.inputs.get("Vector"))
        params = {"texture": idx, "interpolation": interp, "extension": node.extension, "footprint_attr": fp_attr}
        if tiles:
            params["tiles"] = tiles
            self.texture_ids.update(t for _, t in tiles)
        reg = self.emit("tex_image", [vec], params, varying=True)
        return reg if name == "Color" else reg + 1

    def _n_ShaderNodeTexEnvironment(self, node, sock, name, feeds):
        # Cycles svm_node_tex_environment (lightcuts_core.environment_texture):
        # the Vector a direction (unlinked: the hit's world position,
        # SocketType::LINK_POSITION), then the node's own TexMapping
        image = node.image
        if image is None:
            self.problems.append(f"Environment Texture '{node.name}' has no image; rendered black")
            return self.emit("const", [[0.0, 0.0, 0.0]]) if name == "Color" else self.emit("const", [[1.0]])
        idx = self.textures.index(image)
        if idx is None:
            return self._missing_texture(node, image, name)
        interp = self._interpolation(node)
        self.texture_ids.add(idx)
        reg = self._once(node, lambda: self.emit(
            "tex_environment", [self._vector_or_position(node)],
            {"texture": idx, "projection": node.projection, "interpolation": interp}, varying=True))
        return reg if name == "Color" else reg + 1

    def _n_ShaderNodeTexSky(self, node, sock, name, feeds):
        # Cycles svm_node_tex_sky: Preetham evaluated (lightcuts_core.sky, its
        # constants as SkyTextureNode::compile); Hosek / Wilkie and the
        # Nishita skies need Cycles' precomputed tables: baked (addon/bake.py)
        if node.sky_type != 'PREETHAM':
            return self._unsupported(node, feeds, f"of type {node.sky_type}", sock=sock)
        from lightcuts_core.sky import preetham_sky
        sky = preetham_sky(tuple(node.sun_direction), float(node.turbidity))
        return self.emit("tex_sky_preetham", [self.vector_or(node, "Vector", "generated")],
                         {"theta": sky.theta, "phi": sky.phi, "zenith": [float(x) for x in sky.zenith],
                          "perez": [[float(x) for x in row] for row in sky.perez]}, varying=True)

    def _n_ShaderNodeTexIES(self, node, sock, name, feeds):
        # Cycles svm_node_ies (lightcuts_core.ies, the lights' profiles: one
        # home): the profile of the node's text block or file, of the Vector's
        # direction (unlinked: the incoming direction, sd->wi), times Strength
        from lightcuts_core.ies import IESError
        from .light_nodes import ies_node_profile
        try:
            profile = ies_node_profile(node)
        except IESError as exc:
            return self._unsupported(node, feeds, f"(its profile cannot be read: {exc})", sock=sock)
        vector = self._vector_or_position(node, "incoming")
        return self.emit("tex_ies", [vector, self.input(node, "Strength", 'float')],
                         {"h_angles": profile.h_angles.tolist(), "v_angles": profile.v_angles.tolist(),
                          "intensity": profile.intensity.tolist()}, varying=True)

    def _vector_or_position(self, node, which="position"):
        """A texture's Vector input whose default is the hit's position
        (Cycles' LINK_POSITION; which "incoming": the direction towards the
        viewer, LINK_TEXTURE_INCOMING), then the node's own TexMapping."""
        return self._texture_vector(node, "Vector",
                                    lambda: self.emit("geometry", [], {"which": which}, varying=True))

    def vector_or(self, node, key, default_attr):
        """A texture's Vector input, or its default coordinates when unlinked
        (image textures: the active UV map; procedural: Generated), then the
        node's own TexMapping."""
        return self._texture_vector(node, key, lambda: self.attribute(default_attr))

    def _texture_vector(self, node, key, unlinked):
        """The register of a texture's vector input ``key``: its value when
        linked (or fed by a Group node's unlinked input), else ``unlinked()``
        (the node's default coordinates, emitted only then); then the node's
        own TexMapping (Cycles' TextureMapping::compile_begin, before the
        texture)."""
        sock = node.inputs.get(key)
        if self.linked(sock) or (sock is not None and
                                 _source(sock, self.path).default.as_pointer() != sock.as_pointer()):
            vector = self.input(node, key, 'vector')
        else:
            vector = unlinked()
        mapping = _texture_mapping(node)
        if mapping is None or mapping.skip():
            return vector
        return self.emit("tex_mapping", [vector], {"matrix": [float(x) for x in mapping.matrix().ravel()],
                                                   "normalize": mapping.type == "NORMAL"})

    def _coordinate_source(self, sock):
        """The attribute name a texture's coordinates derive from (for the mip
        level's scale), following Mapping / reroutes; 'uv:' when unlinked."""
        cur, path = sock, self.path
        for _ in range(16):
            if cur is None:
                return None
            src = _source(cur, path)
            node, out, path = src.node, src.out, src.path
            if node is None:
                return "uv:"
            if node.bl_idname == 'ShaderNodeUVMap':
                return "uv:" + node.uv_map
            if node.bl_idname == 'ShaderNodeTexCoord':
                return {"UV": "uv:", "Generated": "generated", "Object": "object"}.get(out.name)
            if node.bl_idname == 'ShaderNodeMapping':
                cur = node.inputs.get("Vector")
                continue
            return None
        return None

    def _n_ShaderNodeTexChecker(self, node, sock, name, feeds):
        reg = self.emit("tex_checker", [self.vector_or(node, "Vector", "generated"),
                                        self.input(node, "Color1", 'vector'), self.input(node, "Color2", 'vector'),
                                        self.input(node, "Scale", 'float')], varying=True)
        return reg if name == "Color" else reg + 1

    def _n_ShaderNodeTexGradient(self, node, sock, name, feeds):
        reg = self.emit("tex_gradient", [self.vector_or(node, "Vector", "generated")],
                        {"type": node.gradient_type}, varying=True)
        return reg if name == "Color" else reg + 1

    def _dimension_args(self, node, dims, inputs):
        """The arguments of a texture of 1 to 4 dimensions (Noise, Voronoi):
        the Vector (Generated when unlinked, then the TexMapping) from 2D on,
        zeros in 1D (unread: W alone), then each (key, default) of
        ``inputs``, its default where the node disables the socket."""
        vector = self.vector_or(node, "Vector", "generated") if dims > 1 else [0.0, 0.0, 0.0]
        return [vector] + [self._enabled_input(node, key, default) for key, default in inputs]

    def _n_ShaderNodeTexNoise(self, node, sock, name, feeds):
        # Cycles svm_node_tex_noise (lightcuts_core.noise): the Vector
        # (Generated when unlinked) and W times Scale, the fractal of
        # noise_type over Detail octaves; the Color output's two extra
        # fractals only when it is linked
        def build():
            dims = DIMENSIONS[node.noise_dimensions]
            args = self._dimension_args(node, dims, (
                ("W", 0.0), ("Scale", 5.0), ("Detail", 2.0), ("Roughness", 0.5), ("Lacunarity", 2.0),
                ("Offset", 0.0), ("Gain", 1.0), ("Distortion", 0.0)))
            colour = node.outputs.get("Color")
            reg = self.emit("tex_noise", args, {"dimensions": dims, "type": node.noise_type,
                                                "normalize": bool(node.normalize),
                                                "color": bool(colour is not None and colour.is_linked)})
            return reg

        reg = self._once(node, build)
        return reg + 1 if name == "Color" else reg

    def _n_ShaderNodeTexVoronoi(self, node, sock, name, feeds):
        # Cycles svm_node_tex_voronoi (lightcuts_core.voronoi): the Vector
        # (Generated when unlinked) and W times Scale; feature, metric,
        # fractal Detail and Normalize as the node has them
        def build():
            dims = DIMENSIONS[node.voronoi_dimensions]
            args = self._dimension_args(node, dims, (
                ("W", 0.0), ("Scale", 5.0), ("Detail", 0.0), ("Roughness", 0.5), ("Lacunarity", 2.0),
                ("Smoothness", 1.0), ("Exponent", 0.5), ("Randomness", 1.0)))
            reg = self.emit("tex_voronoi", args, {"dimensions": dims, "feature": node.feature, "metric": node.distance,
                                                  "normalize": bool(node.normalize)})
            return reg

        reg = self._once(node, build)
        return reg + {"Distance": 0, "Color": 1, "Position": 2, "W": 3, "Radius": 4}[name]

    def _n_ShaderNodeTexWave(self, node, sock, name, feeds):
        # Cycles svm_node_tex_wave (lightcuts_core.wave): the Vector (Generated
        # when unlinked) times Scale; Color is the Fac in all three channels
        def build():
            args = [self.vector_or(node, "Vector", "generated")] + [
                self._enabled_input(node, key, default) for key, default in (
                    ("Scale", 5.0), ("Distortion", 0.0), ("Detail", 2.0), ("Detail Scale", 1.0),
                    ("Detail Roughness", 0.5), ("Phase Offset", 0.0))]
            reg = self.emit("tex_wave", args, {"wave_type": node.wave_type, "bands_direction": node.bands_direction,
                                               "rings_direction": node.rings_direction, "profile": node.wave_profile})
            return reg

        reg = self._once(node, build)
        return reg if name == "Color" else reg + 1

    def _n_ShaderNodeTexMagic(self, node, sock, name, feeds):
        # Cycles svm_node_tex_magic (lightcuts_core.magic): the Vector
        # (Generated when unlinked), Scale inside the sines, Depth rounds
        def build():
            reg = self.emit("tex_magic", [self.vector_or(node, "Vector", "generated"),
                                          self._enabled_input(node, "Scale", 5.0),
                                          self._enabled_input(node, "Distortion", 1.0)],
                            {"depth": int(node.turbulence_depth)})
            return reg

        reg = self._once(node, build)
        return reg if name == "Color" else reg + 1

    def _n_ShaderNodeTexBrick(self, node, sock, name, feeds):
        # Cycles svm_node_tex_brick (lightcuts_core.brick): the Vector
        # (Generated when unlinked) times Scale; Offset / Squash and their
        # frequencies are the node's settings
        def build():
            v = 'vector'
            args = [self.vector_or(node, "Vector", "generated"), self.input(node, "Color1", v),
                    self.input(node, "Color2", v), self.input(node, "Mortar", v)] + [
                self._enabled_input(node, key, default) for key, default in (
                    ("Scale", 5.0), ("Mortar Size", 0.02), ("Mortar Smooth", 0.1), ("Bias", 0.0),
                    ("Brick Width", 0.5), ("Row Height", 0.25))]
            reg = self.emit("tex_brick", args, {"offset": float(node.offset),
                                                "offset_frequency": int(node.offset_frequency),
                                                "squash": float(node.squash),
                                                "squash_frequency": int(node.squash_frequency)})
            return reg

        reg = self._once(node, build)
        return reg if name == "Color" else reg + 1

    def _n_ShaderNodeTexGabor(self, node, sock, name, feeds):
        # Cycles svm_node_tex_gabor (lightcuts_core.gabor): the Vector
        # (Generated when unlinked) times Scale, 2D (its x, y) or 3D; the two
        # Orientation sockets share a name (by identifier here)
        def build():
            ids = [s.identifier for s in node.inputs]
            dims = {"2D": 2, "3D": 3}[node.gabor_type]
            args = [self.vector_or(node, "Vector", "generated")] + [
                self._enabled_input(node, key, default) for key, default in (
                    ("Scale", 5.0), ("Frequency", 2.0), ("Anisotropy", 1.0))]
            o2 = self.input(node, ids.index("Orientation 2D"), 'float') if dims == 2 else None
            o3 = self.input(node, ids.index("Orientation 3D"), 'vector') if dims == 3 else None
            args += [[math.pi / 4] if o2 is None else o2, [0.0, 0.0, 1.0] if o3 is None else o3]
            return self.emit("tex_gabor", args, {"dimensions": dims})

        reg = self._once(node, build)
        return reg + {"Value": 0, "Phase": 1, "Intensity": 2}[name]

    def _n_ShaderNodeTexWhiteNoise(self, node, sock, name, feeds):
        # Cycles svm_node_tex_white_noise: Cycles' hashes of the Vector (its
        # value when unlinked, as Cycles' WhiteNoiseTextureNode) and W
        dims = DIMENSIONS[node.noise_dimensions]
        reg = self.emit("tex_white_noise", [self.input(node, "Vector", 'vector'), self.input(node, "W", 'float')],
                        {"dimensions": dims})
        return reg if name == "Color" else reg + 1
