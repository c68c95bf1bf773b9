"""The analytic model: the design, the cap, the hex lattice and the one surface.

Depends on numpy only; every writer, reader and check derives from it.
"""

from .design import DEFAULT_PRESET, PRESETS, Design, Tolerances, load_design, preset
from .geometry import Cap, solve_cap
from .lattice import NEIGHBOURS, Lattice, hex_lattice
from .polarity import POLARITIES, Polarity
from .surface import file_height, nearest_dimple, surface_height, to_part_frame

__all__ = [
    "Cap", "DEFAULT_PRESET", "Design", "Lattice", "NEIGHBOURS", "POLARITIES", "PRESETS",
    "Polarity", "Tolerances", "file_height", "hex_lattice", "load_design", "nearest_dimple",
    "preset", "solve_cap", "surface_height", "to_part_frame",
]
