"""Simulating the part and the film together, and comparing with the reflectance function.

For a light and a view, each dimple is traced on its own geometry (the design's sphere of
radius R, centre ``R cos(theta/2)`` above the rim plane): the one cap point that mirrors the
light into the viewer has the normal ``n = (l + v) / |l + v|``, so it is ``s = o - R n``. It
shows light if it lies on the cap and both rays, to the light and to the viewer, leave the
dimple through its rim opening (not through its wall). The light crosses the film twice:
on the way in along ``l`` and on the way out along ``v``; each crossing is where the ray
meets the ink plane (``Film``: an air gap, then the film, refracted, then the ink), and the
film raster (at device resolution, as printed) attenuates it there. The dimple's value is
the product of the two transmittances: an ideal mirror sends a collimated beam into every
direction with the same density (a sphere scatters uniformly), so an unmasked dimple shows
1 for every light it answers.

Lights: a point light at a position (each dimple sees it from its own direction, as the
seed's moving bulb) or a directional light. The target is the dimple's reflectance function
at the direction it sees the light from. Errors are RMS over the dimples whose cell lies
wholly on the image, per frame and overall; the ``lowpass`` figures compare the means over
each whole dither period of 27 dimples (what the eye averages at viewing distance).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..model.design import Design
from ..optics import Film, view_rotation
from .film_raster import FilmRaster
from .halftone import period_ids
from .sampling import SampleGrid, ink_offset, targets

__all__ = ["Light", "arc_lights", "direction_lights", "trace", "simulate", "Simulation",
           "rms_summary", "trace_dimple", "LOWPASS_DEPTH", "view_vector"]

#: the low-pass block: a dither period of 3^3 = 27 dimples
LOWPASS_DEPTH = 3
#: a dimple counts in the error when this share of its cell lies on the image
ON_IMAGE = 0.999


@dataclass(frozen=True)
class Light:
    """A point light at ``position_mm`` (part coordinates, z above the rim plane) or a
    directional light towards ``direction`` (unit, part axes)."""

    name: str
    position_mm: tuple[float, float, float] | None = None
    direction: tuple[float, float, float] | None = None

    def towards(self, centres: np.ndarray) -> np.ndarray:
        """Unit vectors (M, 3) from each dimple centre (on the rim plane) to the light."""
        if self.direction is not None:
            d = np.asarray(self.direction, float)
            return np.broadcast_to(d / np.linalg.norm(d), (len(centres), 3)).copy()
        p = np.asarray(self.position_mm, float)
        v = p[None, :] - np.c_[centres, np.zeros(len(centres))]
        return v / np.linalg.norm(v, axis=1, keepdims=True)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"name": self.name}
        if self.position_mm is not None:
            out["position_mm"] = [float(v) for v in self.position_mm]
        if self.direction is not None:
            out["direction"] = [float(v) for v in self.direction]
        return out


def arc_lights(design: Design, count: int = 20, arc_deg: float = 90.0,
               distance_mm: float | None = 500.0, azimuth_deg: float = 0.0) -> list[Light]:
    """A light moving over an arc through the zenith (the seed's Fig. 13): ``count`` frames
    from ``-arc/2`` to ``+arc/2`` off the normal, in the vertical plane at ``azimuth``; a
    point at ``distance_mm`` from the plate centre, or directional when None."""
    W, H = design.size_mm
    az = math.radians(azimuth_deg)
    out = []
    for a in np.linspace(-arc_deg / 2, arc_deg / 2, count):
        t = math.radians(float(a))
        d = (math.sin(t) * math.cos(az), math.sin(t) * math.sin(az), math.cos(t))
        name = f"arc {float(a):+.1f} deg"
        if distance_mm is None:
            out.append(Light(name, direction=d))
        else:
            out.append(Light(name, position_mm=(W / 2 + distance_mm * d[0],
                                                H / 2 + distance_mm * d[1], distance_mm * d[2])))
    return out


def direction_lights(dirs: np.ndarray, prefix: str = "capture") -> list[Light]:
    """Directional lights, e.g. the capture's own light vectors (an ``.lp`` file)."""
    return [Light(f"{prefix} {i}", direction=tuple(float(x) for x in d))
            for i, d in enumerate(np.asarray(dirs, float))]


def view_vector(tilt_deg: float = 0.0) -> np.ndarray:
    """The view direction: the plate normal turned by ``tilt_deg`` about x (seed Eq. 7)."""
    return view_rotation(math.radians(tilt_deg)) @ np.array([0.0, 0.0, 1.0])


def _leaves(design: Design, s: np.ndarray, d: np.ndarray) -> np.ndarray:
    """The ray from cap point ``s`` along ``d`` leaves through the rim opening."""
    cap = design.cap
    o = np.array([0.0, 0.0, cap.center_offset_mm])
    with np.errstate(invalid="ignore", divide="ignore"):
        k_rim = -s[..., 2] / d[..., 2]
        k_wall = -2 * np.sum((s - o) * d, axis=-1)
        rim = s[..., :2] + d[..., :2] * k_rim[..., None]
        inside = np.hypot(rim[..., 0], rim[..., 1]) <= cap.rim_radius_mm + 1e-9
        return (d[..., 2] > 1e-9) & (k_rim <= k_wall + 1e-9) & inside


def trace(design: Design, l: np.ndarray, v: np.ndarray, film: Film
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For unit lights ``l`` (..., 3) and view ``v`` (3,): whether the dimple mirrors the light
    to the viewer, and the plan positions (local mm) where the light enters and leaves the
    ink plane."""
    cap = design.cap
    v = np.broadcast_to(np.asarray(v, float), l.shape)
    n = l + v
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    s = np.array([0.0, 0.0, cap.center_offset_mm]) - cap.radius_mm * n
    on_cap = (np.hypot(s[..., 0], s[..., 1]) <= cap.rim_radius_mm + 1e-9) & (s[..., 2] <= 1e-9)
    ok = on_cap & _leaves(design, s, l) & _leaves(design, s, v)
    enter = s[..., :2] + ink_offset(s, l, film)
    leave = s[..., :2] + ink_offset(s, v, film)
    return ok, enter, leave


@dataclass(frozen=True, eq=False)
class Simulation:
    """Simulated and target values (F, M) of every frame and dimple, and which count."""

    lights: list[Light]
    values: np.ndarray
    target: np.ndarray
    used: np.ndarray
    view_tilt_deg: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)


def simulate(design: Design, raster: FilmRaster, coefficients: np.ndarray,
             coverage: np.ndarray, lights: list[Light], *, view_tilt_deg: float = 0.0,
             film: Film | None = None) -> Simulation:
    """Every dimple under every light through the film ``raster`` (module doc)."""
    film = film or Film()
    c = design.lattice.centers
    v = view_vector(view_tilt_deg)
    vals = np.empty((len(lights), len(c)))
    tgt = np.empty_like(vals)
    for f, light in enumerate(lights):
        l = light.towards(c)
        ok, enter, leave = trace(design, l, v, film)
        t_in = raster.at_part(c + np.nan_to_num(enter))
        t_out = raster.at_part(c + np.nan_to_num(leave))
        vals[f] = np.where(ok, t_in * t_out, 0.0)
        tgt[f] = np.einsum("mk,mk->m", coefficients, _basis_rows(l)).clip(0.0, 1.0)
    return Simulation(lights=list(lights), values=vals, target=tgt, used=coverage > ON_IMAGE,
                      view_tilt_deg=float(view_tilt_deg))


def _basis_rows(l: np.ndarray) -> np.ndarray:
    u, w = l[:, 0], l[:, 1]
    return np.stack([u * u, w * w, u * w, u, w, np.ones_like(u)], axis=1)


def _lowpass(design: Design, a: np.ndarray, used: np.ndarray) -> np.ndarray:
    """Means (F, P) over whole dither periods lying on the image."""
    pid = period_ids(design.lattice.axial, LOWPASS_DEPTH)
    full = np.bincount(pid, minlength=pid.max() + 1)
    ok = np.bincount(pid, weights=used.astype(float), minlength=len(full))
    keep = np.flatnonzero((ok == 3 ** LOWPASS_DEPTH) & (full == 3 ** LOWPASS_DEPTH))
    sums = np.stack([np.bincount(pid, weights=row, minlength=len(full)) for row in a])
    return sums[:, keep] / 3 ** LOWPASS_DEPTH


def rms_summary(design: Design, sim: Simulation) -> dict[str, Any]:
    """RMS errors (fractions of full scale) per frame, their mean and worst, and overall;
    the same after averaging over dither periods."""
    u = sim.used
    err = sim.values[:, u] - sim.target[:, u]
    per = np.sqrt(np.mean(err * err, axis=1)) if u.any() else np.full(len(sim.lights), np.nan)
    lv, lt = _lowpass(design, sim.values, u), _lowpass(design, sim.target, u)
    lerr = lv - lt
    lper = np.sqrt(np.mean(lerr * lerr, axis=1)) if lerr.size else np.full(len(per), np.nan)
    return {
        "frames": [x.name for x in sim.lights],
        "rms_per_frame": per.tolist(),
        "rms_mean": float(np.mean(per)),
        "rms_max": float(np.max(per)),
        "rms_overall": float(np.sqrt(np.mean(per * per))),
        "lowpass_rms_per_frame": lper.tolist(),
        "lowpass_rms_mean": float(np.mean(lper)),
        "lowpass_rms_max": float(np.max(lper)),
        "dimples_compared": int(u.sum()),
        "periods_compared": int(lv.shape[1]),
        "view_tilt_deg": sim.view_tilt_deg,
    }


def trace_dimple(design: Design, grid: SampleGrid, film_samples: np.ndarray,
                 coefficients: np.ndarray, *, view_tilt_deg: float = 0.0,
                 film: Film | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One dimple under a directional light from each cap sample's primary direction, its
    film looked up at sample resolution: (target, simulated), both (N, N), NaN off the cap
    (the seed's Fig. 10)."""
    film = film or Film()
    n = grid.samples
    inside = grid.inside.ravel()
    l = grid.primary.reshape(-1, 3)[inside]
    ok, enter, leave = trace(design, l, view_vector(view_tilt_deg), film)
    f = np.asarray(film_samples, float).ravel()

    def at(xy: np.ndarray) -> np.ndarray:
        idx = grid.index_at(xy[:, 0], xy[:, 1])
        return np.where(idx >= 0, f[np.maximum(idx, 0)], 1.0)

    sim = np.full(n * n, np.nan)
    sim[inside] = np.where(ok, at(np.nan_to_num(enter)) * at(np.nan_to_num(leave)), 0.0)
    tgt = np.full(n * n, np.nan)
    tgt[inside] = targets(coefficients[None, :], l)[0]
    return tgt.reshape(n, n), sim.reshape(n, n)
