"""Optics of the substrate: which lighting direction each point of a dimple answers.

This follows the seed's Sections 6-8. A dimple is a concave spherical mirror cut into the
plate top (the substrate polarity: the metalised reflectance paper; a master's optics is that
of the substrate moulded from it). Local coordinates of one dimple, in mm: origin at the
dimple centre on the rim plane (the plate top), x and y along the part axes, z up. The
sphere centre is above the rim plane, as in the seed's Fig. 4::

                      o  sphere centre (0, 0, R cos(eta/2))
                     /|\\
          ink plane /.|.\\ . . . . . . . . . . .  z = gap + film thickness
     rim plane ---+'  |  '+---------------------  z = 0 (plate top)
                   `. | .'      n = (o - s) / R   (the seed's n = -s for r = 1)
                     `s'        l = 2 n (n . v) - v   (Eq. 4)

``v`` points to the viewer and ``l`` to the light (unit vectors). For the normal view
``v = (0, 0, 1)`` a cap point at plan distance ``rho`` answers the light at ``2 asin(rho/R)``
from the plate normal, on the opposite side of the axis (Eq. 6): 70 deg caps answer light up
to 70 deg off the normal, a 140 deg cone.

A mask point ``p`` on the film blocks two directions (Eq. 8-9): the primary ``l1`` answered
at ``s1`` directly below ``p`` (the reflected ray to the viewer crosses ``p``), and the echo
``l2`` answered at the cap point ``s2`` whose incoming ray crosses ``p``. For a film at the
rim plane and 70 deg caps the two are at most 12.9 deg apart (the seed's Fig. 6).

Lengths are mm, angles returned in degrees unless a name says ``_rad``. Everything here is
numpy only; :func:`plot_echo` imports matplotlib when called.
"""

from .constants import NORMAL_VIEW, PET_INDEX
from .echo import EchoMap, Film, echo_map, echo_profile, max_echo_deviation
from .lighting import (
                       LightingMap,
                       coverage,
                       lighting_coverage_deg,
                       lighting_map,
                       lighting_polar_rad,
                       reflect,
                       view_rotation,
                       view_warp_deg,
)
from .plot import plot_echo
from .sensitivity import deg_per_percent_radius, deg_per_um_sag, sensitivity, tolerance_in_degrees
from .summary import optics_summary

__all__ = [
    "NORMAL_VIEW", "PET_INDEX", "Film", "LightingMap", "EchoMap",
    "reflect", "view_rotation", "lighting_map", "lighting_polar_rad", "coverage",
    "lighting_coverage_deg", "view_warp_deg", "echo_map", "echo_profile",
    "max_echo_deviation", "plot_echo", "sensitivity", "deg_per_percent_radius",
    "deg_per_um_sag", "tolerance_in_degrees", "optics_summary",
]
