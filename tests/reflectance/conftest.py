"""Shared by the reflectance tests: independent generators of reflectance data (a Lambertian
and a Phong-lit relief, a textured sphere as in the seed's Fig. 9), a least-squares PTM fit
written here with ``numpy.linalg.lstsq``, a PTM file writer written here byte by byte (and one
of the compressed formats, JPEG or JPEG-LS planes with prediction and side information), a
small design (the PDF renderer is the root conftest's ``render``)."""

import math
import struct

import numpy as np
import pytest

from substrate import Design


def _relief(h: int, w: int):
    """Unit normals (h, w, 3) of a relief of Gaussian bumps and a ridge, image axes (x right,
    y up, row 0 at the top), and an albedo in [0.35, 0.95]."""
    y, x = np.mgrid[0:h, 0:w].astype(float)
    y = (h - 1 - y)  # y up
    z = 6.0 * np.exp(-((x - 0.35 * w) ** 2 + (y - 0.55 * h) ** 2) / (0.02 * w * w))
    z += 4.0 * np.exp(-((x - 0.7 * w) ** 2 + (y - 0.3 * h) ** 2) / (0.01 * w * w))
    z += 2.0 * np.sin(2 * math.pi * x / (0.5 * w)) * np.exp(-((y - 0.8 * h) / (0.08 * h)) ** 2)
    gy, gx = np.gradient(z)
    gy = -gy  # rows run down, y runs up
    n = np.dstack([-gx, -gy, np.ones_like(z)])
    n /= np.linalg.norm(n, axis=2, keepdims=True)
    albedo = 0.65 + 0.3 * np.cos(2 * math.pi * x / w) * np.cos(2 * math.pi * y / h)
    return n, albedo


def _sphere(h: int, w: int):
    """A textured sphere (seed Fig. 9): normals of a sphere filling the image's short side,
    a checker texture as the albedo, background facing up with albedo 0.2."""
    y, x = np.mgrid[0:h, 0:w].astype(float)
    r = 0.45 * min(h, w)
    dx, dy = (x - (w - 1) / 2) / r, ((h - 1) / 2 - y) / r
    inside = dx * dx + dy * dy < 1
    nz = np.sqrt(np.clip(1 - dx * dx - dy * dy, 0, 1))
    n = np.where(inside[..., None], np.dstack([dx, dy, nz]), np.array([0.0, 0.0, 1.0]))
    checker = ((np.floor(4 * dx) + np.floor(4 * dy)) % 2 == 0)
    albedo = np.where(inside, np.where(checker, 0.9, 0.45), 0.2)
    return n, albedo


def _light_dirs(rings=(15, 35, 55, 70), per_ring=12):
    """A capture dome: unit light vectors on rings of polar angle (deg), plus the zenith."""
    out = [(0.0, 0.0, 1.0)]
    for i, t in enumerate(rings):
        t = math.radians(t)
        for k in range(per_ring):
            a = 2 * math.pi * (k + 0.5 * (i % 2)) / per_ring
            out.append((math.sin(t) * math.cos(a), math.sin(t) * math.sin(a), math.cos(t)))
    return np.array(out)


def _lambert(n, albedo, dirs):
    """Images (K, h, w): albedo * max(0, n . l)."""
    return albedo[None] * np.clip(np.einsum("hwc,kc->khw", n, dirs), 0, None)


def _phong(n, albedo, dirs, ks=0.35, power=12):
    """Lambert plus a Phong lobe for a viewer on the z axis."""
    v = np.array([0.0, 0.0, 1.0])
    nl = np.einsum("hwc,kc->khw", n, dirs)
    r = 2 * nl[..., None] * n[None] - dirs[:, None, None, :]
    spec = np.clip(np.einsum("khwc,c->khw", r, v), 0, None) ** power
    return np.clip(albedo[None] * np.clip(nl, 0, None) * 0.75 + ks * spec * (nl > 0), 0, 1)


def _lstsq_fit(images, dirs):
    """PTM coefficients (h, w, 6) by least squares, written out here: columns u^2, v^2, uv,
    u, v, 1 of the normalised light's x and y."""
    u, v = dirs[:, 0], dirs[:, 1]
    a = np.stack([u * u, v * v, u * v, u, v, np.ones_like(u)], axis=1)
    k, h, w = images.shape
    sol, *_ = np.linalg.lstsq(a, images.reshape(k, -1), rcond=None)
    return sol.T.reshape(h, w, 6)


