"""The simulation with stated physics and conditions, for three films side by side.

``simulate`` (:mod:`.simulate`) is the *ideal* case: a perfect mirror, one ray per dimple and
light, the film raster as printed at the film's dpi, nothing else. :func:`simulate_conditions`
adds, each as a stated :class:`Conditions` field:

* **mirror roughness** (``roughness_deg``): the microfacet normals of the metallised cap
  scatter about the macroscopic normal, a Gaussian of that standard deviation per axis; a
  ray reaches the viewer from the cap point whose macroscopic normal is the half vector less
  the facet's tilt, so each dimple is traced ``supersamples`` times with tilts drawn from that
  Gaussian (a fixed seed) and the results averaged (the specular lobe);
* **film reflections** (``fresnel``): every crossing passes the film's two faces, each
  transmitting ``1 - R(angle)`` (unpolarised Fresnel, index 1.65); light reflected back into
  the dimple is not followed (multiple reflections, second order in R ~ 4-6 %);
* **toner** (``toner_density``, ``toner_reflectance``): opaque toner transmits ``10^-OD``,
  and seen from above it is a diffuse surface of that reflectance, lit at ``cos(theta)``; its
  brightness against a dimple's mirror (which spreads the light over the cone of directions
  it answers, ``Omega = 2 pi (1 - cos 2 theta_max)``) is ``rho cos(theta) Omega / pi`` over the
  dark share of the dimple's film;
* **the land** (``land``): the flat land between the dimples (``f`` of each hexagonal cell)
  is under toner (:mod:`.raster`) and shows that toner's diffuse reflection; a cell's value is
  ``(1 - f) D + f L`` against the target ``(1 - f) r``;
* **dot gain** (``dot_gain_um``): toner spreads by that much at every edge: a point is dark
  if the raster is dark within that distance (eight points on a circle and the centre);
* **misregistration** (``misregistration_um``): the film lies shifted by that vector;
* **the print dpi** (``printer``): the film raster at the printer's dpi, or ``None``: the film
  samples themselves, as a continuous ink grid (the seed's simulator).

The values are normalised by an unmasked dimple under a light at the zenith with the same
physics (a clear film, the same roughness and Fresnel losses): full scale is the brightest a
clear dimple looks from straight above.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..model.design import Design
from ..optics import PET_INDEX, Film
from .film_raster import FilmRaster
from .raster import nearest_dimple
from .sampling import SampleGrid, ink_offset
from .simulate import ON_IMAGE, Light, Simulation, _basis_rows, _leaves, view_vector

__all__ = ["Conditions", "SampleFilm", "simulate_conditions", "fresnel_transmittance",
           "subset"]


@dataclass(frozen=True)
class Conditions:
    """The physics and the print of one simulated case (module doc)."""

    name: str
    roughness_deg: float = 0.0
    supersamples: int = 1
    fresnel: bool = False
    toner_density: float | None = None
    toner_reflectance: float = 0.0
    land: bool = False
    dot_gain_um: float = 0.0
    misregistration_um: tuple[float, float] = (0.0, 0.0)
    seed: int = 21

    def to_dict(self) -> dict:
        d = asdict(self)
        d["misregistration_um"] = list(self.misregistration_um)
        return d


def fresnel_transmittance(cos_i: np.ndarray, n: float = PET_INDEX) -> np.ndarray:
    """Unpolarised transmittance of one crossing of a film (two faces), at incidence cos."""
    ci = np.clip(np.asarray(cos_i, float), 1e-6, 1.0)
    si = np.sqrt(1 - ci * ci)
    ct = np.sqrt(np.clip(1 - (si / n) ** 2, 0, 1))
    rs = ((ci - n * ct) / (ci + n * ct)) ** 2
    rp = ((ct - n * ci) / (ct + n * ci)) ** 2
    return (1 - 0.5 * (rs + rp)) ** 2


@dataclass(frozen=True, eq=False)
class SampleFilm:
    """The film at sample resolution (no printer): each part position takes the value of the
    film sample under it (clear off every dimple's square)."""

    design: Design
    grid: SampleGrid
    values: np.ndarray  # (M, N * N) uint8

    def at_part(self, xy: np.ndarray) -> np.ndarray:
        m = nearest_dimple(self.design, xy[..., 0], xy[..., 1])
        c = self.design.lattice.centers[np.maximum(m, 0)]
        j = self.grid.index_at(xy[..., 0] - c[..., 0], xy[..., 1] - c[..., 1])
        ok = (m >= 0) & (j >= 0)
        v = self.values[np.maximum(m, 0), np.maximum(j, 0)] / 255.0
        return np.where(ok, v, 1.0)


def _lookup(film, xy: np.ndarray, cond: Conditions) -> np.ndarray:
    """Transmittance at part positions with misregistration, dot gain and toner leakage."""
    shift = np.asarray(cond.misregistration_um, float) * 1e-3
    p = xy - shift
    t = film.at_part(p)
    g = cond.dot_gain_um * 1e-3
    if g > 0:
        for a in np.arange(8) * math.pi / 4:
            t = np.minimum(t, film.at_part(p + g * np.array([math.cos(a), math.sin(a)])))
    if cond.toner_density is not None:
        tau = 10.0 ** -cond.toner_density
        t = tau + (1 - tau) * t
    return t


#: facet tilts traced at once (memory: a block of 32 tilts over 4000 dimples is 128k rays)
TILT_BLOCK = 32


def _tilts(cond: Conditions, count: int) -> np.ndarray:
    """(S, 2) facet tilts (rad): a fixed Gaussian sample (the centre alone when smooth)."""
    s = max(int(cond.supersamples), 1)
    if cond.roughness_deg <= 0 or s == 1:
        return np.zeros((1, 2))
    rng = np.random.default_rng(cond.seed)
    return rng.normal(0.0, math.radians(cond.roughness_deg), (s, 2))


def _frame(design: Design, film, centres: np.ndarray, l: np.ndarray, v: np.ndarray,
           tilts: np.ndarray, cond: Conditions, ink: Film) -> np.ndarray:
    """One light: the mean over facet tilts of what each dimple sends the viewer (M,)."""
    cap = design.cap
    h = l + v
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    a = np.where(np.abs(h[:, 2:3]) < 0.9, np.array([[0.0, 0.0, 1.0]]), np.array([[1.0, 0, 0]]))
    t1 = np.cross(h, a)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(h, t1)
    out = np.zeros(len(l))
    vb = np.broadcast_to(v, l.shape)
    tf = (fresnel_transmittance(l[:, 2]) * fresnel_transmittance(vb[:, 2]) if cond.fresnel
          else 1.0)
    for a in range(0, len(tilts), TILT_BLOCK):  # a block of tilts at a time: (B, M) arrays
        tb = tilts[a:a + TILT_BLOCK]
        n = h[None] + tb[:, 0, None, None] * t1[None] + tb[:, 1, None, None] * t2[None]
        n /= np.linalg.norm(n, axis=-1, keepdims=True)
        s = np.array([0.0, 0.0, cap.center_offset_mm]) - cap.radius_mm * n
        lb, vbb = np.broadcast_to(l, s.shape), np.broadcast_to(vb, s.shape)
        ok = ((np.hypot(s[..., 0], s[..., 1]) <= cap.rim_radius_mm + 1e-9)
              & (s[..., 2] <= 1e-9) & _leaves(design, s, lb) & _leaves(design, s, vbb))
        enter = centres + np.nan_to_num(s[..., :2] + ink_offset(s, lb, ink))
        leave = centres + np.nan_to_num(s[..., :2] + ink_offset(s, vbb, ink))
        for row in np.where(ok, _lookup(film, enter, cond) * _lookup(film, leave, cond), 0.0):
            out += row  # tilt by tilt, in order
    return out / len(tilts) * tf


def subset(coverage: np.ndarray, limit: int) -> np.ndarray:
    """Indices of at most ``limit`` dimples wholly on the image, evenly spread."""
    on = np.flatnonzero(coverage > ON_IMAGE)
    if len(on) <= limit:
        return on
    return on[np.linspace(0, len(on) - 1, limit).round().astype(np.int64)]


def simulate_conditions(design: Design, film: FilmRaster | SampleFilm, coefficients: np.ndarray,
                        coverage: np.ndarray, dark_share: np.ndarray, lights: list[Light],
                        cond: Conditions, *, ink: Film | None = None, limit: int = 6000
                        ) -> Simulation:
    """Every dimple of a :func:`subset` under every light with the physics of ``cond``
    (module doc); ``dark_share`` (M,) is the dark share of each dimple's film (toner)."""
    ink = ink or Film()
    idx = subset(coverage, limit)
    c = design.lattice.centers[idx]
    v = view_vector(0.0)
    tilts = _tilts(cond, len(idx))
    zen = Light("zenith", direction=(0.0, 0.0, 1.0)).towards(c[:1])
    clear = _ClearFilm()
    norm = float(_frame(design, clear, c[:1], zen, v, tilts, cond, ink)[0])
    cell = design.pitch_mm ** 2 * math.sqrt(3) / 2
    f = max(0.0, 1 - math.pi * design.cap.rim_radius_mm ** 2 / cell) if cond.land else 0.0
    omega = 2 * math.pi * (1 - math.cos(2 * design.cap.half_angle_rad))
    vals = np.empty((len(lights), len(idx)))
    tgt = np.empty_like(vals)
    for k, light in enumerate(lights):
        l = light.towards(c)
        d = _frame(design, film, c, l, v, tilts, cond, ink) / norm
        diffuse = cond.toner_reflectance * np.clip(l[:, 2], 0, None) * omega / math.pi
        d = d + diffuse * dark_share[idx]
        if f > 0:
            d = d + f / (1 - f) * diffuse
        vals[k] = d
        tgt[k] = np.einsum("mk,mk->m", coefficients[idx], _basis_rows(l)).clip(0.0, 1.0)
    return Simulation(lights=list(lights), values=vals, target=tgt,
                      used=np.ones(len(idx), bool), extra={"dimples": idx,
                                                            "normalisation": norm})


class _ClearFilm:
    """A film that transmits everything (the normalisation)."""

    def at_part(self, xy: np.ndarray) -> np.ndarray:
        return np.ones(xy.shape[:-1])
