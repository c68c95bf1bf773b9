"""The spec sheet's layout, read from the PDF itself (pdfplumber's character boxes and
stroked paths): no two text runs overlap, no stroked line crosses a run that holds a digit,
nothing leaves the page, nothing is cut short. A deliberately broken PDF shows the checks can
fail."""

import re

import pytest

from substrate import preset
from substrate.export.spec_sheet import spec_data, write_spec_pdf

pdfplumber = pytest.importorskip("pdfplumber")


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
    out = []
    for r in runs:
        if not re.search(r"\d", r["text"]):
            continue
        b = r["box"]
        box = (b[0] + shrink, b[1] + shrink, b[2] - shrink, b[3] - shrink)
        near = (s for s in segs if not (max(s[0][0], s[1][0]) < box[0]
                                        or min(s[0][0], s[1][0]) > box[2]
                                        or max(s[0][1], s[1][1]) < box[1]
                                        or min(s[0][1], s[1][1]) > box[3]))
        if any(_segment_meets_box(s, box) for s in near):
            out.append(r["text"])
    return out


def layout_faults(path) -> list[str]:
    faults = []
    with pdfplumber.open(path) as pdf:
        for n, page in enumerate(pdf.pages, 1):
            runs = text_runs(page)
            faults += [f"page {n}: {a!r} overlaps {b!r}" for a, b in overlapping(runs)]
            faults += [f"page {n}: a line crosses {t!r}"
                       for t in numbers_crossed(runs, stroked_segments(page))]
            faults += [f"page {n}: {r['text']!r} leaves the page" for r in runs
                       if r["box"][0] < 0 or r["box"][2] > page.width or r["box"][1] < 0
                       or r["box"][3] > page.height]
    return faults


@pytest.fixture(scope="module")
def sheets(tmp_path_factory):
    """The spec sheets of both presets (with their fiducials) and their JSON numbers."""
    from registration.fiducials import place_fiducials

    out = {}
    for name in ("1.0mm", "2.3mm"):
        d = preset(name)
        data = spec_data(d, {}, fiducials=[f.to_dict() for f in place_fiducials(d)])
        out[name] = (write_spec_pdf(d, data, tmp_path_factory.mktemp(name) / "s.pdf"), data)
    return out


@pytest.mark.parametrize("name", ["1.0mm", "2.3mm"])
def test_no_text_overlaps_and_no_line_crosses_a_number(sheets, name):
    path, _ = sheets[name]
    with pdfplumber.open(path) as pdf:
        assert sum(len(text_runs(p)) for p in pdf.pages) > 300  # the checker sees the text
        assert len(stroked_segments(pdf.pages[0])) > 100  # and the drawing's lines
    assert layout_faults(path) == []


def test_the_layout_checks_catch_a_collision_and_a_crossed_number(tmp_path):
    """The defects the old sheet had: two labels set into each other, a witness line through
    a dimension value."""
    from matplotlib.backends.backend_pdf import FigureCanvasPdf
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4, 3))
    FigureCanvasPdf(fig)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.text(0.2, 0.5, "V2x", fontsize=6, color="green")
    ax.text(0.235, 0.5, "a", fontsize=7, color="red")
    ax.text(0.6, 0.3, "d = 1 mm", fontsize=7, ha="center", va="center")
    ax.plot([0.6, 0.6], [0.1, 0.5], color="k", lw=0.4)
    ax.text(0.6, 0.8, "clear = 2 mm", fontsize=7, ha="center", va="center")
    fig.savefig(tmp_path / "bad.pdf")
    faults = layout_faults(tmp_path / "bad.pdf")
    assert any("'V2x' overlaps 'a'" in f or "'a' overlaps 'V2x'" in f for f in faults), faults
    assert any("crosses 'd = 1 mm'" in f for f in faults), faults
    assert not any("clear" in f for f in faults)


@pytest.mark.parametrize("name", ["1.0mm", "2.3mm"])
def test_nothing_is_cut_short(sheets, name):
    path, data = sheets[name]
    with pdfplumber.open(path) as pdf:
        text = " ".join(" ".join(p.extract_text().split()) for p in pdf.pages)
    assert "[...]" not in text and "..." not in text
    flat = text.replace(" ", "")
    order = data["order"]["values"]
    for key in ("cleanliness", "packaging", "roughness_method", "inspect_instrument",
                "master_material", "replica_material", "coated_area", "scratch_dig"):
        assert order[key].replace(" ", "") in flat, key
    assert data["order"]["acceptance"]["rule"].replace(" ", "") in flat
    assert data["order"]["governing"].replace(" ", "") in flat
