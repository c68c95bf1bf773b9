"""What every command shares: exit codes, the parser, argument types, design selection,
progress and the file table."""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

from registration.mask import LATTICE_MODES, TONER_SIDES

from ..errors import DesignError, OptionError, ScanError
from ..io import check_output_target
from ..model.design import DEFAULT_PRESET, PRESETS, Design, load_design, parse_wxh, preset
from ..model.polarity import POLARITIES, Polarity

#: 0 success, 1 a check found the part out of tolerance, 2 invalid input or design,
#: 3 a check could not decide (neither conformance nor non-conformance proven)
EXIT_OK, EXIT_FAIL, EXIT_INVALID, EXIT_INCONCLUSIVE = 0, 1, 2, 3
#: an internal error (a defect of the tool; sysexits' EX_SOFTWARE): no verdict uses it
EXIT_INTERNAL = 70


class Parser(argparse.ArgumentParser):
    """argparse with this tool's one-line error and exit code 2."""

    def parse_known_args(self, args=None, namespace=None):  # type: ignore[override]
        self._argv = list(sys.argv[1:] if args is None else args)
        return super().parse_known_args(args, namespace)

    def error(self, message: str) -> None:
        if message.startswith("the following arguments are required"):
            unknown = self._unknown_options()
            if unknown:  # name the option given wrongly before the one missing
                message = f"unrecognized arguments: {' '.join(unknown)} ({message})"
        self.exit(EXIT_INVALID, f"substrate: error: {message}\n")

    def _unknown_options(self) -> list[str]:
        known = [o for a in self._actions for o in a.option_strings]
        out = []
        for tok in getattr(self, "_argv", []):
            if tok == "--":
                break
            if tok.startswith("--"):
                name = tok.split("=", 1)[0]
                if not any(k.startswith(name) for k in known):
                    out.append(name)
        return out


def size_arg(text: str) -> tuple[float, float]:
    """argparse type of ``--size WxH`` (mm)."""
    try:
        return parse_wxh(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"size={text!r} must be WIDTHxHEIGHT in mm, e.g. 210x297") from None


#: what each output flag of ``substrate check`` writes, by the suffixes its file may have
OUTPUT_SUFFIXES = {"report": (".png",), "csv": (".csv",)}
#: largest coordinate a command line gives (mm): a plate's sides are at most 10 m
MAX_COORDINATE_MM = 10_000.0