def _ptm_file(fmt, planes, scale, bias, rgb=None, one_line_size=False):
    """A PTM 1.2 file, byte by byte: ``planes`` is a list of (h, w, 6) uint8 coefficient
    blocks with row 0 at the top (written bottom row first); ``rgb`` (h, w, 3) uint8."""
    h, w = planes[0].shape[:2]
    size = f"{w} {h}\n" if one_line_size else f"{w}\n{h}\n"
    head = f"PTM_1.2\n{fmt}\n{size}" + " ".join(repr(float(s)) for s in scale) + "\n"
    head += " ".join(str(int(b)) for b in bias) + "\n"
    body = b""
    for p in planes:
        for row in range(h - 1, -1, -1):
            body += bytes(np.asarray(p[row], np.uint8).ravel().tolist())
    if rgb is not None:
        for row in range(h - 1, -1, -1):
            body += bytes(np.asarray(rgb[row], np.uint8).ravel().tolist())
    return head.encode("ascii") + body


def _compressed_ptm(fmt, planes, scale, bias, reference, transform, fixes, encode,
                    parameter=100):
    """A JPEG or JPEG-LS PTM: ``planes`` (P, h, w) uint8 target bytes, row 0 the image's top;
    plane p is stored as the residual against ``reference[p]`` (inverted when
    ``transform[p]``), in file order (bottom row first), coded by ``encode`` (a (h, w) uint8
    array -> bytes); ``fixes`` {p: [(file index, byte)]} go in the side information;
    ``parameter`` is the compression parameter line (JPEG quality, JPEG-LS NEAR)."""
    p_count, h, w = planes.shape
    order = list(range(p_count))[::-1]  # decode the last plane first: references must follow
    ref = list(reference)
    streams, side = [], []
    for p in range(p_count):
        target = planes[p][::-1].astype(int)  # file order
        if ref[p] >= 0:
            r = planes[ref[p]][::-1].astype(int)
            target = (target - (255 - r if transform[p] else r) + 128) % 256
        streams.append(encode(target.astype(np.uint8)))
        side.append(b"".join(struct.pack(">IB", i, v) for i, v in fixes.get(p, [])))
    lines = ["PTM_1.2", fmt, str(w), str(h), " ".join(repr(float(s)) for s in scale),
             " ".join(str(b) for b in bias), str(parameter), " ".join(map(str, transform)),
             " ".join(["0"] * p_count), " ".join(["0"] * p_count), " ".join(map(str, order)),
             " ".join(map(str, ref)), " ".join(str(len(s)) for s in streams),
             " ".join(str(len(s)) for s in side)]
    body = b"".join(a + b for a, b in zip(streams, side, strict=True))
    return ("\n".join(lines) + "\n").encode() + body


def _smooth_planes(count, h, w, seed):
    """``count`` smooth (h, w) uint8 planes in 20..235, each different."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:h, 0:w] / max(h, w)
    out = []
    for _ in range(count):
        a, b, c = rng.uniform(40, 90, 3)
        out.append(128 + a * np.sin(3 * x + c) * np.cos(2 * y) + b * (y - 0.5))
    return np.clip(np.rint(out), 20, 235).astype(np.uint8)


def _small(**kw) -> Design:
    """The seed's 1.0 mm dimples on a small plate (a few hundred dimples)."""
    fields = dict(name="refl", dimple_diameter_mm=1.0, subtended_angle_deg=70.0, pitch_mm=1.05,
                  size_mm=(24.0, 22.0), margin_mm=4.0, base_thickness_mm=2.0)
    fields.update(kw)
    return Design(**fields)


def _flash_run(design, source, rule):
    """(per frame over the arc (12), the most any dimple shows above its own target; the
    simulation): grey film with echo compensation (K = 4), with the flash rule or without."""
    from substrate.reflectance import ReflectanceOptions, arc_lights, prepare, simulate
    from substrate.reflectance.compose import compose_film
    from substrate.reflectance.flash import MARGIN_PX

    job = prepare(design, ReflectanceOptions(source=source, halftone="grayscale"))
    fs = compose_film(design, job.rmap, halftone="grayscale", echo_iterations=4,
                      reach_margin_mm=MARGIN_PX * 25.4 / 1200, flash_rule=rule)
    sim = simulate(design, job.render(fs)[1], fs.coefficients, fs.coverage,
                   arc_lights(design, 12))
    u = sim.used
    return (sim.values[:, u] - sim.target[:, u]).max(axis=1), sim


