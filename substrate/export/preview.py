"""PNG previews of the part, rendered off screen with pyvista (VTK) from the analytic surface.

The surface is sampled from :func:`substrate.model.surface.file_height` on a regular grid (a
small mesh made here, never the multi-hundred-megabyte STL), with the fiducial relief of the
height map, and drawn without vertical exaggeration: what the picture shows is the part's
true shape. The view is a parallel projection from the front (-y), so lengths along x have
one scale everywhere in the picture and the scale bar is exact along x. The key light comes
from the upper left of the picture, where a viewer expects light: a convex cap is bright on
its upper-left flank (it reads convex), a dimple on its lower-right one. The rendering is
framed (matplotlib) with its title, polarity, height exaggeration, lighting, a scale bar and
the fiducials labelled where they are. A plate that is not a rectangle is drawn to its
outline (round, flat, notch, polygon): the surface off the plate is left out, the side wall
follows the outline and the outline's top edge is drawn dark.

Off screen needs no display: VTK renders through EGL (Mesa's software rasteriser is
enough). :data:`VTK_WINDOW_ENV` is set to ``vtkEGLRenderWindow`` when unset or empty, which
skips VTK's attempt to open an X display.
"""

from __future__ import annotations

import contextlib
import io
import logging
import math
import os
import signal
import threading
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ExportError
from ..io import atomic_write_bytes
from ..model.design import Design
from ..model.polarity import Polarity
from ..model.surface import file_height
from ..version import __version__
from .heightmap import paint_relief, relief_features
from .sampling import plate_mask, region_centre

log = logging.getLogger(__name__)

__all__ = ["render_sheet", "render_closeup", "render_view", "closeup_side_mm", "VTK_WINDOW_ENV"]

VTK_WINDOW_ENV = "VTK_DEFAULT_OPENGL_WINDOW"
#: window size of both previews (px)
WINDOW_PX = (1600, 1200)
#: samples per pitch along the longer plate side for the whole-sheet view, and their bounds
#: (a plate of many hundreds of pitches is drawn coarser than its caps: a picture only)
SHEET_SAMPLES_PER_PITCH = 24
SHEET_SAMPLES = (200, 1000)
#: the close-up shows a square at least this many pitches wide around the dimple nearest the
#: centre, its side rounded up to 1, 2 or 5 times a power of ten (mm)
CLOSEUP_PITCHES = 4.0
#: samples along the close-up's side (about 7 um apart for 1.0 mm caps)
CLOSEUP_SAMPLES = 600
#: metal-like colour of a nickel master or a metalized substrate
SURFACE_RGB = (0.78, 0.79, 0.80)
BACKGROUND_RGB = (1.0, 1.0, 1.0)
#: share of the window the part's projected bounding box fills
FILL = 0.94
#: the framed picture: a text band above the rendering (px)
BAND_PX = 150
#: key light from the picture's upper left (world: -x, far side +y, above), and a fill light
KEY_LIGHT = (-1.0, 1.6, 2.2)
FILL_LIGHT = (1.5, -1.0, 1.0)


#: the library each VTK off-screen window class loads when it first renders
_WINDOW_LIBRARY = {"vtkEGLRenderWindow": "EGL", "vtkOSOpenGLRenderWindow": "OSMesa",
                   "vtkXOpenGLRenderWindow": "GL"}
_NO_GL = ("previews need an OpenGL library VTK can reach without a display: EGL with Mesa "
          "(Debian/Ubuntu: apt-get install libegl1 libgl1-mesa-dri) or OSMesa")


def _pyvista():
    if not os.environ.get(VTK_WINDOW_ENV):  # an empty value breaks VTK's window factory
        os.environ[VTK_WINDOW_ENV] = "vtkEGLRenderWindow"
    import pyvista as pv

    pv.OFF_SCREEN = True
    _check_window()
    return pv


