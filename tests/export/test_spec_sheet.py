"""The spec sheet of a small package built by the stages in tmp_path: the derived numbers in
the PDF (a real PDF reader, pypdf) and the JSON, the sha256 of every earlier file, and a real
render (pypdfium2) that repeats to the byte."""

import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest

from substrate import preset
from substrate.export.spec_sheet import spec_data, write_spec_pdf


@pytest.fixture(scope="module")
def expected_numbers(small_design, cap, hex_centres) -> dict[str, str]:
    d = small_design()
    fill = math.pi * cap.d_mm**2 / (2 * math.sqrt(3) * cap.pitch_mm**2)
    return {
        "fill factor": f"{fill:.4f}",
        "dimple count": str(len(hex_centres(d))),
        "radius of curvature": f"{cap.r_mm:.4f} mm",
        "sag": f"{cap.h_mm * 1e3:.2f} um",
        "pitch": f"{cap.pitch_mm:g} mm",
        "lens diameter": f"{cap.d_mm:g} mm",
        "land": f"{(cap.pitch_mm - cap.d_mm) * 1e3:.4g} um",
        "lighting coverage": f"{2 * cap.theta_deg:g} deg",
        "subtended angle": f"{cap.theta_deg:g} deg",
    }


def pdf_text(path: Path) -> str:
    from pypdf import PdfReader

    return "\n".join(page.extract_text() for page in PdfReader(path).pages)


@pytest.mark.slow
def test_spec_sheet_pdf_has_the_derived_numbers(package, expected_numbers, small_design):
    pdf = package.out_dir / package.artifacts["spec_sheet_pdf"]["path"]
    text = pdf_text(pdf)
    for what, value in expected_numbers.items():
        assert value in text, f"{what} {value!r} not in the PDF text"
    for word in ("Tolerances", "Materials and replication", "first replica", "master",
                 "Datum", "Fill factor", "Dimple count", "F1", "F2"):
        assert word in text
    t = small_design().tolerances
    for v in (f"+/- {t.sag_um:g} um", f"+/- {t.pitch_um:g} um", f"<= {t.form_rms_um:g} um",
              f"+/- {t.radius_pct:g} %"):
        assert v in text


def test_spec_sheet_lists_every_earlier_file_with_its_sha256(package):
    text = pdf_text(package.out_dir / package.artifacts["spec_sheet_pdf"]["path"])
    js = json.loads((package.out_dir / package.artifacts["spec_sheet_json"]["path"]).read_text())
    listed = {f["path"]: f["sha256"] for f in js["files"]}
    others = {r: a for r, a in package.artifacts.items() if not r.startswith("spec_sheet")}
    assert set(listed) == {a["path"] for a in others.values()}
    for a in others.values():
        digest = hashlib.sha256((package.out_dir / a["path"]).read_bytes()).hexdigest()
        assert listed[a["path"]] == digest
        assert digest in text.replace("\n", "")


def test_spec_sheet_json_carries_the_same_numbers(package, small_design, cap, hex_centres):
    js = json.loads((package.out_dir / package.artifacts["spec_sheet_json"]["path"]).read_text())
    la = js["lens_array"]
    assert la["radius_of_curvature_mm"] == pytest.approx(cap.r_mm, rel=1e-12)
    assert la["sag_um"] == pytest.approx(cap.h_mm * 1e3, rel=1e-12)
    assert la["fill_factor"] == pytest.approx(math.pi / (2 * math.sqrt(3) * cap.pitch_mm**2),
                                              rel=1e-12)
    assert la["dimple_count"] == len(hex_centres(small_design()))
    assert js["lighting"]["lighting_coverage_deg"] == pytest.approx(2 * cap.theta_deg)
    assert js["tolerances"]["sag_um"] == small_design().tolerances.sag_um
    gens = [r["generation"] for r in js["replication"]]
    assert gens == ["master", "first replica", "second replica"]
    assert [g["name"] for g in js["order"]["generations"]] == ["master", "first replica"]
    assert js["height_maps"]["heightmap_png"]["pixel_um"] == 20.0
    assert [f["id"] for f in js["fiducials"]] == ["F1", "F2"]


@pytest.mark.slow
def test_spec_sheet_pdf_renders_and_repeats_exactly(package, tmp_path):
    import pypdfium2 as pdfium

    pdf = package.out_dir / package.artifacts["spec_sheet_pdf"]["path"]
    doc = pdfium.PdfDocument(str(pdf))
    assert len(doc) >= 3
    w, h = doc[0].get_size()
    assert (round(w), round(h)) == (595, 842)  # A4 in points
    img = np.asarray(doc[0].render(scale=0.5).to_pil().convert("L"), float)
    assert (img < 128).mean() > 0.01  # there is a drawing on the page
    doc.close()
    data = spec_data(package.design, {r: a for r, a in package.artifacts.items()
                                      if not r.startswith("spec_sheet")},
                     fiducials=package.extra["fiducials"], polarities=package.polarities)
    again = write_spec_pdf(package.design, data, tmp_path / "again.pdf")
    assert again.read_bytes() == pdf.read_bytes()


@pytest.mark.slow
def test_the_sheet_of_a_package_with_its_files_keeps_its_layout(package, pdf_layout):
    pytest.importorskip("pdfplumber")
    pdf = package.out_dir / package.artifacts["spec_sheet_pdf"]["path"]
    assert pdf_layout.faults(pdf) == []


def test_replication_follows_the_order_route_when_an_origination_is_set():
    """A diamond-turned original is concave (a cutting tool makes dimples): to a concave
    moulded substrate it goes through one convex nickel shim, each step reversing the
    surface; the legacy 'generation 0 = convex master' list must not be printed."""
    from substrate.export.spec_sheet import _replication

    d = preset("1.0mm").replace(order={"origination": "diamond_turned"})
    art = {role: {"path": path, "polarity": pol, "bytes": 1, "sha256": "0" * 64,
                  "description": role}
           for role, path, pol in (("substrate_step", "s.step", "substrate"),
                                   ("master_step", "m.step", "master"))}
    rep = _replication(d, art, ("master", "substrate"))  # spec_data's "replication"
    assert [r["polarity"] for r in rep] == ["negative", "positive", "negative"]
    assert [r["model_polarity"] for r in rep] == ["substrate", "master", "substrate"]
    assert rep[0]["generation"] == "original" and rep[-1]["deliverable"] is True
    assert "master" not in [r["generation"] for r in rep]
    assert rep[0]["files"] == ["s.step"] and rep[1]["files"] == ["m.step"]
    assert "mirrored" in rep[1]["frame"] and "part coordinates" in rep[0]["frame"]
    # a convex original (reflow) is one moulding from the concave deliverable
    rep = _replication(preset("1.0mm").replace(order={"origination": "reflow"}), {}, ())
    assert [r["polarity"] for r in rep] == ["positive", "negative"]
