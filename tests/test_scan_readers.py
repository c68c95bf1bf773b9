"""Scan readers on the bytes real instruments wrote (tests/data/scan-samples, see its README),
on text files in the styles instruments and spreadsheets write, and on truncated files."""

import re
import zipfile
from pathlib import Path

import numpy as np
import pytest

from substrate.cli import main
from substrate.errors import ScanError
from substrate.metrology.scan import read_scan

DATA = Path(__file__).parent / "data" / "scan-samples"


# -- real instrument files ----------------------------------------------------------------
def test_dektak_csv_uses_length_over_points_not_the_rounded_column():
    s = read_scan(DATA / "dektak-1.csv")
    assert s.format == "dektak-csv"
    assert s.points == 9600  # README: 9600 points over 1.5 mm
    step_mm = 1.5 / 9600  # 0.15625 um; the column is rounded to 0.1 um, Resolution to 0.156
    assert np.allclose(np.diff(s.x_mm), step_mm, rtol=0, atol=1e-12)
    assert s.x_mm[0] == 0.0 and s.x_mm[-1] == pytest.approx(9599 * step_mm, abs=1e-12)
    assert s.tip_radius_um == pytest.approx(2.5)  # "Stylus,Radius: 2.5 µm" (latin-1 micro sign)
    # heights in um, as in the file's "Raw Micrometer" column
    text = (DATA / "dektak-1.csv").read_bytes().decode("latin-1")
    rows = re.findall(r"^([-\d.]+),([-\d.]+),,\r?$", text, flags=re.M)
    assert len(rows) == 9600
    z_file = np.array([float(z) for _, z in rows])
    assert np.array_equal(s.z_um, z_file)
    # the rounded column agrees with the rebuilt grid to its rounding (0.05 um)
    col_mm = np.array([float(x) for x, _ in rows]) * 1e-3
    assert np.max(np.abs(col_mm - s.x_mm)) <= 0.05e-3 + 1e-12
    assert np.max(np.abs(col_mm - s.x_mm)) > 0.04e-3  # and it is not the grid itself


def test_opdx_ascii_export_is_read_in_si_metres():
    s = read_scan(DATA / "opdx-3.txt")
    lines = [ln.split() for ln in (DATA / "opdx-3.txt").read_text().splitlines() if ln.strip()]
    assert s.points == len(lines) == 3001
    assert s.format == "text-si"
    assert s.x_mm[-1] == pytest.approx(float(lines[-1][0]) * 1e3, rel=1e-12)  # 4.9966689e-05 m
    assert s.length_mm == pytest.approx(0.049966689, rel=1e-9)
    assert s.z_um[0] == pytest.approx(1.3718306e-09 * 1e6, rel=1e-12)


def test_sdf_areal_map_gives_one_row_in_um():
    s = read_scan(DATA / "sdf-1.sdf", row=2)
    assert s.points == 7 and s.meta["areal_shape"] == [7, 4]
    assert s.step_mm == pytest.approx(1e-3)  # Xscale = 1.0E-6 m
    # the third profile of the file, Zscale 1e-6 m: the numbers are um
    assert s.z_um.tolist() == pytest.approx(
        [0.99495, 0.99369, 0.98993, 0.98366, 0.97491, 0.96369, 0.99495]
    )


def test_x3p_areal_scan_rows_match_the_binary_data():
    s = read_scan(DATA / "x3p-2.x3p", row=100)
    assert s.format == "x3p" and s.points == 650 and s.meta["areal_shape"] == [650, 650]
    dx_mm, dy_mm = 1.27656509837346e-7 * 1e3, 3.14582113527746e-7 * 1e3  # main.xml increments (m)
    assert s.step_mm == pytest.approx(dx_mm, rel=1e-9)
    assert s.meta["pixel_size_mm"] == pytest.approx([dx_mm, dy_mm], rel=1e-9)
    with zipfile.ZipFile(DATA / "x3p-2.x3p") as zf:
        raw = np.frombuffer(zf.read("bindata/data.bin"), "<f8").reshape(650, 650)  # x fastest
    assert s.z_um == pytest.approx(raw[100] * 1e6, rel=1e-12)  # metres -> um


def test_headerless_nonuniform_text_needs_units():
    with pytest.raises(ScanError, match="pass --x-unit and --z-unit"):
        read_scan(DATA / "nonuniform.asc")
    s = read_scan(DATA / "nonuniform.asc", x_unit="um", z_unit="um")
    assert s.points == 134 and not s.is_uniform
    assert s.x_mm[0] == pytest.approx(39.199303e-3)  # positions kept, not shifted to 0
    assert s.z_um[0] == pytest.approx(190.81437)


# -- text styles ----------------------------------------------------------------------------
X = np.array([0.0, 0.001, 0.002, 0.003, 0.004])
Z = np.array([1.5, -2.25, 3.0, 0.125, -0.5])


