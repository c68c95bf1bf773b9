"""Atomic file output: write to a temporary file in the same folder, then rename into place.

A reader (or a manifest) never sees a half-written file: until the rename the file does not
exist under its name, and the rename is atomic on POSIX file systems. Outputs go only to
regular files or new names: a device, FIFO, socket or folder in the way is refused, never
replaced. Temporaries are named ``.<name>.<random>.part``, so a build can find and remove the
ones an interrupted run left.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import secrets
import stat
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import BinaryIO

from .errors import OutputError, SubstrateError

__all__ = ["atomic_open", "atomic_path", "atomic_write_bytes", "atomic_write_text",
           "check_output_target", "read_input", "remove_live_temporaries", "sha256_file",
           "watch_folder", "TEMP_SUFFIX"]

#: suffix of every temporary the writers leave while a file is being written
TEMP_SUFFIX = ".part"

_KINDS = ((stat.S_ISDIR, "folder"), (stat.S_ISCHR, "character device"),
          (stat.S_ISBLK, "block device"), (stat.S_ISFIFO, "FIFO"), (stat.S_ISSOCK, "socket"))


#: folder (real path) -> what is told of each temporary made there and each file put in place
_WATCH: dict[str, Callable[..., None]] = {}


@contextlib.contextmanager
def watch_folder(folder: str | Path, tell: Callable[..., None]) -> Iterator[None]:
    """While the block runs, ``tell("temp", path, final)`` for each temporary
    :func:`atomic_path` makes in ``folder`` (to be renamed ``final``) and ``tell("file",
    path)`` for each file it puts in place there (the output folder's journal: what a build
    wrote, so that ``--force`` removes only that)."""
    key = os.path.realpath(folder)
    _WATCH[key] = tell
    try:
        yield
    finally:
        _WATCH.pop(key, None)


def _tell(kind: str, path: Path, *more: Path) -> None:
    if _WATCH:
        tell = _WATCH.get(os.path.realpath(path.parent))
        if tell is not None:
            tell(kind, path, *more)


def _reason(e: OSError) -> str:
    return e.strerror or type(e).__name__


def check_output_target(path: str | Path) -> Path:
    """``path`` if a file may be written there: a new name or a regular file.

    Raises :class:`OutputError` naming the place and the reason otherwise.
    """
    path = Path(path)
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return path
    except OSError as e:
        raise OutputError(f"{path}: cannot write here ({_reason(e)})") from None
    for test, kind in _KINDS:
        if test(mode):
            raise OutputError(f"{path}: is a {kind}; outputs go only to regular files or new "
                              "names")
    return path


def read_input(path: str | Path, *, limit: int, what: str,
               error: type[SubstrateError] = SubstrateError,
               head: int | None = None) -> tuple[bytes, int]:
    """(the bytes of ``path``, its size): the whole file, or its first ``head`` bytes.

    Only a regular file of at most ``limit`` bytes is read: a folder, device, FIFO or socket
    is refused before it is opened (and the open does not block, in case one replaced the
    file in between), so ``/dev/zero`` or a FIFO never hangs the reader. Every refusal is
    one ``error`` naming the place, the ``what`` and the reason.
    """
    path = Path(path)

    def refuse(reason: str) -> SubstrateError:
        return error(f"{path}: cannot read {what} ({reason})")

    try:
        st = os.stat(path)
    except OSError as e:
        raise refuse(_reason(e)) from None
    for test, kind in _KINDS:
        if test(st.st_mode):
            raise refuse(f"a {kind}, not a regular file")
    if st.st_size > limit:
        raise error(f"{path}: {st.st_size:,} bytes is too large for a {what} (the cap for "
                    f"{what}s is {limit:,} bytes, {limit / 1024**3:.3g} GiB)")
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as e:
        raise refuse(_reason(e)) from None
    with os.fdopen(fd, "rb", closefd=True) as fh:
        now = os.fstat(fd)
        if not stat.S_ISREG(now.st_mode):
            raise refuse("not a regular file")
        # read(n) allocates n bytes first: ask for what the file holds (and one byte more, to
        # see it grow past the cap), not for the cap (a 4.8 GB request for a 2 x 2 px PTM
        # was a MemoryError under ``ulimit -v 4194304``)
        n = min(limit, max(now.st_size, st.st_size)) + 1
        try:
            data = fh.read(n if head is None else min(head, n))
        except OSError as e:
            raise refuse(_reason(e)) from None
        if head is None and len(data) > limit:
            raise error(f"{path}: more than {limit:,} bytes is too large for a {what} (the "
                        f"cap for {what}s is {limit:,} bytes, {limit / 1024**3:.3g} GiB)")
        return data, st.st_size


#: the temporaries :func:`atomic_path` made and has not yet renamed or removed (their names)
_LIVE: set[str] = set()


def _new_temporary(path: Path) -> str:
    """Make an empty temporary beside ``path``; its name is in :data:`_LIVE` before the file
    exists, so an interrupt landing anywhere in here (Ctrl-C, or SIGTERM turned into one,
    between any two steps) leaves a name :func:`remove_live_temporaries` finds."""
    for _ in range(100):
        name = os.path.join(path.parent, f".{path.name}.{secrets.token_hex(6)}{TEMP_SUFFIX}")
        _LIVE.add(name)
        try:
            fd = os.open(name, os.O_RDWR | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0),
                         0o600)
        except FileExistsError:  # another run's temporary: never ours to remove
            _LIVE.discard(name)
            continue
        os.close(fd)
        return name
    raise FileExistsError(f"no free temporary name beside {path.name}")


def remove_live_temporaries() -> list[str]:
    """Remove the temporaries of writers that never reached their clean-up (an interrupt
    landing while a context manager was entered); the names removed. Called by the command
    line when a command ends, when no writer of this process can still be running."""
    gone = []
    for name in list(_LIVE):
        _LIVE.discard(name)
        with contextlib.suppress(FileNotFoundError):
            os.unlink(name)
            gone.append(name)
    return gone


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path`` for a writer that wants a file name (not a file
    object); renamed to ``path`` if the block succeeds, removed otherwise.

    Signal masks cannot make this safe: a signal sent to the process is delivered to any
    thread not blocking it (OpenBLAS's, OCC's), and Python runs the handler in the main
    thread at the next bytecode, which may be inside ``mkstemp`` after the file was made and
    before its name was returned (1 run in 50 of a build killed at stage 2 left its STEP
    ``.part`` so). The name is therefore chosen and recorded before the file is made.
    """
    path = check_output_target(path)
    tmp = None
    try:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = _new_temporary(path)
        except OSError as e:
            raise OutputError(f"{path}: cannot write here ({_reason(e)})") from None
        _tell("temp", Path(tmp), path)
        yield Path(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
        _LIVE.discard(tmp)
        _tell("file", path)
    except BaseException as e:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            _LIVE.discard(tmp)
        if isinstance(e, OSError) and not isinstance(e, OutputError):
            raise OutputError(f"{path}: cannot write ({_reason(e)})") from None
        raise


@contextlib.contextmanager
def atomic_open(path: str | Path) -> Iterator[BinaryIO]:
    """Open ``path`` for binary writing; the file appears only if the block succeeds."""
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        yield fh


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    with atomic_open(path) as fh:
        fh.write(data)
    return Path(path)


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def sha256_file(path: str | Path, chunk: int = 1 << 22) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while b := fh.read(chunk):
            h.update(b)
    return h.hexdigest()
