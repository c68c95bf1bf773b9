"""Shared by the export tests: the small plates they build, the cap formulas written out
here (d = 2 R sin(t/2), h = R (1 - cos(t/2)), cap volume pi h^2 (3R - h) / 3), an
independent hex block and sphere heights, readers that reload STEP (OCC) and STL
(trimesh), and the layout checks of a PDF from its own character boxes and stroked paths
(pdfplumber)."""

import math
import re
from types import SimpleNamespace
from typing import NamedTuple

import numpy as np
import pytest
from cap_oracle import cap

from substrate import Design, preset

#: the small plate of the CAD tests, and the layouts they run on
SMALL = dict(size_mm=(16.0, 14.0), margin_mm=4.0, fiducial_kind="none")
CASES = {
    "land": dict(),
    "touching": dict(land_mm=0.0),
    "rows_y": dict(lattice_angle_deg=90),
    "touching_rows_y": dict(land_mm=0.0, lattice_angle_deg=90),
}


class SmallCap(NamedTuple):
    """The cap of :func:`small_design`, from the formulas (mm, deg)."""

    d_mm: float
    theta_deg: float
    pitch_mm: float
    r_mm: float  # radius of curvature
    h_mm: float  # sag


D_MM, THETA_DEG, PITCH_MM = 1.0, 70.0, 1.05
R_MM, H_MM = cap(D_MM, THETA_DEG)[2:4]


def _cad_design(case, name="1.0mm"):
    return preset(name).replace(**{**SMALL, **CASES[case]})


def _file_centers(d, polarity):
    """Dimple centres in a polarity's file: part coordinates for the substrate, mirrored
    (x -> W - x) for the master, since a cast mirrors."""
    c = d.lattice.centers.copy()
    if polarity == "master":
        c[:, 0] = d.size_mm[0] - c[:, 0]
    return c


def _load_stl(path):
    import trimesh

    return trimesh.load(path, file_type="stl", process=True)


def _hex_centres(design: Design) -> np.ndarray:
    """Independent centred hex block: rows along x, odd rows shifted by half a pitch, every
    rim inside the field (plate minus margin)."""
    w, h = design.size_mm
    m, d, p = design.margin_mm, design.dimple_diameter_mm, design.pitch_mm
    fw, fh = w - 2 * m, h - 2 * m
    dv = p * math.sqrt(3) / 2
    rows = int((fh - d) / dv + 1e-9) + 1
    n_even = int((fw - d) / p + 1e-9) + 1
    n_odd = n_even if (n_even - 1) * p + p / 2 <= fw - d + 1e-9 else n_even - 1
    width = (n_even - 1) * p + (p / 2 if n_odd == n_even and rows > 1 else 0)
    x0 = m + d / 2 + (fw - d - width) / 2
    y0 = m + d / 2 + (fh - d - (rows - 1) * dv) / 2
    pts = [(x0 + i * p + (p / 2 if j % 2 else 0), y0 + j * dv)
           for j in range(rows) for i in range(n_even if j % 2 == 0 else n_odd)]
    return np.array(pts)


def _analytic_height_above_top(design: Design, x, y, *, mirrored: bool) -> np.ndarray:
    """Cap height above (or depth below) the plate top from the sphere formula; mirrored:
    in the master's file frame, x -> W - x (a cast mirrors)."""
    c = _hex_centres(design)
    if mirrored:
        c = np.column_stack([design.size_mm[0] - c[:, 0], c[:, 1]])
    rho = np.full(np.broadcast(x, y).shape, np.inf)
    for cx, cy in c:
        rho = np.minimum(rho, np.hypot(x - cx, y - cy))
    inside = rho < D_MM / 2
    return np.where(inside, np.sqrt(np.maximum(R_MM**2 - rho**2, 0)) - (R_MM - H_MM), 0.0)


@pytest.fixture(params=sorted(CASES))
def case(request):
    """Each layout of :data:`CASES` in turn (a test's own parametrize of ``case`` wins)."""
    return request.param


@pytest.fixture(scope="session")
def cad_design():
    """``cad_design(case, name="1.0mm")``: the small CAD plate in one of the CASES layouts."""
    return _cad_design


