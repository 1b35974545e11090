"""IES photometric profiles (IESNA LM-63), as Cycles' IES Texture node reads them.

A light whose node tree feeds an IES Texture's Fac into its Emission
Strength is brightened or dimmed per direction by the profile. This module
holds the profile (parsing and evaluation, independent of Blender) and
``IESLights``, the scene's profiles per omni light (Scene.ies_omni), whose
``factor`` shading applies to M*G:

    profile = parse_ies(text)                # or load_ies(path)
    fac = profile.evaluate(local_dirs)       # (R,) for (R, 3) directions
    bound = profile.max_value()              # >= every value evaluate gives

Meaning, as Cycles 5.0 defines it (intern/cycles/util/ies.cpp and
kernel/svm/ies.h, read for their semantics):

- Text: commas count as spaces; the numbers start after the line
  ``TILT=...`` (``TILT=INCLUDE``: the lamp-to-luminaire geometry, the count
  of tilt angles and that many angles and factors follow and are skipped;
  any other TILT value: nothing). Then: lamps, lumens per lamp, candela
  multiplier, number of vertical angles V, number of horizontal angles H,
  photometric type, units, width, length, height, ballast factor,
  ballast-lamp photometric factor, input watts, the V vertical angles, the
  H horizontal angles and H x V candela values (for each horizontal angle,
  its vertical column).
- Scale: candela x multiplier x ballast x ballast-lamp x 4 pi / 177.83 (the
  luminous efficacy of the D65 illuminant, 177.83 lm/W, turning candela
  into W/sr; x 4 pi for the W of a light's power), so that a light's Fac is
  its intensity relative to the uniform light of the same power.
- Type C only (the usual type for luminaires). Horizontal angles given for
  one quadrant (0-90), one half (0-180) or starting at 90 are mirrored and
  shifted to the full 0-360 circle; a single horizontal angle is a
  rotationally symmetric profile. Vertical angles start at 0 (down) or 90.
  Cycles also reads type B; here types A and B are refused with a clear
  error.
- Orientation: in the light's own frame, a direction d (from the light to
  the lit point, normalised) has vertical angle v = acos(-d_z) (0 along the
  light's -Z, where a spot light points) and horizontal angle
  h = atan2(d_x, d_y) + pi.
- Interpolation: Catmull-Rom cubic, first along v within each of the four
  horizontal columns around h, then along h (wrapping around the circle,
  as Cycles 5.0.1 does: before the first column the last, 360 deg, one;
  at v's first row the row beyond is mirrored), clamped at 0; 0 for v at or
  beyond the last vertical angle. Directions above a profile that starts at
  90 deg (v < 90 deg) get 0 here (Cycles extrapolates its cubic there).

Bound: Catmull-Rom's weights for a fraction x in [0, 1] are
w_a = -x(1-x)^2/2 <= 0, w_b, w_c >= 0, w_d = -x^2(1-x)/2 <= 0, summing to 1,
so from values in [0, M] one interpolation gives [-M/8, 9M/8] and the second
(of values in [-M/8, 9M/8]) at most (9/8)^2 M + (1/8)^2 M = 1.28125 M:
``max_value`` returns that multiple of the table's maximum, an upper bound
on every evaluation (tests/core/test_ies.py checks it over many directions
and random tables).
"""

from __future__ import annotations

import dataclasses
import math
import os

import numpy as np

# candela -> the Fac of Cycles' IES node: 4 pi / (the luminous efficacy of D65, 177.83 lm/W)
CANDELA_TO_FAC = 4.0 * math.pi / 177.83
# bound of a 2-D Catmull-Rom interpolation of values in [0, M], as a multiple of M
CUBIC_OVERSHOOT = (9.0 / 8.0) ** 2 + (1.0 / 8.0) ** 2
MAX_ANGLES = 4096
MAX_VALUES = 1 << 20
TYPE_C = 1


class IESError(ValueError):
    """A profile that cannot be read; the message says why."""