@pytest.fixture(scope="session")
def gen():
    """The generators: relief, sphere, light_dirs, lambert, phong, lstsq_fit, ptm_file,
    compressed_ptm, smooth_planes, small (a design); flash_run (a film's excess over its
    targets, see _flash_run)."""
    class G:
        relief = staticmethod(_relief)
        sphere = staticmethod(_sphere)
        light_dirs = staticmethod(_light_dirs)
        lambert = staticmethod(_lambert)
        phong = staticmethod(_phong)
        lstsq_fit = staticmethod(_lstsq_fit)
        ptm_file = staticmethod(_ptm_file)
        compressed_ptm = staticmethod(_compressed_ptm)
        smooth_planes = staticmethod(_smooth_planes)
        small = staticmethod(_small)
        flash_run = staticmethod(_flash_run)

    return G


@pytest.fixture(scope="session")
def relief_ptm(tmp_path_factory):
    """A Lambertian relief (96 x 72 px), fitted here and written as PTM_FORMAT_LUM by the
    package's writer; returns (path, fitted coefficients in [0, 1] units)."""
    from substrate.reflectance import write_ptm

    n, albedo = _relief(72, 96)
    dirs = _light_dirs()
    coef = _lstsq_fit(_lambert(n, albedo, dirs), dirs)
    path = tmp_path_factory.mktemp("ptm") / "relief.ptm"
    write_ptm(path, "PTM_FORMAT_LUM", coef * 255)
    return path, coef


@pytest.fixture(scope="session")
def phong_ptm(tmp_path_factory):
    """A Phong-lit relief (96 x 72 px), fitted here, written as PTM_FORMAT_LUM: sharper
    changes over the lighting directions than the Lambertian one."""
    from substrate.reflectance import write_ptm

    n, albedo = _relief(72, 96)
    dirs = _light_dirs()
    coef = _lstsq_fit(_phong(n, albedo, dirs, ks=0.6, power=6), dirs)
    path = tmp_path_factory.mktemp("ptm") / "phong.ptm"
    write_ptm(path, "PTM_FORMAT_LUM", coef * 255)
    return path, coef


def _shadowed(h: int, w: int, dirs, relief_height: float = 10.0):
    """Images (K, h, w) of a relief with cast shadows, ray-marched here: a raised square
    block and a ridge on a Lambertian ground; a pixel is black (0) where the height field
    hides the light. Heights in pixel units."""
    y, x = np.mgrid[0:h, 0:w].astype(float)
    z = np.where((abs(x - 0.35 * w) < 0.12 * w) & (abs(y - 0.5 * h) < 0.15 * h), relief_height,
                 0.0)
    z += 0.6 * relief_height * np.exp(-((x - 0.72 * w) / (0.05 * w)) ** 2)
    gy, gx = np.gradient(z)
    n = np.dstack([-gx, gy, np.ones_like(z)])  # rows run down: image y = -row
    n /= np.linalg.norm(n, axis=2, keepdims=True)
    albedo = 0.8 + 0.15 * np.cos(2 * math.pi * x / w)
    out = []
    for d in np.asarray(dirs, float):
        lam = albedo * np.clip(n @ d, 0, None)
        hxy = math.hypot(d[0], d[1])
        lit = np.ones_like(z, bool)
        if hxy > 1e-9:
            sx, sy = d[0] / hxy, -d[1] / hxy  # pixel step towards the light (rows down)
            rise = d[2] / hxy
            for k in range(1, int(2 * relief_height / max(rise, 0.05)) + 2):
                xx = np.clip(np.rint(x + k * sx).astype(int), 0, w - 1)
                yy = np.clip(np.rint(y + k * sy).astype(int), 0, h - 1)
                lit &= z[yy, xx] <= z + k * rise
        out.append(lam * lit)
    return np.array(out)


@pytest.fixture(scope="session")
def shadow_ptm(tmp_path_factory):
    """A capture with black cast shadows (a block and a ridge, 96 x 72 px, 49 lights),
    fitted here and written as PTM_FORMAT_LUM."""
    from substrate.reflectance import write_ptm

    dirs = _light_dirs()
    coef = _lstsq_fit(_shadowed(72, 96, dirs), dirs)
    path = tmp_path_factory.mktemp("ptm") / "shadow.ptm"
    write_ptm(path, "PTM_FORMAT_LUM", coef * 255)
    return path, coef