@pytest.fixture(scope="session")
def file_centers():
    """``file_centers(design, polarity)``: dimple centres in that polarity's file frame."""
    return _file_centers


@pytest.fixture(scope="session")
def load_stl():
    """``load_stl(path)``: the STL as a processed trimesh."""
    return _load_stl


@pytest.fixture(scope="session")
def cap():
    """The cap of ``small_design()`` from the formulas: a :class:`SmallCap`."""
    return SmallCap(D_MM, THETA_DEG, PITCH_MM, R_MM, H_MM)


@pytest.fixture(scope="session")
def hex_centres():
    """``hex_centres(design)``: an independent centred hex block."""
    return _hex_centres


@pytest.fixture(scope="session")
def analytic_height_above_top():
    """``analytic_height_above_top(design, x, y, *, mirrored)``: sphere heights (mm)."""
    return _analytic_height_above_top


# -- the layout of a PDF, from its character boxes and stroked paths (pdfplumber) -------------
def _key(c):
    return (c["fontname"].split("+")[-1], round(c["size"], 2), str(c.get("non_stroking_color")),
            c["upright"])


def _continues(cur, c) -> bool:
    """Char ``c`` continues run ``cur``: same style and line, no gap (kerning allowed)."""
    if _key(c) != cur["key"]:
        return False
    s, last = c["size"], cur["last"]
    if c["upright"]:
        gap = c["x0"] - last["x1"]
        return abs(c["bottom"] - last["bottom"]) < 0.2 * s and -0.3 * s < gap < 0.05
    gap = last["top"] - c["bottom"]
    return abs(c["x0"] - last["x0"]) < 0.2 * s and -0.3 * s < gap < 0.05


def text_runs(page) -> list[dict]:
    """Strings as set: maximal runs of characters of one style on one line, each starting
    where the one before ends; boxes span the inked characters (blanks excluded)."""
    runs, cur = [], None
    for c in page.chars:
        if cur is not None and _continues(cur, c):
            cur["text"] += c["text"]
            cur["last"] = c
        else:
            cur = {"key": _key(c), "text": c["text"], "last": c, "box": None}
            runs.append(cur)
        if c["text"].strip():
            b = cur["box"] or (c["x0"], c["top"], c["x1"], c["bottom"])
            cur["box"] = (min(b[0], c["x0"]), min(b[1], c["top"]), max(b[2], c["x1"]),
                          max(b[3], c["bottom"]))
    return [r for r in runs if r["box"] is not None]


def overlapping(runs, tol=0.15) -> list[tuple[str, str]]:
    out = []
    rs = sorted(runs, key=lambda r: r["box"][0])
    for i, a in enumerate(rs):
        for b in rs[i + 1:]:
            if b["box"][0] >= a["box"][2] - tol:
                break
            if (min(a["box"][3], b["box"][3]) - max(a["box"][1], b["box"][1]) > tol
                    and min(a["box"][2], b["box"][2]) - max(a["box"][0], b["box"][0]) > tol):
                out.append((a["text"], b["text"]))
    return out


def stroked_segments(page) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    segs = []
    for o in page.lines + page.curves + page.rects:
        if not o.get("stroke"):
            continue
        if o["object_type"] == "rect":
            x0, x1, t, b = o["x0"], o["x1"], o["top"], o["bottom"]
            pts = [(x0, t), (x1, t), (x1, b), (x0, b), (x0, t)]
        else:
            pts = [(p[0], p[1]) for p in o["pts"]]
        segs += list(zip(pts[:-1], pts[1:], strict=False))
    return segs


def _segment_meets_box(seg, box) -> bool:
    """Liang-Barsky: does the segment enter the box?"""
    (x0, y0), (x1, y1) = seg
    t0, t1 = 0.0, 1.0
    dx, dy = x1 - x0, y1 - y0
    for p, q in ((-dx, x0 - box[0]), (dx, box[2] - x0), (-dy, y0 - box[1]), (dy, box[3] - y0)):
        if p == 0:
            if q < 0:
                return False
        elif p < 0:
            t0 = max(t0, q / p)
        else:
            t1 = min(t1, q / p)
    return t0 < t1


