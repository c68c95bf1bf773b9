"""Mask sampling template: which lighting directions each film pixel over a dimple controls.

A mask renderer fills this template with reflectance data: for film sample ``(row, col)``
of dimple ``m`` it looks up the reflectance function of that dimple's image position at the
sample's primary lighting direction (and may use the echo direction to compensate, as in
Sec. 9.2 of the paper, Printing Reflectance Functions).

All dimples of a design are identical and the optics is the same for each, so the template
stores one local ``N x N`` grid (default 32 x 32, the paper's mask resolution) plus the dimple
centres; the part position of sample ``(row, col)`` of dimple ``m`` is
``centers_mm[m] + local_xy_mm[row, col]``. Mask coordinates are part coordinates seen from
above (x to the right, y up); row 0 is the top (+y) edge of the dimple's square, column 0
its left (-x) edge, samples at pixel centres, pixel size ``diameter / N``.

Files: ``<name>_mask_template.npz`` (a zip of ``.npy`` arrays, readable by ``numpy.load``,
written with fixed zip entry dates so the same design always gives the same bytes) and
``<name>_mask_template.json`` (what each array means, units, conventions, summary numbers).
"""

from __future__ import annotations

import io
import json
import math
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import OptionError
from ..io import atomic_write_bytes, atomic_write_text
from ..model.design import Design
from ..optics import Film, echo_map, lighting_coverage_deg, max_echo_deviation

__all__ = ["DEFAULT_SAMPLES", "FORMAT_VERSION", "mask_template", "write_mask_template",
           "read_mask_template"]

#: the paper's printed mask: 32 x 32 samples per dimple (its Sec. 11)
DEFAULT_SAMPLES = 32
FORMAT_VERSION = 1
#: any fixed date works; zip cannot store dates before 1980
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)
_MAX_SAMPLES = 1024

#: array name -> (unit, meaning); shapes use N (samples per side), K (echoes), M (dimples)
ARRAYS: dict[str, tuple[str, str]] = {
    "local_xy_mm": ("mm", "(N, N, 2) film sample position relative to the dimple centre, "
                    "part axes (x right, y up seen from above); row 0 = +y edge, "
                    "column 0 = -x edge"),
    "inside_cap": ("", "(N, N) bool: the sample lies over the cap (within the rim); outside "
                   "samples lie over the land and control no primary direction"),
    "primary_dir": ("unit vector", "(N, N, 3) lighting direction l1 the sample controls "
                    "(towards the light, part axes, z up from the plate); NaN outside the cap"),
    "primary_polar_deg": ("deg", "(N, N) angle of l1 from the plate normal"),
    "primary_azimuth_deg": ("deg", "(N, N) azimuth of l1, counter-clockwise from +x seen "
                            "from above"),
    "primary_point_mm": ("mm", "(N, N, 3) cap point s1 below the sample (local; z below the rim "
                         "plane is negative)"),
    "echo_count": ("", "(N, N) uint8: number of echo directions of the sample (1 over the cap "
                   "for a film at the rim plane)"),
    "echo_dir": ("unit vector", "(N, N, K, 3) echo directions l2 the sample also blocks; "
                 "NaN-padded"),
    "echo_polar_deg": ("deg", "(N, N, K) angle of each l2 from the plate normal"),
    "echo_azimuth_deg": ("deg", "(N, N, K) azimuth of each l2"),
    "echo_point_mm": ("mm", "(N, N, K, 3) cap point s2 whose incoming ray crosses the sample"),
    "echo_deviation_deg": ("deg", "(N, N, K) angle between l1 and each l2"),
    "centers_mm": ("mm", "(M, 2) dimple centres, part coordinates (design.lattice.centers)"),
    "pixel_mm": ("mm", "() sample spacing, dimple diameter / N"),
}


