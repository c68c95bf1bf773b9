"""The PNG report of a check (the only package that draws): a line scan's profile, bands
and residuals (:mod:`.line`), an areal map's heat maps and worst residual map
(:mod:`.areal`), and for several scans together the radius and sag of every dimple
(:mod:`.bands`)."""

from __future__ import annotations

from pathlib import Path

from ....io import atomic_open
from ..result import CheckResult

__all__ = ["write_report"]


def write_report(result: CheckResult, path: str | Path) -> Path:
    """Draw the report of ``result`` into the PNG ``path`` (written atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if result.kind == "areal":
        from .areal import draw_areal

        fig = draw_areal(result)
    elif result._profile is not None:
        from .line import draw_line

        fig = draw_line(result)
    else:
        from .bands import plot_bands, summary_lines

        fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.5))
        plot_bands(a, b, result)
        fig.suptitle(f"{result.design.name}: {len(result.dimples)} dimples, "
                     f"{result.verdict.upper()}")
        fig.text(0.01, 0.005, "\n".join(summary_lines(result)), fontsize=7, va="bottom")
    with atomic_open(path) as fh:
        fig.savefig(fh, format="png", dpi=90, metadata={"Software": None})
    plt.close(fig)
    return Path(path)
