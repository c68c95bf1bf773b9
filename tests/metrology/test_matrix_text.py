"""Areal maps as matrix text: written here as Gwyddion's ASCII export writes them (``#
Channel:``, ``# Width:``, ``# Height:``, ``# Value units:`` comments, then one row of
heights per y line) and as a bare matrix (no header; the pixel size from --pixel-um), of a
field drawn by the independent generator with one dimple left out (so a transposed or
flipped reading would put the gap elsewhere)."""

import json
import math

import numpy as np
import pytest

from substrate import preset
from substrate.cli import main
from substrate.metrology.check.areal import check_map
from substrate.metrology.scan import read_data

PX = 0.008
NX, NY = 560, 500


@pytest.fixture(scope="module")
def field(kit):
    """(heights um [i, j] at x0 + i PX, y0 + j PX, part origin, the gap's site)."""
    d = preset("1.0mm")
    c = d.lattice.centers
    mid = c[np.argmin(np.hypot(*(c - c.mean(axis=0)).T))]
    x0, y0 = mid - np.array([NX, NY]) * PX / 2
    near = np.all(np.abs(c - mid) < np.array([NX, NY]) * PX, axis=1)
    sites = c[near]
    gap = mid + np.array([d.pitch_mm, 0.0])  # right of the middle: not on any symmetry axis
    gap = sites[np.argmin(np.hypot(*(sites - gap).T))]
    keep = np.hypot(*(sites - gap).T) > 1e-6
    z = kit.areal_map(sites[keep], d_mm=1.0, x0=x0, y0=y0, nx=NX, ny=NY, px=PX,
                      tilt=(2.0, 1.0), offset_um=3.0, noise_um=0.03, na=0.5, seed=2)
    return z, (float(x0), float(y0)), gap


def write_gwyddion(path, z_um, px_mm, *, value_unit="m", factor=1e-6):
    nx, ny = z_um.shape
    head = (f"# Channel: Height\n# Width: {nx * px_mm:.6f} mm\n# Height: {ny * px_mm:.6f} mm\n"
            f"# Value units: {value_unit}\n")
    rows = np.where(np.isfinite(z_um), z_um * factor, np.nan).T  # a row per y line
    with open(path, "w") as fh:
        fh.write(head)
        np.savetxt(fh, rows, fmt="%.6e", delimiter="\t")
    return path


def _check_gap(res, gap):
    miss = [d for d in res.dimples if d.missing]
    assert len(miss) == 1
    assert (miss[0].x_mm, miss[0].y_mm) == pytest.approx(tuple(gap), abs=0.01)


@pytest.mark.slow
def test_a_gwyddion_ascii_export_is_read_and_checked(field, tmp_path):
    z, (x0, y0), gap = field
    p = write_gwyddion(tmp_path / "map.txt", z, PX)
    m = read_data(p)
    assert m.format == "matrix-text" and m.shape == (NX, NY)
    assert (m.dx_mm, m.dy_mm) == pytest.approx((PX, PX), rel=1e-6)
    fin = np.isfinite(z)
    assert np.isnan(m.z_um[~fin]).all()
    assert m.z_um[fin] == pytest.approx(z[fin], rel=1e-5, abs=1e-6)
    r = check_map(m, preset("1.0mm"), origin=(x0, y0))
    assert r.verdict == "fail"  # the left-out dimple, nothing else
    _check_gap(r, gap)
    R = 0.5 / math.sin(math.radians(35))
    for d in r.dimples:
        if not d.missing:
            assert d.verdict == "pass", d.reasons
            assert d.quantities["radius_mm"].value == pytest.approx(R, rel=2e-3)


def test_value_units_in_nm_and_a_channel_that_is_no_height(field, tmp_path, capsys):
    z, _, _ = field
    p = write_gwyddion(tmp_path / "nm.txt", z[:40, :30], PX, value_unit="nm", factor=1e3)
    m = read_data(p)
    assert m.z_um == pytest.approx(z[:40, :30], rel=1e-5, abs=1e-6)
    # three columns: a map because the header says so, not an x, z table
    m3 = read_data(write_gwyddion(tmp_path / "three.txt", z[:3, :12], PX))
    assert m3.format == "matrix-text" and m3.shape == (3, 12)
    q = write_gwyddion(tmp_path / "v.txt", z[:40, :30], PX, value_unit="V", factor=1.0)
    dp = preset("1.0mm").save(tmp_path / "d.toml")
    assert main(["check", str(q), "--design", str(dp)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot read as a height matrix" in err


def test_a_bare_matrix_needs_the_pixel_size(field, tmp_path, capsys):
    z, (x0, y0), gap = field
    p = tmp_path / "bare.txt"
    np.savetxt(p, np.where(np.isfinite(z), z * 1e3, np.nan).T, fmt="%.2f")  # nm
    dp = preset("1.0mm").save(tmp_path / "d.toml")
    assert main(["check", str(p), "--design", str(dp)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pass --pixel-um" in err
    code = main(["check", str(p), "--design", str(dp), "--json", "--pixel-um", str(PX * 1e3),
                 "--z-unit", "nm", "--origin", f"{x0:.6f}", f"{y0:.6f}"])
    res = json.loads(capsys.readouterr().out)
    assert code == 1 and res["kind"] == "areal"
    miss = [d for d in res["dimples"] if d["missing"]]
    assert len(miss) == 1 and (miss[0]["x_mm"], miss[0]["y_mm"]) == pytest.approx(
        tuple(gap), abs=0.01)
    assert all(d["verdict"] == "pass" for d in res["dimples"] if not d["missing"])


@pytest.mark.parametrize("sep", [",", ";"], ids=["commas", "semicolons-decimal-commas"])
def test_bare_matrices_with_other_separators(tmp_path, sep):
    z = np.random.default_rng(4).normal(size=(7, 9)) * 3  # [row y, column x] as written
    z[2, 5] = np.nan
    def cell(v):
        t = "nan" if np.isnan(v) else f"{v:.4f}"
        return t.replace(".", ",") if sep == ";" else t
    p = tmp_path / "m.csv"
    p.write_text("\n".join(sep.join(cell(v) for v in row) for row in z) + "\n")
    m = read_data(p, pixel_um=2.5, z_unit="nm")
    assert m.format == "matrix-text" and m.shape == (9, 7) and m.dx_mm == pytest.approx(2.5e-3)
    want = np.round(z.T, 4) * 1e-3
    assert np.isnan(m.z_um[5, 2]) and np.isnan(m.z_um).sum() == 1
    ok = np.isfinite(want)
    assert m.z_um[ok] == pytest.approx(want[ok], abs=1e-12)


def test_a_dimple_half_cut_by_an_unmeasured_block_beside_its_neighbour(field):
    """The block's edge runs through a dimple's centre; its left neighbour's rim lies in the
    fit window. Fitted on its own visible half: right radius, never a false fail."""
    z, (x0, y0), gap = field
    zb = z.copy()
    zb[150:330, 100:400] = np.nan
    from substrate.metrology.scan import AreaMap

    r = check_map(AreaMap(zb, PX, PX, "t", "block", x0, y0), preset("1.0mm"))
    R = 0.5 / math.sin(math.radians(35))
    bad = [d for d in r.dimples if d.verdict == "fail"]
    assert len(bad) == 1 and bad[0].missing  # only the dimple left out
    half = [d for d in r.dimples if d.quantities and d.aperture_fraction < 0.6]
    assert half
    for d in half:
        assert d.quantities["radius_mm"].value == pytest.approx(R, rel=2e-3)
