"""The simulation: rays meet the cap where Eq. 6 says, a clear film shows every dimple at
full brightness, ink blocks both crossings (the echo), an ideal grayscale film reproduces the
reflectance function within the error stated in the README, and the report compares every
film kind beside the seed's figures."""

import json
import math

import numpy as np
import pytest

from substrate import preset
from substrate.cli import main
from substrate.optics import Film
from substrate.reflectance import (
    ReflectanceOptions,
    arc_lights,
    prepare,
    rms_summary,
    simulate,
)
from substrate.reflectance.simulate import Light, trace, trace_dimple, view_vector

#: the README's statement for the flash-free grayscale film with echo compensation (1200 dpi,
#: ink at the rim plane, normal view; docs/film.md): RMS at most 5.5 % of full scale on average
#: over the arc and 7 % in any frame (measured 4.6 % and 5.9 % on a Phong relief)
GREY_MEAN_RMS, GREY_MAX_RMS = 0.055, 0.07


@pytest.mark.parametrize("polar_deg", [0.0, 12.0, 35.0, 52.0, 69.0])
def test_the_reflecting_point_is_where_eq_6_puts_it(polar_deg, analytic_cap):
    d = preset("1.0mm")
    R, _, _ = analytic_cap(1.0, 70.0)
    az = np.radians([0, 40, 135, 250])
    t = math.radians(polar_deg)
    l = np.stack([np.sin(t) * np.cos(az), np.sin(t) * np.sin(az), np.full(4, np.cos(t))], axis=1)
    ok, enter, leave = trace(d, l, view_vector(0), Film())
    assert ok.all()
    rho = np.hypot(leave[:, 0], leave[:, 1])
    assert rho == pytest.approx(R * math.sin(t / 2), abs=1e-12)  # polar = 2 asin(rho / R)
    if polar_deg > 0:  # on the far side of the axis
        assert np.allclose(leave / rho[:, None], -l[:, :2] / math.sin(t), atol=1e-9)
        assert np.all(np.hypot(enter[:, 0], enter[:, 1]) < rho)  # the light enters nearer the axis
    ok, _, _ = trace(d, np.array([[math.sin(math.radians(71)), 0, math.cos(math.radians(71))]]),
                     view_vector(0), Film())
    assert not ok.any()  # beyond the 140 deg cone


class _Film:
    """A film raster stand-in: transmittance from a function of part positions."""

    def __init__(self, f):
        self.f = f

    def at_part(self, xy):
        return self.f(np.asarray(xy))


def test_clear_dark_and_echo_films():
    d = preset("1.0mm").replace(size_mm=(20.0, 20.0))
    c = d.lattice.centers
    coef = np.zeros((len(c), 6))
    coef[:, 5] = 0.5
    lights = arc_lights(d, 7, distance_mm=None)
    clear = simulate(d, _Film(lambda xy: np.ones(len(xy))), coef, np.ones(len(c)), lights)
    assert np.all(clear.values == 1.0) and np.all(clear.target == 0.5)
    dark = simulate(d, _Film(lambda xy: np.zeros(len(xy))), coef, np.ones(len(c)), lights)
    assert np.all(dark.values == 0.0)

    # clear only in a ring over the cap points that answer 40 deg light: the light leaves
    # through the ring but enters nearer the axis, where the ink blocks it (the echo)
    R = d.cap.radius_mm
    r40 = R * math.sin(math.radians(20))

    def ring(xy):
        m = np.argmin(np.hypot(*(xy[:, None, :] - c[None]).transpose(2, 0, 1)), axis=1)
        rho = np.hypot(*(xy - c[m]).T)
        return (np.abs(rho - r40) < 0.03).astype(float)

    lit = [Light("40", direction=(math.sin(math.radians(40)), 0, math.cos(math.radians(40))))]
    s = simulate(d, _Film(ring), coef, np.ones(len(c)), lit)
    assert np.all(s.values == 0.0)
    both = lambda xy: np.maximum(ring(xy), (np.hypot(*(xy - c[np.argmin(np.hypot(  # noqa: E731
        *(xy[:, None, :] - c[None]).transpose(2, 0, 1)), axis=1)]).T) < r40).astype(float))
    s = simulate(d, _Film(both), coef, np.ones(len(c)), lit)
    assert np.all(s.values == 1.0)


