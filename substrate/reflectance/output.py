"""The reflectance film's files: PDF and TIFF in the registration artwork's frame, and, when
asked, the simulation report and its pictures. Returns manifest entries for the stage."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from registration.artwork import Artwork, PageTransform
from registration.fiducials import place_fiducials
from registration.mask import MaskOptions, TonerSide
from registration.panel_mask import artwork_for

from ..io import sha256_file
from ..model.design import Design
from .artifact import Artifact
from .compose import FilmSamples, compose_film
from .echo_raster import echo_through_raster
from .film_raster import FilmRaster, render_film
from .flash import MARGIN_PX
from .function import ReflectanceMap
from .options import ReflectanceOptions
from .raster import DeviceGrid
from .readers import read_reflectance
from .sheet import write_film_pdf, write_film_tiff

__all__ = ["Artifact", "FilmJob", "prepare", "write_reflectance_film"]


@dataclass(frozen=True, eq=False)
class FilmJob:
    """Everything one film needs: the design, the function, the artwork frame, the grid."""

    design: Design
    rmap: ReflectanceMap
    options: ReflectanceOptions
    toner_side: TonerSide
    art: Artwork
    transform: PageTransform
    dev: DeviceGrid
    info: dict[str, Any]

    def compose(self, halftone: str | None = None, echo_iterations: int | None = None
                ) -> FilmSamples:
        o = self.options
        return compose_film(self.design, self.rmap, halftone=halftone or o.halftone,
                            echo_iterations=o.echo_iterations if echo_iterations is None
                            else echo_iterations, samples=o.samples,
                            film=o.ink(self.toner_side), fit=o.fit,
                            reach_margin_mm=MARGIN_PX * self.dev.pixel_mm)

    def render(self, fs: FilmSamples) -> tuple[FilmRaster, FilmRaster]:
        return render_film(self.design, fs, self.art, self.transform, self.dev)


def prepare(design: Design, options: ReflectanceOptions, mask: MaskOptions | None = None
            ) -> FilmJob:
    """Read the function and draw the frame in the mask artwork's (default:
    :class:`MaskOptions`); checks everything, writes nothing."""
    mask = MaskOptions() if mask is None else mask
    options.check(design, mask.polarity, mask.lattice)
    rmap = read_reflectance(options.source, allow_large=options.allow_large)
    art, t, info = artwork_for(design, place_fiducials(design), mask)
    return FilmJob(design=design, rmap=rmap, options=options, toner_side=mask.toner_side, art=art,
                   transform=t, dev=DeviceGrid(options.dpi, design.size_mm), info=info)


def _film_facts(job: FilmJob, fs: FilmSamples) -> dict[str, Any]:
    o, dev = job.options, job.dev
    ink = o.ink(job.toner_side)
    return {
        "dpi": o.dpi,
        "samples_per_dimple": o.samples,
        "halftone": fs.halftone,
        "echo_reduction": {"iterations": fs.echo_iterations,
                           "discrete_rms_before": fs.stats["discrete_rms_before"],
                           "discrete_rms_after": fs.stats["discrete_rms_after"]},
        "bits_per_pixel": fs.bits,
        "device_pixels": [dev.cols, dev.rows],
        "device_pixel_um": dev.pixel_mm * 1e3,
        "sample_um": fs.grid.pixel_mm * 1e3,
        "image": fs.placement.to_dict(),
        "dimples": fs.stats["dimples"],
        "dimples_on_image": fs.stats["dimples_on_image"],
        "source": {**job.rmap.source, "sha256": sha256_file(o.source)},
        "ink_height_um": ink.ink_height_mm * 1e3,
        "toner_side": job.toner_side,
        "mirrored": job.info["mirrored"],
        "printer_scale": job.info["printer_scale"],
    }


def _pdf_info(job: FilmJob, fs: FilmSamples) -> dict[str, str]:
    o = job.options
    what = (f"{fs.halftone}, echo reduction K={fs.echo_iterations}, {o.samples} x {o.samples} "
            f"samples per dimple, {o.dpi} dpi")
    return {"Title": f"{job.design.name} reflectance film ({what})",
            "Subject": job.art.meta.get("subject", "") + f" | film: {what}",
            "Creator": "substrate (substrate.reflectance)",
            "Keywords": f"dpi={o.dpi}; samples_per_dimple={o.samples}; halftone={fs.halftone}; "
                        f"echo_iterations={fs.echo_iterations}; print=100 % / actual size"}


def write_reflectance_film(job: FilmJob, out_dir: str | Path, stem: str,
                           progress: Callable[[str], None] = lambda m: None
                           ) -> tuple[list[Artifact], dict[str, Any]]:
    """Write the film (and the simulation when asked); returns the manifest entries and the
    manifest's ``reflectance`` section."""
    out_dir = Path(out_dir)
    o = job.options
    progress(f"reflectance film: {job.design.dimple_count} dimples, {o.halftone}, echo "
             f"reduction K={o.echo_iterations}, {o.samples}^2 samples per dimple")
    fs = job.compose()
    progress(f"reflectance film: {job.dev.cols} x {job.dev.rows} px at {o.dpi} dpi")
    _, full = job.render(fs)
    facts = _film_facts(job, fs)
    facts["echo_reduction"].update(echo_through_raster(
        job.design, fs.grid, fs.first, fs.values, fs.coefficients, fs.coverage, fs.bits == 1,
        job.transform, job.dev, o.ink(job.toner_side)))
    base = f"{stem}_reflectance_film"
    what = (f"reflectance film, {fs.halftone}, {o.samples} samples per dimple, {o.dpi} dpi, "
            f"toner side {job.toner_side}{' (mirrored)' if job.info['mirrored'] else ''}")
    pdf = write_film_pdf(out_dir / f"{base}.pdf", job.dev, full.tobytes(), fs.bits,
                         _pdf_info(job, fs))
    tif = write_film_tiff(out_dir / f"{base}.tif", job.dev, full.tobytes(), fs.bits,
                          _pdf_info(job, fs)["Title"])
    arts = [Artifact("reflectance_film_pdf", pdf, f"{what}; image at exact size, print at "
                     "100 % / actual size", facts),
            Artifact("reflectance_film_tiff", tif, f"{what}; {fs.bits}-bit TIFF at the device "
                     "resolution, artwork included", facts)]
    section: dict[str, Any] = {"film": facts}
    if o.simulate:
        from .report import write_simulation

        more, section["simulation"] = write_simulation(job, fs, full, out_dir, stem, progress)
        arts += more
    return arts, section