def _check_window() -> None:
    """Refuse, with a message, where VTK would crash at the first render: its window factory
    falls back to a class whose library is missing, and the render then segfaults."""
    import ctypes.util

    import vtkmodules.vtkRenderingOpenGL2  # noqa: F401 (registers the OpenGL window classes)
    from vtkmodules.vtkRenderingCore import vtkRenderWindow

    kind = vtkRenderWindow().GetClassName()
    lib = _WINDOW_LIBRARY.get(kind)
    if lib is not None and ctypes.util.find_library(lib) is None:
        raise ExportError(f"{_NO_GL}; VTK chose {kind} but lib{lib} is not installed")
    if kind == "vtkXOpenGLRenderWindow" and not os.environ.get("DISPLAY"):
        raise ExportError(f"{_NO_GL}; VTK chose an X window and there is no DISPLAY")


def _surface_grid(pv, design: Design, x0, x1, y0, y1, n_long: int, polarity: Polarity, z_bottom):
    """The top surface over a rectangle (about n_long samples on its longer side), with the
    fiducial relief, and the block's four sides down to z_bottom, as StructuredGrids."""
    w, h = x1 - x0, y1 - y0
    step = max(w, h) / n_long
    nx, ny = max(2, round(w / step) + 1), max(2, round(h / step) + 1)
    xs, ys = np.linspace(x0, x1, nx), np.linspace(y0, y1, ny)
    xx, yy = np.meshgrid(xs, ys)
    zz = file_height(design, xx, yy, polarity)  # the master mirrored, as in its files
    zz = paint_relief(zz, xs, ys, relief_features(design, polarity))
    top = pv.StructuredGrid(xx, yy, zz)
    on = plate_mask(design, xs, ys[::-1], polarity)
    if on is not None and not on.all():
        return _clipped_to_plate(pv, design, top, on[::-1], (xs, ys), polarity, z_bottom)
    sides = []
    for sl in ((0, slice(None)), (-1, slice(None)), (slice(None), 0), (slice(None), -1)):
        ex, ey, ez = xx[sl], yy[sl], zz[sl]
        sides.append(pv.StructuredGrid(np.stack([ex, ex]), np.stack([ey, ey]),
                                       np.stack([ez, np.full_like(ez, z_bottom)])))
    return top, sides


def _clipped_to_plate(pv, design: Design, top, on: np.ndarray, axes, polarity: Polarity,
                      z_bottom: float):
    """A plate that is not a rectangle: the top without the cells off the plate, and the
    plate's side wall along its outline (round, flat, notch), the outline drawn dark."""
    xs, ys = axes
    pts = np.asarray(top.points)
    j = np.clip(np.rint((pts[:, 0] - xs[0]) / (xs[1] - xs[0])).astype(int), 0, len(xs) - 1)
    i = np.clip(np.rint((pts[:, 1] - ys[0]) / (ys[1] - ys[0])).astype(int), 0, len(ys) - 1)
    top.point_data["on_plate"] = on[i, j].astype(float)
    top = top.threshold(0.5, scalars="on_plate", all_scalars=True)
    o = design.plate_outline
    if polarity == Polarity.MASTER:
        o = o.mirrored_x(design.size_mm[0])  # type: ignore[index]
    ring = o.polyline(max(xs[1] - xs[0], 1e-3) / 4)
    ring = np.vstack([ring, ring[:1]])
    t = design.base_thickness_mm
    px, py = ring[:, 0], ring[:, 1]
    wall = pv.StructuredGrid(np.stack([px, px]), np.stack([py, py]),
                             np.stack([np.full_like(px, t), np.full_like(px, z_bottom)]))
    edge = pv.lines_from_points(np.column_stack([px, py, np.full_like(px, t)]))
    return top, [wall, (edge, {"color": (0.15, 0.15, 0.15), "line_width": 2})]


_HELD = threading.local()


