"""The printer calibration sheet: bars drawn 1/F, measured in a PDFium raster."""

import math

import numpy as np
import pytest

from registration.artwork import write_pdf
from registration.calibration import calibration_artwork
from substrate.errors import OptionError


def test_calibration_sheet_bars_at_scale(tmp_path, render, components):
    """Bars of at least 100 mm on A4, drawn 1/F: the printed end-to-end tick distance times F
    is the nominal length (ticks measured in the PDFium raster)."""
    f = 1.004
    art, info = calibration_artwork((210.0, 297.0), scale_x=f)
    assert min(info["bars_mm"].values()) >= 100
    p = write_pdf(art, tmp_path / "cal.pdf")
    dark, page = render(p, dpi=254)  # 10 px/mm is enough for tick centroids on A4
    assert page == pytest.approx((210.0, 297.0), abs=1e-4)  # MediaBox: 4 decimals of a pt
    components(dark, page)  # asserts square pixels
    lx = info["bars_mm"]["x"]
    _, oy = info["bar_x_start_mm"]
    # the x bar with its ticks is one component; find its first and last major tick instead
    # through the column profile of the tick band (just above the baseline)
    px, py = page[0] / dark.shape[1], page[1] / dark.shape[0]
    y_band = oy + 2.2  # between the 5 mm (1.8) and 10 mm (2.6) tick tips: only 10 mm ticks
    row = int(round((page[1] - y_band) / py))
    prof = dark[row - 1:row + 2].mean(axis=0)
    from scipy import ndimage

    lab, n = ndimage.label(prof > 0.05)
    xs = np.array(ndimage.center_of_mass(prof, lab, np.arange(1, n + 1)))[:, 0]
    xs = (xs + 0.5) * px
    ticks = xs[(xs > 10) & (xs < 200)]
    assert len(ticks) == lx // 10 + 1
    measured = ticks[-1] - ticks[0]
    assert measured * f == pytest.approx(lx, abs=0.02)
    assert measured == pytest.approx(lx / f, abs=0.02)
    assert not math.isclose(measured, lx, abs_tol=0.2)  # the compensation is really there


def test_calibration_sheet_refuses_printer_factors_out_of_range():
    with pytest.raises(OptionError, match=r"^scale-x=1\.2 must be a measured printer factor "
                                          r"within 0\.95 \.\. 1\.05$"):
        calibration_artwork((210.0, 297.0), scale_x=1.2)
    with pytest.raises(OptionError, match=r"^scale-y=nan must be a measured printer factor"):
        calibration_artwork((210.0, 297.0), scale_y=float("nan"))
