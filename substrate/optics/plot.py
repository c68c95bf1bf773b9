"""The echo plot (the seed's Fig. 6); the only module here that imports matplotlib."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..io import atomic_write_bytes
from ..model.design import Design
from .echo import Film, echo_profile, max_echo_deviation


def plot_echo(design: Design, path: str | Path, film: Film | None = None) -> Path:
    """Plot primary and echo directions and their angle across the cap (the seed's Fig. 6)."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    film = film or Film()
    prof = echo_profile(design, film)
    mx = max_echo_deviation(design, film)
    a = design.cap.rim_radius_mm
    y = prof["y_mm"]
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(6.4, 6.4), sharex=True)
    ax1.plot(y, prof["primary_deg"], label="primary $l_1$ (below the film point)")
    for k in range(prof["echo_deg"].shape[-1]):
        ax1.plot(y, prof["echo_deg"][:, k], "--", label="echo $l_2$" if k == 0 else None)
    ax1.set_ylabel("lighting angle from normal (deg)")
    ax1.legend(loc="upper right", fontsize=8)
    ax1.grid(alpha=0.3)
    dev = np.where(np.isfinite(prof["deviation_deg"]), prof["deviation_deg"], np.nan)
    for k in range(dev.shape[-1]):
        ax2.plot(y, dev[:, k], color="C3")
    best, r = mx["max_echo_deviation_deg"], mx["at_radius_mm"]
    if math.isfinite(best):
        for sgn in (-1, 1):
            ax2.plot([sgn * r], [best], "o", color="C3")
        ax2.text(0, best * 1.06, f"max {best:.2f} deg at |y| = {r:.3f} mm", ha="center",
                 fontsize=9)
    else:
        best = 1.0
        ax2.text(0, 0.5, "no film point over the cap has an echo in this dimple", ha="center")
    ax2.set_ylabel("angle between $l_1$ and $l_2$ (deg)")
    ax2.set_xlabel("film position y on the x = 0 slice (mm)")
    ax2.set_xlim(-a, a)
    ax2.set_ylim(0, max(best * 1.18, 1))
    ax2.grid(alpha=0.3)
    ink = "ink at the rim plane" if film.ink_height_mm == 0 else (
        f"ink {film.ink_height_mm * 1e3:g} um above the rim")
    fig.suptitle(f"{design.name}: {design.subtended_angle_deg:g} deg caps, "
                 f"d = {design.dimple_diameter_mm:g} mm, {ink}", fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, metadata={"Software": None})
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())


