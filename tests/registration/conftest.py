"""Shared by the registration tests: connected dark regions of a PDFium raster (the
renderer is the root conftest's ``render``), the mask stage run on a design, and the mask
frame written out independently."""

import csv
import io
import json

import numpy as np
import pytest

from registration.mask import MaskOptions
from substrate.pipeline import BuildContext, BuildOptions, write_manifest
from substrate.pipeline.stages import stage_mask


def _components(dark, page_mm):
    """Connected dark regions: darkness-weighted centroid (mm, y up) and size (mm)."""
    from scipy import ndimage

    W, H = page_mm
    px, py = W / dark.shape[1], H / dark.shape[0]  # PDFium fills the bitmap with the page
    assert px == pytest.approx(py, rel=1e-6)
    lab, n = ndimage.label(dark > 0.02)
    idx = np.arange(1, n + 1)
    rows, cols = np.indices(dark.shape)
    m = ndimage.sum(dark, lab, idx)
    cx = (ndimage.sum(dark * (cols + 0.5), lab, idx) / m) * px
    cy = H - (ndimage.sum(dark * (rows + 0.5), lab, idx) / m) * py
    sl = ndimage.find_objects(lab)
    size = np.array([((s[1].stop - s[1].start) * px, (s[0].stop - s[0].start) * py) for s in sl])
    return np.c_[cx, cy], size


def _expected_mask_xy(x, y, W, H, mirror, sx, sy):
    """The mask frame, derived here: mirror about x = W/2, then 1/F about the centre."""
    if mirror:
        x = W - x
    return W / 2 + (x - W / 2) / sx, H / 2 + (y - H / 2) / sy


def _build(tmp_path, design, **mask):
    """Run the mask stage into ``tmp_path``: the context, the manifest and the CSV rows."""
    options = BuildOptions(mask=MaskOptions(**mask))
    ctx = BuildContext(design=design, out_dir=tmp_path, options=options)
    stage_mask(ctx)
    write_manifest(ctx)
    man = json.loads((tmp_path / "manifest.json").read_text())
    rows = list(csv.DictReader(io.StringIO((tmp_path / man["artifacts"]["fiducials_csv"]["path"])
                                           .read_text())))
    return ctx, man, rows




@pytest.fixture
def components():
    """``components(dark, page_mm)``: (centroids in mm, sizes in mm) of the dark regions."""
    return _components


@pytest.fixture
def expected_mask_xy():
    """``expected_mask_xy(x, y, W, H, mirror, sx, sy)``: part -> mask, written out here."""
    return _expected_mask_xy


@pytest.fixture
def build():
    """``build(tmp_path, design, **mask_options)``: (context, manifest, fiducial CSV rows)."""
    return _build
