"""The spec sheet answers the twelve questions a vendor would otherwise ask, for
both presets, from the PDF's own text; the numbers it derives are recomputed here from the
formulas (registration budget, focal length, as-made sizes under shrinkage)."""

import math

import numpy as np
import pytest

from substrate import preset
from substrate.export.spec_sheet import spec_data

pdfplumber = pytest.importorskip("pdfplumber")


def pdf_text(pdf) -> str:
    """The text of a pdfplumber document: its lines, then its turned characters."""
    text = " ".join(" ".join(p.extract_text().split()) for p in pdf.pages)
    turned = "".join(c["text"] for p in pdf.pages for c in p.chars if not c["upright"])
    return f"{text} {turned}"


def sheet_text(sheet) -> tuple[str, dict]:
    """The text of a ``sheet_pdf`` result, and its numbers."""
    path, data = sheet
    with pdfplumber.open(path) as pdf:
        return pdf_text(pdf), data


def budget_um(d_mm: float, theta_deg: float = 70.0, lighting_deg: float = 1.0) -> float:
    """README: half a 1/32 mask sample of the direction map (2 asin(rho / R) at rho = r/32),
    less the lighting tolerance in quadrature, over 2 / (R cos(theta/2)) rad per mm."""
    half = math.radians(theta_deg) / 2
    R = d_mm / 2 / math.sin(half)
    sample = math.degrees(2 * math.asin(d_mm / 2 / 32 / R))
    deg = math.sqrt(sample**2 - lighting_deg**2)
    return deg / (math.degrees(2 / (R * math.cos(half))) * 1e-3)


@pytest.fixture(scope="module", params=["1.0mm", "2.3mm"])
def preset_pdf(request, preset_sheet_pdf):
    return (preset(request.param), *preset_sheet_pdf(request.param))


@pytest.fixture(scope="module")
def preset_sheet(preset_pdf, open_pdf):
    d, path, data = preset_pdf
    return d, pdf_text(open_pdf(path)), data


@pytest.mark.slow
def test_1_deliverable_quantity_and_generation(preset_sheet):
    d, text, data = preset_sheet
    assert "moulded substrate with its reflective coating" in text
    assert f"{d.order.quantity} parts (default)" in text
    assert "first replica (generation 1)" in text
    assert "the deliverable as delivered, after coating" in text


@pytest.mark.slow
def test_2_materials_shrinkage_and_as_made_numbers(preset_sheet, analytic_cap):
    d, text, data = preset_sheet
    R, h, _ = analytic_cap(d.dimple_diameter_mm)
    assert "nickel" in text and "PMMA" in text and "shrinkage 0 %" in text
    assert "by the vendor: the files are at the design (as-used) size" in text
    assert f"R {R:.4f} mm, sag {h * 1e3:.2f} um" in text


@pytest.mark.slow
def test_2_shrinkage_scales_the_as_made_numbers(tmp_path, analytic_cap, sheet_pdf):
    d = preset("1.0mm").replace(order={"shrinkage_pct": [0.6]})
    text, data = sheet_text(sheet_pdf(d, tmp_path / "s.pdf"))
    R, h, _ = analytic_cap(1.0)
    k = 1 / (1 - 0.006)
    assert f"as made (scale {k:.5f})" in text
    assert f"R {R * k:.4f} mm, sag {h * 1e3 * k:.2f} um" in text  # the master
    assert f"R {R:.4f} mm, sag {h * 1e3:.2f} um" in text  # the deliverable, as used
    assert "in the files: each generation's files are drawn at its scale" in text
    assert "0.6 %; linear, isotropic" in text and "0.6 % (default)" not in text


@pytest.mark.slow
def test_3_coating_is_specified_and_the_mirror_focal_length_given(preset_sheet, analytic_cap):
    d, text, data = preset_sheet
    R, _, _ = analytic_cap(d.dimple_diameter_mm)
    for s in ("aluminium (default)", "100 nm (default), +/- 20 % (default)",
              "SiO2, 100 nm (protected aluminium)", "whole top face", "apply after coating",
              f"f = R/2 = {R / 2:.4f} mm"):
        assert s in text, s