@dataclasses.dataclass(frozen=True)
class IESProfile:
    """A processed type C profile: h_angles (H,) radians from 0 to 2 pi,
    v_angles (V,) radians increasing from 0 or pi/2, intensity (H, V) the
    Fac per (horizontal, vertical) angle (candela x factors x 4 pi / 177.83)."""
    h_angles: np.ndarray
    v_angles: np.ndarray
    intensity: np.ndarray

    def max_value(self) -> float:
        """An upper bound on evaluate() over every direction (module docstring)."""
        return float(CUBIC_OVERSHOOT * max(float(self.intensity.max()), 0.0))

    def evaluate(self, local_dirs: np.ndarray) -> np.ndarray:
        """(R, 3) directions in the light's frame (from the light to the point;
        any length > 0) -> (R,) float64 Fac."""
        d = np.asarray(local_dirs, np.float64)
        n = np.sqrt(np.einsum("ij,ij->i", d, d))
        n = np.where(n > 0, n, 1.0)
        # v = acos(-d_z), h = atan2(d_x, d_y) + pi
        v = np.arccos(np.clip(-d[:, 2] / n, -1.0, 1.0))
        h = np.arctan2(d[:, 0] / n, d[:, 1] / n) + math.pi
        H, V = self.h_angles, self.v_angles
        nh, nv = H.shape[0], V.shape[0]
        out = np.zeros(d.shape[0])
        inside = (v < V[-1]) & (v >= V[0])
        if nv < 2 or not inside.any():
            return out
        v, h = v[inside], np.clip(h[inside], H[0], H[-1])
        # table cell: the first i with angle[i + 1] >= the direction's angle
        vi = np.minimum(np.searchsorted(V[1:], v, side="left"), nv - 2)
        hi = np.minimum(np.searchsorted(H[1:], h, side="left"), nh - 2)
        vf = (v - V[vi]) / (V[vi + 1] - V[vi])
        hf = (h - H[hi]) / (H[hi + 1] - H[hi])
        # vertical neighbours: at the first row mirror (row 1), at the end repeat the last
        va = np.where(vi == 0, 1, vi - 1)
        vd = np.minimum(vi + 2, nv - 1)
        # horizontal neighbours wrap around the circle (the 2 pi column repeats
        # the 0 one). Before the first cell Cycles 5.0.1 takes the 2 pi column
        # (= the first, so the cubic starts flat; measured against its pixels:
        # 0.005% mean error, 0.30% with the 3 pi / 2 column instead); after
        # the last cell the pi / 2 one.
        ha = np.where(hi == 0, nh - 1, hi - 1)
        hd = np.where(hi + 2 == nh, 1, hi + 2)
        table = self.intensity
        cols = [_cubic(table[hc, va], table[hc, vi], table[hc, vi + 1], table[hc, vd], vf)
                for hc in (ha, hi, hi + 1, hd)]
        out[inside] = np.maximum(_cubic(*cols, hf), 0.0)
        return out


def _cubic(a, b, c, d, x):
    """Catmull-Rom through b (x = 0) and c (x = 1):
    b + x (c - a)/2 + x^2 (2a - 5b + 4c - d)/2 + x^3 (3b - 3c + d - a)/2."""
    return b + 0.5 * x * ((c - a) + x * ((2 * a - 5 * b + 4 * c - d) + x * (3 * (b - c) + d - a)))


def _numbers(tokens, start, count, what):
    if count < 0 or start + count > len(tokens):
        raise IESError(f"the file ends before its {what}")
    try:
        vals = np.array([float(t) for t in tokens[start:start + count]], np.float64)
    except ValueError as exc:
        raise IESError(f"{what}: not a number ({exc})") from None
    if not np.all(np.isfinite(vals)):
        raise IESError(f"{what}: not finite")
    return vals


def parse_ies(text: str) -> IESProfile:
    """An LM-63 profile's text -> IESProfile (raises IESError)."""
    if not isinstance(text, str) or not text.strip():
        raise IESError("empty profile")
    text = text.replace(",", " ").replace("\r\n", "\n").replace("\r", "\n")
    at = text.find("\nTILT=")
    if at < 0:
        if not text.startswith("TILT="):
            raise IESError("no TILT= line (not an IES LM-63 file)")
        at = -1
    line_end = text.find("\n", at + 1)
    tilt = text[at + 1:line_end if line_end >= 0 else len(text)].strip()
    tokens = text[line_end + 1:].split() if line_end >= 0 else []
    pos = 0
    if tilt.upper().startswith("TILT=INCLUDE"):
        head = _numbers(tokens, 0, 2, "tilt data")
        pos = 2 + 2 * int(head[1])
    head = _numbers(tokens, pos, 13, "header (lamps, lumens, multiplier, angle counts, type, ...)")
    pos += 13
    n_v, n_h, ptype = int(head[3]), int(head[4]), int(head[5])
    if ptype != TYPE_C:
        letter = {2: " (type B)", 3: " (type A)"}.get(ptype, "")
        raise IESError(f"photometric type {ptype}{letter} is not supported (only type C, 1)")
    if not (1 <= n_v <= MAX_ANGLES and 1 <= n_h <= MAX_ANGLES) or n_v * n_h > MAX_VALUES:
        raise IESError(f"{n_v} vertical x {n_h} horizontal angles: expected 1-{MAX_ANGLES} each, "
                       f"at most {MAX_VALUES} values")
    # candela x multiplier x ballast x ballast-lamp factor x 4 pi / 177.83
    factor = head[2] * head[10] * head[11] * CANDELA_TO_FAC
    v_deg = _numbers(tokens, pos, n_v, "vertical angles").astype(np.float32)
    pos += n_v
    h_deg = _numbers(tokens, pos, n_h, "horizontal angles").astype(np.float32)
    pos += n_h
    candela = _numbers(tokens, pos, n_h * n_v, "candela values").reshape(n_h, n_v)
    if np.any(np.diff(v_deg) <= 0) or np.any(np.diff(h_deg) <= 0):
        raise IESError("the angles must increase")
    rows = list(factor * candela)
    h = [float(x) for x in h_deg]
    if h[0] == 90.0:                       # stored from 90 to 270: rotate to 0-180
        h = [x - 90.0 for x in h]
    if h[0] != 0.0:
        raise IESError(f"horizontal angles start at {h_deg[0]:g} deg (expected 0 or 90)")
    if len(h) == 1:                        # rotationally symmetric
        h.append(360.0)
        rows.append(rows[0])
    if h[-1] == 90.0:                      # one quadrant: mirror to a half
        for i in range(len(h) - 2, -1, -1):
            h.append(180.0 - h[i])
            rows.append(rows[i])
    if h[-1] == 180.0:                     # one half: mirror to the full circle
        for i in range(len(h) - 2, -1, -1):
            h.append(360.0 - h[i])
            rows.append(rows[i])
    if h[-1] != 360.0:
        # files that leave out the 360 deg column (equal to 0) when the spacing shows it
        gap = np.float32(360.0) - np.float32(h[-1])
        if gap in (np.float32(h[-1]) - np.float32(h[-2]), np.float32(h[1]) - np.float32(h[0])):
            h.append(360.0)
            rows.append(rows[0])
        else:
            raise IESError(f"horizontal angles end at {h[-1]:g} deg (expected 90, 180 or 360)")
    v = [float(x) for x in v_deg]
    if v[0] == 90.0:
        if v[-1] != 180.0:
            raise IESError(f"vertical angles from 90 deg must end at 180, not {v[-1]:g}")
    elif v[0] != 0.0:
        raise IESError(f"vertical angles start at {v[0]:g} deg (expected 0 or 90)")
    to_rad = np.float32(math.pi / 180.0)
    return IESProfile(h_angles=(np.array(h, np.float32) * to_rad).astype(np.float64),
                      v_angles=(np.array(v, np.float32) * to_rad).astype(np.float64),
                      intensity=np.array(rows, np.float64).reshape(len(h), len(v)))


