"""The converters of Blender's Input menu: Value, RGB, Texture Coordinate, UV
Map, Color Attribute, Attribute, Geometry, Wireframe, Object Info, Light
Path, Light Falloff, Camera Data, Fresnel, Layer Weight, Hair / Point /
Volume Info (constants), Particle Info, Ambient Occlusion, Bevel, Tangent ->
lightcuts_core/node_programs/ops_input.py.

``InputNodes``: a mixin of nodes.ProgramBuilder (the converters' convention is there).
"""

from __future__ import annotations

import numpy as np

from lightcuts_core import node_programs, surface


class InputNodes:
    """Input nodes' converters (a ProgramBuilder mixin)."""

    def _n_ShaderNodeValue(self, node, sock, name, feeds):
        return self.emit("const", [[float(node.outputs[0].default_value)]])

    def _n_ShaderNodeRGB(self, node, sock, name, feeds):
        return self.emit("const", [[float(x) for x in node.outputs[0].default_value[:3]]])

    def _n_ShaderNodeTexCoord(self, node, sock, name, feeds):
        if node.object is not None and name == "Object":
            # Cycles TextureCoordinateNode: the point in the other object's space,
            # transform_inverse(its matrix_world) P
            inv = np.linalg.inv(np.array(node.object.matrix_world, np.float64))
            return self.emit("tex_coord", [], {"which": "object_of", "matrix": inv[:3, :4].tolist()}, varying=True)
        if name in ("Camera", "Reflection"):
            return self.emit("tex_coord", [], {"which": name.lower()}, varying=True)
        if name == "Window":
            # Cycles camera_world_to_ndc: the scene camera's projection
            # (lightcuts_core.camera.world_to_window); a panorama's is not
            import bpy
            cam = getattr(bpy.context.scene, "camera", None)
            if cam is not None and getattr(cam.data, "type", "PERSP") == 'PANO':
                return self._unsupported(node, feeds, "output 'Window' (with a panoramic camera)")
            return self.emit("tex_coord", [], {"which": "window"}, varying=True)
        attr = {"UV": "uv:", "Generated": "generated", "Object": "object"}.get(name)
        if attr is not None:
            return self.attribute(attr)
        if name == "Normal":
            # Cycles: the shading normal in object space (the corners' object-space
            # normals interpolated, normalised: the inverse transpose is linear),
            # from sd->N: negated on a backfacing hit
            reg = self.attribute("object_normal")
            reg = self.emit("vector_math", [reg, None, None, None], {"operation": "NORMALIZE"})
            return self.emit("geometry", [reg], {"which": "object_normal"}, varying=True)
        return self._unsupported(node, feeds, f"output '{name}'")

    def _n_ShaderNodeUVMap(self, node, sock, name, feeds):
        if node.from_instancer:
            return self._unsupported(node, feeds, "'From Instancer'")
        return self.attribute("uv:" + node.uv_map)

    def _n_ShaderNodeVertexColor(self, node, sock, name, feeds):
        return self.attribute("color:" + node.layer_name, "alpha" if name == "Alpha" else "vector")

    def _n_ShaderNodeAttribute(self, node, sock, name, feeds):
        if node.attribute_type != 'GEOMETRY':
            return self._unsupported(node, feeds, f"of type {node.attribute_type}")
        if name == "Alpha":
            return self.attribute("attr:" + node.attribute_name, "alpha")
        reg = self.attribute("attr:" + node.attribute_name)
        if name == "Fac":
            return self.emit("to_float", [reg], {"mode": "color"})
        return reg

    def _n_ShaderNodeNewGeometry(self, node, sock, name, feeds):
        which = {"Position": "position", "Normal": "normal", "True Normal": "geo_normal",
                 "Incoming": "incoming"}.get(name)
        if which is None:
            return self._unsupported(node, feeds, f"output '{name}'")
        return self.emit("geometry", [], {"which": which}, varying=True)

    def _n_ShaderNodeWireframe(self, node, sock, name, feeds):
        # Cycles svm_node_wireframe: the edges of the hit's triangle (Blender's
        # tessellation, as Cycles'); Size in world units or, with Pixel Size,
        # in pixels: the camera path's ray differential at the hit
        # (lightcuts_core/ray_differentials.py; where no camera ray reaches
        # the surface: named by build_program, _pixel_size_problems)
        reg = self.emit("wireframe", [self._enabled_input(node, "Size", 0.01)],
                        {"pixel_size": True} if node.use_pixel_size else {}, varying=True)
        if node.use_pixel_size:
            self.pixel_wires.append((node.name, len(self.ops) - 1))
        return reg

    def _n_ShaderNodeObjectInfo(self, node, sock, name, feeds):
        # Cycles svm_node_object_info: per instance (the attributes OBJECT_MATRIX,
        # OBJECT_INFO); Material Index the material's pass index
        if name == "Material Index":
            return self.emit("const", [[float(getattr(self.material, "pass_index", 0)) if self.material else 0.0]])
        which = {"Location": "location", "Color": "color", "Alpha": "alpha", "Object Index": "index",
                 "Random": "random"}.get(name)
        if which is None:
            return self._unsupported(node, feeds, f"output '{name}'")
        self.attributes.add(node_programs.attributes.OBJECT_MATRIX if which == "location" else node_programs.attributes.OBJECT_INFO)
        return self.emit("object_info", [], {"output": which}, varying=True)

    def _n_ShaderNodeLightPath(self, node, sock, name, feeds):
        # Cycles svm_node_light_path of the ray's path state (lightcuts_core/
        # path_state.py: camera and specular hits, shadow rays, mesh lights'
        # emission, VPLs); what is not Cycles' somewhere is named here
        if name not in node_programs.ops_input.LIGHT_PATH_OUTPUTS:
            return self._unsupported(node, feeds, f"output '{name}'")
        where = f"Light Path '{node.name}' output '{name}'"
        if name == "Ray Length":
            self._ray_length_warning(where)
        elif name == "Is Singular Ray":
            self.problems.append(
                f"{where} is 1 after the engine's near-mirror bounces too (GGX lobes of roughness <= "
                f"{surface.MIRROR_ROUGHNESS:g} are rendered as mirrors), where Cycles' is 1 only after a "
                "delta lobe (alpha_x alpha_y <= 2e-10)")
        elif name in ("Ray Depth", "Diffuse Depth", "Glossy Depth", "Transmission Depth", "Transparent Depth"):
            self.problems.append(
                f"{where} is Cycles' at camera and specular hits; in shadow rays, in the light an emissive "
                "surface casts and at the surfaces that place VPLs it is the value of the light reaching a "
                "camera hit directly (Cycles': the depths of the shading point's path, one bounce further for "
                "VPLs of later bounces)")
        reg = self._once(node, lambda: self.emit("light_path", [], varying=True))
        return reg + node_programs.ops_input.LIGHT_PATH_OUTPUTS.index(name)

    def _ray_length_warning(self, where):
        """The places where the engine has no ray length (Light Path's Ray
        Length and Light Falloff read it: path_state.PathState.ray_length)."""
        self.problems.append(
            f"{where} is Cycles' at camera and specular hits and in shadow rays; 0 where the engine traces "
            "no ray: in the light an emissive surface casts (Cycles: the distance to the light sample) and "
            "at the surfaces that place VPLs (Cycles: the diffuse bounce ray's length)")

    def _n_ShaderNodeLightFalloff(self, node, sock, name, feeds):
        # Cycles svm_node_light_falloff of sd->ray_length (lightcuts_core/
        # light_falloff.py; the ray length of Light Path's, path_state.py)
        def build():
            self._ray_length_warning(f"the ray length of Light Falloff '{node.name}'")
            return self.emit("light_falloff", [self.input(node, "Strength", 'float'),
                                               self.input(node, "Smooth", 'float')], varying=True)
        reg = self._once(node, build)
        return reg + node_programs.ops_input.LIGHT_FALLOFF_OUTPUTS.index(name)

    def _n_ShaderNodeCameraData(self, node, sock, name, feeds):
        # Cycles svm_node_camera: the hit in its camera space
        reg = self.emit("camera_data", [], varying=True)
        return reg + {"View Vector": 0, "View Z Depth": 1, "View Distance": 2}[name]

    def _fresnel_normal(self, node):
        # (unlinked: Cycles' sd->N, the shading normal on the viewer's side)
        sock = node.inputs.get("Normal")
        return self.input(node, "Normal", 'vector') if self.linked(sock) else None

    def _n_ShaderNodeFresnel(self, node, sock, name, feeds):
        # Cycles svm_node_fresnel
        return self.emit("fresnel", [self.input(node, "IOR", 'float'), self._fresnel_normal(node)],
                         {"kind": "fresnel"}, varying=True)

    def _n_ShaderNodeLayerWeight(self, node, sock, name, feeds):
        # Cycles svm_node_layer_weight: its Fresnel and Facing outputs
        return self.emit("fresnel", [self.input(node, "Blend", 'float'), self._fresnel_normal(node)],
                         {"kind": "layer_fresnel" if name == "Fresnel" else "layer_facing"}, varying=True)

    # -- the Info nodes on triangles: constants, as Cycles evaluates them there
    def _info_constant(self, sock, value=0.0):
        return self.emit("const", [[value] if sock.type == 'VALUE' else [value] * 3])

    def _n_ShaderNodeHairInfo(self, node, sock, name, feeds):
        # Cycles svm_node_hair_info on a triangle: Is Strand = (sd->type &
        # PRIMITIVE_CURVE) != 0 = 0, curve_thickness and curve_tangent_normal 0
        # off curves; Intercept, Length, Random are the attributes
        # ATTR_STD_CURVE_*, which no mesh has (svm_node_attr: 0). Hair is not
        # rendered (unsupported.py names it): every rendered hit is a triangle
        return self._info_constant(sock)

    def _n_ShaderNodePointInfo(self, node, sock, name, feeds):
        # Cycles svm_node_point_info on a triangle: point_position and
        # point_radius are 0 off points; Random the absent ATTR_STD_POINT_RANDOM
        # (0). Point clouds are not rendered (mesh.py names them)
        return self._info_constant(sock)

    def _n_ShaderNodeVolumeInfo(self, node, sock, name, feeds):
        # Cycles VolumeInfoNode::expand: the attributes ATTR_STD_VOLUME_COLOR /
        # DENSITY / FLAME / TEMPERATURE, which a mesh never has (not even one
        # with generic attributes of those names: measured): 0 on a surface
        return self._info_constant(sock)

    def _n_ShaderNodeParticleInfo(self, node, sock, name, feeds):
        # Cycles svm_node_particle_info: the particle of the instance
        # (object_particle_id), per instance in the attribute PARTICLE_INFO
        # (mesh.py _particle_info: index = persistent_id[0], age = frame -
        # birth_time, ..., random = hash_uint2_to_float(index, 0)); an object
        # not instanced by particles reads the dummy particle 0: every output 0
        # but Random = hash_uint2_to_float(0, 0)
        which = {"Index": "index", "Random": "random", "Age": "age", "Lifetime": "lifetime",
                 "Location": "location", "Size": "size", "Velocity": "velocity",
                 "Angular Velocity": "angular_velocity"}.get(name)
        if which is None:
            return self._unsupported(node, feeds, f"output '{name}'")
        self.attributes.add(node_programs.attributes.PARTICLE_INFO)
        return self.emit("particle_info", [], {"output": which}, varying=True)

    def _n_ShaderNodeAmbientOcclusion(self, node, sock, name, feeds):
        # Cycles svm_node_ao (AmbientOcclusionNode::compile): Distance 0 and
        # unlinked is NODE_AO_GLOBAL_RADIUS, the integrator's AO distance
        # (the World's light_settings.distance); rays traced per hit
        # (lightcuts_core.ambient_occlusion)
        dist_sock = node.inputs.get("Distance")
        distance = self.input(node, "Distance", 'float')
        if not self.linked(dist_sock) and float(dist_sock.default_value) == 0.0:
            import bpy
            world = bpy.context.scene.world if bpy.context.scene else None
            distance = [float(world.light_settings.distance) if world is not None else 10.0]
        if getattr(node, "only_local", False):
            self.problems.append(f"Only Local of {node.name} is not supported (rendered with every object "
                                 "occluding)")
        normal = self.input(node, "Normal", 'vector') if self.linked(node.inputs.get("Normal")) else None
        reg = self.emit("ambient_occlusion", [self.input(node, "Color", 'vector'), distance, normal],
                        {"samples": int(node.samples), "inside": bool(node.inside)}, varying=True)
        return reg + (1 if name == "AO" else 0)

    def _n_ShaderNodeBevel(self, node, sock, name, feeds):
        # Cycles svm_node_bevel: the normals of the object's own surface
        # within Radius, rays traced per hit (lightcuts_core/bevel.py)
        normal = self.input(node, "Normal", 'vector') if self.linked(node.inputs.get("Normal")) else None
        return self.emit("bevel", [self.input(node, "Radius", 'float'), normal], {"samples": int(node.samples)},
                         varying=True)

    def _n_ShaderNodeTangent(self, node, sock, name, feeds):
        # Cycles svm_node_tangent: radial about an axis of the Generated
        # coordinates, or the UV map's tangent
        attr = "tangent:" + node.uv_map if node.direction_type == 'UV_MAP' else "generated"
        self.attributes.update((attr, node_programs.attributes.OBJECT_MATRIX))
        return self.emit("tangent", [], {"direction": node.direction_type, "axis": node.axis, "attribute": attr},
                         varying=True)
