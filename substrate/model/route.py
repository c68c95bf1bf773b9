"""The process route: how the original is made (``[order] origination``), the generations
from it to the deliverable (``[order] generations``), the polarity and file frame of each,
and whether the design lies within the origination's capability.

Every generation step (electroform, recombine, mould, cast) takes the surface of the one
before and reverses it: convex caps become concave dimples and the part comes off mirrored.
So polarity and frame go together: a concave generation lies, face up, in part coordinates
(the substrate's files: ``substrate_step``, ``substrate_stl``, ``substrate_grayscale_gds``),
a convex one in the mirrored file frame x = W - x_part (the master's files). The concave
deliverable (``coated_substrate``, ``substrate``) is an odd number of steps from a convex
original and an even number from a concave one; ``deliverable = "master"`` is the convex
generation that the replicas would be moulded from.

The capability figures of each origination are published or commonly quoted figures (see
docs/order.md for where each comes from); a vendor's own statement governs. They are
checked against the generation-0 design (its as-made scale): relief depth (the sag, or the
marks' height where larger), sphere radius, slope at the rim (the cap's half angle) and
plate size. This module has no import of the design: it takes any object with the
design's attributes.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from typing import Any

from .polarity import Polarity

__all__ = ["Process", "Step", "ORIGINATIONS", "STEPS", "CONVEX", "CONCAVE",
           "default_generations", "original_polarity", "limit_violations", "route_of",
           "route_table", "geometry_hash", "default_part_number", "check_route"]

CONVEX, CONCAVE = "convex", "concave"


@dataclass(frozen=True)
class Process:
    """An origination process: what it makes and what it can hold."""

    name: str
    polarities: tuple[str, ...]
    what: str
    material: str
    #: deepest relief (um) it makes (sag or mark height, whichever is larger)
    max_depth_um: float
    #: sphere radius range (mm)
    radius_mm: tuple[float, float]
    #: steepest surface slope at the rim (deg, the cap's half angle)
    max_slope_deg: float
    #: largest plate side (mm); None: not the limit
    max_plate_mm: float | None
    #: form error it typically holds (PV, um) and roughness (Sq, nm)
    form_pv_um: float
    roughness_sq_nm: float
    #: the files it works from
    files: str
    source: str


@dataclass(frozen=True)
class Step:
    """A replication step: each reverses the polarity and mirrors the part."""

    name: str
    product: str
    what: str
    material: str
    shrinkage: str
    #: thickness of the product as usually made (mm)
    thickness_mm: float


#: where each capability figure comes from (docs/order.md says more)
_SOURCES = {
    "diamond_turned": ("diamond-turning literature for microlens arrays (Sq 1.6-2.8 nm); tool "
        "nose, clearance and machine travel: engineering figures"),
    "milled": "engineering figures for ball-end micro-milling before polishing",
    "ball_pressed": ("ball form: ISO 3290-1 grades G3-G5 (0.08-0.13 um); springback, "
        "pile-up and stock ball sizes: engineering figures"),
    "laser_written": "engineering figures",
    "grayscale_lithography": ("8-bit grayscale writers: 256 grey levels; one thick positive resist "
        "coat: about 100 um"),
    "reflow": ("sag ratio h/D <= 0.095 (AZ4620 on silicon, Tsai and Hsu 2008): half "
        "angle <= 21.5 deg"),
}
_GDS = "grayscale GDS of its polarity (or the height map)"
ORIGINATIONS: dict[str, Process] = {p.name: p for p in (
    Process("diamond_turned", (CONCAVE,),
            "single-point diamond turning of each dimple on axis (indexed fixture) or by "
            "slow tool servo", "nickel-phosphorus (electroless, high P), brass, copper or "
            "aluminium", 2000.0, (0.1, 1000.0), 60.0, 300.0, 0.2, 3.0,
            "STEP of its polarity (the exact spheres); lattice CSV", _SOURCES["diamond_turned"]),
    Process("milled", (CONCAVE,),
            "ball-end (diamond or carbide) micro-milling, contour passes per dimple",
            "nickel-phosphorus, brass, hardened tool steel", 2000.0, (0.05, 1000.0), 60.0,
            500.0, 1.0, 20.0, "STEP of its polarity; lattice CSV", _SOURCES["milled"]),
    Process("ball_pressed", (CONCAVE,),
            "a precision ball (ISO 3290-1 grade G3-G5) pressed into each site, land lapped "
            "after", "annealed copper, brass or aluminium", 5000.0, (0.15, 12.5), 45.0, 300.0,
            1.0, 10.0, "dimple centres (lattice CSV) and the ball radius; STEP to check",
            _SOURCES["ball_pressed"]),
    Process("laser_written", (CONCAVE,),
            "laser ablation or femtosecond writing and etching into glass or polymer",
            "fused silica, glass or PMMA", 100.0, (0.01, 2.0), 45.0, 150.0, 1.0, 10.0,
            "STEP or height map of its polarity", _SOURCES["laser_written"]),
    Process("grayscale_lithography", (CONVEX, CONCAVE),
            "grayscale laser or mask lithography in thick positive resist",
            "photoresist on silicon or glass (electroformed next)", 100.0, (0.005, 100.0),
            45.0, 200.0, 1.0, 5.0, _GDS, _SOURCES["grayscale_lithography"]),
    Process("reflow", (CONVEX,),
            "resist cylinders melted into caps by surface tension", "photoresist on glass",
            100.0, (0.005, 5.0), 21.5, 200.0, 1.0, 2.0,
            "binary mask of the cylinders (their diameter and volume from the cap)",
            _SOURCES["reflow"]),
)}

STEPS: dict[str, Step] = {s.name: s for s in (
    Step("electroform", "nickel shim", "nickel electroformed on the generation before and "
         "separated", "nickel (sulphamate bath)", "about 0 % (state the vendor's figure)", 0.5),
    Step("recombine", "recombined shim", "step-and-repeat imprint of the generation before "
         "into a larger plate (tiles joined)", "UV-cured resin on glass", "UV resin, "
         "0.5-3 % linear", 1.1),
    Step("mould", "replica", "injection moulding or hot embossing of a thermoplastic",
         "thermoplastic (the replica material)", "PMMA 0.2-0.8 % linear", 2.0),
    Step("cast", "cast replica", "casting and curing a resin on the generation before",
         "UV or thermally cured resin, or silicone", "1-3 % linear", 2.0),
)}


def _flip(p: str) -> str:
    return CONCAVE if p == CONVEX else CONVEX


def _wanted(deliverable: str) -> str:
    return CONVEX if deliverable == "master" else CONCAVE


def original_polarity(origination: str | None, steps: int, deliverable: str) -> str:
    """The polarity the original is made in: the one whose ``steps`` reversals give the
    deliverable (``None``, the legacy route: convex)."""
    if origination is None:
        return CONVEX
    want = _wanted(deliverable)
    need = want if steps % 2 == 0 else _flip(want)
    pols = ORIGINATIONS[origination].polarities
    return need if need in pols else pols[0]


def default_generations(origination: str | None, deliverable: str,
                        shrinkages: int | None = None) -> tuple[str, ...]:
    """The shortest route from the original to the deliverable: moulded replicas for a
    concave deliverable, an electroformed shim between a concave original and them."""
    if origination is None:  # legacy: convex master, one moulding per shrinkage
        if shrinkages is None:
            return () if deliverable == "master" else ("mould",)
        return ("mould",) * shrinkages
    pols = ORIGINATIONS[origination].polarities
    if deliverable == "master":
        return () if CONVEX in pols else ("electroform",)
    return ("mould",) if CONVEX in pols else ("electroform", "mould")


def chain_error(origination: str | None, generations: tuple[str, ...],
                deliverable: str) -> str | None:
    """Why the chain cannot give the deliverable's polarity, or None."""
    start = original_polarity(origination, len(generations), deliverable)
    end = start if len(generations) % 2 == 0 else _flip(start)
    if end == _wanted(deliverable):
        return None
    orig = "the legacy convex master" if origination is None else \
        f"a {'/'.join(ORIGINATIONS[origination].polarities)} {origination} original"
    return (f"order.generations={list(generations)} gives a {end} {deliverable}: each "
            f"generation reverses the surface, so from {orig} the {_wanted(deliverable)} "
            f"{deliverable} needs an {'even' if start == _wanted(deliverable) else 'odd'} "
            "number of generations")


