"""Fiducial marks in areal maps: a map of a field corner holding F1 (and F4) beside the
dimples, its stated origin off by more than half a pitch. The lattice alone snaps to the
wrong site; the marks fix the translation and, with F4, the frame. Maps are drawn here:
caps by ``kit.areal_map``, the marks as flat crosses (arm width 0.2 of the size) standing
``fiducial_height_mm`` on a master, recessed in a substrate, at the design's mark places
(and, to be ignored, the vernier bars as flat rectangles at the same height)."""

import json
import math

import numpy as np
import pytest

from registration.fiducials import outline, place_fiducials
from substrate import preset
from substrate.cli import main
from substrate.metrology.check.areal import check_map
from substrate.metrology.scan import AreaMap

PX = 0.006


def _draw_features(z, x, y, design, polarity, *, verniers=True, marks=True):
    """Add the marks (and vernier bars) of ``design`` to the map ``z`` (um)."""
    sgn = 1.0 if polarity == "master" else -1.0
    hf = design.fiducial_height_mm * 1e3
    X, Y = np.meshgrid(x, y, indexing="ij")
    for f in place_fiducials(design):
        if f.kind == "cross" and marks:
            h, t = f.size_mm / 2, 0.1 * f.size_mm
            dx, dy = np.abs(X - f.x_mm), np.abs(Y - f.y_mm)
            z[((dx <= h) & (dy <= t)) | ((dy <= h) & (dx <= t))] += sgn * hf
        elif f.kind.startswith("vernier") and verniers:
            for loop in outline(f):
                (x0, y0), (x1, y1) = loop.min(axis=0), loop.max(axis=0)
                z[(X >= x0) & (X <= x1) & (Y >= y0) & (Y <= y1)] += sgn * hf
    return z


def _corner(kit, *, polarity="substrate", lo=(0.7, 0.7), hi=(7.3, 7.0), wrong=(0.62, -0.41),
            sag_defect=None, verniers=True, field_shift=(0.0, 0.0), marks=True):
    """A map of the lower-left corner in part coordinates lo..hi, written with its origin
    ``wrong`` mm off the truth. Returns (AreaMap, sites drawn whole in the map)."""
    d = preset("1.0mm")
    nx, ny = int((hi[0] - lo[0]) / PX), int((hi[1] - lo[1]) / PX)
    x, y = lo[0] + np.arange(nx) * PX, lo[1] + np.arange(ny) * PX
    c = d.lattice.centers
    sites = c[np.all((c > np.array(lo) - 1) & (c < np.array(hi) + 1), axis=1)]
    sites = sites + np.asarray(field_shift)
    caps = None
    R, h = kit.cap70(1.0)
    whole = np.all((sites > np.array(lo) + 0.6) & (sites < np.array(hi) - 0.6), axis=1)
    if sag_defect is not None:
        hs = h - sag_defect * 1e-3
        k = int(np.flatnonzero(whole)[3])
        caps = {k: (R, math.sqrt(2 * R * hs - hs * hs))}
    z = kit.areal_map(sites, d_mm=1.0, polarity=polarity, x0=lo[0], y0=lo[1], nx=nx, ny=ny,
                      px=PX, tilt=(3.0, -1.5), offset_um=5.0, noise_um=0.05, na=0.5,
                      caps=caps, seed=3)
    z = _draw_features(z, x, y, d, polarity, verniers=verniers, marks=marks)
    m = AreaMap(z, PX, PX, "test", "corner", lo[0] + wrong[0], lo[1] + wrong[1])
    return m, sites[whole]


def _placed_right(r, shift=(0.0, 0.0), tol=0.004):
    """Each dimple within ``tol`` of a design site (moved by ``shift``): (all are, errors)."""
    sites = preset("1.0mm").lattice.centers + np.asarray(shift)
    got = np.array([[dd.x_mm, dd.y_mm] for dd in r.dimples if not dd.missing])
    err = np.min(np.hypot(*(got[:, None, :] - sites[None, :, :]).transpose(2, 0, 1)), axis=1)
    return err.max() < tol, err


