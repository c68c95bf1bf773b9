"""``shape = "round"`` (a plate), ``"circle"`` (the same; as a field or keep-out also
``center_mm``) and ``"wafer"`` (SEMI M1 sizes, with the standard's primary flat or notch):
``diameter_mm``, optional ``flat_mm`` (chord of a locating flat at -y) or ``notch = true``
(a 90 deg V, :data:`NOTCH_DEPTH_MM` deep)."""

from __future__ import annotations

import math

from ...errors import DesignError
from ..limits import check_number, show
from ..pieces import Arc, Line, Outline
from .base import PlateShape, check_keys, g, pair_mm

__all__ = ["Round", "Circle", "Wafer", "round_outline", "WAFER_FLATS_MM", "NOTCH_DEPTH_MM"]

#: SEMI M1 primary flat length (mm) by wafer diameter; 0: the standard uses a notch
WAFER_FLATS_MM = {100: 32.5, 150: 57.5, 200: 0.0}
#: SEMI M1 orientation notch: depth from the circle (mm), 90 deg included angle
NOTCH_DEPTH_MM = 1.0


def round_outline(d: float, *, cx: float | None = None, cy: float | None = None,
                  flat_mm: float = 0.0, notch: bool = False, shape: str = "round",
                  spec: dict | None = None) -> Outline:
    """A circle of diameter ``d`` (centre default (d/2, d/2)), with a flat (a chord of
    length ``flat_mm`` at -y) or a 90 deg V notch at -y, or neither."""
    R = d / 2
    cx = R if cx is None else cx
    cy = R if cy is None else cy
    down = -math.pi / 2
    if flat_mm > 0:
        h = math.asin(flat_mm / d)  # half the angle the flat subtends
        a, b = (cx - flat_mm / 2, cy - R * math.cos(h)), (cx + flat_mm / 2, cy - R * math.cos(h))
        pieces = (Line(a, b), Arc((cx, cy), R, down + h, down + 2 * math.pi - h))
    elif notch:
        # a 90 deg V whose apex lies NOTCH_DEPTH_MM inside the circle at -y
        apex = (cx, cy - R + NOTCH_DEPTH_MM)
        # the V's sides at +-45 deg meet the circle where (x - cx) = t, y = apex_y - t:
        # t^2 + (apex_y - t - cy)^2 = R^2
        k = apex[1] - cy
        t = (k + math.sqrt(2 * R**2 - k**2)) / 2
        h = math.atan2(t, -(k - t))  # angle of the meeting point from -y
        left, right = (cx - t, apex[1] - t), (cx + t, apex[1] - t)
        pieces = (Line(left, apex), Line(apex, right),
                  Arc((cx, cy), R, down + h, down + 2 * math.pi - h))
    else:
        pieces = (Arc((cx, cy), R, 0.0, math.pi), Arc((cx, cy), R, math.pi, 2 * math.pi))
    return Outline(shape, pieces, spec or {"shape": shape, "diameter_mm": d}, KINDS[shape])


