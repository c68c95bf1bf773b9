"""Command line: ``substrate <command>``; the command table and the error boundary.

Exit codes: 0 success, 1 a check found the part out of tolerance, 2 invalid input or design,
3 a check could not decide, 70 an internal error (a bug: never a verdict), 130 interrupted
(Ctrl-C), 143 terminated (SIGTERM), 129 hung up (SIGHUP). SIGTERM and SIGHUP are handled as
Ctrl-C is: temporaries removed, the output folder left consistent.
"""

from __future__ import annotations

import atexit
import contextlib
import logging
import os
import shutil
import signal
import sys
import tempfile
import threading
import traceback
from pathlib import Path

from ..errors import ContradictionError, SubstrateError
from ..io import remove_live_temporaries
from . import build, calibration, check, mask, optics, order, profile, spec, tiles
from .common import EXIT_INTERNAL, EXIT_INVALID, EXIT_OK, Parser

#: one module per command, each with ``register(sub)`` and ``run(args)``, in help order
COMMANDS = (spec, build, order, optics, check, profile, mask, calibration, tiles)


def make_parser() -> Parser:
    parser = Parser(prog="substrate", description="Reflectance-paper substrates: design, "
                    "STEP/STL, order package, registration artwork and scan checks.")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress details")
    sub = parser.add_subparsers(dest="command", parser_class=Parser)
    for command in COMMANDS:
        command.register(sub)
    return parser


#: the cache folders of runs: ``substrate-cache-<pid>-<random>`` in the temporary folder,
#: holding :data:`_CACHE_MARK` (the pid); one whose run is gone is removed by the next run
_CACHE_PREFIX, _CACHE_MARK = "substrate-cache-", ".substrate-cache"


def _sweep_caches(tmpdir: Path) -> None:
    """Remove cache folders that runs killed without a chance to clean up (``kill -9``) left:
    only folders of this user holding the mark whose run no longer exists."""
    with contextlib.suppress(OSError):
        for p in tmpdir.iterdir():
            if not p.name.startswith(_CACHE_PREFIX):
                continue
            try:
                st = os.lstat(p)
                pid = int((p / _CACHE_MARK).read_text(encoding="ascii").strip())
            except (OSError, ValueError):
                continue
            if not os.path.isdir(p) or os.path.islink(p) or st.st_uid != os.getuid():
                continue
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                shutil.rmtree(p, ignore_errors=True)
            except OSError:
                continue


def _private_caches() -> None:
    """Keep the caches of matplotlib, fontconfig, ezdxf and Mesa's shader cache out of the
    user's home: a temporary folder of this run (removed at exit, and by the next run if
    this one is killed outright), unless the user set them."""
    if all(v in os.environ for v in ("MPLCONFIGDIR", "XDG_CACHE_HOME")):
        os.environ.setdefault("MESA_SHADER_CACHE_DISABLE", "true")
        return
    _sweep_caches(Path(tempfile.gettempdir()))
    tmp = tempfile.mkdtemp(prefix=f"{_CACHE_PREFIX}{os.getpid()}-")
    Path(tmp, _CACHE_MARK).write_text(f"{os.getpid()}\n", encoding="ascii")
    atexit.register(shutil.rmtree, tmp, True)
    for var in ("MPLCONFIGDIR", "XDG_CACHE_HOME"):
        os.environ.setdefault(var, tmp)
    os.environ.setdefault("MESA_SHADER_CACHE_DISABLE", "true")


#: the signal that ended the run, when it was SIGTERM or SIGHUP (delivered as Ctrl-C)
_STOPPED: list[int] = []
_SIGNAL_EXITS = {signal.SIGTERM: (143, "terminated"), signal.SIGHUP: (129, "hung up")}


def _as_interrupt(signum: int, frame: object) -> None:
    """SIGTERM and SIGHUP become Ctrl-C (SIGINT): every clean-up Ctrl-C runs runs, and code
    that holds Ctrl-C while a C++ kernel works (the preview render) holds these too."""
    _STOPPED.append(signum)
    held = signal.getsignal(signal.SIGINT)  # SIG_IGN in a job started in the background
    if callable(held) and held is not signal.default_int_handler:
        held(signal.SIGINT, frame)
    else:
        raise KeyboardInterrupt


def _unraisable(hook):
    """``sys.unraisablehook`` while a command runs: an interrupt that landed in a finalizer
    or a weak reference's callback (Python prints it as "Exception ignored in ..." and
    drops it: a SIGTERM at stage 1 of a 999-part panel was lost so) is delivered again, to
    the main thread at its next bytecode, and nothing is printed."""
    def again(u):
        if isinstance(u.exc_value, KeyboardInterrupt):
            import _thread

            # from another thread, a little later: raised here, it would be ignored again
            t = threading.Timer(0.01, _thread.interrupt_main,
                                (_STOPPED[-1] if _STOPPED else signal.SIGINT,))
            t.daemon = True
            t.start()
            return
        hook(u)
    return again


