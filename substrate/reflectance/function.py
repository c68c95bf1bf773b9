"""A reflectance function per image pixel: the PTM biquadratic in the light direction.

Every reader turns its file into a :class:`ReflectanceMap`: per pixel the six coefficients of
the grey reflectance ``r(u, v) = a0 u^2 + a1 v^2 + a2 u v + a3 u + a4 v + a5`` (the PTM form),
where ``(u, v)`` are the x and y components of the unit vector towards the light in image
axes (x to the right, y up, z out of the image towards the viewer), and ``r`` is in [0, 1]
(1: the brightest value the file can hold). Rows are stored top-down (row 0 is the top of
the image), whatever the file's order.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["ReflectanceMap", "basis", "LUMA"]

#: grey from linear R, G, B (Rec. 709 luma weights)
LUMA = (0.2126, 0.7152, 0.0722)


def basis(u, v) -> np.ndarray:
    """The PTM monomials ``(u^2, v^2, u v, u, v, 1)`` along a new last axis."""
    u, v = np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float))
    return np.stack([u * u, v * v, u * v, u, v, np.ones_like(u)], axis=-1)


@dataclass(frozen=True, eq=False)
class ReflectanceMap:
    """Grey reflectance functions of an image (see the module doc)."""

    #: (H, W, 6) float64, a0..a5 per pixel, row 0 = top of the image
    coefficients: np.ndarray
    #: where it came from: format, file, fit residuals (JSON-ready)
    source: dict[str, Any] = field(default_factory=dict)
    #: (K, 3) unit light vectors of the capture in image axes, when known (an ``.lp`` file)
    light_dirs: np.ndarray | None = None

    @property
    def height(self) -> int:
        return int(self.coefficients.shape[0])

    @property
    def width(self) -> int:
        return int(self.coefficients.shape[1])

    def evaluate(self, u, v) -> np.ndarray:
        """``r(u, v)`` of every pixel for one light (scalars), clipped to [0, 1]: (H, W)."""
        return np.clip(self.coefficients @ basis(u, v), 0.0, 1.0)