# -- the design against the route ---------------------------------------------------------
def limit_violations(process: Process, design: Any, scale: float = 1.0) -> list[str]:
    """The capability limits of ``process`` the design (made at ``scale``) breaks, each as a
    phrase naming the value and the limit."""
    cap = design.cap
    depth = max(cap.sag_mm, design.fiducial_height_mm if design.fiducial_kind != "none"
                else 0.0) * 1e3 * scale
    what = "mark height" if depth > cap.sag_mm * 1e3 * scale + 1e-9 else "cap depth"
    r = cap.radius_mm * scale
    slope = cap.max_normal_tilt_deg
    side = max(design.size_mm) * scale
    out = []
    if depth > process.max_depth_um:
        out.append(f"{what} {depth:.1f} um > {process.max_depth_um:g} um")
    lo, hi = process.radius_mm
    if not lo <= r <= hi:
        out.append(f"sphere radius {r:.4g} mm outside {lo:g} .. {hi:g} mm")
    if slope > process.max_slope_deg + 1e-9:
        out.append(f"rim slope {slope:.1f} deg > {process.max_slope_deg:g} deg")
    if process.max_plate_mm is not None and side > process.max_plate_mm:
        out.append(f"plate side {side:.4g} mm > {process.max_plate_mm:g} mm")
    if design.order.form_pv_um < process.form_pv_um:
        out.append(f"form PV {design.order.form_pv_um:g} um asked < the {process.form_pv_um:g} "
                   "um the process holds")
    return out


