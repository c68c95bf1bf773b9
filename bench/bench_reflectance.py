"""Scale benchmark of the reflectance film and its simulation on an A4 sheet. Not part of pytest.

Run from the repository root::

    .venv/bin/python bench/bench_reflectance.py                 # A4 at 1200 dpi, 20 frames
    .venv/bin/python bench/bench_reflectance.py --quick         # a 60 x 60 mm sheet
    .venv/bin/python bench/bench_reflectance.py --json bench_reflectance.json

What is timed, in this process, wall clock:

* **film**: ``prepare`` (read the PTM, draw the artwork frame) and
  ``write_reflectance_film``: cell averages onto ~61,000 dimples, 32 x 32 samples each, the
  hex27 dither, Algorithm 1's echo reduction (K = 4), the 1200 dpi raster with the artwork,
  the PDF and the TIFF written. Target: <= 30 s.
* **simulation**: 20 frames of a point light over a 90 deg arc, every dimple traced through
  the film raster. Target: <= 60 s. Also the manifest's three cases (``ideal``,
  ``as_printed``, ``seed_recipe``: supersampled on subsets of 4000 dimples), same target.

Baselines, measured in the same run on a subset and scaled to the whole sheet (per dimple or
per pixel), each written here the straightforward way:

* echo reduction: Algorithm 1 transcribed per dimple in Python (the seed's pseudocode);
* raster: every device pixel on its own, nearest dimple by hexagonal rounding (numpy);
* files: ``numpy.packbits`` of the same raster written raw (the bytes a PDF and a TIFF need
  at least);
* simulation: every dimple traced in a Python loop.

The input is a synthetic reflectance function made here (a Phong-lit relief over a textured
sphere, 1000 x 1414 px, fitted to the PTM biquadratic and written as PTM_FORMAT_LRGB).
Also (unless ``--no-rip``) the film PDF of the 2.3 mm preset ripped at its own 600, 1200 and
2400 dpi by pdftoppm (``-gray -aa no -aaVector no``) and PDFium (pypdfium2, no smoothing),
each against its TIFF: the share of pixels equal ("not installed" where a renderer is
missing). Prints a table, the ratios, the film's CPU time beside its wall clock and one
PASS/FAIL line per target; exits 1 if a target fails.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from registration.mask import MaskOptions
from substrate import preset
from substrate.optics import Film
from substrate.reflectance import (
    ReflectanceOptions,
    arc_lights,
    prepare,
    rms_summary,
    simulate,
    write_ptm,
)
from substrate.reflectance.halftone import echo_model
from substrate.reflectance.output import write_reflectance_film
from substrate.reflectance.sheet import write_film_pdf, write_film_tiff
from substrate.reflectance.simulate import trace, view_vector

FILM_MAX_S = 30.0
SIM_MAX_S = 60.0
A4_MM = (210.0, 297.0)
QUICK_MM = (60.0, 60.0)


def synthetic_ptm(path: Path, w: int = 1000, h: int = 1414) -> Path:
    """A Phong-lit relief over a textured sphere, least-squares fitted, as PTM LRGB."""
    y, x = np.mgrid[0:h, 0:w].astype(float)
    y = h - 1 - y
    r = 0.4 * w
    dx, dy = (x - w / 2) / r, (y - h / 2) / r
    inside = dx * dx + dy * dy < 1
    z = np.where(inside, np.sqrt(np.clip(1 - dx * dx - dy * dy, 0, 1)) * r * 0.3, 0.0)
    z += 3 * np.sin(x / 23.0) * np.cos(y / 31.0)
    gy, gx = np.gradient(z)
    n = np.dstack([-gx, gy, np.ones_like(z)])
    n /= np.linalg.norm(n, axis=2, keepdims=True)
    albedo = np.where(inside, np.where((np.floor(4 * dx) + np.floor(4 * dy)) % 2 == 0, 0.9, 0.5),
                      0.35)
    dirs = []
    for t in (0, 20, 40, 60, 75):
        for k in range(1 if t == 0 else 12):
            a = 2 * math.pi * k / 12
            tt = math.radians(t)
            dirs.append((math.sin(tt) * math.cos(a), math.sin(tt) * math.sin(a), math.cos(tt)))
    dirs = np.array(dirs)
    u, v = dirs[:, 0], dirs[:, 1]
    a = np.stack([u * u, v * v, u * v, u, v, np.ones_like(u)], axis=1)
    pinv = np.linalg.pinv(a)
    coef = np.zeros((h, w, 6))
    for k, l in enumerate(dirs):  # accumulate pinv @ images without holding the stack
        nl = np.clip(n @ l, 0, None)
        refl = 2 * nl[..., None] * n - l
        img = np.clip(0.8 * nl + 0.4 * np.clip(refl[..., 2], 0, None) ** 10 * (nl > 0), 0, 1)
        coef += img[..., None] * pinv[:, k]
    rgb = np.rint(np.dstack([albedo, albedo * 0.8, albedo * 0.6]) * 255).astype(np.uint8)
    return write_ptm(path, "PTM_FORMAT_LRGB", coef * 255, rgb)


def literal_algorithm_1(h: np.ndarray, entry: np.ndarray, echoes: dict, cap: list,
                        iterations: int) -> list:
    """The seed's Algorithm 1 for one dimple, in Python (as the tests transcribe it)."""
    t = [float(x) for x in h]

    def obs(d):
        e = entry[d]
        return t[d] * (t[e] if e >= 0 else 1.0)

    def err(k):
        return sum(abs(h[d] - obs(d)) for d in [k] + echoes[k])

    for _ in range(iterations):
        for k in cap:
            if t[k] == 0 and any(t[d] == 1 for d in echoes[k]):
                before = err(k)
                t[k] = 1.0
                if not err(k) < before:
                    t[k] = 0.0
    return t


