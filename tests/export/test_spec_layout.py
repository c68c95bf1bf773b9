"""The spec sheet's layout, read from the PDF itself (pdfplumber's character boxes and
stroked paths): no two text runs overlap, no stroked line crosses a run that holds a digit,
nothing leaves the page, nothing is cut short. A deliberately broken PDF shows the checks can
fail."""

import pytest

from substrate import preset
from substrate.export.spec_sheet import spec_data, write_spec_pdf

pdfplumber = pytest.importorskip("pdfplumber")


@pytest.fixture(scope="module")
def sheets(preset_sheet_pdf):
    """The spec sheets of both presets (with their fiducials) and their JSON numbers."""
    return {name: preset_sheet_pdf(name) for name in ("1.0mm", "2.3mm")}


@pytest.mark.slow
@pytest.mark.parametrize("name", ["1.0mm", "2.3mm"])
def test_no_text_overlaps_and_no_line_crosses_a_number(sheets, name, pdf_layout, open_pdf):
    path, _ = sheets[name]
    pdf = open_pdf(path)
    assert sum(len(pdf_layout.text_runs(p)) for p in pdf.pages) > 300  # it sees the text
    assert len(pdf_layout.stroked_segments(pdf.pages[0])) > 100  # and the drawing's lines
    assert pdf_layout.faults(path, pdf=pdf) == []


def test_the_layout_checks_catch_a_collision_and_a_crossed_number(tmp_path, pdf_layout):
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
    faults = pdf_layout.faults(tmp_path / "bad.pdf")
    assert any("'V2x' overlaps 'a'" in f or "'a' overlaps 'V2x'" in f for f in faults), faults
    assert any("crosses 'd = 1 mm'" in f for f in faults), faults
    assert not any("clear" in f for f in faults)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["1.0mm", "2.3mm"])
def test_nothing_is_cut_short(sheets, name, open_pdf):
    path, data = sheets[name]
    text = " ".join(" ".join(p.extract_text().split()) for p in open_pdf(path).pages)
    assert "[...]" not in text and "..." not in text
    flat = text.replace(" ", "")
    order = data["order"]["values"]
    for key in ("cleanliness", "packaging", "roughness_method", "inspect_instrument",
                "master_material", "replica_material", "coated_area", "scratch_dig"):
        assert order[key].replace(" ", "") in flat, key
    assert data["order"]["acceptance"]["rule"].replace(" ", "") in flat
    assert data["order"]["governing"].replace(" ", "") in flat


@pytest.mark.slow
@pytest.mark.parametrize("name", ["1.0mm", "2.3mm"])
def test_every_sheet_reference_names_the_sheet_its_table_is_on(sheets, name, open_pdf):
    """The page references come from the layout: the sheet whose header opens the order,
    the fiducial table's sheet, the acceptance section's sheet."""
    path, data = sheets[name]
    texts = [p.extract_text() for p in open_pdf(path).pages]
    first = {k: next(i for i, t in enumerate(texts, 1) if mark in t) for k, mark in (
        ("order", "spec sheet, order"), ("fiducials", "Fiducials (mm): part coordinates"),
        ("acceptance", "10 Acceptance"), ("height_maps", "Which CAD form"),
        ("route", "spec sheet, route and tool"))}
    sheets_ = data["sheets"]
    assert sheets_["total"] == len(texts)
    assert sheets_["order"] == first["order"] and sheets_["fiducials"] == first["fiducials"]
    assert sheets_["acceptance"] == first["acceptance"]
    assert sheets_["route"] == first["route"]
    flat = " ".join(" ".join(t.split()) for t in texts)
    assert "<<sheet:" not in flat and "page 3" not in flat and "route page" not in flat
    assert f"(route: sheet {first['route']})" in flat
    assert f"coordinates: sheet {first['fiducials']}" in flat
    assert f"the order (sheet {first['order']}) has the rest" in flat


@pytest.mark.slow
@pytest.mark.parametrize("name", ["1.0mm", "2.3mm"])
def test_the_drawing_carries_what_a_vendor_reads(sheets, name, pdf_layout, open_pdf):
    """Origin and axes, datums A B C in frames, scale, projection, section line, thickness,
    status DRAFT on every sheet's title block, the whole sha256, no text under 7 pt."""
    path, data = sheets[name]
    pages = list(open_pdf(path).pages)
    texts = [p.extract_text() for p in pages]
    sizes = {round(c["size"], 2) for p in pages for c in p.chars if c["upright"]}
    p1 = {r["text"].strip() for r in pdf_layout.text_runs(pages[0])}
    assert min(sizes) >= 7.0 - 1e-6, sorted(sizes)[:5]
    for t in ("O (0, 0)", "x", "y", "A", "B", "C", "E", "t = 2 \u00b1 0.1", "1:1",
              "third angle", "General tolerances", "Date", "Checked", "Approved",
              "DRAFT: not for manufacture"):
        assert t in p1, t
    for t in texts[1:]:
        assert "DRAFT" in t.splitlines()[-1] or "DRAFT" in t  # the reduced title block
    sha = data["design_sha256"]
    assert len(sha) == 64 and sha in "".join(texts[0].split())