def test_a_point_light_is_seen_from_each_dimple_s_own_direction():
    d = preset("1.0mm").replace(size_mm=(30.0, 30.0))
    light = Light("p", position_mm=(0.0, 15.0, 100.0))
    c = d.lattice.centers
    l = light.towards(c)
    want = np.c_[0 - c[:, 0], 15 - c[:, 1], np.full(len(c), 100.0)]
    assert np.allclose(l, want / np.linalg.norm(want, axis=1, keepdims=True), atol=1e-15)
    arc = arc_lights(d, 5, arc_deg=90, distance_mm=500)
    p = np.array([x.position_mm for x in arc])
    assert np.hypot(p[:, 0] - 15, p[:, 2]) == pytest.approx(500)
    assert math.degrees(math.atan2(p[0, 0] - 15, p[0, 2])) == pytest.approx(-45)


def test_oblique_view_moves_the_reflecting_point_as_eq_7_says():
    d = preset("1.0mm")
    v = view_vector(10.0)
    assert v == pytest.approx([0, math.sin(math.radians(10)), math.cos(math.radians(10))])
    l = np.array([[0.0, 0.0, 1.0]])
    ok, enter, leave = trace(d, l, v, Film())
    n = (l[0] + v) / np.linalg.norm(l[0] + v)
    s = np.array([0, 0, d.cap.center_offset_mm]) - d.cap.radius_mm * n
    assert ok.all() and enter[0] == pytest.approx(s[:2])  # normal light: enters straight down
    assert leave[0, 1] - s[1] == pytest.approx(-s[2] * math.tan(math.radians(10)))


@pytest.fixture(scope="module")
def grey_runs(phong_ptm):
    """The ideal grayscale film (and one without echo reduction) of the Phong relief on the
    1.0 mm preset at 1200 dpi, simulated over a 9-frame 90 deg arc."""
    d = preset("1.0mm").replace(size_mm=(40.0, 36.0))
    out = {}
    for k in (0, 6):
        job = prepare(d, ReflectanceOptions(source=phong_ptm[0], halftone="grayscale",
                                            echo_iterations=k))
        fs = job.compose()
        raster = job.render(fs)[1]
        sim = simulate(d, raster, fs.coefficients, fs.coverage, arc_lights(d, 9))
        out[k] = (fs, sim, rms_summary(d, sim))
    return d, out


@pytest.mark.slow
def test_ideal_grayscale_film_reproduces_the_function(grey_runs):
    d, runs = grey_runs
    _, sim, s = runs[6]
    assert s["dimples_compared"] > 600
    assert s["rms_max"] <= GREY_MAX_RMS and s["rms_mean"] <= GREY_MEAN_RMS, s["rms_per_frame"]
    # the echo, left alone, darkens it far beyond that: the check can fail
    assert runs[0][2]["rms_mean"] > 2.5 * s["rms_mean"]
    # the summary's numbers are the RMS written out here
    u = sim.used
    per = np.sqrt(np.mean((sim.values[:, u] - sim.target[:, u]) ** 2, axis=1))
    assert s["rms_per_frame"] == pytest.approx(per.tolist(), rel=1e-12)
    assert s["rms_mean"] == pytest.approx(per.mean()) and s["rms_max"] == pytest.approx(per.max())


@pytest.mark.slow
def test_no_flashes_on_a_capture_with_shadows(gen, shadow_ptm):
    """In no frame does the compensation make a dimple brighter than its own target by more
    than one film step (1/255), on a capture with black cast shadows; without the rule it
    does (the check can fail), at a lower RMS: the price of the rule."""
    d = gen.small(size_mm=(30.0, 24.0))
    over, sim = gen.flash_run(d, shadow_ptm[0], True)
    s = rms_summary(d, sim)
    assert over.max() <= 1 / 255 + 1e-9, over
    free, sim_free = gen.flash_run(d, shadow_ptm[0], False)
    s_free = rms_summary(d, sim_free)
    assert free.max() > 5 / 255 and (free > 1 / 255).sum() >= 6
    assert s["rms_mean"] < 0.06 and s_free["rms_mean"] < s["rms_mean"]