def _polar_azimuth(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    polar = np.degrees(np.arccos(np.clip(d[..., 2], -1, 1)))
    az = np.degrees(np.arctan2(d[..., 1], d[..., 0])) % 360.0
    return polar, np.where(np.isfinite(polar), az, np.nan)


def mask_template(design: Design, samples: int = DEFAULT_SAMPLES, film: Film | None = None
                  ) -> dict[str, np.ndarray]:
    """The local sampling grid of one dimple and its lighting directions (see module doc).

    Examples
    --------
    >>> from substrate import preset
    >>> t = mask_template(preset("1.0mm"))
    >>> t["primary_dir"].shape, int(t["inside_cap"].sum()), t["echo_dir"].shape[2]
    ((32, 32, 3), 812, 1)
    """
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or not (
            2 <= samples <= _MAX_SAMPLES):
        raise OptionError(f"mask samples={samples!r} must be a whole number in 2..{_MAX_SAMPLES}")
    film = film or Film()
    d = design.dimple_diameter_mm
    pixel = d / samples
    g = (np.arange(samples) + 0.5) * pixel - d / 2
    x, y = np.meshgrid(g, g[::-1])  # row 0 at +y: the image as seen from above
    e = echo_map(design, x, y, film)
    pp, pa = _polar_azimuth(e.primary)
    ep, ea = _polar_azimuth(e.echo)
    return {
        "local_xy_mm": np.stack([x, y], axis=-1),
        "inside_cap": e.inside,
        "primary_dir": e.primary,
        "primary_polar_deg": pp,
        "primary_azimuth_deg": pa,
        "primary_point_mm": e.primary_point_mm,
        "echo_count": e.echo_count.astype(np.uint8),
        "echo_dir": e.echo,
        "echo_polar_deg": ep,
        "echo_azimuth_deg": ea,
        "echo_point_mm": e.echo_point_mm,
        "echo_deviation_deg": e.deviation_deg,
        "centers_mm": np.asarray(design.lattice.centers, dtype=float),
        "pixel_mm": np.float64(pixel),
    }


def _npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """An ``.npz`` with fixed entry dates and order (``np.savez`` stamps the current time)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=9) as zf:
        for name in sorted(arrays):
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            body = io.BytesIO()
            np.lib.format.write_array(body, np.asarray(arrays[name]), allow_pickle=False)
            zf.writestr(info, body.getvalue(), compresslevel=9)
    return buf.getvalue()


def _finite(v: float) -> float | None:
    """JSON has no NaN or infinity: a missing number is null."""
    return float(v) if math.isfinite(v) else None


def _description(design: Design, arrays: dict[str, np.ndarray], film: Film, npz_name: str
                 ) -> dict[str, Any]:
    n = arrays["inside_cap"].shape[0]
    echo = max_echo_deviation(design, film)
    return {
        "format": "substrate mask sampling template",
        "format_version": FORMAT_VERSION,
        "design": design.name,
        "npz": npz_name,
        "samples_per_dimple": n,
        "pixel_mm": float(arrays["pixel_mm"]),
        "dimple_diameter_mm": design.dimple_diameter_mm,
        "dimple_count": int(len(arrays["centers_mm"])),
        # the text is part of the file's bytes: "seed" is the paper, Printing Reflectance Functions
        "view": "normal to the plate (seed Sec. 6); directions are unit vectors towards the light",
        "frame": ("part coordinates seen from above: x right, y up, z up out of the plate "
                  "(the substrate: concave metalised dimples; a master's optics is that of the "
                  "substrate moulded from it; mirroring for printing is the artwork's job)"),
        "grid": ("row 0 = +y edge, column 0 = -x edge of the dimple's diameter-sized square; "
                 "samples at pixel centres"),
        "position": ("part position of sample (row, col) of dimple m = "
                     "centers_mm[m] + local_xy_mm[row, col]"),
        "identical_dimples": ("every dimple of the design has the same template; neighbouring "
                              "squares overlap only outside the caps"),
        "film": film.to_dict() | {"ink_height_mm": film.ink_height_mm},
        "summary": {
            "inside_samples": int(arrays["inside_cap"].sum()),
            "lighting_coverage_deg": lighting_coverage_deg(design),
            "max_echo_deviation_deg": _finite(echo["max_echo_deviation_deg"]),
            "max_echo_deviation_in_grid_deg": _finite(np.max(
                arrays["echo_deviation_deg"], initial=-np.inf,
                where=np.isfinite(arrays["echo_deviation_deg"]))),
            "cross_dimple_echo": echo["cross_dimple_echo"],
        },
        "arrays": {
            k: {"shape": list(np.shape(arrays[k])), "dtype": str(np.asarray(arrays[k]).dtype),
                "unit": ARRAYS[k][0], "meaning": ARRAYS[k][1]}
            for k in sorted(arrays)
        },
    }


def write_mask_template(design: Design, out_dir: str | Path, *, samples: int = DEFAULT_SAMPLES,
                        film: Film | None = None, stem: str | None = None
                        ) -> tuple[Path, Path, dict[str, Any]]:
    """Write ``<stem>_mask_template.npz`` and ``.json``; returns both paths and the description."""
    film = film or Film()
    out_dir = Path(out_dir)
    stem = stem or design.name
    arrays = mask_template(design, samples, film)
    npz = out_dir / f"{stem}_mask_template.npz"
    desc = _description(design, arrays, film, npz.name)
    atomic_write_bytes(npz, _npz_bytes(arrays))
    js = atomic_write_text(out_dir / f"{stem}_mask_template.json",
                           json.dumps(desc, indent=2, allow_nan=False) + "\n")
    return npz, js, desc


def read_mask_template(path: str | Path) -> dict[str, np.ndarray]:
    """Load a template ``.npz`` into a dict of arrays."""
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}
