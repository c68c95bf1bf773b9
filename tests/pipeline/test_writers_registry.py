"""``export.WRITERS`` drives the build: a CAD format registered there, and nowhere else, is
accepted by ``--formats``, written by the CAD stage and by every tile, named in the help and
held to its size cap. The format here is a throwaway written in the test (a text file of the
dimple centres), so nothing of it comes from the code under test."""

import json

import pytest

from substrate.errors import OptionError
from substrate.export import WRITERS, CadFormat
from substrate.io import atomic_write_text
from substrate.pipeline import BuildContext, BuildOptions
from substrate.pipeline.stages import stage_cad
from substrate.pipeline.tile_jobs import TileJob, tile_job
from substrate.pipeline.tiles import plan_tiles


def _write_centres(design, path, *, polarity, features, scale_note="none"):
    c = design.lattice.centers
    atomic_write_text(path, f"{polarity} {len(c)} {len(features or [])} {scale_note}\n")
    return path, {"centres": len(c), "note": scale_note}


@pytest.fixture
def fake(monkeypatch):
    fmt = CadFormat(
        "xyzc", _write_centres,
        describe=lambda pol, o: f"{pol}: the centres as text",
        progress=lambda d, pol, o: f"XYZC {pol}",
        kwargs=lambda o: {"scale_note": f"tol {o.stl_tolerance_mm * 1e3:g}"},
        estimate_bytes=lambda d, o: 10.0 * d.estimated_dimples, max_bytes=5e9)
    monkeypatch.setitem(WRITERS, "xyzc", fmt)
    return fmt


def test_a_registered_format_is_written_by_the_cad_stage(fake, small_design, tmp_path):
    d = small_design()
    o = BuildOptions(formats={"XYZC "}, polarities=("substrate",))  # normalised like --formats
    assert o.formats == {"xyzc"}
    ctx = BuildContext(design=d, out_dir=tmp_path, options=o)
    stage_cad(ctx)
    assert list(ctx.artifacts) == ["substrate_xyzc"]
    e = ctx.artifacts["substrate_xyzc"]
    assert e["path"] == "pkg_substrate.xyzc"
    assert e["description"] == "substrate: the centres as text"
    assert e["centres"] == d.dimple_count and e["note"] == "tol 1"
    assert (tmp_path / e["path"]).read_text().split()[:2] == ["substrate", str(d.dimple_count)]
    assert o.estimate(d)["xyzc_bytes"] == 10.0 * d.estimated_dimples


def test_an_unregistered_format_is_refused_naming_the_registry(fake):
    with pytest.raises(OptionError, match=r"formats=ply must be among step,stl,xyzc"):
        BuildOptions(formats={"ply"})


def test_the_size_cap_of_a_registered_format_guards_the_build(monkeypatch, fake, small_design):
    import substrate.pipeline.options as options

    monkeypatch.setitem(options.LARGE, "xyzc_bytes", 1.0)
    d = small_design()
    with pytest.raises(OptionError, match=r"a XYZC of about .* GB per polarity .*--allow-large"):
        BuildOptions(formats={"xyzc"}).check(d)
    est = BuildOptions(formats={"step"}).estimate(d)
    assert options.over_large(est, frozenset({"step"})) is None  # not asked for: not guarded
    assert options.over_large(est, frozenset({"step", "xyzc"})) == "xyzc_bytes"
    assert options.large_help().endswith("1e-09 GB XYZC)")


def test_a_registered_format_is_written_by_every_tile(fake, small_design, tmp_path):
    sheet = small_design(size_mm=(12.0, 8.4))
    plan = plan_tiles(sheet, (7.0, 9.0))
    job = TileJob(formats=frozenset({"xyzc"}), polarities=("master",))
    entry = tile_job(plan, 0, tmp_path, job)
    name = entry["design_name"]
    assert entry["files"]["master_xyzc"]["path"] == f"{name}_master.xyzc"
    assert set(entry["files"]) == {"master_xyzc", "dimple_centers_csv"}
    assert entry["facts"]["master_xyzc"]["centres"] == entry["dimple_count"]
    saved = json.loads((tmp_path / plan.tiles[0].name / "tile.json").read_text())
    assert "master_xyzc" in saved["timings_s"]


def test_the_help_names_the_registered_formats(fake):
    from substrate.cli.main import make_parser

    sub = next(a for a in make_parser()._actions if a.dest == "command").choices
    for cmd in ("build", "tiles"):
        fmt = next(a for a in sub[cmd]._actions if a.dest == "formats")
        assert fmt.default == "step,stl,xyzc" and fmt.help == "comma list of step, stl, xyzc"