def load_ies(path: str | os.PathLike) -> IESProfile:
    """parse_ies of a file (raises IESError naming the file when it cannot
    be read or parsed)."""
    try:
        with open(path, encoding="latin-1") as f:
            text = f.read()
    except OSError as exc:
        raise IESError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    try:
        return parse_ies(text)
    except IESError as exc:
        raise IESError(f"{path}: {exc}") from None


def light_frame_directions(light_to_world: np.ndarray, light_idx: np.ndarray,
                           light_to_point: np.ndarray) -> np.ndarray:
    """Directions in each light's frame: light_to_world (N, 3, 3) the lights'
    rotations (columns = the light's X, Y, Z in world space), light_idx (R,)
    the light of each pair, light_to_point (R, 3) world directions from the
    light to the point -> (R, 3) local directions (R^T d)."""
    rot = np.asarray(light_to_world, np.float64)[np.asarray(light_idx)]
    return np.einsum("rji,rj->ri", rot, np.asarray(light_to_point, np.float64))


@dataclasses.dataclass(eq=False)
class IESLights:
    """The IES profiles of a scene's omni lights (Scene.ies_omni).

    profile (No,) int32: each omni light's index into ``profiles``, -1 for a
    light without one; to_world (No, 3, 3) float32: each light's rotation
    (columns = its X, Y, Z axes in world space); profiles: the IESProfiles.
    The light's exported intensity (Scene.omni_intensity) is its uniform
    intensity x the profile's ``max_value()``, so that the light tree's
    bounds hold unchanged; shading multiplies M*G by ``factor`` <= 1.
    """
    profile: np.ndarray
    to_world: np.ndarray
    profiles: tuple

    def validate(self, n_omni: int) -> None:
        if self.profile.shape != (n_omni,) or self.to_world.shape != (n_omni, 3, 3):
            raise ValueError(f"ies_omni: profile {self.profile.shape} and to_world {self.to_world.shape} "
                             f"must be ({n_omni},) and ({n_omni}, 3, 3)")
        if self.profile.size and (self.profile.min() < -1 or self.profile.max() >= len(self.profiles)):
            raise ValueError("ies_omni: profile indices must lie in [-1, number of profiles)")

    def factor(self, light_idx: np.ndarray, wi: np.ndarray) -> np.ndarray | None:
        """(R,) float32 Fac / max_value in [0, 1] for pairs (light_idx (R,),
        wi (R, 3) from the point to the light); None when no pair's light has
        a profile."""
        prof = self.profile[np.asarray(light_idx)]
        rows = np.flatnonzero(prof >= 0)
        if not rows.size:
            return None
        out = np.ones(prof.shape[0], np.float32)
        for k in np.unique(prof[rows]):          # (a loop over the profiles, a handful)
            r = rows[prof[rows] == k]
            # the direction from the light to the point, in the light's frame: R^T (-wi)
            local = light_frame_directions(self.to_world, np.asarray(light_idx)[r], -np.asarray(wi)[r])
            p = self.profiles[k]
            bound = p.max_value()
            out[r] = p.evaluate(local) / bound if bound > 0 else 0.0
        return out
