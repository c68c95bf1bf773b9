"""PNG previews of the part, rendered off screen with pyvista (VTK) from the analytic surface.

The surface is sampled from :func:`substrate.model.surface.file_height` on a regular grid (a
small mesh made here, never the multi-hundred-megabyte STL) and drawn without vertical
exaggeration: what the picture shows is the part's true shape.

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
from ..model.surface import file_height
from .sampling import region_centre

log = logging.getLogger(__name__)

__all__ = ["render_sheet", "render_closeup", "VTK_WINDOW_ENV"]

VTK_WINDOW_ENV = "VTK_DEFAULT_OPENGL_WINDOW"
#: window size of both previews (px)
WINDOW_PX = (1600, 1200)
#: samples per pitch along the longer plate side for the whole-sheet view, and their bounds
#: (a plate of many hundreds of pitches is drawn coarser than its caps: a picture only)
SHEET_SAMPLES_PER_PITCH = 24
SHEET_SAMPLES = (200, 1000)
#: the close-up shows a square this many pitches wide around the dimple nearest the centre
CLOSEUP_PITCHES = 4.0
#: samples along the close-up's side (about 7 um apart for 1.0 mm caps)
CLOSEUP_SAMPLES = 600
#: metal-like colour of a nickel master or a metalized substrate
SURFACE_RGB = (0.78, 0.79, 0.80)
BACKGROUND_RGB = (1.0, 1.0, 1.0)
#: zoom after fitting the part in the window
ZOOM = 1.25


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


def _surface_grid(pv, design: Design, x0, x1, y0, y1, n_long: int, polarity: str, z_bottom):
    """The top surface over a rectangle (about n_long samples on its longer side) and the
    block's four sides down to z_bottom, as StructuredGrids."""
    w, h = x1 - x0, y1 - y0
    step = max(w, h) / n_long
    nx, ny = max(2, round(w / step) + 1), max(2, round(h / step) + 1)
    xx, yy = np.meshgrid(np.linspace(x0, x1, nx), np.linspace(y0, y1, ny))
    zz = file_height(design, xx, yy, polarity)  # the master mirrored, as in its files
    top = pv.StructuredGrid(xx, yy, zz)
    sides = []
    for sl in ((0, slice(None)), (-1, slice(None)), (slice(None), 0), (slice(None), -1)):
        ex, ey, ez = xx[sl], yy[sl], zz[sl]
        sides.append(pv.StructuredGrid(np.stack([ex, ex]), np.stack([ey, ey]),
                                       np.stack([ez, np.full_like(ez, z_bottom)])))
    return top, sides


@contextlib.contextmanager
def _interrupt_after():
    """Hold Ctrl-C while VTK renders (an interrupt inside its C++ can crash the process) and
    raise it when the render is done."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    hit: list[int] = []
    old = signal.signal(signal.SIGINT, lambda signum, frame: hit.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
    if hit:
        raise KeyboardInterrupt


def _render(pv, meshes: list[tuple[Any, dict]], camera: tuple, path: Path) -> Path:
    with _interrupt_after():
        img = _screenshot(pv, meshes, camera, path)
    return _write_png(img, path)


def _screenshot(pv, meshes: list[tuple[Any, dict]], camera: tuple, path: Path) -> np.ndarray:
    pl = pv.Plotter(off_screen=True, window_size=list(WINDOW_PX), lighting="none")
    try:
        pl.set_background(BACKGROUND_RGB)
        # two fixed lights, so the picture does not depend on VTK's default light kit
        pl.add_light(pv.Light(position=(-1.0, -2.0, 3.0), focal_point=(0, 0, 0),
                              intensity=0.85, light_type="scene light"))
        pl.add_light(pv.Light(position=(2.0, 1.0, 1.5), focal_point=(0, 0, 0),
                              intensity=0.35, light_type="scene light"))
        for mesh, kw in meshes:
            pl.add_mesh(mesh, **kw)
        pl.camera_position = camera
        pl.reset_camera()  # keep the view direction, fit everything in the window
        pl.camera.zoom(ZOOM)
        img = pl.screenshot(return_img=True)
    except Exception as e:  # VTK raises plain RuntimeErrors when no OpenGL context exists
        raise ExportError(
            f"preview {path.name}: off-screen rendering failed ({e}); {_NO_GL}") from e
    finally:
        pl.close()
    return img


def _write_png(img: np.ndarray, path: Path) -> Path:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(img)).save(buf, format="PNG", optimize=False)
    return atomic_write_bytes(path, buf.getvalue())


def _camera(centre, span: float, elevation_deg: float, azimuth_deg: float, distance: float):
    el, az = math.radians(elevation_deg), math.radians(azimuth_deg)
    d = np.array([math.cos(el) * math.sin(az), -math.cos(el) * math.cos(az), math.sin(el)])
    pos = np.asarray(centre, float) + d * span * distance
    return (tuple(pos), tuple(map(float, centre)), (0.0, 0.0, 1.0))


_LOOK = dict(color=SURFACE_RGB, smooth_shading=True, specular=0.6, specular_power=30)
_SIDE_LOOK = dict(color=SURFACE_RGB, smooth_shading=False, specular=0.2)


def sheet_samples(design: Design) -> int:
    """Samples along the longer plate side of the whole-sheet preview."""
    lo, hi = SHEET_SAMPLES
    n = SHEET_SAMPLES_PER_PITCH * max(design.size_mm) / design.pitch_mm  # type: ignore[arg-type]
    return int(min(hi, max(lo, round(n))))


def render_sheet(design: Design, path: str | Path, *, polarity: str = "master") -> Path:
    """The whole plate, seen obliquely from the front (-y) side."""
    pv = _pyvista()
    path = Path(path)
    w, h = design.size_mm  # type: ignore[misc]
    t = design.base_thickness_mm
    top, sides = _surface_grid(pv, design, 0.0, w, 0.0, h, sheet_samples(design), polarity, 0.0)
    cam = _camera((w / 2, h / 2, t / 2), max(w, h), 48.0, 20.0, 1.55)
    return _render(pv, [(top, _LOOK)] + [(s, _SIDE_LOOK) for s in sides], cam, path)


def render_closeup(design: Design, path: str | Path, *, polarity: str = "master") -> Path:
    """A few cells around the dimple nearest the plate centre, on a cut-out of the plate."""
    pv = _pyvista()
    path = Path(path)
    cx, cy = region_centre(design, polarity)
    half = CLOSEUP_PITCHES * design.pitch_mm / 2
    t = design.base_thickness_mm
    depth = min(t, 4 * design.cap.sag_mm)  # a slab of the plate below the surface
    top, sides = _surface_grid(pv, design, cx - half, cx + half, cy - half, cy + half,
                               CLOSEUP_SAMPLES, polarity, t - depth)
    cam = _camera((cx, cy, t - depth / 2), 2 * half, 35.0, 25.0, 1.9)
    return _render(pv, [(top, _LOOK)] + [(s, _SIDE_LOOK) for s in sides], cam, path)
