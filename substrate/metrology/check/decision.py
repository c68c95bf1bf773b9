"""The decision rule (ISO 14253-1): a measured value with its expanded uncertainty U against
a tolerance zone.

* **pass**: value - U and value + U both inside the zone (conformance proven);
* **fail**: value + U below the zone or value - U above it (non-conformance proven);
* **inconclusive**: otherwise: the uncertainty interval straddles a limit.

A dimple fails when any of its quantities fails, passes when all pass, and is inconclusive
otherwise; a check fails when any dimple fails, passes when every dimple passes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal, get_args

__all__ = ["K", "K_PLANE", "VERDICTS", "Verdict", "Measured", "combine", "decide", "measured",
           "worst"]

#: coverage factor of the expanded uncertainty U = k u (about 95 %)
K = 2.0

#: coverage factor of a point's place in the plane (a map's centre: two coordinates of
#: standard uncertainty u each): the radius k u of the circle holding it with the coverage
#: k = 2 gives one coordinate, 95.45 % (k^2 = chi-squared of 2 degrees of freedom). The
#: distance of a centre from its site is the length of that 2-D error, which k = 2 covers
#: only 86 % of the time when the true distance is small (e^-2 of it lies beyond 2 u).
K_PLANE = math.sqrt(-2.0 * math.log(1.0 - math.erf(K / math.sqrt(2.0))))

#: the verdict of a quantity, a dimple or a check
Verdict = Literal["pass", "inconclusive", "fail"]
#: verdicts, best first
VERDICTS: tuple[Verdict, ...] = get_args(Verdict)


def decide(value: float, U: float, lo: float | None, hi: float | None) -> Verdict:
    """Verdict of ``value +- U`` against the zone [lo, hi] (either limit may be None)."""
    if not (math.isfinite(value) and math.isfinite(U)):
        return "inconclusive"
    if (lo is not None and value + U < lo) or (hi is not None and value - U > hi):
        return "fail"
    if (lo is None or value - U >= lo) and (hi is None or value + U <= hi):
        return "pass"
    return "inconclusive"


def worst(verdicts: list[Verdict]) -> Verdict:
    """fail if any fails, else inconclusive if any is, else pass (pass for none)."""
    return max(verdicts, key=VERDICTS.index) if verdicts else "pass"


@dataclass
class Measured:
    """One judged quantity: value, standard uncertainty ``u``, expanded ``U`` = k u, the
    tolerance zone and the verdict; ``budget``: the standard uncertainty by source."""

    value: float
    u: float
    U: float
    lo: float | None
    hi: float | None
    verdict: Verdict
    budget: dict[str, float] = field(default_factory=dict)

    def dominant(self) -> str | None:
        """The source contributing most to ``u``."""
        return max(self.budget, key=self.budget.get) if self.budget else None  # type: ignore[arg-type]

    def to_json(self, digits: int = 7) -> dict[str, Any]:
        def r(v: float | None) -> float | None:
            return None if v is None else (float(f"{v:.{digits}g}") if math.isfinite(v) else None)

        return {
            "value": r(self.value),
            "u": r(self.u),
            "U": r(self.U),
            "verdict": self.verdict,
            "tolerance": [r(self.lo), r(self.hi)],
            "u_budget": {k: r(v) for k, v in self.budget.items()},
        }


def measured(value: float, budget: dict[str, float], lo: float | None, hi: float | None,
             *, U: float | None = None) -> Measured:
    """A :class:`Measured` from its value and uncertainty budget (standard uncertainties,
    combined in quadrature); ``U`` overrides k u (a one-sided quantity's reach)."""
    u = math.sqrt(sum(v * v for v in budget.values()))
    UU = K * u if U is None else U
    return Measured(value, u, UU, lo, hi, decide(value, UU, lo, hi), dict(budget))


def combine(a: Measured, b: Measured) -> Measured:
    """Two independent measurements of one quantity: the inverse-variance mean."""
    if not (a.u > 0 and b.u > 0):
        return a if a.u <= b.u else b
    wa, wb = 1 / a.u**2, 1 / b.u**2
    v = (wa * a.value + wb * b.value) / (wa + wb)
    u = math.sqrt(1 / (wa + wb))
    return Measured(v, u, K * u, a.lo, a.hi, decide(v, K * u, a.lo, a.hi),
                    {"combined": u})