class Round(PlateShape):
    """A round plate: the circle of its diameter, a locating flat or notch at -y."""

    name = "round"
    round = True

    def _flat_notch(self, what: str, spec: dict, d) -> tuple[float, bool]:
        return spec.get("flat_mm", 0.0), spec.get("notch", False)

    def parse(self, spec: dict, *, what: str, plate: bool) -> Outline:
        check_keys(what, spec, {"diameter_mm", "flat_mm", "notch", "center_mm"})
        if "diameter_mm" not in spec:
            raise DesignError(f"{what}: a {self.name} needs diameter_mm")
        d = spec["diameter_mm"]
        flat, notch = self._flat_notch(what, spec, d)
        d = check_number(f"{what}.diameter_mm", d)
        flat = check_number(f"{what}.flat_mm", flat, allow_zero=True)
        if not isinstance(notch, bool):
            raise DesignError(f"{what}.notch={show(notch)} must be true or false")
        if flat and notch:
            raise DesignError(f"{what}: give flat_mm or notch, not both")
        if flat >= d:
            raise DesignError(f"{what}.flat_mm={flat:g} must be shorter than the diameter {d:g}")
        if notch and d <= 4 * NOTCH_DEPTH_MM:
            raise DesignError(f"{what}: a notch needs diameter_mm > {4 * NOTCH_DEPTH_MM:g}")
        if plate and "center_mm" in spec:
            raise DesignError(f"{what}: a plate outline is centred at (D/2, D/2); "
                              "center_mm is for fields and keep-outs")
        cx, cy = (None, None) if plate else pair_mm(f"{what}.center_mm", spec.get("center_mm"))
        return round_outline(d, cx=cx, cy=cy, flat_mm=flat, notch=notch, shape=self.name,
                             spec=spec)

    def mark(self, o: Outline) -> tuple[str, float, tuple[float, float]] | None:
        lines = [p for p in o.pieces if isinstance(p, Line)]
        if len(lines) == 1:
            (x0, y0), (x1, y1) = lines[0].p0, lines[0].p1
            return "flat", math.hypot(x1 - x0, y1 - y0), ((x0 + x1) / 2, (y0 + y1) / 2)
        if len(lines) == 2:
            return "notch", NOTCH_DEPTH_MM, lines[0].p1
        return None

    def describe(self, o: Outline, *, placed: bool = False) -> str:
        d = float(o.spec["diameter_mm"])
        feat = self.mark(o)
        words = f"{'circle' if placed else 'round'}, diameter {g(d)} mm"
        if placed:
            c = o.spec.get("center_mm", (d / 2, d / 2))
            words += f" at ({g(c[0])}, {g(c[1])})"
        if feat and feat[0] == "flat":
            words += f", locating flat {g(feat[1])} mm at -y"
        elif feat:
            words += f", 90 deg V notch {NOTCH_DEPTH_MM:g} mm deep at -y"
        return words

    def label(self, j: int, o: Outline) -> str:
        c = o.spec["center_mm"]
        return f"K{j} \u00d8{g(o.spec['diameter_mm'])} at {g(c[0])}, {g(c[1])}"

    def _centre(self, spec: dict) -> tuple[float, float]:
        r = float(spec["diameter_mm"]) / 2
        return tuple(spec.get("center_mm", (r, r)))  # type: ignore[return-value]

    def moved(self, spec: dict, dx: float, dy: float) -> dict:
        x, y = self._centre(spec)
        return self._at(spec, x + dx, y + dy)

    def mirrored(self, spec: dict, width_mm: float) -> dict:
        x, y = self._centre(spec)
        return self._at(spec, width_mm - x, y)

    def _at(self, spec: dict, x: float, y: float) -> dict:
        """The table centred at (x, y); a plate's (no center_mm) stays without one while
        the circle's box stays at the part origin."""
        r = float(spec["diameter_mm"]) / 2
        if "center_mm" not in spec and x == r and y == r:
            return dict(spec)
        return {**spec, "center_mm": [x, y]}


class Circle(Round):
    """The same as a round plate; the name a field or keep-out is given."""

    name = "circle"


class Wafer(Round):
    """A SEMI M1 wafer of 100, 150 or 200 mm: the standard's primary flat or notch unless the
    table names one."""

    name = "wafer"
    standard = "SEMI M1"

    def _flat_notch(self, what: str, spec: dict, d) -> tuple[float, bool]:
        if d not in WAFER_FLATS_MM or isinstance(d, bool):
            raise DesignError(f"{what}.diameter_mm={show(d)} must be one of "
                              f"{', '.join(map(str, WAFER_FLATS_MM))} for a wafer")
        std = WAFER_FLATS_MM[int(d)]
        # the standard mark unless the table names one (a flat_mm on a notched size)
        notch = spec.get("notch", std == 0.0 and "flat_mm" not in spec)
        return spec.get("flat_mm", 0.0 if notch else std), notch

    def describe(self, o: Outline, *, placed: bool = False) -> str:
        d = float(o.spec["diameter_mm"])
        feat = self.mark(o)
        std = WAFER_FLATS_MM.get(int(d), 0.0)
        head = f"{d:g} mm wafer"
        if feat and feat[0] == "flat":
            kind = "SEMI M1 primary flat" if abs(feat[1] - std) < 1e-9 else "flat"
            return f"{head}, {kind} {g(feat[1])} mm at -y"
        if feat:
            return f"{head}, SEMI M1 notch (90 deg, {NOTCH_DEPTH_MM:g} mm deep) at -y"
        return head

    def scaled(self, spec: dict, k: float) -> tuple[PlateShape, dict]:
        """A scaled wafer is the round plate it is (no standard wafer), its mark kept."""
        _, out = super().scaled(spec, k)
        std = WAFER_FLATS_MM[int(spec["diameter_mm"])]
        notch = spec.get("notch", std == 0.0 and "flat_mm" not in spec)
        out["shape"] = "round"
        out["notch"] = notch
        if not notch:
            out["flat_mm"] = spec.get("flat_mm", std) * k
        return KINDS["round"], out


KINDS: dict[str, Round] = {c.name: c() for c in (Round, Circle, Wafer)}
