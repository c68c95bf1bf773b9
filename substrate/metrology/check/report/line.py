"""The report of a line scan: the levelled scan against the design, the deviation inside
the rim bands, radius and sag of every dimple with their uncertainty and the tolerance, and
each dimple's residuals to its circle."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ....export.profiles import ProfileLine, reference_profile
from ....model.design import Design, Tolerances
from ..params import FIT
from ..result import CheckResult, DimpleResult, LevelledProfile, SectionFit
from .bands import COLOURS, plot_bands, summary_lines

#: the dimples with a circle fit, and their fits
Fitted = list[tuple[DimpleResult, SectionFit]]

__all__ = ["draw_line"]

#: per-dimple panels in a row
_PANEL_COLUMNS = 4


def _template(
    design: Design, pol: str, e_mm: float, half_mm: float, step_mm: float, tip_um: float | None
) -> tuple[np.ndarray, np.ndarray]:
    """Design section at offset e from a centre: (dx_mm, z_um), tip-dilated if a tip is given."""
    c = design.lattice.centers[0]
    u = np.array(
        [
            math.cos(math.radians(design.lattice_angle_deg)),
            math.sin(math.radians(design.lattice_angle_deg)),
        ]
    )
    nrm = np.array([-u[1], u[0]])
    start = c - half_mm * u + e_mm * nrm
    end = c + half_mm * u + e_mm * nrm
    line = ProfileLine("template", tuple(start), tuple(end), "design section")
    prof = reference_profile(
        design, line, polarity=pol, step_mm=step_mm, tip_radius_um=tip_um or None
    )
    z = prof.z_tip_um if prof.z_tip_um is not None else prof.z_um
    return prof.x_mm - half_mm, z


def _reference(result: CheckResult, prof: LevelledProfile, fitted: Fitted) -> np.ndarray:
    """The design reference along the scan: the design section placed at each fitted centre
    (um, zero elsewhere)."""
    x = prof.x
    half = 0.5 * result.design.pitch_mm  # to the midpoint between neighbours along a row
    step_ref = min(max(result.scan["step_mm"], 2e-4), 2e-3)
    tip_um = result.scan.get("tip_radius_um")
    ref = np.zeros_like(prof.z_level_um)
    cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}
    for d, _ in fitted:
        rng = d.apex_offset_range_um or [0.0, 0.0]
        key = round(0.5 * (rng[0] + rng[1]) * 1e-3, 4)
        if key not in cache:
            cache[key] = _template(result.design, result.polarity, key, half, step_ref, tip_um)
        tx, tz = cache[key]
        m = np.abs(x - d.x_mm) <= half
        ref[m] = np.interp(x[m] - d.x_mm, tx, tz)
    return ref


def _plot_scan(
    ax: Any, result: CheckResult, prof: LevelledProfile, ref: np.ndarray, fitted: Fitted
) -> None:
    """The levelled scan, the design reference, the land and a label at every dimple."""
    x, z, land = prof.x, prof.z_level_um, prof.land
    ax.plot(x, z, lw=0.8, color="0.2", label="measured (levelled)")
    if fitted:
        ax.plot(x, ref, lw=0.8, color="tab:blue", alpha=0.8, label="design reference")
    ax.plot(x[land], z[land], ".", ms=1.5, color="tab:green", label="land used for levelling")
    for d in result.dimples:
        col = COLOURS.get(d.verdict, "tab:red")
        ax.axvline(d.x_mm, color=col, lw=0.6, ls=":")
        ax.text(
            d.x_mm,
            0.5,
            f"#{d.index}",
            transform=ax.get_xaxis_transform(),
            ha="center",
            va="center",
            color=col,
            fontsize=8,
            bbox={"fc": "white", "ec": "none", "alpha": 0.7, "pad": 1},
        )
    ax.set_xlabel("x along the scan (mm)")
    ax.set_ylabel("z (um)")
    ax.set_title(
        f"{Path(result.scan['source']).name} vs {result.design.name} ({result.polarity}): "
        f"{result.verdict.upper()}  [{len(result.dimples)} dimples, "
        f"tilt removed {result.leveling['tilt_um_per_mm']:.3g} um/mm]",
        color=COLOURS.get(result.verdict, "tab:red"),
    )
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False)


def _plot_deviation(ax: Any, prof: LevelledProfile, ref: np.ndarray, fitted: Fitted) -> None:
    """Measured minus design, inside each fitted dimple's rim band."""
    x = prof.x
    if fitted:
        inside = np.zeros(len(x), bool)
        for d, f in fitted:
            inside |= np.abs(x - d.x_mm) <= f.half_chord - f.band
        ax.plot(x[inside], (prof.z_level_um - ref)[inside], ",", color="tab:purple")
    ax.set_ylabel("measured - design (um)")
    ax.set_xlabel("x along the scan (mm)")
    ax.set_title("deviation from the design inside the rim bands", fontsize=9)