@pytest.mark.slow
def test_one_dimple_map_matches_the_sheet_simulation(grey_runs):
    """Seed Fig. 10: the dimple under each of its own sample directions, its film at sample
    resolution; the reduced film reproduces that dimple's function closely."""
    d, runs = grey_runs
    fs = runs[6][0]
    m = int(np.flatnonzero(fs.coverage > 0.999)[len(fs.coverage) // 3])
    tgt, sim = trace_dimple(d, fs.grid, fs.values[m] / 255, fs.coefficients[m])
    on = np.isfinite(tgt)
    assert on.sum() == fs.grid.inside.sum()
    assert np.sqrt(np.nanmean((sim - tgt) ** 2)) < GREY_MAX_RMS


@pytest.mark.slow
def test_cli_simulation_report_and_pictures(tmp_path, phong_ptm):
    design = tmp_path / "d.json"
    preset("2.3mm").replace(size_mm=(40.0, 40.0)).save(design)
    out = tmp_path / "o"
    assert main(["mask", "--design", str(design), "--reflectance", str(phong_ptm[0]),
                 "--simulate", "--frames", "5", "--dpi", "600", "--out", str(out)]) == 0
    man = json.loads((out / "manifest.json").read_text())
    for role in ("reflectance_simulation_json", "reflectance_frames_png",
                 "reflectance_dimple_png", "reflectance_frames_gif"):
        assert (out / man["artifacts"][role]["path"]).stat().st_size > 1000
    from PIL import Image

    with Image.open(out / man["artifacts"]["reflectance_frames_gif"]["path"]) as im:
        assert im.format == "GIF" and im.n_frames == 5 and im.info.get("loop") == 0
        first = np.asarray(im.convert("L"))
        im.seek(4)
        assert not np.array_equal(first, np.asarray(im.convert("L")))  # the light moves
    sim = man["reflectance"]["simulation"]
    for case in ("ideal", "as_printed", "seed_recipe"):
        assert 0 < sim[case]["rms_mean_pct"] <= sim[case]["rms_worst_pct"] < 100
    assert sim["seed_recipe"]["conditions"]["supersamples"] == 100
    assert sim["as_printed"]["conditions"]["dot_gain_um"] == 20.0
    assert (sim["seed_paper"]["rms_mean_pct"], sim["seed_paper"]["rms_worst_pct"]) == (5.0, 6.3)
    rep = json.loads((out / man["artifacts"]["reflectance_simulation_json"]["path"]).read_text())
    assert rep["seed"] == {"fig12_overlay_rms": 0.032, "fig13_arc_mean_rms": 0.050,
                           "fig13_arc_max_rms": 0.063}
    kinds = {(r["halftone"], r["echo_iterations"], r["scene"]) for r in rep["rows"]}
    for h in ("threshold", "hex27", "grayscale"):
        for k in (0, 4):
            assert {(h, k, "arc, normal view"), (h, k, "arc, view tilted 10 deg")} <= kinds
    assert all(len(r["rms_per_frame"]) == 5 for r in rep["rows"])


@pytest.mark.slow
def test_capture_directions_are_simulated_for_an_lp_stack(tmp_path, gen):
    """An .lp capture: the report adds a scene lit from the capture's own light vectors."""
    from PIL import Image

    from substrate.reflectance.report import simulation_table

    n, albedo = gen.sphere(40, 40)
    dirs = gen.light_dirs(rings=(25, 50), per_ring=6)
    lines = []
    for i, img in enumerate(gen.lambert(n, albedo, dirs)):
        Image.fromarray(np.rint(np.clip(img, 0, 1) * 255).astype(np.uint8)).save(
            tmp_path / f"c{i}.png")
        lines.append(f"c{i}.png {dirs[i][0]:.9f} {dirs[i][1]:.9f} {dirs[i][2]:.9f}")
    (tmp_path / "cap.lp").write_text("\n".join(lines) + "\n")
    d = preset("2.3mm").replace(size_mm=(40.0, 40.0))
    job = prepare(d, ReflectanceOptions(source=tmp_path / "cap.lp", halftone="grayscale",
                                        dpi=600, frames=3))
    rows, kept = simulation_table(job)
    cap = [r for r in rows if r["scene"] == "capture directions, normal view"]
    assert len(cap) == 6 and all(len(r["frames"]) == len(dirs) for r in cap)
    grey = {r["echo_iterations"]: r["rms_mean"] for r in cap if r["halftone"] == "grayscale"}
    assert grey[4] < grey[0]
    assert "capture directions, normal view" in kept