@contextlib.contextmanager
def _interrupt_after():
    """Hold Ctrl-C while VTK works (an interrupt inside its C++, from loading pyvista to the
    last pixel, can crash the process) and raise it when the block is done. Nested uses
    share the outer hold."""
    if threading.current_thread() is not threading.main_thread() or getattr(_HELD, "on", False):
        yield
        return
    _HELD.on = True
    hit: list[int] = []
    old = signal.signal(signal.SIGINT, lambda signum, frame: hit.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
        _HELD.on = False
    if hit:
        raise KeyboardInterrupt


def _render(pv, meshes: list[tuple[Any, dict]], camera: tuple, path: Path,
            points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    with _interrupt_after():
        return _screenshot(pv, meshes, camera, path, points)


def _screenshot(pv, meshes: list[tuple[Any, dict]], camera: tuple, path: Path,
                points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """The rendering, the picture positions (column, row) of ``points`` (world, mm) and the
    scale (px per mm, exact along x in the parallel projection)."""
    pl = pv.Plotter(off_screen=True, window_size=list(WINDOW_PX), lighting="none")
    try:
        pl.set_background(BACKGROUND_RGB)
        # two fixed lights, so the picture does not depend on VTK's default light kit
        pl.add_light(pv.Light(position=KEY_LIGHT, focal_point=(0, 0, 0), intensity=0.9,
                              light_type="scene light"))
        pl.add_light(pv.Light(position=FILL_LIGHT, focal_point=(0, 0, 0), intensity=0.3,
                              light_type="scene light"))
        for mesh, kw in meshes:
            pl.add_mesh(mesh, **kw)
        pl.camera_position = camera
        pl.camera.parallel_projection = True
        pl.reset_camera()  # keep the view direction, fit everything in the window
        pl.render()
        # then fill the window: the projected bounding box of the meshes to FILL of it
        b = np.array([m.bounds for m, _ in meshes])
        lo, hi = b[:, 0::2].min(axis=0), b[:, 1::2].max(axis=0)
        corners = np.array([(x, y, z) for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                            for z in (lo[2], hi[2])])
        uv = _project(pl.renderer, corners, WINDOW_PX[1])
        span = uv.max(axis=0) - uv.min(axis=0)
        pl.camera.parallel_scale *= max(span[0] / WINDOW_PX[0], span[1] / WINDOW_PX[1]) / FILL
        img = pl.screenshot(return_img=True)
        px_per_mm = img.shape[0] / (2 * pl.camera.parallel_scale)
        uv = _project(pl.renderer, points, img.shape[0])
    except Exception as e:  # VTK raises plain RuntimeErrors when no OpenGL context exists
        raise ExportError(
            f"preview {path.name}: off-screen rendering failed ({e}); {_NO_GL}") from e
    finally:
        pl.close()
    return img, uv, px_per_mm


def _project(renderer, points: np.ndarray, height_px: int) -> np.ndarray:
    """(N, 2) picture positions (column, row from the top) of world points."""
    from vtkmodules.vtkRenderingCore import vtkCoordinate

    co = vtkCoordinate()
    co.SetCoordinateSystemToWorld()
    out = []
    for p in np.asarray(points, float).reshape(-1, 3):
        co.SetValue(*p)
        x, y = co.GetComputedDoubleDisplayValue(renderer)
        out.append((x, height_px - y))
    return np.array(out).reshape(-1, 2)


def _nice(v: float) -> float:
    """The smallest of 1, 2 or 5 times a power of ten that is >= v."""
    e = math.floor(math.log10(v))
    for m in (1, 2, 5, 10):
        if m * 10**e >= v - 1e-12:
            return float(m * 10**e)
    return float(10 ** (e + 1))  # pragma: no cover


def _compose(img: np.ndarray, lines: list[str], px_per_mm: float,
             labels: list[tuple[str, float, float]], path: Path) -> dict[str, Any]:
    """The framed picture: text band with the scale bar (along x), rendering, fiducial
    labels."""
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    h, w = img.shape[:2]
    dpi = 100
    with matplotlib.rc_context({"font.family": "DejaVu Sans"}):
        fig = Figure(figsize=(w / dpi, (h + BAND_PX) / dpi), dpi=dpi)
        FigureCanvasAgg(fig)
        ax = fig.add_axes((0, 0, 1, h / (h + BAND_PX)))
        ax.imshow(img, interpolation="nearest")
        ax.set_xlim(0, w)
        ax.set_ylim(h, 0)
        ax.axis("off")
        for i, t in enumerate(lines):
            fig.text(0.012, 1 - (18 + 26 * i) / (h + BAND_PX), t, va="top", parse_math=False,
                     fontsize=15 if i == 0 else 11.5, fontweight="bold" if i == 0 else "normal")
        bar_mm = _nice(0.15 * w / px_per_mm)
        bar_px = bar_mm * px_per_mm
        # the scale bar in the band, at the rendering's scale (the axes keep image pixels)
        bx = fig.add_axes((1 - (bar_px + 40) / w, h / (h + BAND_PX), (bar_px + 40) / w,
                           BAND_PX / (h + BAND_PX)))
        bx.set_xlim(0, bar_px + 40)
        bx.set_ylim(0, BAND_PX)
        bx.axis("off")
        bx.plot([20, 20 + bar_px], [40, 40], color="black", lw=5, solid_capstyle="butt")
        bx.text(20 + bar_px / 2, 52, f"{bar_mm:g} mm (along x)", ha="center", va="bottom",
                fontsize=12, parse_math=False)
        for name, u, v in labels:
            ax.plot([u], [v], marker="o", ms=14, mfc="none", mec="tab:red", mew=1.6)
            ax.text(u + 11, v - 11, name, color="tab:red", fontsize=11, fontweight="bold",
                    parse_math=False)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=dpi, metadata={
            "Software": f"substrate {__version__}", "Title": lines[0],
            "Description": " | ".join(lines[1:])})
    atomic_write_bytes(path, buf.getvalue())
    return {"scale_bar_mm": bar_mm, "px_per_mm_along_x": px_per_mm}


def _camera(centre, span: float, elevation_deg: float, azimuth_deg: float, distance: float):
    el, az = math.radians(elevation_deg), math.radians(azimuth_deg)
    d = np.array([math.cos(el) * math.sin(az), -math.cos(el) * math.cos(az), math.sin(el)])
    pos = np.asarray(centre, float) + d * span * distance
    return (tuple(pos), tuple(map(float, centre)), (0.0, 0.0, 1.0))


_LOOK = dict(color=SURFACE_RGB, smooth_shading=True, specular=0.6, specular_power=30)
_SIDE_LOOK = dict(color=SURFACE_RGB, smooth_shading=False, specular=0.2, ambient=0.35)


def sheet_samples(design: Design) -> int:
    """Samples along the longer plate side of the whole-sheet preview."""
    lo, hi = SHEET_SAMPLES
    n = SHEET_SAMPLES_PER_PITCH * max(design.size_mm) / design.pitch_mm  # type: ignore[arg-type]
    return int(min(hi, max(lo, round(n))))


def _caption(design: Design, polarity: Polarity, what: str) -> list[str]:
    cap = design.cap
    shape = (f"convex caps standing {cap.sag_mm * 1e3:.1f} um (master: mirrored, x = W - x, "
             "as in its files)" if polarity == Polarity.MASTER else
             f"concave dimples {cap.sag_mm * 1e3:.1f} um deep (substrate face up, part "
             "coordinates)")
    return [f"{design.name}: {what}, {polarity}",
            f"d = {design.dimple_diameter_mm:g} mm, pitch {design.pitch_mm:g} mm, R = "
            f"{cap.radius_mm:.4f} mm; {shape}",
            "height exaggeration 1 (true shape); parallel projection from the front, 35-48 deg "
            "above the plate; light from the upper left",
            "a rendering for orientation, not for manufacture; red rings: fiducials"]


def _fiducial_points(design: Design, polarity: Polarity, box) -> list[tuple[str, np.ndarray]]:
    """(id, world point) of the marks and verniers inside ``box`` (x0, x1, y0, y1), in the
    polarity's file frame."""
    from registration.fiducials import place_fiducials

    out = []
    t = design.base_thickness_mm
    w = design.size_mm[0]  # type: ignore[index]
    for f in place_fiducials(design):
        if f.through:
            continue
        x = w - f.x_mm if polarity == Polarity.MASTER else f.x_mm
        if box[0] <= x <= box[1] and box[2] <= f.y_mm <= box[3]:
            out.append((f.id, np.array([x, f.y_mm, t])))
    return out


def render_view(design: Design, box: tuple[float, float, float, float], n_long: int,
                polarity: Polarity, z_bottom: float, camera: tuple, path: Path,
                extra_points: np.ndarray | None = None):
    """Render the surface over ``box`` (x0, x1, y0, y1) in the polarity's file frame;
    returns the image, the labels (id, column, row) of the fiducials inside the box, the
    picture positions of ``extra_points`` and the scale (px per mm along x)."""
    pv = _pyvista()
    top, sides = _surface_grid(pv, design, *box, n_long, polarity, z_bottom)
    fids = _fiducial_points(design, polarity, box)
    pts = np.array([p for _, p in fids] + ([] if extra_points is None else
                                            list(np.asarray(extra_points, float))))
    meshes = [(top, _LOOK)] + [sd if isinstance(sd, tuple) else (sd, _SIDE_LOOK)
                               for sd in sides]
    img, uv, ppm = _render(pv, meshes, camera, path, pts.reshape(-1, 3))
    labels = [(name, float(u), float(v)) for (name, _), (u, v) in zip(fids, uv, strict=False)]
    return img, labels, uv[len(fids):], ppm


def render_sheet(design: Design, path: str | Path, *, polarity: Polarity = Polarity.MASTER) -> Path:
    """The whole plate, seen obliquely from the front (-y) side."""
    return render_sheet_meta(design, path, polarity=polarity)[0]


def render_sheet_meta(design: Design, path: str | Path, *, polarity: Polarity = Polarity.MASTER
                      ) -> tuple[Path, dict[str, Any]]:
    """:func:`render_sheet`, and the picture's facts for the manifest."""
    with _interrupt_after():
        return _sheet(design, Path(path), polarity)


def _sheet(design: Design, path: Path, polarity: Polarity) -> tuple[Path, dict[str, Any]]:
    w, h = design.size_mm  # type: ignore[misc]
    t = design.base_thickness_mm
    cam = _camera((w / 2, h / 2, t / 2), max(w, h), 48.0, 0.0, 1.55)
    img, labels, _, ppm = render_view(design, (0.0, w, 0.0, h), sheet_samples(design), polarity,
                                      0.0, cam, path)
    meta = _compose(img, _caption(design, polarity, "whole sheet"), ppm, labels, path)
    return path, {**meta, "fiducials_marked": [n for n, _, _ in labels]}


def closeup_side_mm(design: Design) -> float:
    """Side of the close-up: at least CLOSEUP_PITCHES pitches, rounded up to 1-2-5."""
    return _nice(CLOSEUP_PITCHES * design.pitch_mm)


def render_closeup(design: Design, path: str | Path, *,
                   polarity: Polarity = Polarity.MASTER) -> Path:
    """A few cells around the dimple nearest the plate centre, on a cut-out of the plate."""
    return render_closeup_meta(design, path, polarity=polarity)[0]


def render_closeup_meta(design: Design, path: str | Path, *, polarity: Polarity = Polarity.MASTER
                        ) -> tuple[Path, dict[str, Any]]:
    """:func:`render_closeup`, and the picture's facts for the manifest."""
    with _interrupt_after():
        return _closeup(design, Path(path), polarity)


def _closeup(design: Design, path: Path, polarity: Polarity) -> tuple[Path, dict[str, Any]]:
    cx, cy = region_centre(design, polarity)
    half = closeup_side_mm(design) / 2
    t = design.base_thickness_mm
    depth = min(t, 4 * design.cap.sag_mm)  # a slab of the plate below the surface
    cam = _camera((cx, cy, t - depth / 2), 2 * half, 35.0, 0.0, 1.9)
    img, labels, _, ppm = render_view(design, (cx - half, cx + half, cy - half, cy + half),
                                      CLOSEUP_SAMPLES, polarity, t - depth, cam, path)
    meta = _compose(img, _caption(design, polarity, f"close-up, {2 * half:g} mm square"), ppm,
                    labels, path)
    return path, {**meta, "side_mm": 2 * half, "fiducials_marked": [n for n, _, _ in labels]}
