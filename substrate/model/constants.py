"""Every numerical tolerance of the project, in one place (lengths in mm unless named)."""

from dataclasses import dataclass


@dataclass(frozen=True)
class ToleranceModel:
    #: two lengths closer than this are the same length (mm); 1 nm, far below any process
    length_mm: float = 1e-6
    #: relative agreement for the cap solver to call two derived values equal
    solver_rel: float = 1e-6
    #: absolute agreement for the cap solver on angles (deg)
    solver_angle_deg: float = 1e-6
    #: default chordal tolerance of STL output (mm)
    stl_chord_mm: float = 1e-3


TOL = ToleranceModel()