def numbers_crossed(runs, segs, shrink=0.3) -> list[str]:
    import numpy as np

    out = []
    # the segments' bounding boxes as arrays: only those near a run are clipped against it
    # (a wafer's sheet holds tens of thousands of strokes)
    a = np.asarray(segs, float).reshape(-1, 4) if segs else np.zeros((0, 4))
    lo_x, hi_x = np.minimum(a[:, 0], a[:, 2]), np.maximum(a[:, 0], a[:, 2])
    lo_y, hi_y = np.minimum(a[:, 1], a[:, 3]), np.maximum(a[:, 1], a[:, 3])
    for r in runs:
        if not re.search(r"\d", r["text"]):
            continue
        b = r["box"]
        box = (b[0] + shrink, b[1] + shrink, b[2] - shrink, b[3] - shrink)
        near = np.nonzero(~((hi_x < box[0]) | (lo_x > box[2]) | (hi_y < box[1])
                            | (lo_y > box[3])))[0]
        if any(_segment_meets_box(segs[i], box) for i in near):
            out.append(r["text"])
    return out


def layout_faults(path, pdf=None) -> list[str]:
    """The faults of the PDF at ``path`` (or of ``pdf``, a pdfplumber document already open:
    its pages parsed once serve the caller's own reading too)."""
    import contextlib

    import pdfplumber

    faults = []
    with (contextlib.nullcontext(pdf) if pdf is not None else pdfplumber.open(path)) as doc:
        for n, page in enumerate(doc.pages, 1):
            runs = text_runs(page)
            faults += [f"page {n}: {a!r} overlaps {b!r}" for a, b in overlapping(runs)]
            faults += [f"page {n}: a line crosses {t!r}"
                       for t in numbers_crossed(runs, stroked_segments(page))]
            faults += [f"page {n}: {r['text']!r} leaves the page" for r in runs
                       if r["box"][0] < 0 or r["box"][2] > page.width or r["box"][1] < 0
                       or r["box"][3] > page.height]
    return faults


@pytest.fixture(scope="session")
def pdf_layout():
    """``pdf_layout.faults(path)``: overlapping text runs, stroked lines through a run with a
    digit, text off the page; also ``text_runs(page)`` and ``stroked_segments(page)``."""
    return SimpleNamespace(faults=layout_faults, text_runs=text_runs,
                           stroked_segments=stroked_segments)


@pytest.fixture(scope="session")
def open_pdf():
    """``open_pdf(path)``: the PDF opened by pdfplumber once a test process, its pages parsed
    on first reading and kept (a sheet's drawing takes seconds to parse; several tests read
    the same sheet). Read it only; it is closed at the end of the run."""
    import pdfplumber

    docs: dict = {}

    def get(path):
        st = path.stat()
        key = (str(path), st.st_mtime_ns, st.st_size)
        if key not in docs:
            docs[key] = pdfplumber.open(path)
        return docs[key]

    yield get
    for doc in docs.values():
        doc.close()


def _sheet_with_fiducials(design, path):
    """Write the spec sheet of ``design`` with the fiducials a build places on it; returns
    ``(path, data)``, the PDF and its JSON numbers."""
    from registration.fiducials import place_fiducials
    from substrate.export.spec_sheet import spec_data, write_spec_pdf

    data = spec_data(design, {}, fiducials=[f.to_dict() for f in place_fiducials(design)])
    return write_spec_pdf(design, data, path), data


@pytest.fixture(scope="session")
def sheet_pdf():
    """``sheet_pdf(design, path)``: the spec sheet of a design with the fiducials a build
    places on it, written at ``path``; ``(path, data)`` with its JSON numbers."""
    return _sheet_with_fiducials


@pytest.fixture(scope="session")
def preset_sheet_pdf(made_once):
    """``preset_sheet_pdf(name)``: ``sheet_pdf`` of a preset, made once a run
    (``made_once``) and shared by the layout and the order tests. Read them only."""
    import pickle

    def get(name: str):
        def make(folder):
            folder.mkdir()
            _, data = _sheet_with_fiducials(preset(name), folder / "s.pdf")
            (folder / "data.pickle").write_bytes(pickle.dumps(data))  # exactly, types kept

        folder = made_once(f"preset-sheet-{name}", make)
        return folder / "s.pdf", pickle.loads((folder / "data.pickle").read_bytes())

    return get