@pytest.mark.slow
@pytest.mark.parametrize("polarity", ["substrate", "master"])
def test_the_mark_fixes_a_translation_beyond_half_a_pitch(kit, polarity):
    m, sites = _corner(kit, polarity=polarity)
    d = preset("1.0mm")
    r = check_map(m, d)
    assert r.polarity == polarity and r.verdict == "pass", r.reasons
    ok, err = _placed_right(r)
    assert ok, err
    assert len([dd for dd in r.dimples if not dd.missing]) >= len(sites) >= 8
    f = r.fiducials
    assert [k["id"] for k in f["found"]] == ["F1"]
    f1 = next(x for x in place_fiducials(d) if x.id == "F1")
    assert f["shift_mm"] == pytest.approx([-0.62, 0.41], abs=0.003)
    assert (f["found"][0]["map_x_mm"] - 0.62, f["found"][0]["map_y_mm"] + 0.41) == \
        pytest.approx((f1.x_mm, f1.y_mm), abs=0.003)
    assert f["agrees"] and math.hypot(*f["lattice_offset_um"]) < 3.0
    # the same map of a design without marks: the lattice alone takes the wrong sites
    bare = check_map(m, d.replace(fiducial_kind="none"))
    ok, err = _placed_right(bare)
    assert not ok and np.median(err) > 0.3
    assert bare.fiducials is None


def test_without_marks_in_view_the_lattice_alone_registers(kit):
    m, sites = _corner(kit, lo=(4.0, 3.8), hi=(8.5, 7.5), wrong=(0.05, -0.03), verniers=False)
    r = check_map(m, preset("1.0mm"))
    assert r.verdict == "pass" and r.fiducials["found"] == []
    assert "no whole fiducial mark" in r.fiducials["note"]
    # the dimples stay at the map's coordinates; the lattice fit finds the offset
    assert _placed_right(r, (0.05, -0.03))[0]
    assert r.pitch["translation_um"] == pytest.approx([50.0, -30.0], abs=1.5)


@pytest.mark.slow
@pytest.mark.parametrize("polarity", ["substrate", "master"])
def test_f1_and_f4_tell_the_mirrored_frame(kit, polarity):
    """A strip up the left edge holding F1 and F4, written in the master's mirrored file
    frame (x -> W - x) but not declared so: the marks and the field beside them say so."""
    d = preset("1.0mm")
    m, sites = _corner(kit, polarity=polarity, lo=(0.7, 0.7), hi=(6.8, 15.3), wrong=(0, 0),
                       verniers=True)
    W = d.size_mm[0]
    x_last = m.x0_mm + (m.shape[0] - 1) * m.dx_mm
    mir = AreaMap(m.z_um[::-1].copy(), PX, PX, "test", "mirrored", W - x_last + 0.55,
                  m.y0_mm - 0.7)
    r = check_map(mir, d)
    f = r.fiducials
    assert sorted(k["id"] for k in f["found"]) == ["F1", "F4"]
    assert f["frame"] == "master" and f["frame_source"] == "fiducials"
    assert f["residual_um"] < 3.0 and abs(f["rotation_deg"]) < 0.02
    assert r.verdict == "pass", r.reasons
    assert _placed_right(r)[0]


@pytest.mark.slow
def test_a_defect_is_named_at_its_own_site_in_a_shifted_map(kit, tmp_path, capsys):
    m, sites = _corner(kit, sag_defect=3.0)
    r = check_map(m, preset("1.0mm"))
    assert r.verdict == "fail"
    bad = [dd for dd in r.dimples if dd.verdict == "fail"]
    assert len(bad) == 1 and bad[0].quantities["sag_um"].verdict == "fail"
    assert np.min(np.hypot(*(sites - (bad[0].x_mm, bad[0].y_mm)).T)) < 0.004
    # through the command line: the JSON records the marks
    dp = preset("1.0mm").save(tmp_path / "d.toml")
    p = kit.write_xyz(tmp_path / "m.xyz", m.z_um[::2, ::2], m.x0_mm, m.y0_mm, 2 * PX)
    code = main(["check", str(p), "--design", str(dp), "--json"])
    res = json.loads(capsys.readouterr().out)
    assert code == 1 and res["fiducials"]["found"][0]["id"] == "F1"


@pytest.mark.slow
def test_marks_and_lattice_that_disagree_leave_the_part_undecided(kit):
    """The whole field drawn 25 um off the marks (a field misplaced on the plate): each
    dimple sits well on the fitted lattice, but the marks say the field is elsewhere."""
    m, _ = _corner(kit, field_shift=(0.025, 0.0))
    r = check_map(m, preset("1.0mm"))
    f = r.fiducials
    assert not f["agrees"] and f["lattice_offset_um"][0] == pytest.approx(25.0, abs=1.5)
    assert r.verdict == "inconclusive"
    assert any("from where the fiducial marks put it" in x for x in r.reasons)


