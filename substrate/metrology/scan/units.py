"""Length units in scan files: a unit as written -> its key -> millimetres."""

from __future__ import annotations

from ...errors import ScanCorrupt
from ...model.limits import show

__all__ = ["parse_unit", "unit_factor_mm"]

#: unit key -> millimetres per unit
_UNIT_MM = {
    "m": 1e3,
    "mm": 1.0,
    "um": 1e-3,
    "nm": 1e-6,
    "a": 1e-7,
    "ka": 1e-4,
    "pm": 1e-9,
    "cm": 10.0,
    "in": 25.4,
    "mil": 25.4e-3,
}
#: other spellings -> unit key (the micro signs are read as u: "µm" is "um")
_UNIT_WORDS = {
    "meter": "m",
    "metre": "m",
    "meters": "m",
    "metres": "m",
    "millimeter": "mm",
    "millimetre": "mm",
    "millimeters": "mm",
    "millimetres": "mm",
    "micrometer": "um",
    "micrometre": "um",
    "micrometers": "um",
    "micrometres": "um",
    "micron": "um",
    "microns": "um",
    "mum": "um",
    "nanometer": "nm",
    "nanometre": "nm",
    "nanometers": "nm",
    "nanometres": "nm",
    "angstrom": "a",
    "angstroms": "a",
    "å": "a",
    "kå": "ka",
    "inch": "in",
    "inches": "in",
}


def _normalise(text: str) -> str:
    """Lower case, without brackets and blanks, both micro signs (µ, μ) written u."""
    return text.strip().strip("[]()").strip().lower().replace("μ", "u").replace("µ", "u")


#: every accepted spelling, normalised -> unit key
_UNIT_KEYS = {_normalise(k): k for k in _UNIT_MM} | {
    _normalise(w): k for w, k in _UNIT_WORDS.items()
}


def parse_unit(text: str | None) -> str | None:
    """Unit key ('m', 'mm', 'um', 'nm', 'a', ...) of a unit string, or None."""
    return None if text is None else _UNIT_KEYS.get(_normalise(text))


def unit_factor_mm(unit: str) -> float:
    """Millimetres per ``unit``."""
    key = parse_unit(unit)
    if key is None:
        raise ScanCorrupt(
            f"unit={show(unit, 30)} must be a length unit ({', '.join(sorted(_UNIT_MM))})"
        )
    return _UNIT_MM[key]