@contextlib.contextmanager
def _signals_as_interrupt():
    """SIGTERM and SIGHUP handled as Ctrl-C while the command runs (main thread only)."""
    old = {}
    hook = sys.unraisablehook
    if threading.current_thread() is threading.main_thread():
        old = {s: signal.signal(s, _as_interrupt) for s in _SIGNAL_EXITS}
        sys.unraisablehook = _unraisable(hook)
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        sys.unraisablehook = hook


class _OncePerKind(logging.Filter):
    """A warning once per kind (its logger and message text): a 999-part panel says that a
    part's scale bar does not fit once, not for every part."""

    def __init__(self) -> None:
        super().__init__()
        self.seen: set[tuple[str, str]] = set()

    def filter(self, record: logging.LogRecord) -> bool:
        if record.levelno < logging.WARNING:
            return True
        key = (record.name, str(record.msg))
        if key in self.seen:
            return False
        self.seen.add(key)
        return True


class _OursOnly(logging.Filter):
    """Only this tool's own log records (``substrate``, ``registration``): a library's log
    line is its internal text, not a message to the user (SurfaceTopography's igor2 reader,
    trying a file that is not Igor's, logged 1.5 kB of the file's bytes as an ERROR before
    the one-line refusal). With ``--verbose`` everything is shown."""

    def filter(self, record: logging.LogRecord) -> bool:
        return record.name.split(".")[0] in ("substrate", "registration")


def _one_line(msg: object) -> str:
    """A message as one line: control characters (a newline in a file name) escaped."""
    s = str(msg)
    return s if s.isprintable() else "".join(c if c.isprintable() else ascii(c)[1:-1]
                                             for c in s)


def _internal(e: BaseException, verbose: bool) -> int:
    """An error no check caught: one line (the traceback with -v), exit 70, never a verdict."""
    if verbose:
        traceback.print_exception(e)
    tb = traceback.extract_tb(e.__traceback__)
    where = f" at {Path(tb[-1].filename).name}:{tb[-1].lineno}" if tb else ""
    print(f"substrate: internal error ({type(e).__name__}{where}): a defect of this tool, not "
          f"a verdict on the input; exit {EXIT_INTERNAL} (-v shows the traceback)",
          file=sys.stderr)
    return EXIT_INTERNAL


def main(argv: list[str] | None = None) -> int:
    _STOPPED.clear()
    with _signals_as_interrupt():
        try:
            return _main(argv)
        except KeyboardInterrupt:  # during parsing or the cache set-up
            return _interrupted()
        finally:  # a writer interrupted while its context manager was entered left its
            # temporary to this (no writer of this command runs any more)
            remove_live_temporaries()


def _interrupted() -> int:
    code, what = _SIGNAL_EXITS.get(_STOPPED[-1] if _STOPPED else 0, (130, "interrupted"))
    print(f"substrate: {what}; no partial file was left under a final name", file=sys.stderr)
    return code


def _main(argv: list[str] | None) -> int:
    _private_caches()
    parser = make_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    for h in logging.getLogger().handlers:  # a fresh memory of warnings for each command
        for f in [f for f in h.filters if isinstance(f, _OncePerKind | _OursOnly)]:
            h.removeFilter(f)
        h.addFilter(_OncePerKind())
        if not args.verbose:
            h.addFilter(_OursOnly())
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_INVALID
    if hasattr(args, "allow_large_scans"):
        from ..metrology.scan import allow_large

        allow_large(args.allow_large_scans)
    try:
        return int(args.func(args))
    except ContradictionError as e:
        print(f"substrate: contradiction: {_one_line(e)}", file=sys.stderr)
        return EXIT_INVALID
    except SubstrateError as e:
        print(f"substrate: error: {_one_line(e)}", file=sys.stderr)
        return EXIT_INVALID
    except BrokenPipeError:  # e.g. piped into head
        return EXIT_OK
    except OSError as e:  # a place the system refuses: one line, never exit 1 (a failed part)
        where = f"{e.filename}: " if e.filename else ""
        print(f"substrate: error: {_one_line(where)}{e.strerror or type(e).__name__}",
              file=sys.stderr)
        return EXIT_INVALID
    except KeyboardInterrupt:
        return _interrupted()
    except MemoryError:
        print("substrate: error: out of memory: the input needs more memory than this "
              "machine has free", file=sys.stderr)
        return EXIT_INVALID
    except Exception as e:  # noqa: BLE001 (the boundary: a defect is one line, exit 70)
        return _internal(e, args.verbose)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
