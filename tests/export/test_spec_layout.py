"""The spec sheet's layout, read from the PDF itself (pdfplumber's character boxes and
stroked paths): no two text runs overlap, no stroked line crosses a run that holds a digit,
nothing leaves the page, nothing is cut short. A deliberately broken PDF shows the checks can
fail."""

import pytest

from substrate import preset
from substrate.export.spec_sheet import spec_data, write_spec_pdf

pdfplumber = pytest.importorskip("pdfplumber")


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
def test_no_text_overlaps_and_no_line_crosses_a_number(sheets, name, pdf_layout):
    path, _ = sheets[name]
    with pdfplumber.open(path) as pdf:
        assert sum(len(pdf_layout.text_runs(p)) for p in pdf.pages) > 300  # it sees the text
        assert len(pdf_layout.stroked_segments(pdf.pages[0])) > 100  # and the drawing's lines
    assert pdf_layout.faults(path) == []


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


@pytest.mark.parametrize("name", ["1.0mm", "2.3mm"])
def test_the_order_fits_its_page(sheets, name):
    path, _ = sheets[name]
    with pdfplumber.open(path) as pdf:
        heads = [p.extract_text().splitlines()[1] for p in pdf.pages]
    assert heads[1].endswith("spec sheet, order")
    assert not any("order (continued)" in h for h in heads)
