"""The report of an areal map: the levelled field with every dimple marked by its verdict,
heat maps of radius, sag and position error over the field (colour limits at the
tolerance), the worst dimple's residual map, and radius and sag of every dimple with their
uncertainty against the tolerance."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..decision import VERDICTS
from ..result import CheckResult, DimpleResult
from .bands import COLOURS, plot_bands, summary_lines

__all__ = ["draw_areal"]


def _worst(result: CheckResult) -> DimpleResult | None:
    """The dimple furthest out: a failed one first, then by its largest deviation in
    tolerances."""
    tol = result.tolerances
    cap = result.design.cap

    def score(d: DimpleResult) -> tuple[int, float]:
        q = d.quantities
        dev = 0.0
        if "radius_mm" in q:
            dev = max(abs(q["radius_mm"].value / cap.radius_mm - 1) * 100 / tol.radius_pct,
                      abs(q["sag_um"].value - cap.sag_mm * 1e3) / tol.sag_um,
                      q.get("form_rms_um").value / tol.form_rms_um if "form_rms_um" in q else 0)
        return (VERDICTS.index(d.verdict), dev)

    cands = [d for d in result.dimples if d._resmap is not None]
    return max(cands, key=score) if cands else None


def _heat(ax: Any, fig: Any, result: CheckResult, values: list[float], lim: float,
          title: str, unit: str) -> None:
    ds = [d for d in result.dimples if d.quantities]
    x = [d.x_mm for d in ds]
    y = [d.y_mm for d in ds]
    sc = ax.scatter(x, y, c=values, cmap="coolwarm", vmin=-lim, vmax=lim, s=60,
                    edgecolors=[COLOURS.get(d.verdict, "k") for d in ds], linewidths=1.2)
    for p in result.partial:
        ax.plot(p["x_mm"], p["y_mm"], "x", color="0.6", ms=5)
    for d in result.dimples:
        if d.missing:
            ax.plot(d.x_mm, d.y_mm, "s", mfc="none", color="tab:red", ms=8)
    fig.colorbar(sc, ax=ax, shrink=0.8, label=unit)
    ax.set_title(title, fontsize=9)
    ax.set_aspect("equal")
    ax.tick_params(labelsize=7)
    ax.set_xlabel("x (mm, part)", fontsize=7)
    ax.set_ylabel("y (mm, part)", fontsize=7)


def _overview(ax: Any, result: CheckResult) -> None:
    if result._overview is not None:
        img, (x0, x1, y0, y1) = result._overview
        ax.imshow(img.T, origin="lower", extent=(x0, x1, y0, y1), cmap="gray", aspect="equal")
    for d in result.dimples:
        ax.plot(d.x_mm, d.y_mm, "o", mfc="none", ms=7, color=COLOURS.get(d.verdict, "tab:red"))
        ax.text(d.x_mm, d.y_mm, str(d.index), fontsize=5, ha="center", va="center",
                color=COLOURS.get(d.verdict, "tab:red"))
    ax.set_title(f"levelled map ({result.polarity}), {len(result.dimples)} dimples, "
                 f"{len(result.partial)} partial", fontsize=9)
    ax.tick_params(labelsize=7)


def _residual(ax: Any, fig: Any, d: DimpleResult | None, tol_rms: float) -> None:
    if d is None or d._resmap is None:
        ax.set_axis_off()
        return
    res, px = d._resmap
    n, m = res.shape
    lim = max(3 * tol_rms, float(np.nanpercentile(np.abs(res), 99)) if np.isfinite(res).any()
              else 1.0)
    im = ax.imshow(res.T, origin="lower", cmap="coolwarm", vmin=-lim, vmax=lim,
                   extent=(-n * px / 2 * 1e3, n * px / 2 * 1e3, -m * px / 2 * 1e3,
                           m * px / 2 * 1e3))
    fig.colorbar(im, ax=ax, shrink=0.8, label="residual to sphere (um)")
    ax.set_title(f"worst: #{d.index} ({d.x_mm:.3f}, {d.y_mm:.3f}) {d.verdict.upper()}\n"
                 f"form {d.form_rms_um:.3f} um RMS, aperture measured "
                 f"{(d.aperture_fraction or 0) * 100:.0f} %", fontsize=8,
                 color=COLOURS.get(d.verdict, "tab:red"))
    ax.set_xlabel("x - centre (um)", fontsize=7)
    ax.tick_params(labelsize=7)


def _plate_form(ax: Any, fig: Any, result: CheckResult, ds: list[DimpleResult]) -> None:
    """The plate's form over the map less its plane (bow, warp), which every dimple's own
    reference takes out; the apertures' measured fraction in the title."""
    ap = [d.aperture_fraction or 0.0 for d in ds]
    if result._form_map is None or result._overview is None:
        ax.set_axis_off()
        return
    _, (x0, x1, y0, y1) = result._overview
    im = ax.imshow(result._form_map.T, origin="lower", extent=(x0, x1, y0, y1),
                   cmap="viridis", aspect="equal")
    fig.colorbar(im, ax=ax, shrink=0.8, label="plate form less its plane (um)")
    pf = result.plate_form or {}
    ax.set_title(f"plate form: PV {pf.get('pv_um', float('nan')):.3f} um; apertures "
                 f"measured {min(ap, default=0) * 100:.0f}-{max(ap, default=0) * 100:.0f} %",
                 fontsize=9)
    ax.tick_params(labelsize=7)


def draw_areal(result: CheckResult) -> Any:
    """The figure of an areal map's check."""
    import matplotlib.pyplot as plt

    cap, tol = result.design.cap, result.tolerances
    ds = [d for d in result.dimples if d.quantities]
    summary = summary_lines(result)
    fig = plt.figure(figsize=(16, 13))
    gs = fig.add_gridspec(3, 3, height_ratios=[1.2, 1.2, 0.8], hspace=0.35, wspace=0.3,
                          bottom=0.05 + 0.012 * len(summary), top=0.93)
    pm = result.pitch.get("pitch_mm")
    rot = result.pitch.get("rotation_deg")
    fig.suptitle(
        f"{result.scan['source']} vs {result.design.name}: {result.verdict.upper()}"
        + (f"  [pitch {pm.value:.5f} +- {pm.U:.5f} mm, rotation {rot.value:.3f} deg]"
           if pm is not None and rot is not None else ""),
        color=COLOURS.get(result.verdict, "tab:red"),
    )
    _overview(fig.add_subplot(gs[0, 0]), result)
    _heat(fig.add_subplot(gs[0, 1]), fig, result,
          [(d.quantities["radius_mm"].value / cap.radius_mm - 1) * 100 for d in ds],
          tol.radius_pct, "radius - design (colour limits: tolerance)", "%")
    _heat(fig.add_subplot(gs[0, 2]), fig, result,
          [d.quantities["sag_um"].value - cap.sag_mm * 1e3 for d in ds], tol.sag_um,
          "sag - design", "um")
    _heat(fig.add_subplot(gs[1, 0]), fig, result,
          [d.quantities["position_um"].value if "position_um" in d.quantities else 0.0
           for d in ds], tol.pitch_um, "position error from the lattice site", "um")
    _residual(fig.add_subplot(gs[1, 1]), fig, _worst(result), tol.form_rms_um)
    _plate_form(fig.add_subplot(gs[1, 2]), fig, result, ds)
    plot_bands(fig.add_subplot(gs[2, :2]), fig.add_subplot(gs[2, 2]), result)
    if summary:
        fig.text(0.01, 0.005, "\n".join(summary), fontsize=7, color="tab:red", va="bottom")
    return fig
