"""The sag tables of a region: Zemax grid sag and the x-y-z table, against the sphere
formula over an independent hex block (conftest)."""

import numpy as np
import pytest

from substrate.export.gridsag import write_sag_xyz, write_zemax_grid_sag


def test_zemax_grid_sag_header_order_and_slopes(tmp_path, small_design, cap,
                                                analytic_height_above_top):
    d = small_design()
    path, meta = write_zemax_grid_sag(d, tmp_path / "z.dat", pixel_um=10)
    lines = path.read_text().splitlines()
    head = lines[0].split()
    nx, ny, dx, dy, unit, xdec, ydec = int(head[0]), int(head[1]), *map(float, head[2:])
    assert (nx, ny) == (211, 211) and nx % 2 == 1 and nx >= 5  # 2 pitches at 10 um, odd
    assert (dx, dy, unit, xdec, ydec) == (0.01, 0.01, 0, 0, 0)
    data = np.array([ln.split() for ln in lines[1:]], float)
    assert data.shape == (nx * ny, 5) and (data[:, 4] == 0).all()
    z, dzdx, dzdy = (data[:, k].reshape(ny, nx) for k in range(3))
    # the middle point is on a dimple axis: the apex
    assert z[ny // 2, nx // 2] == pytest.approx(cap.h_mm, abs=1e-7)
    # first point (-x, +y), rows along +x, then towards -y: check against the sphere
    cx, cy = meta["region_centre_mm"]
    u = (np.arange(nx) - nx // 2) * 0.01  # x offset of each column
    v = (ny // 2 - np.arange(ny)) * 0.01  # y offset of each row (row 0 is +y)
    uu, vv = np.meshgrid(u, v)
    np.testing.assert_allclose(z, analytic_height_above_top(d, cx + uu, cy + vv, mirrored=True),
                               atol=2e-7)
    assert "mirrored" in meta["frame"]
    r2 = uu**2 + vv**2
    inner = r2 < (0.4 * cap.d_mm) ** 2  # well inside the central cap
    root = np.sqrt(cap.r_mm**2 - r2[inner])
    np.testing.assert_allclose(dzdx[inner], -uu[inner] / root, atol=1e-5)
    np.testing.assert_allclose(dzdy[inner], -vv[inner] / root, atol=1e-5)
    assert dzdx[ny // 2, nx // 2 - 10] > 0 and dzdy[ny // 2 - 10, nx // 2] < 0


def test_sag_xyz_table_in_micrometres(tmp_path, small_design, cap, analytic_height_above_top):
    d = small_design()
    path, meta = write_sag_xyz(d, tmp_path / "s.txt", pixel_um=20)
    text = path.read_text()
    assert text.startswith("#") and "micrometres" in text.splitlines()[0]
    xyz = np.loadtxt(path, comments="#")
    n = meta["points_x"] * meta["points_y"]
    assert xyz.shape == (n, 3)
    cx, cy = meta["region_centre_mm"]
    want = analytic_height_above_top(d, cx + xyz[:, 0] * 1e-3, cy + xyz[:, 1] * 1e-3,
                                     mirrored=True) * 1e3
    np.testing.assert_allclose(xyz[:, 2], want, atol=1e-4)  # um, to the written digits
    assert xyz[:, 2].max() == pytest.approx(cap.h_mm * 1e3, abs=1e-4)
    assert xyz[0, 1] < xyz[-1, 1]  # rows from -y to +y