#: the plates of the issue: coupons of both presets, wafers, a panel, A4 (margins: the
#: coupon rule's, README "Coupons and other plates")
PLATES = {
    "coupon10_1.0": ("1.0mm", dict(size_mm=(10.0, 10.0), margin_mm=3.0)),
    "coupon15_1.0": ("1.0mm", dict(size_mm=(15.0, 15.0), margin_mm=3.0)),
    "coupon10_2.3": ("2.3mm", dict(size_mm=(10.0, 10.0), margin_mm=2.7)),
    "coupon15_2.3": ("2.3mm", dict(size_mm=(15.0, 15.0), margin_mm=2.8)),
    "wafer100": ("1.0mm", dict(outline={"shape": "wafer", "diameter_mm": 100}, margin_mm=3.0,
                               keep_outs=[{"shape": "circle", "center_mm": [50, 50],
                                           "diameter_mm": 8}])),
    "wafer150": ("2.3mm", dict(outline={"shape": "wafer", "diameter_mm": 150}, margin_mm=3.0)),
    "panel": ("2.3mm", dict(size_mm=(32.0, 32.0), margin_mm=5.0, panel={
        "rows": 2, "columns": 3, "street_mm": 1.0, "border_mm": 6.0})),
    "a4": ("1.0mm", dict(size_mm=(210.0, 297.0))),
}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(PLATES))
def test_the_sheets_of_coupons_wafers_a_panel_and_a4_keep_their_layout(tmp_path, name,
                                                                        pdf_layout):
    """Each plate's sheet, its marks placed as a build places them: no overlap, no line
    through a number, nothing off the page, no text under 7 pt, and the coupon's marks and
    acceptance lines stated as built (its vernier bar counts, the whole dimples its lines
    cross)."""
    from registration.fiducials import place_fiducials

    base, kw = PLATES[name]
    d = preset(base).replace(name=name, **kw)
    fids = [f.to_dict() for f in place_fiducials(d)]
    data = spec_data(d, {}, fiducials=fids)
    path = write_spec_pdf(d, data, tmp_path / "s.pdf")
    with pdfplumber.open(path) as pdf:  # parsed once: the layout and the text read from it
        assert pdf_layout.faults(path, pdf=pdf) == []
        assert min(c["size"] for p in pdf.pages for c in p.chars if c["upright"]) >= 7 - 1e-6
        flat = " ".join(" ".join(p.extract_text().split()) for p in pdf.pages)
    counts = sorted({int(f["count"]) for f in fids if f.get("count")})
    for n in counts:
        assert f"{n} bars 0.1 mm wide" in flat
    if 41 not in counts:
        assert "41 bars" not in flat
    lines = data["order"]["acceptance"]["whole_dimples_on_line"]
    for ln, n in lines.items():
        want = (f"{ln}: all {n} whole dimples it crosses" if n < 5 else
                f"{ln}: at least 5 of the {n} whole dimples it crosses")
        assert want in flat


@pytest.mark.slow
@pytest.mark.parametrize("name", ["1.0mm", "2.3mm"])
def test_no_sheet_is_a_near_empty_continuation(sheets, name):
    """Each sheet carries more than a stray row of the one before it (page 1 of the default
    and of A4 ran over by one lighting row onto a sheet of its own)."""
    import pypdfium2 as pdfium

    path, _ = sheets[name]
    doc = pdfium.PdfDocument(str(path))
    try:
        for i in range(len(doc)):
            page = doc[i]
            w, h = page.get_size()
            # between the header (title, 'sheet n of m') and the footer's title block
            body = page.get_textpage().get_text_bounded(0, 50, w, h - 45).split()
            assert len(body) > 20, (i + 1, " ".join(body))
    finally:
        doc.close()


def _wrap_word_by_word(text, width, size, width_pt, protect, nb):
    """The definition the sheet's wrapping keeps: words added one at a time while the line
    fits; a number group wider than the line falls apart into its words; a token wider than
    the line is broken between characters."""
    lines = []
    for par in text.split("\n"):
        cur, words = "", protect(par).split(" ")
        while words:
            word = words.pop(0)
            plain = word.replace(nb, " ")
            trial = f"{cur} {plain}" if cur else plain
            if width_pt(trial, size) <= width:
                cur = trial
                continue
            if nb in word and width_pt(plain, size) > width:
                words[:0] = word.split(nb)
                continue
            if cur:
                lines.append(cur)
            if width_pt(plain, size) <= width:
                cur = plain
                continue
            cur = ""
            for ch in plain:
                if cur and width_pt(cur + ch, size) > width:
                    lines.append(cur)
                    cur = ch
                else:
                    cur += ch
        lines.append(cur)
    return lines


def test_wrap_breaks_where_a_word_by_word_fill_breaks():
    """The wrapper measures a few trial lines per line, not every word: its lines are the
    word-by-word fill's, on texts with number groups, units, long tokens, blanks, newlines."""
    import random

    from substrate.export import spec_layout as sl

    vocab = ["the", "dimple", "pitch", "1.05 mm", "50 x 50", "+/- 5", "<= 2", "x = 12.5",
             "sag", "157.6 um", "tolerance", "", "a", "OpticStudio", "(route: sheet 3)",
             "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855", "10, 20",
             "\n", "polarity", "mirrored", "frame", "100 nm", "is", "of",
             # glyphs far narrower and wider than the average: a guess from the mean is off
             "iiiiiiii", "l.l.l.l", "WWWWWW", "MMMMMMMMM", "i", "W"]
    rng = random.Random(20261222)
    for _ in range(120):
        text = " ".join(rng.choice(vocab) for _ in range(rng.randint(1, 14)))
        width, size = rng.uniform(25.0, 250.0), rng.choice([7.0, 8.0])
        want = _wrap_word_by_word(text, width, size, sl.width_pt, sl._protect, sl._NB)
        got = sl.wrap(text, width, size)
        assert got == want, (text, width, size)
        assert all(sl.width_pt(ln, size) <= width or len(ln) == 1 for ln in got)
        assert "".join(got).replace(" ", "") == text.replace("\n", "").replace(" ", "")