@pytest.mark.slow
def test_4_position_tolerances_against_the_registration_budget(preset_sheet):
    d, text, data = preset_sheet
    b = budget_um(d.dimple_diameter_mm)
    pos = max(1.0, math.floor(b / 2))
    assert f"within {pos:g} um (radius) of nominal, relative to A|B|C" in text
    assert f"{b:.1f} um in all (half a mask sample of the direction map less the lighting " \
        f"tolerance): {pos:g} um here" in text
    assert "README" not in text and "bench/" not in text  # nothing the package does not hold
    assert f"{math.sqrt(b * b - pos * pos):.1f} um left for placing the mask" in text
    assert "between any two dimples of a row" in text and "rows against datum B" in text
    assert data["order"]["position"]["rotation_deg"] > 0


@pytest.mark.slow
def test_5_6_surface_rim_and_land(preset_sheet):
    d, text, data = preset_sheet
    land_um = (d.pitch_mm - d.dimple_diameter_mm) * 1e3
    for s in ("Sq (areal RMS) <= 5 nm", "60-40 (MIL-PRF-13830B)", "RMS <= 0.5 um",
              "PV <= 2 um", "central 84 % of each rim diameter",
              f"tool or fillet radius <= {max(2.0, round(0.2 * land_um, 1)):g} um",
              "PV <= 1 um about the land's own plane"):
        assert s in text, s


@pytest.mark.slow
def test_7_plate_tolerances_datums_and_orientation(preset_sheet):
    d, text, data = preset_sheet
    for s in ("50 x 50 mm +/- 0.1 mm", "2 mm +/- 0.1 mm", "<= 50 um", "chamfer 0.3 mm x 45 deg",
              "corner chamfer 3 mm x 45 deg", "orientation chamfer 3 mm",
              "the back face (z = 0), on three supports",
              "the line through the centres of marks F1 and F2", "the centre of mark F1",
              "W = 50 mm", "H = 50 mm"):
        assert s in text, s


@pytest.mark.slow
def test_8_fiducials_height_line_widths_and_tolerances(preset_sheet):
    d, text, data = preset_sheet
    s = d.fiducial_size_mm
    assert f"cross arms {0.2 * s:g} mm wide" in text
    assert "41 bars 0.1 mm wide" in text and "pitch 0.2 mm" in text
    assert f"{d.fiducial_height_mm * 1e3:g} um +/- 5 um (default)" in text
    assert "Line widths +/- 5 um" in text and "within 2 um of nominal" in text


@pytest.mark.slow
def test_9_10_governing_file_and_acceptance(preset_sheet):
    d, text, data = preset_sheet
    assert "The surface is governed by the STEP files" in text
    assert "substrate check SCAN --design manifest.json --polarity substrate" in text
    assert "exits 0 for every line" in text and "rejects the part" in text
    assert "ISO 14253-1 with a guard band" in text and "no guard band" not in text
    n = data["order"]["acceptance"]["whole_dimples_on_line"]["row_x"]
    c = d.lattice.centers
    mid = c[np.argmin(np.hypot(*(c - c.mean(axis=0)).T))]
    assert n == int((np.abs(c[:, 1] - mid[1]) < 1e-9).sum())  # the row through the middle
    assert f"row_x: at least 5 of the {n} whole dimples it crosses" in text and "5 of 5" in text


@pytest.mark.slow
def test_11_12_mask_revision_title_block_cleanliness(preset_sheet):
    d, text, data = preset_sheet
    assert "not part of this order" in text and "no mask GDSII in this build" in text
    assert "drawn polygons are dark" in text
    pn = data["order"]["values"]["part_number"]  # the name and a hash of the geometry
    assert pn.startswith(f"{d.name}-") and len(pn) == len(d.name) + 7
    assert f"{pn} rev A" in text and "sheet 1 of" in text
    for s in ("Part number", "Revision", "Quantity", "Cleanliness", "Packaging",
              "ISO 14644-1 class 7", "coated face up"):
        assert s in text, s


@pytest.mark.slow
def test_sheet_defects_of_the_old_sheet_are_gone(preset_sheet, analytic_cap):
    d, text, data = preset_sheet
    assert "Plate (array size)" not in text
    lt = data["lighting"]["tolerance_in_degrees"]
    assert lt["combined_deg"] >= max(lt["from_radius_deg"], lt["from_sag_deg"])
    assert f"{lt['combined_deg']:.3g} deg at most, of which" in text
    p = d.pitch_mm
    assert f"({p:.5g}, 0) mm" in text  # lattice vector a
    assert f"({p / 2:.5g}, {p * math.sqrt(3) / 2:.5g}) mm" in text  # b
    c0 = d.lattice.centers[0]
    assert f"First dimple centre ({c0[0]:.4f}, {c0[1]:.4f})" in text  # the lattice phase