def _write(tmp_path, name, text, encoding="utf-8"):
    p = tmp_path / name
    p.write_bytes(text.encode(encoding))
    return p


@pytest.mark.parametrize(
    "name,text,encoding",
    [
        (
            "semicolon.csv",
            "x [mm]; z [µm]\n"
            + "".join(f"{x:.3f};{z}\n".replace(".", ",") for x, z in zip(X, Z, strict=True)),
            "utf-8",
        ),
        (
            "tab.txt",
            "Lateral(um)\tHeight(nm)\r\n"
            + "".join(
                f"{x * 1e3:g}\t{z * 1e3:g}\r\n".replace(".", ",") for x, z in zip(X, Z, strict=True)
            ),
            "latin-1",
        ),
        (
            "comma.csv",
            "# exported\nx_mm,z_um\n" + "".join(f"{x},{z}\n" for x, z in zip(X, Z, strict=True)),
            "utf-8",
        ),
        (
            "blank.txt",
            "Position [µm]   Height [µm]\n"
            + "".join(f"{x * 1e3:g}  {z:g}\n".replace(".", ",") for x, z in zip(X, Z, strict=True)),
            "latin-1",
        ),
        ("kla.txt", "".join(f"{x:.4f}\t{z:.4f}\n" for x, z in zip(X, Z, strict=True)), "utf-8"),
    ],
)
def test_two_column_text_styles(tmp_path, name, text, encoding):
    s = read_scan(_write(tmp_path, name, text, encoding))
    # whatever the units and separators written, read back as mm and um
    assert s.points == 5
    assert s.x_mm == pytest.approx(X, abs=1e-12)
    assert s.z_um == pytest.approx(Z, abs=1e-9)
    if name == "kla.txt":
        assert s.format == "kla-text"


def test_units_unknown_or_conflicting_are_errors(tmp_path):
    p = _write(
        tmp_path,
        "a.csv",
        "Position,Height\n" + "".join(f"{x},{z}\n" for x, z in zip(X, Z, strict=True)),
    )
    with pytest.raises(ScanError, match="units"):
        read_scan(p)
    s = read_scan(p, x_unit="mm", z_unit="nm")
    assert s.z_um == pytest.approx(Z * 1e-3)
    q = _write(
        tmp_path, "b.csv", "x_mm,z_um\n" + "".join(f"{x},{z}\n" for x, z in zip(X, Z, strict=True))
    )
    with pytest.raises(ScanError, match="header gives z in um"):
        read_scan(q, z_unit="nm")


def test_undefined_points_are_dropouts(tmp_path):
    p = _write(tmp_path, "nan.txt", "x_mm;z_um\n0;1\n0,001;NaN\n0,002;3\n0,003;4\n")
    s = read_scan(p)
    assert s.points == 3 and "dropouts" in " ".join(s.notes)


# -- truncated and unreadable files ----------------------------------------------------------
def _cut(src: Path, dst: Path, n: int) -> Path:
    dst.write_bytes(src.read_bytes()[:n])
    return dst


def _truncations(tmp_path):
    dek = (DATA / "dektak-1.csv").read_bytes()
    at_break = dek.index(b"\r\n", 100_000) + 2
    return {
        "dektak mid-line": _cut(DATA / "dektak-1.csv", tmp_path / "d1.csv", 100_000),
        "dektak at a line break": _cut(DATA / "dektak-1.csv", tmp_path / "d2.csv", at_break),
        "x3p": _cut(DATA / "x3p-2.x3p", tmp_path / "t.x3p", 2_000_000),
        "opdx text mid-number": _cut(DATA / "opdx-3.txt", tmp_path / "t.txt", 59_985),
        "asc mid-number": _cut(DATA / "nonuniform.asc", tmp_path / "t.asc", 4_400),
    }


def test_truncated_files_raise_a_clear_error(tmp_path):
    for what, p in _truncations(tmp_path).items():
        with pytest.raises(ScanError, match="truncated") as e:
            read_scan(
                p,
                x_unit="um" if p.suffix == ".asc" else None,
                z_unit="um" if p.suffix == ".asc" else None,
            )
        assert str(p) in str(e.value), what


def test_cli_exits_2_with_one_line_on_truncated_or_missing_files(tmp_path, capsys):
    from substrate import preset

    design = preset("1.0mm").save(tmp_path / "design.toml")
    cases = list(_truncations(tmp_path).values()) + [
        tmp_path / "missing.csv",
        _write(tmp_path, "empty.txt", "\n"),
    ]
    for p in cases:
        code = main(["check", str(p), "--design", str(design), "--x-unit", "um", "--z-unit", "um"])
        out, err = capsys.readouterr()
        assert code == 2, p
        assert (
            err.count("\n") == 1 and err.startswith("substrate: error: ") and "Traceback" not in err
        )
        assert out == ""