def per_pixel_rows(design, fs, job, rows: int) -> float:
    """Seconds for ``rows`` device rows rendered pixel by pixel (nearest dimple by hex
    rounding, then its sample), the straightforward way."""
    from substrate.reflectance.raster import nearest_dimple

    t, dev = job.transform, job.dev
    g = fs.grid
    t0 = time.perf_counter()
    px, py = dev.centres(dev.rows // 2, dev.rows // 2 + rows)
    x, y = np.broadcast_arrays(((px - t.bx) / t.ax)[None, :], ((py - t.by) / t.ay)[:, None])
    m = nearest_dimple(design, x, y)
    mm = np.maximum(m, 0)
    lx = x - design.lattice.centers[mm, 0]
    ly = y - design.lattice.centers[mm, 1]
    col = np.floor((lx + g.diameter_mm / 2) / g.pixel_mm).astype(np.int64)
    row = np.floor((g.diameter_mm / 2 - ly) / g.pixel_mm).astype(np.int64)
    ok = (m >= 0) & (col >= 0) & (col < g.samples) & (row >= 0) & (row < g.samples)
    out = np.zeros(x.shape, np.uint8)
    out[ok] = fs.values[mm[ok], row[ok] * g.samples + col[ok]]
    return time.perf_counter() - t0


def loop_simulation(design, raster, lights, count: int) -> float:
    """Seconds to trace ``count`` dimples for every light, one dimple at a time in Python."""
    c = design.lattice.centers[:count]
    v = view_vector(0.0)
    t0 = time.perf_counter()
    for light in lights:
        for xy in c:
            l = light.towards(xy[None, :])
            ok, enter, leave = trace(design, l, v, Film())
            if ok[0]:
                raster.at_part(xy[None, :] + enter) * raster.at_part(xy[None, :] + leave)
    return time.perf_counter() - t0


def run(args: argparse.Namespace) -> dict:
    work = Path(args.workdir or tempfile.mkdtemp(prefix="bench-refl-"))
    work.mkdir(parents=True, exist_ok=True)
    size = QUICK_MM if args.quick else A4_MM
    design = preset("1.0mm").replace(size_mm=size, name="bench")
    assert len(design.lattice) > 0  # the lattice is built before the clock starts
    res: dict = {"sheet_mm": size, "dimples": design.dimple_count, "dpi": args.dpi,
                 "python": platform.python_version(), "numpy": np.__version__,
                 "cpus": os.cpu_count(), "load_start": os.getloadavg()}
    t0 = time.perf_counter()
    ptm = synthetic_ptm(work / "bench.ptm")
    res["make_ptm_s"] = time.perf_counter() - t0
    opts = ReflectanceOptions(source=ptm, halftone="hex27", echo_iterations=4, dpi=args.dpi)
    out = work / "film"
    out.mkdir(exist_ok=True)
    t0 = time.perf_counter()
    c0 = time.process_time()
    job = prepare(design, opts)
    t1 = time.perf_counter()
    arts, _ = write_reflectance_film(job, out, "bench")
    res["film_s"] = time.perf_counter() - t0
    res["film_cpu_s"] = time.process_time() - c0
    res["prepare_s"] = t1 - t0
    res["film_bytes"] = {a.role: a.path.stat().st_size for a in arts}
    # the stages again, one by one, for the breakdown (not the target)
    t0 = time.perf_counter()
    fs = job.compose()
    t1 = time.perf_counter()
    _, full = job.render(fs)
    t2 = time.perf_counter()
    res.update(compose_s=t1 - t0, render_s=t2 - t1, device_px=[job.dev.cols, job.dev.rows])
    t0 = time.perf_counter()
    write_film_pdf(out / "again.pdf", job.dev, full.tobytes(), fs.bits, {"Title": "b"})
    t1 = time.perf_counter()
    write_film_tiff(out / "again.tif", job.dev, full.tobytes(), fs.bits, "b")
    res.update(pdf_s=t1 - t0, tiff_s=time.perf_counter() - t1)
    fs0 = job.compose(echo_iterations=0)
    res["echo_reduction_s"] = time_echo_reduction(fs0, 4)
    res["discrete_rms"] = [fs.stats["discrete_rms_before"], fs.stats["discrete_rms_after"]]
    # simulation: 20 frames over the arc
    lights = arc_lights(design, args.frames)
    t0 = time.perf_counter()
    sim = simulate(design, full, fs.coefficients, fs.coverage, lights)
    res["simulate_s"] = time.perf_counter() - t0
    s = rms_summary(design, sim)
    res["rms"] = {k: s[k] for k in ("rms_mean", "rms_max", "lowpass_rms_mean", "lowpass_rms_max",
                                    "dimples_compared")}
    # the manifest's three cases: ideal, as printed, the seed's recipe (supersampled subsets)
    from substrate.reflectance.cases import three_cases

    t0 = time.perf_counter()
    cases, _ = three_cases(job, fs, full)
    res["three_cases_s"] = time.perf_counter() - t0
    res["cases"] = {k: [cases[k]["rms_mean_pct"], cases[k]["rms_worst_pct"],
                        cases[k]["dimples_compared"]]
                    for k in ("ideal", "as_printed", "seed_recipe")}
    res["echo_raster"] = {k: v for k, v in arts[0].facts["echo_reduction"].items()
                          if k.startswith("raster")}
    baselines(design, job, fs, fs0, full, lights, res)
    if not args.no_rip:
        res["rip"] = rip_table(work / "rip", ptm)
    res["peak_rss_bytes"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    res["load_end"] = os.getloadavg()
    return res


def baselines(design, job, fs, fs0, full, lights, res) -> None:
    """The straightforward routes, on subsets, scaled to the sheet."""
    grid = fs.grid
    cap = [int(k) for k in np.flatnonzero(grid.inside.ravel())]
    entry = grid.entry_index.ravel()
    model = echo_model(grid)
    echoes = {k: [int(d) for d in model.echoes[k] if d >= 0 and d != k]
              for k in range(grid.flat)}
    on = np.flatnonzero(fs0.coverage > 0.999)
    sub = on[np.linspace(0, len(on) - 1, min(60, len(on))).astype(int)]
    t0 = time.perf_counter()
    for m in sub:
        literal_algorithm_1((fs0.values[m] >= 128).astype(float), entry, echoes, cap, 4)
    per = (time.perf_counter() - t0) / len(sub)
    res["baseline_echo_s"] = per * design.dimple_count
    rows = 128
    res["baseline_raster_s"] = per_pixel_rows(design, fs, job, rows) * job.dev.rows / rows
    packed = full.tobytes()
    raw = Path(tempfile.gettempdir()) / "bench-refl-raw.bin"
    t0 = time.perf_counter()
    for _ in range(2):  # the PDF's image and the TIFF, uncompressed
        np.frombuffer(packed, np.uint8).tofile(raw)
    res["baseline_files_s"] = time.perf_counter() - t0
    raw.unlink()
    count = 300
    res["baseline_simulate_s"] = (loop_simulation(design, full, lights, count)
                                  * design.dimple_count / count)


def _ripped(pdf: Path, dpi: int, renderer: str) -> np.ndarray | None:
    """The PDF rasterised at ``dpi`` without rescaling or anti-aliasing, grey (rows, cols),
    by ``pdftoppm`` or PDFium (pypdfium2); None when that renderer is not installed."""
    import shutil
    import subprocess

    from PIL import Image

    if renderer == "pdftoppm":
        exe = shutil.which("pdftoppm")
        if exe is None:
            return None
        stem = pdf.with_name(f"{pdf.stem}_pdftoppm")
        subprocess.run([exe, "-r", str(dpi), "-gray", "-aa", "no", "-aaVector", "no", "-png",
                        "-singlefile", str(pdf), str(stem)], check=True, capture_output=True)
        with Image.open(f"{stem}.png") as im:
            return np.asarray(im.convert("L"))
    try:
        import pypdfium2 as pdfium
    except ImportError:
        return None
    doc = pdfium.PdfDocument(str(pdf))
    try:
        a = doc[0].render(scale=dpi / 72, grayscale=True, no_smoothpath=True,
                          no_smoothimage=True, no_smoothtext=True).to_numpy()
    finally:
        doc.close()
    return a[..., 0] if a.ndim == 3 else a


def rip_table(work: Path, ptm: Path) -> list[dict]:
    """The film PDF ripped at its own dpi against its TIFF: the 2.3 mm preset (50 x 50 mm),
    hex27, toner side down, printer factors 1.003 x 0.997, at 600, 1200 and 2400 dpi; per
    renderer the share of pixels equal (None: renderer not installed)."""
    from PIL import Image

    design = preset("2.3mm")
    out = []
    for dpi in (600, 1200, 2400):
        folder = work / str(dpi)
        folder.mkdir(parents=True, exist_ok=True)
        job = prepare(design, ReflectanceOptions(source=ptm, halftone="hex27", dpi=dpi),
                      MaskOptions(toner_side="down", scale_x=1.003, scale_y=0.997))
        arts, _ = write_reflectance_film(job, folder, "rip")
        files = {a.role: a.path for a in arts}
        with Image.open(files["reflectance_film_tiff"]) as im:
            tif = np.asarray(im, dtype=bool)
        row = {"dpi": dpi, "px": [int(tif.shape[1]), int(tif.shape[0])]}
        for name in ("pdftoppm", "pdfium"):
            grey = _ripped(files["reflectance_film_pdf"], dpi, name)
            row[name] = (None if grey is None else
                         float(np.mean((grey >= 128) == tif)) if grey.shape == tif.shape else
                         f"bitmap {grey.shape[1]} x {grey.shape[0]}, TIFF {tif.shape[1]} x "
                         f"{tif.shape[0]}")
        out.append(row)
    return out


def time_echo_reduction(fs0, iterations: int) -> float:
    """Seconds of Algorithm 1 alone on the first-stage films of every dimple, in the chunks
    ``compose_film`` uses."""
    from substrate.reflectance.compose import CHUNK_DIMPLES
    from substrate.reflectance.halftone import reduce_echo_binary

    total = 0.0
    for a in range(0, len(fs0.values), CHUNK_DIMPLES):
        h = (fs0.values[a:a + CHUNK_DIMPLES] >= 128).T.copy()
        t0 = time.perf_counter()
        reduce_echo_binary(h.copy(), h, fs0.model, iterations)
        total += time.perf_counter() - t0
    return total


def report(res: dict) -> int:
    print(f"reflectance film benchmark: {res['sheet_mm'][0]:g} x {res['sheet_mm'][1]:g} mm, "
          f"{res['dimples']:,} dimples of 1.0 mm, 32 x 32 samples, hex27 + echo reduction K=4, "
          f"{res['dpi']} dpi ({res['device_px'][0]:,} x {res['device_px'][1]:,} px)")
    print(f"python {res['python']}, numpy {res['numpy']}, {res['cpus']} cpus; load average "
          f"{' '.join(f'{x:.2f}' for x in res['load_start'])} at start")
    rows = [
        ("film: read + halftone + echo + raster + PDF + TIFF", res["film_s"], None),
        ("  of which: cell averages + dither + echo reduction", res["compose_s"], None),
        ("  of which: echo reduction (Algorithm 1, K=4)", res["echo_reduction_s"],
         res["baseline_echo_s"]),
        ("  of which: raster at device resolution + artwork", res["render_s"],
         res["baseline_raster_s"]),
        ("  of which: PDF (Flate) + TIFF (group 4) writes", res["pdf_s"] + res["tiff_s"], None),
        ("simulation: 20 frames, every dimple", res["simulate_s"], res["baseline_simulate_s"]),
        ("simulation: ideal + as printed + seed recipe, 20 frames", res["three_cases_s"], None),
    ]
    print(f"\n{'step':54s} {'ours s':>9s} {'baseline s':>11s} {'ratio':>8s}")
    for name, ours, base in rows:
        b = f"{base:11.2f}" if base is not None else f"{'':11s}"
        r = f"{base / ours:7.1f}x" if base else ""
        print(f"{name:54s} {ours:9.2f} {b} {r:>8s}")
    files = res["pdf_s"] + res["tiff_s"]
    print(f"the packed raster written raw twice (numpy, no compression): "
          f"{res['baseline_files_s']:.3f} s, so the two files take "
          f"{files / max(res['baseline_files_s'], 1e-9):.1f}x a raw write")
    print("files: " + ", ".join(f"{k} {v / 1e6:.1f} MB" for k, v in res["film_bytes"].items()))
    r = res["rms"]
    print(f"simulation RMS (hex27 + echo reduction): per dimple mean {100 * r['rms_mean']:.1f} % "
          f"(binary dots), over 27-dimple periods mean {100 * r['lowpass_rms_mean']:.2f} %, "
          f"worst {100 * r['lowpass_rms_max']:.2f} % ({r['dimples_compared']:,} dimples)")
    print(f"discrete echo model RMS before / after echo reduction: "
          f"{100 * res['discrete_rms'][0]:.2f} % / {100 * res['discrete_rms'][1]:.2f} %")
    print(f"echo figures through the {res['dpi']} dpi raster: "
          f"{100 * res['echo_raster']['raster_rms_before']:.2f} % / "
          f"{100 * res['echo_raster']['raster_rms_after']:.2f} % "
          f"({res['echo_raster']['raster_dimples']:,} dimples)")
    for k, (mean, worst, n) in res["cases"].items():
        print(f"simulation {k:12s}: RMS mean {mean:.2f} %, worst frame {worst:.2f} % "
              f"({n:,} dimples)")
    print(f"film CPU time (this process): {res['film_cpu_s']:.2f} s of its "
          f"{res['film_s']:.2f} s wall clock")
    if res.get("rip"):
        print("film PDF ripped at its own dpi against its TIFF (2.3 mm preset, 50 x 50 mm, "
              "hex27), pixels equal:")
        for r in res["rip"]:
            cells = [f"{k} " + (f"{100 * v:.3f} %" if isinstance(v, float) else
                                "not installed" if v is None else v)
                     for k, v in r.items() if k in ("pdftoppm", "pdfium")]
            print(f"  {r['dpi']:5d} dpi ({r['px'][0]} x {r['px'][1]} px): " + ", ".join(cells))
    print(f"peak RSS {res['peak_rss_bytes'] / 1e9:.2f} GB; load average "
          f"{' '.join(f'{x:.2f}' for x in res['load_end'])} at end\n")
    full = tuple(res["sheet_mm"]) == A4_MM
    fails = 0
    for name, value, limit in (("A4 film halftoned with echo reduction, PDF + TIFF, s",
                                res["film_s"], FILM_MAX_S),
                               ("20 simulated frames over the A4 field, s", res["simulate_s"],
                                SIM_MAX_S),
                               ("the three simulated cases, 20 frames each, s",
                                res["three_cases_s"], SIM_MAX_S)):
        status = ("PASS" if value <= limit else "FAIL") if full else "SKIP"
        fails += status == "FAIL"
        print(f"{status}  {name}: {value:.2f} s (target <= {limit:g} s)")
    return 1 if fails else 0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="a 60 x 60 mm sheet (targets SKIP)")
    p.add_argument("--dpi", type=int, default=1200)
    p.add_argument("--frames", type=int, default=20)
    p.add_argument("--json", type=Path, help="write every number as JSON")
    p.add_argument("--workdir", type=Path, help="where the files go (default: a temp folder)")
    p.add_argument("--no-rip", action="store_true",
                   help="skip ripping the film PDF with pdftoppm and PDFium")
    args = p.parse_args()
    res = run(args)
    code = report(res)
    if args.json:
        args.json.write_text(json.dumps(res, indent=1) + "\n")
    return code


if __name__ == "__main__":
    sys.exit(main())