def coordinate_mm(text: str) -> float:
    """argparse type of a position in mm (``--origin``, ``--line``): a finite number within
    +-:data:`MAX_COORDINATE_MM`."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number (mm)") from None
    if not (math.isfinite(v) and abs(v) <= MAX_COORDINATE_MM):
        raise argparse.ArgumentTypeError(
            f"{text!r} must be a finite position within +-{MAX_COORDINATE_MM:g} mm")
    return v


def add_scan_memory_arg(p: argparse.ArgumentParser) -> None:
    """``--allow-large``: read scans past the memory budget (see ``metrology.scan.budget``)."""
    p.add_argument("--allow-large", dest="allow_large_scans", action="store_true",
                   help="read scans whose reading is estimated above the memory budget (half "
                        "the machine's memory, or of the address space left under a limit)")


def _real(p: Path) -> str:
    return os.path.realpath(p)  # never raises: a symlink loop resolves as far as it goes


def check_outputs(scans: list[Path], outputs: dict[str, Path | None]) -> None:
    """Refuse output places before any work: a scan path that cannot be followed (a symlink
    loop), an output that is a folder, device or FIFO, one of the scans, the file another
    output names, or a suffix that is not the format written (``--report r.pdf``)."""
    real = {}
    for p in scans:
        try:
            os.stat(p)
        except OSError as e:
            if e.errno == 40:  # ELOOP
                raise ScanError(f"{_shown(p)}: cannot read scan file (a loop of symbolic "
                                "links)") from None
        real[_real(p)] = p
    seen: dict[str, str] = {}
    for flag, out in outputs.items():
        if out is None:
            continue
        check_output_target(out)
        r = _real(out)
        if r in real:
            raise OptionError(f"--{flag} {_shown(out)} is one of the scans; it would be "
                              "overwritten")
        if r in seen:
            raise OptionError(f"--{seen[r]} and --{flag} both name {_shown(out)}; one would "
                              "replace the other")
        seen[r] = flag
    for flag, out in outputs.items():
        want = OUTPUT_SUFFIXES.get(flag)
        if out is not None and want and out.suffix.lower() not in want:
            raise OptionError(f"--{flag} {_shown(out)}: the {flag} is written as "
                              f"{want[0][1:].upper()}; name it with {' or '.join(want)}")


def _shown(p: Path) -> str:
    s = str(p)
    return s if s.isprintable() else ascii(s)[1:-1]


def progress(msg: str) -> None:
    """Progress on stderr, time-stamped."""
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def human(n: float) -> str:
    """A byte count for people: 58.7 MB."""
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    return str(n)


def print_artifacts(artifacts: dict[str, dict[str, Any]], width: int) -> None:
    """One line per written file: path, size, role and description."""
    for role, a in artifacts.items():
        print(f"{a['path']:{width}s} {human(a['bytes']):>10s}  {role}: {a['description']}")


def manifest_path(p: Path) -> Path:
    """A build folder stands for its ``manifest.json``."""
    return p / "manifest.json" if p.is_dir() else p


def add_design_args(p: argparse.ArgumentParser, *, positional: bool = True) -> None:
    """DESIGN_FILE or --preset, and the design fields the command line may change."""
    if positional:
        p.add_argument("design_file", nargs="?", metavar="DESIGN_FILE",
                       help="design file (TOML or JSON, or a build's manifest.json)")
    p.add_argument("--preset", choices=sorted(PRESETS), help="a built-in design")
    p.add_argument("--size", type=size_arg, metavar="WxH", help="plate size in mm, e.g. 210x297")
    p.add_argument("--pitch", type=float, metavar="MM", help="centre-to-centre pitch (mm)")
    p.add_argument("--margin", type=float, metavar="MM", help="margin around the dimple field (mm)")
    p.add_argument("--name", help="design name (names the output folder)")
    p.add_argument("--fiducial-kind", choices=("cross", "dot", "none"),
                   help="registration marks in the margin")


#: command-line flag (argparse dest) -> design field
_DESIGN_FLAGS = {"size": "size_mm", "pitch": "pitch_mm", "margin": "margin_mm", "name": "name",
                 "fiducial_kind": "fiducial_kind"}


def design_from_args(args: argparse.Namespace, design_file: str | None = None) -> Design:
    """The design a command works on (:func:`design_and_notes` without the notes)."""
    return design_and_notes(args, design_file)[0]


def design_and_notes(args: argparse.Namespace, design_file: str | None = None
                     ) -> tuple[Design, tuple[str, ...]]:
    """The design a command works on: the file (``design_file``, else ``DESIGN_FILE``) or
    preset, with the flags applied, and how the flags changed it (notes for the manifest).

    A preset given another ``--size`` and no ``--margin`` keeps its margin if the plate then
    holds the full registration set; otherwise (a coupon) the margin becomes the smallest
    that holds the fullest set (:func:`registration.fiducials.fit_margin`), said on the
    console and in a note."""
    design_file = design_file or getattr(args, "design_file", None)
    if design_file and args.preset:
        raise DesignError("give a DESIGN_FILE or --preset, not both")
    design = load_design(design_file) if design_file else preset(args.preset or DEFAULT_PRESET)
    changes = {field: getattr(args, flag) for flag, field in _DESIGN_FLAGS.items()
               if getattr(args, flag, None) is not None}
    if not design_file and "size_mm" in changes and "margin_mm" not in changes:
        from registration.fiducials import fit_margin

        def make(m: float | None) -> Design:
            return design.replace(**changes, **({} if m is None else {"margin_mm": m}))

        design, note = fit_margin(make, design.margin_mm)
        if note:
            progress(note)
        return design, (note,) if note else ()
    return design.replace(**changes) if changes else design, ()


def add_mask_args(p: argparse.ArgumentParser) -> None:
    """The mask artwork options (``substrate build`` and ``substrate mask``)."""
    g = p.add_argument_group("mask artwork")
    g.add_argument("--toner-side", choices=TONER_SIDES, default="down",
                   help="down: toner on the dimples, artwork mirrored (default); up: not mirrored")
    g.add_argument("--scale-x", type=float, default=1.0, metavar="F",
                   help="printer's measured x factor, printed / drawn length (see `substrate "
                        "calibration`); the artwork is drawn 1/F about the sheet centre")
    g.add_argument("--scale-y", type=float, default=1.0, metavar="F",
                   help="printer's measured y factor")
    g.add_argument("--gds", action="store_true", help="also write the artwork as GDSII")
    g.add_argument("--mask-lattice", choices=LATTICE_MODES, default="none",
                   help="extra layer: a dot at each dimple centre, or each rim circle")
    g.add_argument("--csv-dimples", action="store_true",
                   help="list every dimple centre in the fiducials CSV, part and mask frames")


#: the polarities' names, master first: ``--polarity`` choices (argparse shows their repr)
POLARITY_NAMES = tuple(map(str, POLARITIES))
#: ``--polarity`` of the commands that build both: one polarity, or ``both``
POLARITY_CHOICES = (*POLARITY_NAMES, "both")


def polarities_arg(value: str) -> tuple[Polarity, ...]:
    """The polarities a ``--polarity`` of :data:`POLARITY_CHOICES` names, master first."""
    return POLARITIES if value == "both" else (Polarity(value),)


def mask_options(args: argparse.Namespace, polarity: Polarity = Polarity.SUBSTRATE):
    """The :class:`registration.mask.MaskOptions` the flags of :func:`add_mask_args` give."""
    from registration.mask import MaskOptions

    return MaskOptions(toner_side=args.toner_side, scale_x=args.scale_x, scale_y=args.scale_y,
                       lattice=args.mask_lattice, polarity=polarity, gds=args.gds,
                       csv_dimples=args.csv_dimples)


def add_reflectance_args(p: argparse.ArgumentParser) -> None:
    """The reflectance film's options (``substrate build`` and ``substrate mask``)."""
    g = p.add_argument_group("reflectance film")
    g.add_argument("--reflectance", type=Path, metavar="FILE.ptm",
                   help="print this reflectance function (PTM 1.2, an HSH .rti, or an .lp "
                        "image stack) as "
                        "the film over the dimples, in the mask artwork's frame")
    g.add_argument("--halftone", default="hex27", metavar="KIND",
                   help="hex27 (default), hex3, hex243 (hexagonal dither), threshold, grayscale")
    g.add_argument("--echo-iterations", type=int, default=4, metavar="K",
                   help="echo reduction iterations (seed Algorithm 1; 0: none; default 4)")
    g.add_argument("--dpi", type=int, default=1200, help="the printer's resolution (default 1200)")
    g.add_argument("--image-fit", default="fit", metavar="fit|fill|MM",
                   help="image inside the dimple field (fit), covering it (fill), or MM per "
                        "image pixel; aspect kept")
    g.add_argument("--film-samples", type=int, default=32, metavar="N",
                   help="film samples per dimple side (default 32)")
    g.add_argument("--film-um", type=float, default=100.0, metavar="UM",
                   help="film thickness; the ink sits on its top face with --toner-side up")
    g.add_argument("--gap-um", type=float, default=0.0, metavar="UM",
                   help="air gap between the rim plane and the film (default 0)")
    g.add_argument("--simulate", action="store_true",
                   help="also simulate part and film: RMS error report and pictures")
    g.add_argument("--frames", type=int, default=20, metavar="N",
                   help="simulated frames over the 90 deg arc (default 20)")
    g.add_argument("--dot-gain-um", type=float, default=20.0, metavar="UM",
                   help="printer model of the as-printed simulation: toner spread at each edge "
                        "(default 20)")
    g.add_argument("--misregistration-um", type=float, default=50.0, metavar="UM",
                   help="printer model: the film's shift against the part along x (default 50)")