def _plot_panel(
    ax: Any, d: DimpleResult, f: SectionFit, tol: Tolerances, first_in_row: bool
) -> None:
    """One dimple's residuals to its circle, outliers marked, the form tolerance dashed."""
    dx = (f.x - d.x_mm) * 1e3
    res_um = f.res_um
    ax.plot(dx[f.inl], res_um[f.inl], ",", color="0.2")
    if (~f.inl).any():
        ax.plot(dx[~f.inl], res_um[~f.inl], "x", ms=3, color="tab:orange")
    for sgn in (1, -1):
        ax.axhline(sgn * tol.form_rms_um, color="0.6", lw=0.6, ls="--")
    lim = max(3 * tol.form_rms_um, 1.2 * float(np.max(np.abs(res_um[f.inl]))))
    ax.set_ylim(-lim, lim)
    ax.set_title(
        f"#{d.index} x={d.x_mm:.3f}  R={d.radius_mm:.4f} mm  sag={d.sag_um:.1f} um\n"
        f"form {d.form_rms_um:.3f} um RMS  {d.verdict.upper()}",
        fontsize=8,
        color=COLOURS.get(d.verdict, "tab:red"),
    )
    ax.tick_params(labelsize=7)
    ax.set_xlabel("x - centre (um)", fontsize=7)
    if first_in_row:
        ax.set_ylabel("residual to circle (um)", fontsize=7)


def draw_line(result: CheckResult) -> Any:
    """The figure of a line scan's check."""
    import matplotlib.pyplot as plt

    prof = result._profile
    assert prof is not None
    fitted = [(d, d._fit) for d in result.dimples if d._fit is not None]
    ref = _reference(result, prof, fitted)
    panels = sorted(fitted, key=lambda df: (df[0].verdict == "pass", df[0].x_mm))
    panels = panels[: FIT.report_max_panels]
    panels.sort(key=lambda df: df[0].x_mm)
    ncol = _PANEL_COLUMNS
    nrow = math.ceil(len(panels) / ncol) if panels else 0
    summary = summary_lines(result)
    height_in = 8.5 + 2.6 * nrow
    fig = plt.figure(figsize=(14, height_in))
    gs = fig.add_gridspec(
        3 + nrow,
        ncol,
        height_ratios=[2.2, 1.2, 1.5] + [1.3] * nrow,
        hspace=0.7,
        wspace=0.3,
        bottom=0.06 + 0.16 * len(summary) / height_in,
        top=0.95,
        right=0.88,
    )
    ax = fig.add_subplot(gs[0, :])
    _plot_scan(ax, result, prof, ref, fitted)
    if summary:
        fig.text(0.01, 0.005, "\n".join(summary), fontsize=7, color="tab:red", va="bottom")
    _plot_deviation(fig.add_subplot(gs[1, :], sharex=ax), prof, ref, fitted)
    half = ncol // 2
    plot_bands(fig.add_subplot(gs[2, :half]), fig.add_subplot(gs[2, half:]), result)
    for k, (d, f) in enumerate(panels):
        axp = fig.add_subplot(gs[3 + k // ncol, k % ncol])
        _plot_panel(axp, d, f, result.tolerances, first_in_row=k % ncol == 0)
    return fig
