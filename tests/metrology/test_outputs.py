"""What the command writes: no verdict where nothing was checked (exit 2, verdict ``none``,
no report or CSV), a report for every result, the CSV's ``partial`` rows, and one exit rule."""

import csv
import json

import pytest

from substrate import preset
from substrate.cli import common, main
from substrate.metrology.check.result import EXIT


@pytest.fixture(scope="module")
def design_file(tmp_path_factory):
    return preset("1.0mm").save(tmp_path_factory.mktemp("d") / "design.toml")


def test_the_exit_rule_is_the_commands(capsys):
    assert EXIT == {"pass": common.EXIT_OK, "fail": common.EXIT_FAIL,
                    "inconclusive": common.EXIT_INCONCLUSIVE, "none": common.EXIT_INVALID}


def test_nothing_checked_is_no_verdict_and_writes_nothing(kit, design_file, tmp_path, capsys):
    x, z, c = kit.synth(n=2)
    m = x < c[0] + 0.3  # the scan ends inside the first dimple: no whole one
    p = kit.write_kla(tmp_path / "p.txt", x[m], z[m])
    rep, tab = tmp_path / "r.png", tmp_path / "d.csv"
    code = main(["check", str(p), "--design", str(design_file), "--json", "--report",
                 str(rep), "--csv", str(tab)])
    cap = capsys.readouterr()
    res = json.loads(cap.out)
    assert code == 2 and res["verdict"] == "none"
    assert not rep.exists() and not tab.exists()
    assert cap.err.count("\n") == 1 and "no --report or --csv written" in cap.err
    code = main(["check", str(p), "--design", str(design_file)])
    out = capsys.readouterr().out
    assert code == 2 and "verdict NONE" in out and "FAIL" not in out


@pytest.mark.slow
def test_every_result_gets_its_report_and_partial_rows_say_so(kit, design_file, tmp_path,
                                                               capsys):
    from substrate.metrology.check import check_scan
    from substrate.metrology.check.run import write_reports
    from substrate.metrology.scan import Scan

    x, z, c = kit.synth(n=3)
    cut = x > c[0] - 0.2  # the first dimple cut by the scan start
    d = preset("1.0mm")
    results = [check_scan(Scan(x, z, "t", "a"), d), check_scan(Scan(x[cut], z[cut], "t", "b"), d)]
    paths = write_reports(results, tmp_path / "r.png")
    assert [p.name for p in paths] == ["r.png", "r-2.png"]
    assert all(p.read_bytes()[:4] == b"\x89PNG" for p in paths)
    b = kit.write_kla(tmp_path / "b.txt", x[cut], z[cut])
    tab = tmp_path / "d.csv"
    code = main(["check", str(b), "--design", str(design_file), "--csv", str(tab)])
    capsys.readouterr()
    assert code == 0
    rows = list(csv.DictReader(open(tab)))
    part = [r for r in rows if r["partial"] == "1"]
    assert len(part) == 1 and part[0]["verdict"] == "partial"
    judged = [r for r in rows if r["partial"] == "0"]
    assert len(judged) == 2 and all(r["verdict"] == "pass" for r in judged)


def test_the_second_report_is_guarded_like_the_first(kit, design_file, tmp_path, capsys):
    """Two scans give two reports, ``r.png`` and ``r-2.png``: a scan named ``r-2.png`` (or
    the CSV) in that place was overwritten after the check, as ``--report`` itself is
    refused before any work when it names a scan."""
    x, z, _ = kit.synth(n=3)
    a = kit.write_kla(tmp_path / "a.txt", x, z)
    b = kit.write_kla(tmp_path / "r-2.png", x, z)  # a scan, whatever its name
    kept = b.read_bytes()
    code = main(["check", str(a), str(b), "--design", str(design_file), "--report",
                 str(tmp_path / "r.png")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "r-2.png is one of the scans" in err
    assert b.read_bytes() == kept and not (tmp_path / "r.png").exists()
