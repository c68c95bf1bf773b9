"""The film's samples: every dimple's reflectance function halftoned onto its film samples."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..model.design import Design
from ..optics import Film
from .flash import (
    clamp_flashes,
    flash_bounds,
    group_bounds,
    quantize_within,
    reach_and_rules,
    upper_bound,
)
from .function import ReflectanceMap
from .halftone import (
    BINARY,
    EchoModel,
    bounded_sweeps,
    echo_model,
    halftone_error,
    reduce_echo_binary,
    reduce_echo_grey,
    thresholds,
)
from .sampling import (
    Placement,
    SampleGrid,
    dimple_coefficients,
    place_image,
    sample_grid,
    targets,
)

__all__ = ["FilmSamples", "compose_film", "CHUNK_DIMPLES", "film_values"]

#: dimples halftoned at a time (memory: a chunk's (J, M) arrays stay near 100 MB)
CHUNK_DIMPLES = 12288
#: with the flash rule, whose bounds are (J, 25, M) float32
CHUNK_GREY = 1024
#: grey sweeps within the flash rule after the clamp
FLASH_SWEEPS = 1


@dataclass(frozen=True, eq=False)
class FilmSamples:
    """The film of every dimple and how it was made."""

    grid: SampleGrid
    model: EchoModel
    #: (M, N * N) uint8 transmittance, 255 clear, 0 opaque
    values: np.ndarray
    #: (M, 6) cell-averaged reflectance coefficients, (M,) share of each cell on the image
    coefficients: np.ndarray
    coverage: np.ndarray
    placement: Placement
    halftone: str
    echo_iterations: int
    stats: dict[str, Any] = field(default_factory=dict)
    #: (M, N * N) uint8 the first-stage film (before echo reduction)
    first: np.ndarray | None = None

    @property
    def bits(self) -> int:
        return 1 if self.halftone in BINARY else 8


def _u8(t: np.ndarray) -> np.ndarray:
    """A film (J, m) bool or [0, 1] as (m, J) uint8."""
    if t.dtype == bool:
        return t.T.astype(np.uint8) * np.uint8(255)
    return np.rint(t.T * 255).astype(np.uint8)


def film_values(ideal: np.ndarray, model: EchoModel, halftone: str, thr: np.ndarray | None,
                iterations: int, keep: list | None = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list]:
    """One chunk: targets ``ideal`` (C, m) on the cap samples -> film (J, m) in [0, 1], the
    discrete-model error per dimple before and after echo reduction, and the iteration log."""
    j, m = model.inside.size, ideal.shape[1]
    land = model.land[:, None]
    if halftone in BINARY:
        h = np.zeros((j, m), bool)
        h[model.cap] = ideal > thr[None, :]
        t = h.copy()
        t[~model.inside] = land[~model.inside] > 0
        before = halftone_error(t, h, model)
        if keep is not None:
            keep.append(_u8(t))
        t, log = reduce_echo_binary(t, h, model, iterations)
        return t, before, halftone_error(t, h, model), log
    g = np.zeros((j, m))
    g[model.cap] = ideal
    t = g.copy()
    t[~model.inside] = np.broadcast_to(land, (j, m))[~model.inside]
    before = halftone_error(t, g, model)
    if keep is not None:
        keep.append(_u8(t))
    t, log = reduce_echo_grey(t, g, model, iterations)
    return t, before, halftone_error(t, g, model), log


def _ceiling(t: np.ndarray, k: int, *, bound: np.ndarray, table) -> np.ndarray:
    return upper_bound(t, k, bound, table)


def _padded(ideal: np.ndarray, model: EchoModel) -> np.ndarray:
    """Cap targets (C, m) on the full sample grid (J, m)."""
    g = np.zeros((model.inside.size, ideal.shape[1]))
    g[model.cap] = ideal
    return g


def compose_film(design: Design, rmap: ReflectanceMap, *, halftone: str = "hex27",
                 echo_iterations: int = 4, samples: int = 32, film: Film | None = None,
                 fit: str | float = "fit", reach_margin_mm: float = 0.0,
                 flash_rule: bool = True) -> FilmSamples:
    """Place, sample and halftone ``rmap`` on ``design``'s dimples (see the package doc).

    A grey film with echo compensation is then held below flashing (:mod:`.flash`): the
    light of a sample's directions may enter anywhere within ``reach_margin_mm`` (half a
    device pixel's diagonal, from the printer) of where the sample's corners put it."""
    grid = sample_grid(design, samples, film)
    clamp = flash_rule and halftone not in BINARY and echo_iterations > 0
    if clamp:
        reach, table = reach_and_rules(design, int(samples), film or Film(),
                                       float(reach_margin_mm))
    model = echo_model(grid)
    placement = place_image(design, rmap.width, rmap.height, fit)
    coeffs, coverage = dimple_coefficients(rmap, design, placement)
    dirs = grid.primary.reshape(-1, 3)[model.cap]
    thr = thresholds(design.lattice.axial, halftone) if halftone in BINARY else None
    count = len(coeffs)
    values = np.empty((count, grid.flat), np.uint8)
    first = np.empty((count, grid.flat), np.uint8)
    err0 = np.empty(count)
    err1 = np.empty(count)
    logs = []
    lowered = 0
    chunk = CHUNK_GREY if clamp else CHUNK_DIMPLES
    for a in range(0, count, chunk):
        b = min(a + chunk, count)
        ideal = targets(coeffs[a:b], dirs).T
        keep: list = []
        t, e0, e1, log = film_values(ideal, model, halftone,
                                     None if thr is None else thr[a:b], echo_iterations, keep)
        first[a:b] = keep[0]
        if clamp:  # held below flashing, then swept within the rule (.flash)
            bound = group_bounds(flash_bounds(coeffs[a:b], reach, model.cap).reshape(-1, b - a),
                                 table)
            t_ext = np.vstack([t, np.zeros((1, b - a))])
            lowered += clamp_flashes(t_ext, bound, table)
            full = _padded(ideal, model)
            log.extend(bounded_sweeps(t_ext, full, model, FLASH_SWEEPS,
                                      functools.partial(_ceiling, bound=bound, table=table)))
            t = quantize_within(t_ext, bound, table)[:-1]  # film steps, within the rule
            e1 = halftone_error(t, full, model)
        values[a:b] = _u8(t)
        err0[a:b], err1[a:b] = e0, e1
        logs.append(log)
    n_dir = len(model.cap)
    stats = {
        "dimples": int(count),
        "cap_samples_per_dimple": int(n_dir),
        "echo_reduction_log": logs,
        "discrete_rms_before": float(np.sqrt(err0.sum() / (count * n_dir))),
        "discrete_rms_after": float(np.sqrt(err1.sum() / (count * n_dir))),
        "dimples_on_image": int(np.count_nonzero(coverage > 0.999)),
        "flash_limited_samples": int(lowered),
    }
    return FilmSamples(grid=grid, model=model, values=values, coefficients=coeffs,
                       coverage=coverage, placement=placement, halftone=halftone,
                       echo_iterations=int(echo_iterations), stats=stats, first=first)