@pytest.mark.slow
@pytest.mark.parametrize("polarity", ["substrate", "master"])
def test_marks_beside_the_large_design_and_dot_marks(kit, polarity):
    """2.3 mm caps (their sag far deeper than the marks; coarse blocks of 57 um on arms of
    200 um) with the origin 1.58 mm off (half a pitch is 1.2 mm); and dot marks."""
    d = preset("2.3mm")
    lo, hi, px = (0.7, 0.7), (10.5, 10.0), 0.008
    nx, ny = int((hi[0] - lo[0]) / px), int((hi[1] - lo[1]) / px)
    x, y = lo[0] + np.arange(nx) * px, lo[1] + np.arange(ny) * px
    c = d.lattice.centers
    sites = c[np.all((c > np.array(lo) - 1.3) & (c < np.array(hi) + 1.3), axis=1)]
    z = kit.areal_map(sites, d_mm=2.3, polarity=polarity, x0=lo[0], y0=lo[1], nx=nx, ny=ny,
                      px=px, noise_um=0.05, na=0.5)
    z = _draw_features(z, x, y, d, polarity)
    r = check_map(AreaMap(z, px, px, "t", "c23", lo[0] + 1.3, lo[1] - 0.9), d)
    assert r.verdict == "pass", r.reasons
    assert [k["id"] for k in r.fiducials["found"]] == ["F1"]
    assert r.fiducials["shift_mm"] == pytest.approx([-1.3, 0.9], abs=0.004)
    got = np.array([[q.x_mm, q.y_mm] for q in r.dimples if q.quantities])
    assert len(got) >= 4
    assert np.min(np.hypot(*(got[:, None] - c[None]).transpose(2, 0, 1)), axis=1).max() < 0.004
    # dot marks on the 1.0 mm design
    d = preset("1.0mm").replace(fiducial_kind="dot")
    lo, hi = (0.7, 0.7), (7.3, 7.0)
    nx, ny = int((hi[0] - lo[0]) / PX), int((hi[1] - lo[1]) / PX)
    x, y = lo[0] + np.arange(nx) * PX, lo[1] + np.arange(ny) * PX
    c = d.lattice.centers
    z = kit.areal_map(c[np.all((c > np.array(lo) - 1) & (c < np.array(hi) + 1), axis=1)],
                      d_mm=1.0, polarity=polarity, x0=lo[0], y0=lo[1], nx=nx, ny=ny, px=PX,
                      noise_um=0.05, na=0.5)
    X, Y = np.meshgrid(x, y, indexing="ij")
    f1 = next(f for f in place_fiducials(d) if f.id == "F1")
    z[np.hypot(X - f1.x_mm, Y - f1.y_mm) <= f1.size_mm / 2] += (
        (1 if polarity == "master" else -1) * d.fiducial_height_mm * 1e3)
    r = check_map(AreaMap(z, PX, PX, "t", "dot", lo[0] + 0.62, lo[1] - 0.41), d)
    assert r.verdict == "pass" and [k["id"] for k in r.fiducials["found"]] == ["F1"]
    assert _placed_right(r)[0]


def test_a_mark_shaped_spot_in_the_margin_is_not_a_mark(kit):
    """A cross of the mark's size and depth in the margin where the design has no mark (F1
    itself not in the map): taking it for F1 would move the dimples off the design's sites,
    so it is not used and the lattice alone registers."""
    d = preset("1.0mm")
    m, _ = _corner(kit, wrong=(0.05, -0.03), verniers=False, marks=False)
    x = m.x0_mm - 0.05 + np.arange(m.shape[0]) * PX
    y = m.y0_mm + 0.03 + np.arange(m.shape[1]) * PX
    X, Y = np.meshgrid(x, y, indexing="ij")
    dx, dy = np.abs(X - 2.9), np.abs(Y - 5.2)
    h, t = d.fiducial_size_mm / 2, 0.1 * d.fiducial_size_mm
    m.z_um[((dx <= h) & (dy <= t)) | ((dy <= h) & (dx <= t))] -= 50.0
    r = check_map(m, d)
    assert r.fiducials["found"] == [] and r.fiducials["shift_mm"] == [0.0, 0.0]
    assert r.fiducials["partial"] == 0  # nor are the walls of dimples cut by the map edge
    assert r.fiducials["unmatched"] == 1 and "not used" in r.fiducials["note"]
    assert r.verdict == "pass", r.reasons
    assert _placed_right(r, (0.05, -0.03))[0]
