"""ISO 10303-21 (STEP Part 21) text, written directly: fixed-point REALs, point and
reference lists, and :class:`Part21Writer`, which numbers entities in the order they are
added. Shared by the plate's STEP (:mod:`substrate.export.step`) and its unit-cell and
instanced forms (:mod:`substrate.export.step_cell`)."""

from __future__ import annotations

import numpy as np

__all__ = ["STAMP", "Part21Writer", "real", "points", "point", "refs"]

STAMP = "2000-01-01T00:00:00"  # fixed: the same design must give the same bytes


def real(values) -> list[str]:
    """STEP REALs: fixed point, always with a decimal point (``1.`` , ``-0.25``)."""
    return [("%.10f" % v).rstrip("0") for v in np.asarray(values, float).ravel()]


def points(xyz: np.ndarray) -> list[str]:
    s = real(xyz)
    return [f"({s[3 * i]},{s[3 * i + 1]},{s[3 * i + 2]})" for i in range(len(xyz))]


def point(x: float, y: float, z: float) -> str:
    return points(np.array([[x, y, z]]))[0]


def refs(ids) -> str:
    ids = list(ids)
    out = []
    for j in range(0, len(ids), 12):  # keep lines short for picky readers
        out.append(",".join(f"#{int(i)}" for i in ids[j : j + 12]))
    return "(" + ",\n  ".join(out) + ")"


class Part21Writer:
    """Numbers entities in the order they are added."""

    def __init__(self) -> None:
        self.lines: list[str] = []
        self.next = 1

    def add(self, body: str) -> int:
        i = self.next
        self.lines.append(f"#{i}={body};")
        self.next += 1
        return i

    def loop(self, items) -> int:
        """An EDGE_LOOP of (edge id, forward) pairs, with its ORIENTED_EDGEs."""
        ids = [self.add(f"ORIENTED_EDGE('',*,*,#{e},{'.T.' if fw else '.F.'})") for e, fw in items]
        return self.add(f"EDGE_LOOP('',{refs(ids)})")

    def block(self, bodies: list[str]) -> np.ndarray:
        """Add many entities; returns their ids."""
        i0 = self.next
        self.lines.extend(f"#{i0 + j}={b};" for j, b in enumerate(bodies))
        self.next += len(bodies)
        return np.arange(i0, self.next)

    def points(self, xyz: np.ndarray) -> np.ndarray:
        """CARTESIAN_POINTs of the rows of ``xyz``; returns their ids."""
        return self.block([f"CARTESIAN_POINT('',{p})" for p in points(xyz)])

    def vertices(self, point_ids) -> np.ndarray:
        return self.block([f"VERTEX_POINT('',#{i})" for i in point_ids])

    def face(self, loop: int, surface: int, same_sense: str = ".T.") -> int:
        """An ADVANCED_FACE bounded by one outer loop."""
        fb = self.add(f"FACE_OUTER_BOUND('',#{loop},.T.)")
        return self.add(f"ADVANCED_FACE('',(#{fb}),#{surface},{same_sense})")
