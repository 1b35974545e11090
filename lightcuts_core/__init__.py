"""Lightcuts (Walter et al. 2005) for direct light, with the extensions of
De Bodt & Dutre 2008, on numpy and embree. Importable without Blender."""

__version__ = "0.1.0"
