"""The converters of Blender's Shader menu: Principled, Diffuse, Glossy
(Anisotropic), Metallic, Emission, Transparent, Glass, Refraction, Mix
Shader, Add Shader -> the closure ops of
lightcuts_core/node_programs/ops_bsdf.py.

``ShaderNodes``: a mixin of nodes.ProgramBuilder (the converters' convention is there).
"""

from __future__ import annotations


# Glossy / Metallic BSDF distribution -> the lobe with its multiscatter
# weight (True) or single-scattering (False). Cycles 5.0.1 renders Beckmann
# and Ashikhmin-Shirley as their own single-scattering lobes (kernel/svm/
# closure.h: only Multiscatter GGX gets the energy compensation), and so does
# the engine (lightcuts_core/microfacet.py; tools/bench/bench_glossy_distribution.py,
# docs/MATERIALS.md). The benchmark sets these to compare the mappings.
MULTISCATTER = {"MULTI_GGX": True, "GGX": False, "BECKMANN": False, "ASHIKHMIN_SHIRLEY": False}
# The distributions with a lobe of their own (the "distribution" param of
# node_programs.ops_bsdf's bsdf_glossy); the others are GGX lobes.
OWN_LOBE = ("BECKMANN", "ASHIKHMIN_SHIRLEY")


class ShaderNodes:
    """Shader nodes' converters (a ProgramBuilder mixin)."""

    def _n_ShaderNodeBsdfPrincipled(self, node, sock, name, feeds):
        f, v = 'float', 'vector'
        # (each changes Cycles' image when linked or above 0; Anisotropic: the
        # GGX lobes stay isotropic; Diffuse Roughness: the base stays Lambert,
        # where Cycles turns it Oren-Nayar)
        for key in ("Coat Weight", "Sheen Weight", "Subsurface Weight", "Thin Film Thickness", "Anisotropic",
                    "Diffuse Roughness"):
            s = node.inputs.get(key)
            if s is not None and (s.is_linked or s.default_value > 0):
                self.problems.append(f"'{key}' of {node.name} is not supported (ignored)")
        self._normal_warning(node)
        return self.emit("principled", [
            self.input(node, "Base Color", v), self.input(node, "Metallic", f), self.input(node, "Roughness", f),
            self.input(node, "IOR", f), self.input(node, "Alpha", f), self._normal_in(node),
            self.input(node, "Specular IOR Level", f), self.input(node, "Specular Tint", v),
            self.input(node, "Transmission Weight", f), self.input(node, "Emission Color", v),
            self.input(node, "Emission Strength", f)],
            # the node's distribution: Multiscatter GGX (default) or GGX (no multiscatter weight)
            {"multiscatter": getattr(node, "distribution", "MULTI_GGX") != "GGX"})

    def _normal_warning(self, node):
        pass

    def _n_ShaderNodeBsdfDiffuse(self, node, sock, name, feeds):
        return self.emit("bsdf_diffuse", [self.input(node, "Color", 'vector'), self._normal_in(node)])

    def _n_ShaderNodeBsdfAnisotropic(self, node, sock, name, feeds):
        aniso = node.inputs.get("Anisotropy")
        if aniso is not None and (aniso.is_linked or abs(aniso.default_value) > 1e-4):
            self.problems.append(f"'Anisotropy' of {node.name} is not supported (isotropic)")
        return self.emit("bsdf_glossy", [self.input(node, "Color", 'vector'), self.input(node, "Roughness", 'float'),
                                         self._normal_in(node)], self._distribution(node))

    def _distribution(self, node, metallic=False, **params):
        """The lobe's params: Blender's Multiscatter GGX (the default) or
        single-scattering GGX, Beckmann or Ashikhmin-Shirley (their own
        single-scattering lobes, as Cycles 5.0.1: svm/closure.h); the
        multiscatter weight as MULTISCATTER says. The Metallic BSDF (metallic)
        has Beckmann or GGX lobes (Cycles: any other distribution is GGX).
        Another distribution renders as Multiscatter GGX, named."""
        dist = getattr(node, "distribution", "MULTI_GGX")
        multi = MULTISCATTER.get(dist, True)
        known = ("MULTI_GGX", "GGX", *OWN_LOBE)
        if dist not in known:
            self.problems.append(f"distribution '{dist}' of {node.name} is not supported (rendered as "
                                 f"{'Multiscatter GGX' if multi else 'single-scattering GGX'} of its roughness)")
        own = dist == "BECKMANN" if metallic else dist in OWN_LOBE
        return {"multiscatter": multi, **({"distribution": dist} if own else {}), **params}

    def _n_ShaderNodeBsdfMetallic(self, node, sock, name, feeds):
        fresnel = getattr(node, "fresnel_type", "F82")
        if fresnel != "F82":
            self.problems.append(f"Fresnel '{fresnel}' of {node.name} is not supported (rendered as F82 of its "
                                 "Base Color and Edge Tint)")
        return self.emit("bsdf_glossy", [self.input(node, "Base Color", 'vector'),
                                         self.input(node, "Roughness", 'float'), self._normal_in(node),
                                         self.input(node, "Edge Tint", 'vector')],
                         self._distribution(node, metallic=True, schlick=True))

    def _n_ShaderNodeEmission(self, node, sock, name, feeds):
        return self.emit("emission", [self.input(node, "Color", 'vector'), self.input(node, "Strength", 'float')])

    def _n_ShaderNodeBsdfTransparent(self, node, sock, name, feeds):
        return self.emit("transparent", [self.input(node, "Color", 'vector')])

    def _dielectric(self, node, reflect):
        # rough glass (lightcuts_core/dielectric.py): Multiscatter GGX, GGX
        # or Beckmann as the node's distribution (Cycles 5.0.1 svm/closure.h:
        # bsdf_microfacet_beckmann_glass_setup / _refraction_setup, no energy
        # preservation but for Multiscatter GGX); another renders as GGX, named
        from lightcuts_core.surface import MIRROR_ROUGHNESS
        r = node.inputs.get("Roughness")
        rough = r is not None and (r.is_linked or r.default_value > MIRROR_ROUGHNESS)
        dist = getattr(node, "distribution", "MULTI_GGX")
        if rough and dist not in ("MULTI_GGX", "GGX", "BECKMANN"):
            self.problems.append(f"distribution '{dist}' of {node.name} is not supported (rendered as "
                                 "single-scattering GGX of its roughness)")
        params = {"reflect": reflect, "multiscatter": dist == "MULTI_GGX"}
        if dist == "BECKMANN":
            params["distribution"] = "BECKMANN"
        return self.emit("dielectric", [self.input(node, "Color", 'vector'), self.input(node, "IOR", 'float'),
                                        self._normal_in(node), self.input(node, "Roughness", 'float')],
                         params, varying=rough)

    def _n_ShaderNodeBsdfGlass(self, node, sock, name, feeds):
        return self._dielectric(node, True)

    def _n_ShaderNodeBsdfRefraction(self, node, sock, name, feeds):
        return self._dielectric(node, False)

    def _n_ShaderNodeMixShader(self, node, sock, name, feeds):
        return self.emit("mix_shader", [self.input(node, "Fac", 'float'), self.input(node, 1, 'shader'),
                                        self.input(node, 2, 'shader')])

    def _n_ShaderNodeAddShader(self, node, sock, name, feeds):
        return self.emit("add_shader", [self.input(node, 0, 'shader'), self.input(node, 1, 'shader')])

    _n_ShaderNodeBsdfGlossy = _n_ShaderNodeBsdfAnisotropic
