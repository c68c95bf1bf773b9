"""What every report shows: each dimple's radius and sag as value +- U against the
tolerance band, coloured by verdict, and the summary of what did not pass."""

from __future__ import annotations

from typing import Any

from ..result import CheckResult

__all__ = ["COLOURS", "plot_bands", "summary_lines"]

#: verdict -> colour
COLOURS = {"pass": "tab:green", "inconclusive": "tab:orange", "fail": "tab:red"}


def summary_lines(result: CheckResult, most: int = 6) -> list[str]:
    """The reasons of the dimples that did not pass (the first ``most``), else the check's."""
    bad = [d for d in result.dimples if d.verdict != "pass"]
    out = []
    for d in bad[:most]:
        where = f"({d.x_mm:.3f}, {d.y_mm:.3f})" if d.y_mm is not None else f"x={d.x_mm:.4f}"
        out.append(f"#{d.index} {where} mm {d.verdict}: {'; '.join(d.reasons)}"[:200])
    if len(bad) > most:
        out.append(f"... and {len(bad) - most} more")
    return out if bad else result.reasons[:2]


def plot_bands(ax_r: Any, ax_s: Any, result: CheckResult) -> None:
    """Radius and sag deviation of every dimple with its expanded uncertainty U (k = 2) as a
    bar, the tolerance as a grey band: pass when the bar lies inside the band."""
    cap, tol = result.design.cap, result.tolerances
    for ax, name, scale, ref, lim, unit in (
        (ax_r, "radius_mm", 100 / cap.radius_mm, cap.radius_mm, tol.radius_pct, "%"),
        (ax_s, "sag_um", 1.0, cap.sag_mm * 1e3, tol.sag_um, "um"),
    ):
        ax.axhspan(-lim, lim, color="0.9", zorder=0, label="tolerance")
        ax.axhline(0, color="0.6", lw=0.6)
        for d in result.dimples:
            q = d.quantities.get(name)
            if q is None:
                continue
            ax.errorbar(d.index, (q.value - ref) * scale, yerr=q.U * scale, fmt="o", ms=3,
                        capsize=2, color=COLOURS.get(q.verdict, "tab:red"))
        ax.set_xlabel("dimple #", fontsize=8)
        word = "radius" if name == "radius_mm" else "sag"
        ax.set_ylabel(f"{word} - design ({unit})", fontsize=8)
        ax.set_title(f"{word}: value +- U (k = 2) against +-{lim:g} {unit}", fontsize=9)
        ax.tick_params(labelsize=7)
