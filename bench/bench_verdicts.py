"""Verdicts and coverage of ``substrate check`` on realistic scans of known truth.

The scans come from the independent-physics generator of the acceptance tests
(``tests/metrology/independent``: analytic caps, plate bow/cylinder/saddle of 1-5 um over the
scanned area, tilt up to 1 deg as a rigid rotation, stylus tips of 2 and 12.5 um, optical
maps losing the slopes beyond the objective's acceptance angle, noise, spikes, drift,
lateral scale error; bad parts with one bad dimple, a bump, pit or scratch on a cap, a
bump or debris on the land, astigmatism, a displaced dimple or a uniform shrinkage), written
as the instruments write them (Dektak CSV, two-column text, X3P, Gwyddion ASCII). Each scan
is checked by ``python -m substrate check --json`` in a subprocess whose PYTHONPATH is the
worktree under test, so any branch can be judged by the same scans. Not part of pytest.

Prints (a) the verdict table: case, truth, verdict, exit, right or wrong (and why), with
the counts of false passes, false fails and inconclusives; (b) the coverage table: for sag,
radius and position, the fraction of measured dimples whose value +- U holds the truth
(target >= 95 %), overall and on bowed plates (form PV >= 1 um). Dimples carrying a local
defect (whose "true sag" is not defined) and the radius of a toric cap are left out of (b).

Run from the repository root::

    .venv/bin/python bench/bench_verdicts.py                      # 80 scans, this tree
    .venv/bin/python bench/bench_verdicts.py --quick              # 24 scans
    .venv/bin/python bench/bench_verdicts.py --tree /work/wt-h18  # judge another worktree
    .venv/bin/python bench/bench_verdicts.py --json out.json --keep DIR
    .venv/bin/python bench/bench_verdicts.py --polarity master   # scans of masters' caps
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "metrology"))
sys.path.insert(0, str(ROOT))

from independent import cases as cs  # noqa: E402
from independent import scenes as sc  # noqa: E402


def plan(n: int, seed: int):
    """(name, design key, kind, defect or None) for n scans: about 55 % good, lines and maps
    in equal shares, the defects taken in turn."""
    rng = np.random.default_rng(seed)
    out = []
    li = mi = 0
    for i in range(n):
        kind = "line" if i % 2 == 0 else "map"
        good = rng.random() < 0.55
        if kind == "line":
            bad = None if good else cs.LINE_DEFECTS[li % len(cs.LINE_DEFECTS)]
            li += 0 if good else 1
        else:
            bad = None if good else cs.MAP_DEFECTS[mi % len(cs.MAP_DEFECTS)]
            mi += 0 if good else 1
        design = "2.3mm" if (kind == "line" and rng.random() < 0.25) else "1.0mm"
        seed_i = int(rng.integers(1 << 30))
        out.append((f"{i:03d}-{kind}-{bad or 'good'}", design, kind, bad, seed_i))
    return out


def strata(n: int, seed: int) -> list[float]:
    """The n scans' lateral scale errors drawn stratified: one from each of n equally likely
    slices of the same normal (sigma ``cs.LATERAL_SIGMA``), in random order. The dimples of
    a scan share its scale error, so with independent draws a few scans decide the coverage
    of the radius (seed 18's first 60 draws hold 8 beyond 2 sigma, where 2.7 are expected);
    stratified, the sample holds the distribution's tails in their share."""
    from scipy.stats import norm

    order = np.random.default_rng([seed, 1]).permutation(n)
    return [float(norm.ppf((k + 0.5) / n) * cs.LATERAL_SIGMA) for k in order]


def _excluded(case) -> set[int]:
    """Caps carrying a defect: no defined truth for their sag, radius or form."""
    out = set()
    for d in case.part.defects:
        for c in case.part.caps:
            if np.hypot(d.x - c.x, d.y - c.y) < c.rim + d.reach:
                out.add(id(c))
    return out


def coverage(case, res, f):
    pairs = sc.match(case, res, f)
    pos = sc.position_truth(case, pairs)
    skip = _excluded(case)
    rows = []
    for d, c in pairs:
        if id(c) in skip:
            continue
        for key, q, truth in (("sag", "sag_um", c.sag * 1e3), ("radius", "radius_mm", c.R),
                              ("position", "position_um", pos.get(id(d)))):
            v = d.get(q)
            if not isinstance(v, dict) or v.get("value") is None or truth is None:
                continue
            if key == "radius" and c.R2 is not None:
                continue
            val, U = float(v["value"]), float(v.get("U") or 0.0)
            if key == "position" and case.kind == "map":
                val = abs(val)
            err = val - truth
            rows.append((key, abs(err) <= U, err / U if U else float("inf")))
    return rows


def run(args) -> int:
    designs = {k: sc.coupon(k) for k in ("1.0mm", "2.3mm")}
    facts = {k: sc.facts(d) for k, d in designs.items()}
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench-verdicts-"))
    work.mkdir(parents=True, exist_ok=True)
    dfiles = {k: d.save(work / f"coupon-{k}.toml") for k, d in designs.items()}
    tree = str(Path(args.tree).resolve())
    n = 24 if args.quick else args.n
    rows, cov = [], []
    # the operator states the instruments' lateral calibration (what the scans were drawn with)
    extra = ["--lateral-u-pct", f"{args.lateral_u_pct:g}"] if args.lateral_u_pct else []
    t0 = time.time()
    cases = plan(n, args.seed)
    scale = strata(len(cases), args.seed) if args.stratified_scale else [None] * len(cases)
    for (name, dk, kind, bad, seed), lat_err in zip(cases, scale, strict=True):
        if args.only and not any(o in name for o in args.only):
            continue
        rng = np.random.default_rng(seed)
        f = facts[dk]
        if kind == "line":
            case = cs.random_line(rng, f, name, bad, lateral_err=lat_err,
                                  polarity=args.polarity).write(work)
        else:
            case = cs.random_map(rng, f, name, bad, polarity=args.polarity,
                                 lateral_err=lat_err).write(work)
        code, res, text = sc.run_check(case, dfiles[dk], *extra, pythonpath=tree)
        right, why = sc.judge(case, code, res)
        verdict = res.get("verdict") if res else "-"
        bowed = case.part.form.pv_um >= 1.0
        lat = case.setup.lateral_err / cs.LATERAL_SIGMA  # the scale error's draw, in sigmas
        for q, ok, z in coverage(case, res, f) if res else []:
            cov.append((q, ok, bowed, z, kind, lat, name))
        rows.append(dict(case=name, design=dk, truth=case.truth, verdict=verdict, exit=code,
                         right=right, why=why, tags=list(case.tags), bowed=bowed,
                         error=None if res else text.strip().splitlines()[-1:]))
        print(f"  {name:26s} {dk:5s} {case.truth:4s} -> {verdict:12s} exit {code}  "
              f"{'right' if right else 'WRONG: ' + why[:110]}", file=sys.stderr, flush=True)
    report(rows, cov, tree, time.time() - t0)
    if args.json:
        Path(args.json).write_text(json.dumps({"tree": tree, "rows": rows, "coverage": [
            dict(quantity=q, held=ok, bowed=b, err_over_U=z, kind=k, lateral_sigmas=lat,
                 case=c) for q, ok, b, z, k, lat, c in cov]},
            indent=1, default=str))
    return 0


def report(rows, cov, tree, secs):
    print(f"\n# bench_verdicts: {len(rows)} scans, checker from {tree} ({secs:.0f} s)\n")
    print("| case | design | set-up | truth | verdict | exit | right |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['case']} | {r['design']} | {', '.join(r['tags'][1:])} | {r['truth']} | "
              f"{r['verdict']} | {r['exit']} | {'yes' if r['right'] else 'NO: ' + r['why'][:90]} |")
    good = [r for r in rows if r["truth"] == "pass"]
    bad = [r for r in rows if r["truth"] == "fail"]
    fp = sum(r["verdict"] == "pass" for r in bad)
    ff = sum(r["verdict"] == "fail" for r in good)
    inc_g = sum(r["verdict"] == "inconclusive" for r in good)
    inc_b = sum(r["verdict"] == "inconclusive" for r in bad)
    other = sum(not r["right"] for r in rows) - fp - ff - inc_g - inc_b
    print(f"\nright {sum(r['right'] for r in rows)} of {len(rows)}; good parts {len(good)}, "
          f"bad parts {len(bad)}; false pass {fp}, false fail {ff}, inconclusive on good "
          f"parts {inc_g}, inconclusive on bad parts {inc_b}, other wrong (defect not "
          f"named, wrong dimple, no verdict) {max(other, 0)}")
    for kind in ("line", "map"):
        sub = [r for r in rows if f"-{kind}-" in r["case"]]
        print(f"  {kind}s: right {sum(r['right'] for r in sub)} of {len(sub)}")
    print("\n| quantity | all: held / measured | % | bowed plates: held / measured | % | "
          "max |err|/U |")
    print("|---|---|---|---|---|---|")
    for q in ("sag", "radius", "position"):
        a = [c for c in cov if c[0] == q]
        b = [c for c in a if c[2]]
        zmax = max((abs(c[3]) for c in a), default=0.0)
        pct = lambda s: f"{100 * sum(c[1] for c in s) / len(s):.1f}" if s else "-"  # noqa: E731
        print(f"| {q} | {sum(c[1] for c in a)} / {len(a)} | {pct(a)} | "
              f"{sum(c[1] for c in b)} / {len(b)} | {pct(b)} | {zmax:.1f} |")
    # the dimples of one scan share its scale error: a scan drawn beyond 2 sigma takes all of
    # them outside a k = 2 interval together, so a few scans swing the fraction
    print("\n| quantity | lines | maps | scans drawn within 2 sigma of scale | beyond | "
          "scans beyond |")
    print("|---|---|---|---|---|---|")
    frac = lambda s: f"{sum(c[1] for c in s)}/{len(s)}" if s else "-"  # noqa: E731
    for q in ("sag", "radius", "position"):
        a = [c for c in cov if c[0] == q]
        out = sorted({c[6] for c in a if abs(c[5]) > 2})
        print(f"| {q} | {frac([c for c in a if c[4] == 'line'])} | "
              f"{frac([c for c in a if c[4] == 'map'])} | "
              f"{frac([c for c in a if abs(c[5]) <= 2])} | "
              f"{frac([c for c in a if abs(c[5]) > 2])} | {len(out)} |")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--tree", default=str(ROOT), help="worktree whose checker is judged")
    p.add_argument("--n", type=int, default=80, help="number of scans (default 80)")
    p.add_argument("--quick", action="store_true", help="24 scans")
    p.add_argument("--seed", type=int, default=18)
    p.add_argument("--lateral-u-pct", type=float, default=cs.LATERAL_SIGMA * 100,
                   help="passed to the check: the scans' lateral scale error is drawn with "
                   "this standard deviation (default %(default)g %%; 0: the checker's own "
                   "default)")
    p.add_argument("--polarity", default="substrate", choices=["substrate", "master"],
                   help="the part scanned: a substrate's dimples or a master's caps")
    p.add_argument("--stratified-scale", action="store_true",
                   help="draw the scans' lateral scale errors stratified (see strata)")
    p.add_argument("--only", nargs="+", help="run only the cases whose name contains one "
                   "of these (the plan, and so every case's scan, stays the same)")
    p.add_argument("--json", help="write the rows and coverage records here")
    p.add_argument("--keep", help="write the scans into this folder (kept)")
    return run(p.parse_args())


if __name__ == "__main__":
    sys.exit(main())