@pytest.mark.slow
def test_explicit_values_are_not_marked_default(tmp_path, sheet_pdf):
    d = preset("2.3mm").replace(order={"quantity": 40, "coating_metal": "silver",
                                       "mask": "chrome", "position_um": 7.0})
    text, _ = sheet_text(sheet_pdf(d, tmp_path / "s.pdf"))
    assert "40 parts" in text and "40 parts (default)" not in text
    assert "silver" in text and "within 7 um (radius) of nominal, relative to A|B|C" in text
    assert "(default, derived)" in text  # the rotation still is
    assert "chrome-on-glass mask" in text


@pytest.mark.slow
def test_acceptance_names_the_deliverables_reference_profiles():
    d = preset("1.0mm")
    fake = {r: {"path": f"{r}.csv", "bytes": 1, "sha256": "0", "description": "", "polarity": p}
            for r, p in (("profile_reference_row_x", "master"),
                         ("profile_reference_row_x_substrate", "substrate"),
                         ("profile_reference_row_60", "master"),
                         ("profile_reference_row_60_substrate", "substrate"))}
    acc = spec_data(d, fake)["order"]["acceptance"]
    assert acc["reference_files"] == ("profile_reference_row_x_substrate.csv, "
                                      "profile_reference_row_60_substrate.csv")
    master = spec_data(d.replace(order={"deliverable": "master", "shrinkage_pct": []}), fake)
    assert master["order"]["acceptance"]["reference_files"] == (
        "profile_reference_row_x.csv, profile_reference_row_60.csv")


def _route_page_faults(pdf, pdf_layout) -> list[str]:
    """Overlapping text runs and stroked lines through a run with a digit, on the route page
    only (checked here with a box test and points sampled along each line)."""
    # page 1 is the drawing; the route page follows the order page
    (page,) = [p for p in pdf.pages[1:] if "route and tool" in (p.extract_text() or "")]
    runs = pdf_layout.text_runs(page)
    segs = pdf_layout.stroked_segments(page)
    out = []
    for i, a in enumerate(runs):
        for b in runs[i + 1:]:
            ax0, at, ax1, ab = a["box"]
            bx0, bt, bx1, bb = b["box"]
            if min(ax1, bx1) - max(ax0, bx0) > 0.15 and min(ab, bb) - max(at, bt) > 0.15:
                out.append(f"{a['text']!r} overlaps {b['text']!r}")
    for r in runs:
        if not any(ch.isdigit() for ch in r["text"]):
            continue
        x0, t, x1, b = r["box"]
        for (p0, q0), (p1, q1) in segs:
            for u in [i / 64 for i in range(65)]:
                x, y = p0 + u * (p1 - p0), q0 + u * (q1 - q0)
                if x0 + 0.3 < x < x1 - 0.3 and t + 0.3 < y < b - 0.3:
                    out.append(f"a line crosses {r['text']!r}")
                    break
    out += [f"{r['text']!r} leaves the page" for r in runs
            if r["box"][0] < 0 or r["box"][2] > page.width]
    return out


@pytest.mark.slow
def test_route_page_of_the_presets_keeps_its_layout(preset_pdf, preset_sheet, pdf_layout,
                                                    open_pdf):
    d, path, data = preset_pdf
    assert _route_page_faults(open_pdf(path), pdf_layout) == []
    text = preset_sheet[1]
    assert "spec sheet, route and tool" in text
    assert "The tool the parts are made on: generation 0, original" in text  # legacy route
    assert "grayscale_lithography not feasible: cap depth" in text
    assert "All dimensions at 20 degC (ISO 1)" in text


def test_an_infeasible_origination_is_flagged_on_the_sheet():
    """The rows the order and route pages print (the PDF is laid out as the presets' above)."""
    from substrate.export.spec_order import order_sections
    from substrate.export.spec_route import route_table_rows

    d = preset("2.3mm").replace(order={"origination": "grayscale_lithography"})
    data = spec_data(d, {}, fiducials=[])
    od = data["order"]
    rows = dict(order_sections(od, d)[1][1])
    assert rows["0: original"].endswith("grayscale_lithography: NOT FEASIBLE for this design: "
                                        "cap depth 362.6 um > 100 um (route: <<sheet:route>>)")
    assert rows["0: original"].startswith("convex caps (master polarity), mirrored frame")
    table = dict(route_table_rows(od["route"]))
    assert table["grayscale_lithography"].startswith("not feasible: cap depth 362.6 um")
    assert od["route"]["feasible"] is False and od["status"] == "draft"