def _gen_entry(g: int, pol: str, name: str, made_by: str, material: str, scale: float,
               deliverable: bool) -> dict[str, Any]:
    convex = pol == CONVEX
    return {
        "generation": g, "name": name, "polarity": pol, "made_by": made_by,
        "material": material, "scale": scale, "deliverable": deliverable,
        "model_polarity": Polarity.MASTER if convex else Polarity.SUBSTRATE,
        "frame": ("mirrored: x = W - x_part (the master's file frame)" if convex
                  else "part coordinates, face up"),
        "files": (["master_step", "master_stl", "master_grayscale_gds", "master_cell_step",
                   "master_lattice_csv", "master_instanced_step"] if convex else
                  ["substrate_step", "substrate_stl", "substrate_grayscale_gds"]),
        # the master's files are drawn at the master's scale, the substrate's as used
        "file_scale_note": "",
    }


def route_of(design: Any) -> dict[str, Any]:
    """The route of the design's order: the original, each generation (polarity, frame,
    files, scale, the vendor's step) and the feasibility of the origination."""
    o = design.order
    gens = o.route_generations
    start = original_polarity(o.origination, len(gens), o.deliverable)
    proc = ORIGINATIONS.get(o.origination) if o.origination else None
    out = []
    pol = start
    out.append(_gen_entry(0, pol, "original" if gens else "original = deliverable",
                          proc.what if proc else "machined or written (process not chosen)",
                          o.master_material if proc is None else proc.material,
                          o.scale(0), not gens))
    for g, step in enumerate(gens, 1):
        pol = _flip(pol)
        s = STEPS[step]
        last = g == len(gens)
        out.append(_gen_entry(g, pol, s.product, f"{step}: {s.what}",
                              o.replica_material if last and step in ("mould", "cast")
                              else s.material, o.scale(g), last))
        out[-1]["shrinkage_pct"] = o.shrinkages[g - 1]
        out[-1]["step"] = step
    master_k = o.scale(0)
    for e in out:
        file_k = master_k if e["polarity"] == CONVEX else 1.0
        f = e["scale"] / file_k
        e["file_scale"] = file_k
        e["apply_scale"] = f
        e["file_scale_note"] = ("files at this generation's size" if abs(f - 1) < 1e-12
                                else f"scale the files by {f:.6f} (x, y and z)")
    limits = limit_violations(proc, design, o.scale(0)) if proc else []
    return {
        "origination": o.origination, "process": _process_dict(proc) if proc else None,
        "original_polarity": start, "generations": out,
        "feasible": None if proc is None else not limits, "limits": limits,
    }


def _process_dict(p: Process) -> dict[str, Any]:
    return {"name": p.name, "polarities": list(p.polarities), "what": p.what,
            "material": p.material, "max_depth_um": p.max_depth_um,
            "radius_mm": list(p.radius_mm), "max_slope_deg": p.max_slope_deg,
            "max_plate_mm": p.max_plate_mm, "form_pv_um": p.form_pv_um,
            "roughness_sq_nm": p.roughness_sq_nm, "files": p.files, "source": p.source}


def route_table(design: Any) -> list[dict[str, Any]]:
    """Every origination for this design and deliverable: feasible or the limits broken,
    its default generations and the polarity of each."""
    o = design.order
    rows = []
    for name, p in ORIGINATIONS.items():
        gens = (o.generations if o.generations is not None and o.origination == name
                else default_generations(name, o.deliverable))
        if chain_error(name, gens, o.deliverable):
            gens = default_generations(name, o.deliverable)
        shr = (o.shrinkages if len(o.shrinkages) == len(gens) else (0.0,) * len(gens))
        k0 = 1.0
        for s in shr:
            k0 /= 1 - s / 100
        pol = original_polarity(name, len(gens), o.deliverable)
        pols = [pol]
        for _ in gens:
            pols.append(_flip(pols[-1]))
        lim = limit_violations(p, design, k0)
        rows.append({"origination": name, "feasible": not lim, "limits": lim,
                     "generations": ["original", *gens], "polarities": pols,
                     "files": ["master (mirrored)" if q == CONVEX else "substrate (part frame)"
                               for q in pols]})
    return rows


def check_route(design: Any) -> None:
    """A released order whose origination the design cannot take: DesignError naming the
    limit (a draft is flagged on the sheet instead)."""
    from ..errors import DesignError

    o = design.order
    if o.draft or o.origination is None:
        return
    lim = limit_violations(ORIGINATIONS[o.origination], design, o.scale(0))
    if lim:
        raise DesignError(f"order.origination={o.origination!r} cannot make this design: "
                          + "; ".join(lim))


# -- part number ---------------------------------------------------------------------------
def geometry_hash(design_dict: dict[str, Any]) -> str:
    """sha256 of the design fields that define the part (everything but its name and the
    ``[order]`` table), canonical JSON."""
    d = {k: v for k, v in design_dict.items() if k not in ("name", "order")}
    text = json.dumps(d, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def default_part_number(design: Any) -> str:
    """The design name and the first 6 hex digits of its geometry hash (at most 40
    characters): different geometry, different part number."""
    h = geometry_hash(design.to_dict())[:6]
    return f"{design.name[:33]}-{h}"

