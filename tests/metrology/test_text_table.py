"""The numeric text-table reader on the real exports (tests/data/scan-samples, see its
README), on text files in the styles instruments and spreadsheets write, and on copies cut
short."""

from pathlib import Path

import numpy as np
import pytest

from substrate.errors import ScanCorrupt
from substrate.metrology.scan import read_scan, text

DATA = Path(__file__).parents[1] / "data" / "scan-samples"


def test_opdx_ascii_export_is_read_in_si_metres():
    s = read_scan(DATA / "opdx-3.txt")
    lines = [ln.split() for ln in (DATA / "opdx-3.txt").read_text().splitlines() if ln.strip()]
    assert s.points == len(lines) == 3001
    assert s.format == "text-si"
    assert s.x_mm[-1] == pytest.approx(float(lines[-1][0]) * 1e3, rel=1e-12)  # 4.9966689e-05 m
    assert s.length_mm == pytest.approx(0.049966689, rel=1e-9)
    assert s.z_um[0] == pytest.approx(1.3718306e-09 * 1e6, rel=1e-12)


def test_headerless_nonuniform_text_needs_units():
    with pytest.raises(ScanCorrupt, match="pass --x-unit and --z-unit"):
        read_scan(DATA / "nonuniform.asc")
    s = read_scan(DATA / "nonuniform.asc", x_unit="um", z_unit="um")
    assert s.points == 134 and not s.is_uniform
    assert s.x_mm[0] == pytest.approx(39.199303e-3)  # positions kept, not shifted to 0
    assert s.z_um[0] == pytest.approx(190.81437)


def test_the_reader_leaves_binary_files_and_other_tables_alone(tmp_path):
    for name in ("opdx-3.txt", "nonuniform.asc"):
        assert text.matches(DATA / name, (DATA / name).read_bytes()), name
    for name in ("sdf-1.sdf", "x3p-2.x3p"):  # SDF is text, but a height matrix
        assert not text.matches(DATA / name, (DATA / name).read_bytes()), name
    xyz = "".join(f"{i} {j} {i * j}\n" for i in range(4) for j in range(4)).encode()
    assert not text.matches(tmp_path / "map.xyz", xyz)  # an x, y, z map: SurfaceTopography's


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
    with pytest.raises(ScanCorrupt, match="units"):
        read_scan(p)
    s = read_scan(p, x_unit="mm", z_unit="nm")
    assert s.z_um == pytest.approx(Z * 1e-3)
    q = _write(
        tmp_path, "b.csv", "x_mm,z_um\n" + "".join(f"{x},{z}\n" for x, z in zip(X, Z, strict=True))
    )
    with pytest.raises(ScanCorrupt, match="header gives z in um"):
        read_scan(q, z_unit="nm")


def test_undefined_points_are_dropouts(tmp_path):
    p = _write(tmp_path, "nan.txt", "x_mm;z_um\n0;1\n0,001;NaN\n0,002;3\n0,003;4\n")
    s = read_scan(p)
    assert s.points == 3 and "dropouts" in " ".join(s.notes)


# -- broken tables ----------------------------------------------------------------------------
@pytest.mark.parametrize(
    "name,n,message",
    [
        ("opdx-3.txt", 59_985, "'2.4300466e-05  1' is incomplete"),
        ("nonuniform.asc", 4_400, "'1.723800' is incomplete"),
    ],
)
def test_copies_cut_mid_number_are_corrupt(tmp_path, name, n, message):
    p = tmp_path / name
    p.write_bytes((DATA / name).read_bytes()[:n])
    with pytest.raises(ScanCorrupt, match=message):
        read_scan(p, x_unit="um", z_unit="um")


def test_interrupted_data_and_too_few_points_are_corrupt(tmp_path):
    p = _write(tmp_path, "gap.txt", "x_mm,z_um\n0,1\n1,2\nend of part 1\n2,3\n3,4\n")
    with pytest.raises(ScanCorrupt, match="line 4 .* interrupts the data"):
        read_scan(p)
    q = _write(tmp_path, "few.txt", "x_mm,z_um\n0,1\n1,nan\n2,nan\n3,4\n")
    with pytest.raises(ScanCorrupt, match="only 2 valid points"):
        read_scan(q)