#: the reflectance flags' defaults (argparse dest -> value): any other value needs --reflectance
_REFLECTANCE_DEFAULTS = {"halftone": "hex27", "echo_iterations": 4, "dpi": 1200,
                         "image_fit": "fit", "film_samples": 32, "film_um": 100.0,
                         "gap_um": 0.0, "simulate": False, "frames": 20, "dot_gain_um": 20.0,
                         "misregistration_um": 50.0}


def reflectance_options(args: argparse.Namespace):
    """The :class:`substrate.reflectance.ReflectanceOptions` of the flags, or None."""
    if getattr(args, "reflectance", None) is None:
        given = [k for k, v in _REFLECTANCE_DEFAULTS.items() if getattr(args, k, v) != v]
        if given:
            raise OptionError(f"--{given[0].replace('_', '-')} is a reflectance film option: "
                              "it needs --reflectance FILE")
        return None
    from ..reflectance.options import ReflectanceOptions

    return ReflectanceOptions(source=args.reflectance, halftone=args.halftone,
                              echo_iterations=args.echo_iterations, dpi=args.dpi,
                              fit=args.image_fit, samples=args.film_samples,
                              film_um=args.film_um, gap_um=args.gap_um,
                              simulate=args.simulate, frames=args.frames,
                              dot_gain_um=args.dot_gain_um,
                              misregistration_um=args.misregistration_um,
                              allow_large=bool(getattr(args, "allow_large", False)))
